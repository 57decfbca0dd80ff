"""Data-parallel training (DDP on ``torch.distributed``) and mixed precision (device selection: :mod:`dill_cli.devices`).

Every training stage runs unchanged in one process or under ``torchrun``::

    torchrun --nproc-per-node=4 -m dill_cli.cli pretrain-policy --variant dill --device cuda

:func:`distributed` reads torchrun's environment (``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK``,
``MASTER_ADDR``, ``MASTER_PORT``) and joins the process group (NCCL on CUDA, gloo on the
CPU); without those variables (or with ``WORLD_SIZE=1``) it is a no-op single-process
context, and the trainers run exactly the code they ran before DDP existed.

How a step is split (:class:`Dist`):

* **Data.** A step's *global* batch indices are a pure function of (seed, step), the same
  on every rank. :meth:`Dist.shard` gives rank r the r-th of ``world_size`` equal
  contiguous slices, and the rank materialises (decodes, transforms, collates) only its
  slice, so data preparation is parallel too. The global batch must be divisible by the
  world size (:meth:`Dist.check_divisible`).
* **Batch-statistic losses.** InfoNCE's in-batch negatives and SIGReg's empirical
  characteristic function are functions of the whole batch, so they are computed on
  embeddings gathered from every rank (:meth:`Dist.gather`, autograd-aware): each rank
  evaluates the single-process loss of the global batch, in the single-process row order
  (contiguous slices, concatenated by rank). Per-sample terms (the L1 action loss) stay
  local: the mean over the local slice.
* **Gradients.** See :meth:`Dist.gather` for why neither kind of term needs rescaling.
* **Side effects.** Only rank 0 (:attr:`Dist.is_main`) writes checkpoints, metrics,
  plots and caches and drives the progress bar; the others wait at :meth:`Dist.barrier`.

Mixed precision: on CUDA the forward passes run under ``torch.autocast("cuda",
dtype=torch.bfloat16)`` (:meth:`Dist.autocast`); the losses are computed outside it in
float32. On the CPU nothing changes (float32 throughout).
"""

from __future__ import annotations

import contextlib
import os
import warnings
from dataclasses import dataclass
from typing import Iterator

import numpy as np
import torch
from torch import Tensor, nn

from dill_cli.devices import resolve_device
from dill_cli.errors import ConfigError

__all__ = ["Dist", "distributed", "process_rank", "to_device"]


def process_rank() -> int:
    """This process's global rank as torchrun set it (0 when not launched by torchrun).
    Cheap (no torch.distributed call): the CLI uses it to keep non-zero ranks quiet."""
    return int(os.environ.get("RANK", "0") or 0)


def to_device(batch: dict, device: torch.device) -> dict:
    """Every tensor of ``batch`` on ``device`` (a no-op on the CPU: the same tensors)."""
    if device.type == "cpu":
        return batch
    return {k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v for k, v in batch.items()}


