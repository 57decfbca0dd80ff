"""Atomic torch checkpoints: the file layer under training's resume and the self-contained policy
checkpoint (a bottom module: imports nothing above ``atomic`` and ``errors``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from dill_cli.atomic import atomic_output
from dill_cli.errors import DataError

__all__ = ["save_checkpoint", "load_checkpoint"]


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
