"""LeRobot's inference path, as a subprocess that answers action-chunk requests on stdin / stdout.

Runs in the LeRobot environment (``.venv-lerobot``), never imports dill. It loads a policy saved by
``lerobot-train`` (``<output_dir>/checkpoints/<step>/pretrained_model``) the way LeRobot's own
policy server (``lerobot.async_inference.policy_server``) does: ``get_policy_class(type)
.from_pretrained(path)`` and ``make_pre_post_processors(config, pretrained_path=path)``; then, per
request, the preprocessor (batching, normalisation with the dataset's stats), ``predict_action_chunk``
and the postprocessor (unnormalisation) on each action of the chunk.

    python lerobot_worker.py PRETRAINED_MODEL_DIR

Framing (both directions): a 4-byte big-endian length, a JSON header of that length, then the raw
bytes the header announces. The worker first sends ``{"ready": true, ...}`` with the policy's
camera keys, image size and chunk sizes. A request is ``{"op": "reset"}`` or ``{"op": "chunk",
"instruction": str, "images": {key: [H, W, 3]}, "state": n}`` followed by the uint8 images in key
order and the float32 state; the answer is ``{"shape": [K, D]}`` followed by float32 actions, or
``{"error": "..."}``.
"""

from __future__ import annotations

import json
import os
import struct
import sys
from typing import BinaryIO


def read_message(stream: BinaryIO) -> tuple[dict, bytes] | None:
    """(header, payload) of the next message, or None at end of stream."""
    head = stream.read(4)
    if len(head) < 4:
        return None
    header = json.loads(stream.read(struct.unpack(">I", head)[0]))
    size = int(header.get("payload_bytes", 0))
    payload = stream.read(size) if size else b""
    if len(payload) != size:
        return None
    return header, payload


def write_message(stream: BinaryIO, header: dict, payload: bytes = b"") -> None:
    """Send one message (header and payload) and flush."""
    text = json.dumps({**header, "payload_bytes": len(payload)}).encode()
    stream.write(struct.pack(">I", len(text)) + text + payload)
    stream.flush()


def main(path: str) -> int:
    """Serve ``path``'s policy until stdin closes; 0 on a clean end."""
    import numpy as np
    import torch

    # one thread per worker: dill runs one worker per evaluation process, one per core
    torch.set_num_threads(int(os.environ.get("LEROBOT_WORKER_THREADS", "1")))
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    out = sys.stdout.buffer
    sys.stdout = sys.stderr  # LeRobot's prints must not corrupt the framed channel
    config = PreTrainedConfig.from_pretrained(path)
    policy = get_policy_class(config.type).from_pretrained(path)
    policy.to("cpu")
    policy.eval()
    device = {"device": "cpu"}
    preprocessor, postprocessor = make_pre_post_processors(
        policy.config, pretrained_path=path, preprocessor_overrides={"device_processor": device},
        postprocessor_overrides={"device_processor": device})
    images = {k: list(f.shape) for k, f in policy.config.input_features.items() if k.startswith("observation.image")}
    state = policy.config.input_features.get("observation.state")
    write_message(out, {"ready": True, "type": config.type, "images": images,
                        "state_dim": int(state.shape[0]) if state is not None else 0,
                        "chunk_size": int(getattr(policy.config, "chunk_size", 0) or 0),
                        "n_action_steps": int(getattr(policy.config, "n_action_steps", 0) or 0)})
    inp = sys.stdin.buffer
    while (msg := read_message(inp)) is not None:
        header, payload = msg
        try:
            if header.get("op") == "reset":
                policy.reset()
                write_message(out, {"ok": True})
                continue
            obs, offset = {}, 0
            for key, shape in header["images"].items():
                n = int(np.prod(shape))
                rgb = np.frombuffer(payload, np.uint8, n, offset).reshape(shape)
                offset += n
                # as LeRobot's policy server prepares an image: (1, C, H, W) float in [0, 1]
                obs[key] = torch.from_numpy(rgb.copy()).permute(2, 0, 1).float().div(255).unsqueeze(0)
            if header.get("state"):
                obs["observation.state"] = torch.from_numpy(
                    np.frombuffer(payload, np.float32, int(header["state"]), offset).copy())
            obs["task"] = header.get("instruction", "")
            with torch.inference_mode():
                batch = preprocessor(obs)
                chunk = policy.predict_action_chunk(batch)
                if chunk.ndim != 3:
                    chunk = chunk.unsqueeze(0)
                actions = torch.stack([postprocessor(chunk[:, i, :]) for i in range(chunk.shape[1])], dim=1)
            a = actions[0].detach().cpu().numpy().astype(np.float32)
            write_message(out, {"shape": list(a.shape)}, a.tobytes())
        except Exception as e:  # noqa: BLE001 - the client turns it into one error line
            write_message(out, {"error": f"{type(e).__name__}: {e}"})
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python lerobot_worker.py PRETRAINED_MODEL_DIR")
    raise SystemExit(main(sys.argv[1]))
