"""The one training loop of ``dill pretrain-encoder``, ``dill pretrain-policy`` and ``dill finetune``.

:func:`train` owns what every trainer shares: AdamW with a warm-up + cosine schedule, resume
from ``last.pt`` (refused when the checkpoint was written by another run), a checkpoint every
``checkpoint_every`` steps, the data-parallel plumbing (:mod:`dill_cli.train.distributed`),
optional gradient clipping and weight EMA, the loss history, ``on_step`` and the timing; it
builds each step's batch one step ahead, in a thread, while the previous step computes. A
trainer hands it a :class:`Step`: how to build step ``i``'s batch and which losses to take
from the model's outputs; it builds the model before and writes its own files after.

Every step is a pure function of (params, step): the trainer's batch depends on the step
index alone, and SIGReg's directions come from :func:`step_generator`, so a run resumed from
its last checkpoint continues exactly as the uninterrupted run would have.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np
import torch
from torch import Tensor, nn

from dill_cli.config import recorded_dict
from dill_cli.errors import DataError
from dill_cli.checkpoints import load_checkpoint, save_checkpoint
from dill_cli.train.distributed import Dist, to_device

__all__ = ["LoopConfig", "Step", "Trained", "train", "recorded_config", "step_generator", "warmup_cosine"]

OnStep = Callable[[int, dict], None]
#: loop fields whose value 0 means "off"; a run with them off records its config without them
_OFF_BY_ZERO = ("grad_clip", "ema")


class LoopConfig(Protocol):
    """The fields of a trainer's config section that the loop reads."""

    seed: int
    steps: int
    lr: float
    weight_decay: float
    warmup_steps: int
    grad_clip: float
    ema: float
    checkpoint_every: int


@dataclass
class Step:
    """What differs between the trainers: one step's batch and its losses.

    ``batch(i)``: this rank's slice of step ``i``'s batch (CPU tensors; the loop moves them).
    ``net``: the module the loop calls as ``net(batch)`` under autocast (DDP wraps it, so it
    must run every forward pass of the step and hold exactly the trained parameters).
    ``losses(outputs, batch, generator)``: the loss terms of the (float32) outputs, ``loss``
    their weighted sum; ``generator`` is the step's seeded RNG (:func:`step_generator`).
    ``find_unused_parameters``: some parameters get no gradient (DDP must not wait for them).
    """

    batch: Callable[[int], dict]
    net: nn.Module
    losses: Callable[[dict, dict, torch.Generator], dict[str, Tensor]]
    find_unused_parameters: bool = False


@dataclass
class Trained:
    """What the loop leaves for the trainer's metrics: the history and the timing."""

    start: int  # the step the run resumed from (0: a fresh run)
    history: list[dict]  # one row per step: the loss terms (averaged over ranks) and the learning rate
    train_seconds: float  # wall time of this process's steps (data, forward, backward, update)
    data_seconds: float  # the part spent waiting for batches (built one step ahead, in a thread)

    @property
    def done(self) -> int:
        """Steps this process ran (the run's steps less those it resumed from)."""
        return len(self.history) - self.start

    @property
    def seconds_per_step(self) -> float:
        return self.train_seconds / max(1, self.done)

    @property
    def data_share(self) -> float:
        return self.data_seconds / max(self.train_seconds, 1e-9)

    @property
    def first(self) -> dict:
        return self.history[0] if self.history else {}

    @property
    def final(self) -> dict[str, float]:
        """The loss terms averaged over the last 20 steps (fewer in a shorter run)."""
        tail = self.history[-max(1, min(20, len(self.history))):]
        return {k: float(np.mean([r[k] for r in tail])) for k in tail[-1] if k != "lr"}


