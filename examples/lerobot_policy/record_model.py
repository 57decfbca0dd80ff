"""Write ``model.json``: what an external model is and what its training cost, for ``dill report``.

``dill report`` shows every ``<reports_dir>/eval_external/<run>/shortcut.json`` as an external
model's row of the shortcut table; the ``model.json`` beside it names the model and states its
training cost and seed. Everything here is read from LeRobot's own files (the checkpoint's
``train_config.json`` and ``config.json``, the ``lerobot-train`` log), never typed in.

    python record_model.py PRETRAINED_MODEL_DIR TRAIN_LOG TRAIN_SECONDS OUT_JSON [LABEL]

Standard library only (runs in either environment).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

#: one line of lerobot-train's progress log: "step:2K smpl:64K ep:1K epch:13.02 loss:0.213 ..."
LOG_LINE = re.compile(r"step:(?P<step>[\d.]+[KMB]?) .*?loss:(?P<loss>[-\d.e]+)")


def _count(text: str) -> int:
    """lerobot's abbreviated counts ("2K", "1.5M") as integers."""
    scale = {"K": 1e3, "M": 1e6, "B": 1e9}.get(text[-1], 1)
    return int(round(float(text.rstrip("KMB")) * scale))


def read_losses(log: Path) -> list[tuple[int, float]]:
    """(step, loss) of every progress line of a lerobot-train log (its ``log_freq`` lines)."""
    return [(_count(m["step"]), float(m["loss"])) for m in LOG_LINE.finditer(log.read_text(errors="replace"))]


def record(pretrained: Path, log: Path, seconds: float, label: str | None = None) -> dict:
    """The model description: LeRobot's training config, its final logged loss and the wall time."""
    train = json.loads((pretrained / "train_config.json").read_text())
    policy = json.loads((pretrained / "config.json").read_text())
    losses = read_losses(log)
    if not losses:
        raise SystemExit(f"{log}: no 'step:... loss:...' line (is it lerobot-train's log?)")
    steps = int(train["steps"])
    params = re.search(r"num_learnable_params=(\d+)", log.read_text(errors="replace"))
    from importlib import metadata

    try:
        version = metadata.version("lerobot")
    except metadata.PackageNotFoundError:  # run from dill's venv: the checkpoint's trainer version is unknown here
        version = None
    return {
        "kind": "external_model",
        "label": label or f"LeRobot {policy['type'].upper()}",
        "framework": "lerobot" + (f" {version}" if version else ""),
        "trainer": "lerobot-train",
        "policy_type": policy["type"],
        "seed": train["seed"],
        "steps": steps,
        "batch_size": int(train["batch_size"]),
        "train_seconds": round(float(seconds), 1),
        "seconds_per_step": round(float(seconds) / steps, 4),
        "final_loss": losses[-1][1],
        "loss_curve": losses,
        "learnable_params": int(params.group(1)) if params else None,
        "dataset": {"repo_id": train["dataset"]["repo_id"], "root": train["dataset"]["root"]},
        "policy": {k: policy.get(k) for k in ("chunk_size", "n_action_steps", "vision_backbone",
                                               "pretrained_backbone_weights", "dim_model", "n_encoder_layers",
                                               "n_decoder_layers", "use_vae", "input_features")},
        "optimizer_lr": policy.get("optimizer_lr"),
        "checkpoint": str(pretrained),
    }


if __name__ == "__main__":
    if len(sys.argv) not in (5, 6):
        raise SystemExit("usage: python record_model.py PRETRAINED_MODEL_DIR TRAIN_LOG TRAIN_SECONDS OUT_JSON [LABEL]")
    out = Path(sys.argv[4])
    out.parent.mkdir(parents=True, exist_ok=True)
    model = record(Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3]), sys.argv[5] if len(sys.argv) == 6 else None)
    out.write_text(json.dumps(model, indent=2) + "\n")
    print(f"{model['label']}: {model['steps']} steps x batch {model['batch_size']}, {model['train_seconds']} s, "
          f"seed {model['seed']}, final loss {model['final_loss']}; wrote {out}")