@dataclass
class Dist:
    """This process's place in the run (a single process: rank 0 of 1, no collectives)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def enabled(self) -> bool:
        """True under torchrun with more than one process."""
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Rank 0: the process that writes files and reports progress."""
        return self.rank == 0

    # --- synchronisation -------------------------------------------------------------------------
    def barrier(self) -> None:
        if not self.enabled:
            return
        if self.device.type == "cuda":  # NCCL: name the rank's GPU rather than let it guess
            torch.distributed.barrier(device_ids=[self.device.index])
        else:
            torch.distributed.barrier()

    @contextlib.contextmanager
    def main_first(self) -> Iterator[None]:
        """Rank 0 runs the body first (e.g. computes and caches the encoder targets); the
        others wait, then run it (and find the cache)."""
        if not self.is_main:
            self.barrier()
        yield
        if self.is_main:
            self.barrier()

    # --- data --------------------------------------------------------------------------------------
    def check_divisible(self, size: int, key: str) -> None:
        """A ConfigError unless the global batch ``size`` splits into equal per-rank slices."""
        if size % self.world_size:
            raise ConfigError(f"bad value for '{key}': the global batch of {size} must be divisible by "
                              f"the world size {self.world_size} (torchrun --nproc-per-node x --nnodes)")

    def shard(self, indices: np.ndarray) -> np.ndarray:
        """This rank's contiguous slice of a step's global batch indices."""
        n = len(indices)
        if n % self.world_size:
            raise ConfigError(f"a step's batch has {n} items, not divisible by the world size {self.world_size} "
                              "(the dataset holds fewer items than the configured batch: lower the batch)")
        per = n // self.world_size
        return indices[self.rank * per:(self.rank + 1) * per]

    # --- losses ------------------------------------------------------------------------------------
    def gather(self, x: Tensor) -> Tensor:
        """Concatenate every rank's ``x`` along dim 0 in rank order, differentiably.

        Gradient scaling. ``torch.distributed.nn.functional.all_gather``'s backward is a
        *sum* reduce-scatter: rank r's slice receives the sum over all ranks of the
        gradient that each rank's copy of the loss sends to it. A gathered loss L is the
        same on every rank, so rank r's embeddings get ``W * dL/dz_r`` (W = world size),
        and DDP's all-reduce then *averages* the parameter gradients over the W ranks:
        ``1/W * sum_r W * dL/dz_r * dz_r/dtheta = dL/dtheta``, the single-process gradient
        of the global-batch loss. So the factor W that "the loss is identical on every rank,
        DDP divides by W" calls for is already supplied by this collective's backward, and
        the gathered terms are *not* multiplied by W before backward (that is only right
        for a gather whose backward keeps the local slice of the gradient and drops the
        other ranks' contributions; here it would make those terms' gradients W times too
        large). Local terms (a mean over the local slice) need nothing either: the average
        of the W local-mean gradients is the gradient of the global mean, the slices being
        equal. tests/test_distributed.py checks both against single-process gradients.
        """
        if not self.enabled:
            return x
        from torch.distributed.nn.functional import all_gather

        with warnings.catch_warnings():  # torch 2.10+ points to a private replacement; this one is public
            warnings.filterwarnings("ignore", message=r".*all_gather is deprecated.*", category=FutureWarning)
            return torch.cat(all_gather(x.contiguous()), dim=0)

    def mean(self, values: dict[str, Tensor]) -> dict[str, float]:
        """Detached scalars averaged over the ranks, as floats (the reported history row).
        Gathered terms are equal on every rank (their mean is the value); local means
        average to the global mean (equal slices)."""
        keys = list(values)
        if not self.enabled:
            return {k: float(values[k].detach()) for k in keys}
        v = torch.stack([values[k].detach().float() for k in keys])
        torch.distributed.all_reduce(v)
        return {k: float(x) / self.world_size for k, x in zip(keys, v.cpu())}

    # --- models ------------------------------------------------------------------------------------
    def wrap(self, module: nn.Module, find_unused_parameters: bool = False) -> nn.Module:
        """``module`` in DDP (its gradients averaged over the ranks), or itself alone.
        DDP broadcasts rank 0's parameters when it wraps, so every rank starts alike."""
        if not self.enabled:
            return module
        from torch.nn.parallel import DistributedDataParallel

        ids = [self.device.index] if self.device.type == "cuda" else None
        return DistributedDataParallel(module, device_ids=ids, find_unused_parameters=find_unused_parameters)

    def autocast(self) -> contextlib.AbstractContextManager:
        """bf16 autocast on CUDA; nothing on the CPU (float32)."""
        if self.device.type == "cuda":
            return torch.autocast("cuda", dtype=torch.bfloat16)
        return contextlib.nullcontext()


@contextlib.contextmanager
def distributed(device: str | torch.device = "auto") -> Iterator[Dist]:
    """The process group of a torchrun launch (joined here, left on exit), or a
    single-process :class:`Dist` when the process was not launched with several ranks.

    A process group that is already initialised (e.g. by a test harness) is reused and
    left open."""
    world = int(os.environ.get("WORLD_SIZE", "1") or 1)
    rank, local = process_rank(), int(os.environ.get("LOCAL_RANK", "0") or 0)
    dev = resolve_device(device, local)
    if world <= 1:
        yield Dist(0, 1, 0, dev)
        return
    missing = [k for k in ("MASTER_ADDR", "MASTER_PORT") if not os.environ.get(k)]
    if missing and not torch.distributed.is_initialized():
        raise ConfigError(f"WORLD_SIZE={world} but {' and '.join(missing)} not set: launch the stage with torchrun")
    if not torch.distributed.is_available():
        raise ConfigError("this torch build has no torch.distributed: run without torchrun")
    if dev.type == "cuda":
        torch.cuda.set_device(dev)
    owner = not torch.distributed.is_initialized()
    if owner:
        torch.distributed.init_process_group("nccl" if dev.type == "cuda" else "gloo", init_method="env://")
    try:
        yield Dist(torch.distributed.get_rank(), torch.distributed.get_world_size(), local, dev)
    finally:
        if owner:
            torch.distributed.destroy_process_group()
