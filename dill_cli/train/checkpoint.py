"""The training loops' learning-rate schedule and optimiser step (the checkpoint files that let a
killed run continue: :mod:`dill_cli.checkpoints`)."""

from __future__ import annotations

import math

import torch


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
