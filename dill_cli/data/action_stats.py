"""Per-dataset normalisation statistics of the common action (docs/architecture.md: actions are stored in one
convention and normalised per dataset with stored statistics).

Training computes them from its samples and normalises the behaviour-cloning targets; the
policy checkpoint carries them (``to_dict``), and inference maps predictions back to raw
commands. This module imports nothing of the training-data pipeline, so the inference side
(:mod:`dill_cli.inference`) reads them without loading it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Protocol, Sequence

import numpy as np
import torch
from torch import Tensor

from dill_cli.errors import DataError
from dill_cli.interface import ACTION_DIM

__all__ = ["GRIPPER_DIM", "ActionStats", "EpisodeActions"]

#: index of the gripper command in the common action (interface.ACTION_DIM layout)
GRIPPER_DIM = ACTION_DIM - 1
_EPS = 1e-6


class EpisodeActions(Protocol):
    """What :meth:`ActionStats.from_samples` reads of a sample index: each episode's actions.
    :class:`dill_cli.train.policy_data.PolicySamples` is one (named here only in words: the
    training-data pipeline sits a layer above this module)."""

    @property
    def actions(self) -> Mapping[int, np.ndarray]:
        """episode -> its (num_steps, 7) actions."""
        ...

    @property
    def episodes(self) -> Sequence[int]:
        """The episodes to take statistics over."""
        ...


@dataclass
class ActionStats:
    """Per-dimension normalisation statistics of a dataset's actions.

    ``mode="meanstd"``: ``(a - mean) / std``; ``mode="minmax"``: affine map of
    ``[min, max]`` onto ``[-1, 1]``. The gripper dimension is never rescaled: it is
    already a command in ``[-1 (open), 1 (closed)]`` (interface.py), and rescaling a
    nearly binary signal by its std would blow it up; it is only clipped to ``[-1, 1]``.
    Constant dimensions get a unit scale (``std``/range below ``1e-6``) instead of a
    division by zero.
    """

    mean: np.ndarray
    std: np.ndarray
    min: np.ndarray
    max: np.ndarray
    mode: str = "meanstd"

    def __post_init__(self) -> None:
        if self.mode not in ("meanstd", "minmax"):
            raise ValueError(f"action stats mode must be 'meanstd' or 'minmax', got {self.mode!r}")
        for k in ("mean", "std", "min", "max"):
            v = np.asarray(getattr(self, k), dtype=np.float32).reshape(-1)
            if v.shape != (ACTION_DIM,):
                raise ValueError(f"action stats {k} must have {ACTION_DIM} entries, got {v.shape}")
            setattr(self, k, v)

    @classmethod
    def from_actions(cls, actions: np.ndarray, mode: str = "meanstd") -> "ActionStats":
        """Statistics of an (N, 7) array of actions."""
        a = np.asarray(actions, dtype=np.float64).reshape(-1, ACTION_DIM)
        if len(a) == 0:
            raise DataError("no actions to compute statistics from")
        return cls(a.mean(0), a.std(0), a.min(0), a.max(0), mode)

    @classmethod
    def from_samples(cls, samples: EpisodeActions, mode: str = "meanstd") -> "ActionStats":
        """Statistics over every step of the episodes in ``samples`` (each step once,
        whatever the number of cameras: the actions do not depend on the camera)."""
        return cls.from_actions(np.concatenate([samples.actions[e] for e in samples.episodes]), mode)

    def _shift_scale(self) -> tuple[np.ndarray, np.ndarray]:
        if self.mode == "meanstd":
            shift, scale = self.mean.copy(), self.std.copy()
        else:
            shift, scale = (self.max + self.min) / 2, (self.max - self.min) / 2
        scale = np.where(scale < _EPS, 1.0, scale)
        shift[GRIPPER_DIM], scale[GRIPPER_DIM] = 0.0, 1.0
        return shift.astype(np.float32), scale.astype(np.float32)

    def normalize(self, actions: np.ndarray | Tensor) -> np.ndarray | Tensor:
        """Raw actions (..., 7) -> normalised (same type as the input)."""
        shift, scale = self._shift_scale()
        if isinstance(actions, Tensor):
            out = (actions - torch.as_tensor(shift, dtype=actions.dtype)) / torch.as_tensor(scale, dtype=actions.dtype)
            out[..., GRIPPER_DIM] = out[..., GRIPPER_DIM].clamp(-1, 1)
            return out
        out = (np.asarray(actions, dtype=np.float32) - shift) / scale
        out[..., GRIPPER_DIM] = np.clip(out[..., GRIPPER_DIM], -1, 1)
        return out

    def denormalize(self, actions: np.ndarray | Tensor) -> np.ndarray | Tensor:
        """Normalised actions (..., 7) -> raw (the policy's predictions back to commands)."""
        shift, scale = self._shift_scale()
        if isinstance(actions, Tensor):
            out = actions * torch.as_tensor(scale, dtype=actions.dtype) + torch.as_tensor(shift, dtype=actions.dtype)
            out[..., GRIPPER_DIM] = out[..., GRIPPER_DIM].clamp(-1, 1)
            return out
        out = np.asarray(actions, dtype=np.float32) * scale + shift
        out[..., GRIPPER_DIM] = np.clip(out[..., GRIPPER_DIM], -1, 1)
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable (it travels in the policy checkpoint)."""
        return {"mode": self.mode, **{k: [float(x) for x in getattr(self, k)] for k in ("mean", "std", "min", "max")}}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ActionStats":
        return cls(np.asarray(d["mean"]), np.asarray(d["std"]), np.asarray(d["min"]), np.asarray(d["max"]),
                   str(d.get("mode", "meanstd")))
