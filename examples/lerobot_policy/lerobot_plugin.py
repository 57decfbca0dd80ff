"""A LeRobot policy as a dill plug-in (``py:MODULE:FACTORY``, dill_cli/interface.py version 1).

LeRobot cannot share dill's environment (its pins: docs/lerobot.md), so this plug-in, which runs
inside dill, starts ``lerobot_worker.py`` in the LeRobot environment and talks to it over a pipe:
each ``predict_chunk`` sends the camera image, the proprioception and the instruction, and the
worker answers with the chunk that LeRobot's own inference path computed (``from_pretrained``, the
saved pre/post-processors, ``predict_action_chunk``). It imports numpy only, never lerobot.

    LEROBOT_POLICY=/tmp/lerobot_work/act/checkpoints/last/pretrained_model \\
      dill evaluate --protocol shortcut --policy py:examples/lerobot_policy/lerobot_plugin.py:make_policy
    LEROBOT_POLICY=... dill serve --policy py:examples/lerobot_policy/lerobot_plugin.py:make_policy --port 8765

Environment: ``LEROBOT_POLICY`` (required) the ``pretrained_model`` directory ``lerobot-train``
saved; ``LEROBOT_PYTHON`` the LeRobot environment's interpreter (default: ``.venv-lerobot`` at the
repository root); ``LEROBOT_REPLAN_EVERY`` actions executed per chunk (default: the policy's own
``n_action_steps``).
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from lerobot_worker import read_message, write_message  # noqa: E402 - the framing both sides share

REPO = HERE.parents[1]
IMAGE_PREFIX = "observation.images."


class LeRobotChunkPolicy:
    """The ChunkPolicy: one LeRobot worker process per instance (dill builds one per evaluation worker)."""

    interface_version = 1

    def __init__(self, pretrained: str | Path, python: str | Path, replan_every: int | None = None):
        pretrained, python = Path(pretrained), Path(python)
        if not (pretrained / "config.json").is_file():
            raise FileNotFoundError(f"{pretrained}: no config.json (expected lerobot-train's pretrained_model dir)")
        if not Path(python).exists():
            raise FileNotFoundError(f"{python}: no LeRobot environment (run `make lerobot-env`)")
        env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
        self._proc = subprocess.Popen([str(python), str(HERE / "lerobot_worker.py"), str(pretrained)],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        atexit.register(self.close)
        ready = read_message(self._proc.stdout)
        if ready is None or not ready[0].get("ready"):
            self.close()
            raise RuntimeError(f"the LeRobot worker for {pretrained} did not start (its stderr says why)")
        info = ready[0]
        self.info = info
        self.images: dict[str, list[int]] = info["images"]  # key -> (C, H, W)
        self.state_dim = int(info["state_dim"])
        sizes = {tuple(s[1:]) for s in self.images.values()}
        if len(sizes) != 1 or len(next(iter(sizes))) != 2 or len(set(next(iter(sizes)))) != 1:
            self.close()
            raise ValueError(f"{pretrained}: image features {self.images}; this plug-in needs square images of one size")
        self.resolution = int(next(iter(sizes))[0])
        self.replan_every = int(replan_every or info["n_action_steps"] or info["chunk_size"] or 1)

    def reset(self) -> None:
        write_message(self._proc.stdin, {"op": "reset"})
        self._answer()

    def predict_chunk(self, observation, instruction: str) -> np.ndarray:
        shapes, parts = {}, []
        for key in self.images:
            cam = key[len(IMAGE_PREFIX):] if key.startswith(IMAGE_PREFIX) else key.split(".")[-1]
            frame = observation.frames.get(cam) or next(iter(observation.frames.values()))
            rgb = np.ascontiguousarray(frame.rgb, dtype=np.uint8)
            shapes[key] = list(rgb.shape)
            parts.append(rgb.tobytes())
        header = {"op": "chunk", "instruction": instruction, "images": shapes}
        if self.state_dim:
            state = np.zeros(self.state_dim, np.float32)
            p = np.asarray(observation.proprio, np.float32).reshape(-1)[: self.state_dim]
            state[: len(p)] = p
            header["state"] = self.state_dim
            parts.append(state.tobytes())
        write_message(self._proc.stdin, header, b"".join(parts))
        header, payload = self._answer()
        return np.frombuffer(payload, np.float32).reshape(header["shape"]).copy()

    def _answer(self) -> tuple[dict, bytes]:
        msg = read_message(self._proc.stdout)
        if msg is None:
            raise RuntimeError(f"the LeRobot worker ended (exit code {self._proc.poll()})")
        if "error" in msg[0]:
            raise RuntimeError(f"LeRobot worker: {msg[0]['error']}")
        return msg

    def close(self) -> None:
        """End the worker (idempotent): closing its stdin ends its loop."""
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            try:
                proc.stdin.close()
                proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                proc.kill()


def make_policy() -> LeRobotChunkPolicy:
    """The plug-in factory: the policy in ``$LEROBOT_POLICY``, run by ``$LEROBOT_PYTHON``."""
    path = os.environ.get("LEROBOT_POLICY")
    if not path:
        raise RuntimeError("set LEROBOT_POLICY to lerobot-train's pretrained_model directory")
    python = os.environ.get("LEROBOT_PYTHON", str(REPO / ".venv-lerobot" / "bin" / "python"))
    replan = os.environ.get("LEROBOT_REPLAN_EVERY")
    return LeRobotChunkPolicy(path, python, int(replan) if replan else None)
