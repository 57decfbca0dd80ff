"""Atomic checkpoints that let a killed training run continue where it stopped."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import torch

from dill_cli.atomic import atomic_output
from dill_cli.errors import DataError


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` with torch.save to a temporary file, then rename it onto ``path``."""
    with atomic_output(path) as tmp:
        torch.save(payload, tmp)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint`; a bad file is a one-line DataError."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: no such checkpoint")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unreadable checkpoint is the same user error
        raise DataError(f"{path}: not a readable checkpoint ({type(e).__name__})") from None


def warmup_cosine(step: int, total: int, warmup: int, min_ratio: float = 0.05) -> float:
    """Learning-rate multiplier: linear warm-up to 1, then cosine decay to ``min_ratio``."""
    if step < warmup:
        return (step + 1) / max(1, warmup)
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    return min_ratio + (1.0 - min_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


def optimizer_step(losses: dict[str, torch.Tensor], opt: torch.optim.Optimizer, sched, dist, history: list[dict]) -> dict:
    """Backward ``losses["loss"]``, step the optimizer and the schedule, and append the
    step's loss terms (averaged over ranks by ``dist.mean``) and learning rate to ``history``."""
    opt.zero_grad(set_to_none=True)
    losses["loss"].backward()
    opt.step()
    sched.step()
    row = dist.mean(losses)
    row["lr"] = float(sched.get_last_lr()[0])
    history.append(row)
    return row
