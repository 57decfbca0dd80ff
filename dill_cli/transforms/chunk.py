"""A video chunk: T consecutive frames of one camera, with semantic masks and other views."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Chunk:
    """``T`` consecutive frames of one camera.

    ``rgb`` is ``(T, H, W, 3)`` uint8, ``seg`` ``(T, H, W)`` uint8 semantic ids
    (:data:`dill_cli.sim.base.SEMANTIC_LABELS`: 0 background/wall, 1 floor, 2 table, 3 robot,
    objects from 4). ``views`` maps other camera names to their ``(rgb, seg)`` of the *same*
    timesteps -- real re-renders from the simulator, which ``rendered_view`` selects.
    """

    rgb: np.ndarray
    seg: np.ndarray
    camera: str = "main"
    views: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_pair(self.rgb, self.seg, self.camera)
        for name, (rgb, seg) in self.views.items():
            _check_pair(rgb, seg, name)
            if rgb.shape[0] != self.rgb.shape[0]:
                raise ValueError(f"view {name!r} has {rgb.shape[0]} frames, the chunk {self.rgb.shape[0]}")

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(T, H, W)``."""
        t, h, w, _ = self.rgb.shape
        return t, h, w


def _check_pair(rgb: np.ndarray, seg: np.ndarray, name: str) -> None:
    if rgb.ndim != 4 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"camera {name!r}: rgb must be (T,H,W,3) uint8, got {rgb.shape} {rgb.dtype}")
    if seg.shape != rgb.shape[:3] or seg.dtype != np.uint8:
        raise ValueError(f"camera {name!r}: seg must be {rgb.shape[:3]} uint8, got {seg.shape} {seg.dtype}")
