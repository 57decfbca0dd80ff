"""The pure pieces of positive-pair mining for the Task-Domain Encoder (paper Appendix A.1):
window arithmetic, the held-out split, the domain item's number of transform types, and the
batching of materialised items. They read no episode store and write no file.

The manifest itself (:class:`~dill_cli.data.pairs.Manifest`: every item by indices and seeds), its
mining over an episode store and its materialisation with the domain transforms
(:class:`~dill_cli.data.pairs.PairDataset`) live in :mod:`dill_cli.data.pairs`, beside the
``dill augment`` stage that writes it (:mod:`dill_cli.data.augment`).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from dill_cli.errors import DataError

#: distinct transform types of one domain item (its four pairs)
NUM_DOMAIN_TYPES = 4


def window_span(chunk_len: int, stride: int) -> int:
    """Steps covered by one clip."""
    return (chunk_len - 1) * stride + 1


def two_windows(rng: np.random.Generator, steps: int, span: int) -> tuple[int, int]:
    """Starts of two non-overlapping windows in an episode of ``steps`` steps."""
    if steps < 2 * span:
        raise DataError(f"an episode of {steps} steps cannot hold two windows of {span} steps")
    while True:
        a, b = rng.integers(0, steps - span + 1, size=2)
        if abs(int(a) - int(b)) >= span:
            return int(a), int(b)


def split_holdout(task_ids: Sequence[str], per_task: int, seed: int) -> tuple[list[int], list[int]]:
    """Train and held-out episode indices: ``per_task`` episodes of every task held out."""
    rng = np.random.default_rng([seed, 17])
    train, hold = [], []
    for task in sorted(set(task_ids)):
        idx = [i for i, t in enumerate(task_ids) if t == task]
        rng.shuffle(idx)
        k = min(per_task, max(0, len(idx) - 1))  # keep at least one episode per task for training
        hold += idx[:k]
        train += idx[k:]
    return sorted(train), sorted(hold)


# --- batching -------------------------------------------------------------------------------------

def stack_pairs(items: Sequence[np.ndarray]):
    """Stack items of P pairs each and flatten ``[B, P, 2, ...] -> [P*B, 2, ...]`` (paper A.1).

    Returns a uint8 torch tensor (P*B, 2, T, 3, H, W); axis 1 is (anchor, positive) and
    each item's pairs stay contiguous.
    """
    import torch

    x = np.stack(items)  # (B, P, 2, T, H, W, 3)
    x = x.reshape(-1, *x.shape[2:])
    return torch.from_numpy(np.ascontiguousarray(x.transpose(0, 1, 2, 5, 3, 4)))


def collate_pairs(items: Sequence[dict[str, np.ndarray]]) -> dict:
    """Collate :class:`~dill_cli.data.pairs.PairDataset` items: task ``[B, 2, ...] -> [2B, ...]``, domain ``[B, 4, ...] -> [4B, ...]``."""
    return {key: stack_pairs([it[key] for it in items]) for key in ("task", "domain")}


def batch_indices(n_items: int, batch_size: int, step: int, seed: int) -> np.ndarray:
    """Item indices of training step ``step``: a fresh seeded permutation per epoch."""
    per_epoch = max(1, n_items // batch_size)
    epoch, k = divmod(step, per_epoch)
    perm = np.random.default_rng([seed, epoch]).permutation(n_items)
    return perm[k * batch_size:(k + 1) * batch_size]