def warmup_cosine(step: int, total: int, warmup: int, min_ratio: float = 0.05) -> float:
    """Learning-rate multiplier: linear warm-up to 1, then cosine decay to ``min_ratio``."""
    if step < warmup:
        return (step + 1) / max(1, warmup)
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    return min_ratio + (1.0 - min_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


def step_generator(seed: int, step: int) -> torch.Generator:
    """The RNG of step ``step`` (SIGReg's directions): resampled every step, a function of (seed, step)."""
    return torch.Generator().manual_seed(seed * 1_000_003 + step)


def recorded_config(cfg: Any) -> dict:
    """``cfg`` as checkpoints record it (and resume compares it). Gradient clipping and EMA
    appear only when on, and keys that a section gained later (``dill_cli.config.ADDED_LATER``)
    only when set, so that a run that leaves them off records what it did before they existed,
    and its older checkpoints still resume."""
    return {k: v for k, v in recorded_dict(cfg).items() if not (k in _OFF_BY_ZERO and v == 0)}


class _Ema:
    """Exponential moving average of the trained parameters, updated after every step:
    ``avg = decay * avg + (1 - decay) * p``."""

    def __init__(self, params: list[nn.Parameter], decay: float) -> None:
        self.params, self.decay = params, decay
        self.avg = [p.detach().clone() for p in params]

    @torch.no_grad()
    def update(self) -> None:
        for a, p in zip(self.avg, self.params):
            a.lerp_(p, 1.0 - self.decay)

    @torch.no_grad()
    def load(self, avg: list[Tensor]) -> None:
        for a, saved in zip(self.avg, avg):
            a.copy_(saved)

    @torch.no_grad()
    def copy_to_params(self) -> None:
        for p, a in zip(self.params, self.avg):
            p.copy_(a)


def train(cfg: LoopConfig, dist: Dist, model: nn.Module, step: Step, last: Path, identity: dict, resume: bool,
          on_step: OnStep | None = None, legacy: dict | None = None) -> Trained:
    """Train ``model`` (on ``dist.device``) for ``cfg.steps`` steps of ``step``, checkpointing to ``last``.

    ``identity``: what names the run in its checkpoint (:func:`recorded_config` and the
    like); ``--resume`` refuses a ``last`` whose identity differs (one-line DataError),
    ``legacy`` giving the value of a key that older checkpoints lack. Rank 0 alone writes
    ``last`` and calls ``on_step(i, row)``. With ``cfg.ema`` the model ends holding the
    averaged weights (``last`` keeps the raw ones, to resume from)."""
    params = [p for p in model.parameters() if p.requires_grad]
    # fused: one kernel over all parameters instead of a Python loop of small ops (the same update)
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: warmup_cosine(s, cfg.steps, cfg.warmup_steps))
    ema = _Ema(params, cfg.ema) if cfg.ema else None
    start, history = 0, []
    if resume and last.exists():
        ck = load_checkpoint(last)
        if {k: ck.get(k, (legacy or {}).get(k)) for k in identity} != identity:
            raise DataError(f"{last}: was written with other parameters; run without --resume to start over")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        if ema:
            ema.load(ck["ema"])
        start, history = int(ck["step"]), ck["history"]
    net = dist.wrap(step.net, find_unused_parameters=step.find_unused_parameters)

    def _step(i: int, batch: dict) -> None:
        with dist.autocast():
            out = net(batch)
        # the losses in float32, outside autocast (bf16 on CUDA)
        out = {k: v.float() if torch.is_tensor(v) else v for k, v in out.items()}
        losses = step.losses(out, batch, step_generator(cfg.seed, i))
        opt.zero_grad(set_to_none=True)
        losses["loss"].backward()
        if cfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
        opt.step()
        sched.step()
        if ema:
            ema.update()
        row = dist.mean(losses)
        row["lr"] = float(sched.get_last_lr()[0])
        history.append(row)

    def checkpoint(i: int) -> None:
        if dist.is_main:
            save_checkpoint(last, {"model": model.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                                   "step": i, "history": history, **({"ema": ema.avg} if ema else {}), **identity})
        dist.barrier()

    t_data = t_step = 0.0
    model.train()
    # Step i+1's batch is built in a thread while step i computes: a batch is a pure function
    # of the step index, so the order of work changes nothing, and torch's kernels release the GIL.
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="batch")
    ahead = pool.submit(step.batch, start) if start < cfg.steps else None
    try:
        for i in range(start, cfg.steps):
            t0 = time.perf_counter()
            batch = to_device(ahead.result(), dist.device)
            ahead = pool.submit(step.batch, i + 1) if i + 1 < cfg.steps else None
            t1 = time.perf_counter()
            _step(i, batch)
            t2 = time.perf_counter()
            t_data, t_step = t_data + (t1 - t0), t_step + (t2 - t0)
            if on_step and dist.is_main:
                on_step(i, history[-1])
            if (i + 1) % cfg.checkpoint_every == 0 or i + 1 == cfg.steps:
                checkpoint(i + 1)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    if ema:
        ema.copy_to_params()
    return Trained(start, history, t_step, t_data)
