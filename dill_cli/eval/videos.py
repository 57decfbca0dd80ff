"""Episode videos (MP4, mp4v) and a PNG contact sheet of first/last frames per condition.

Frames are what the policy saw (perturbed, at the policy's resolution), upscaled with
nearest-neighbour so that 64x64 pixels stay visible. Every file is written atomically; a
video is read back with ``cv2.VideoCapture`` before it replaces anything.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from dill_cli.atomic import atomic_output
from dill_cli.errors import DillError

SHEET_SCALE = 2  # contact-sheet tiles: 2x the policy's images
_LABEL_W = 150
_CAPTION_H = 14
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _upscale(frames: np.ndarray, scale: int) -> np.ndarray:
    return frames if scale == 1 else frames.repeat(scale, axis=-3).repeat(scale, axis=-2)


def read_video(path: str | Path) -> np.ndarray:
    """Every frame of a video as (T, H, W, 3) uint8 RGB (empty (0, 0, 0, 3) if unreadable)."""
    cap = cv2.VideoCapture(str(path))
    frames = []
    try:
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    finally:
        cap.release()
    return np.stack(frames) if frames else np.zeros((0, 0, 0, 3), np.uint8)


def write_video(path: str | Path, frames: np.ndarray, fps: int, scale: int = 1) -> None:
    """Write (T, H, W, 3) uint8 RGB ``frames`` as an MP4 at ``fps``, upscaled ``scale`` times."""
    frames = _upscale(np.asarray(frames, np.uint8), scale)
    t, h, w = frames.shape[:3]
    with atomic_output(path, keep_suffix=True) as tmp:  # cv2 picks the container by the extension
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
        if not writer.isOpened():
            raise DillError(f"{path}: OpenCV cannot write mp4v videos here")
        try:
            for f in frames:
                writer.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        finally:
            writer.release()
        back = read_video(tmp)
        if back.shape[:3] != (t, h, w):
            raise DillError(f"{path}: the written video reads back as {back.shape[:3]}, expected {(t, h, w)}")


def _caption(tile: np.ndarray, text: str) -> np.ndarray:
    bar = np.full((_CAPTION_H, tile.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, text, (2, _CAPTION_H - 4), _FONT, 0.33, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([bar, tile], axis=0)


def contact_sheet(path: str | Path, rows: Sequence[tuple[str, Sequence[tuple[str, str, np.ndarray]]]]) -> None:
    """A PNG with one row per condition: its label, then the first and the last frame of each
    recorded episode, each under a caption.
    ``rows`` = [(label, [(first caption, last caption, frames (T,H,W,3)), ...]), ...]."""
    if not rows or not any(eps for _, eps in rows):
        raise ValueError("contact_sheet needs at least one recorded episode")
    h, w = next(eps[0][2].shape[1:3] for _, eps in rows if eps)
    th, tw = h * SHEET_SCALE + _CAPTION_H, w * SHEET_SCALE
    width = _LABEL_W + max(len(eps) for _, eps in rows) * 2 * tw
    lines = []
    for label, eps in rows:
        line = np.full((th, width, 3), 255, np.uint8)
        cv2.putText(line, label, (4, th // 2 + 4), _FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        x = _LABEL_W
        for first, last, frames in eps:
            for i, name in ((0, first), (-1, last)):
                tile = _upscale(np.asarray(frames[i], np.uint8), SHEET_SCALE)
                line[:, x:x + tw] = _caption(tile, name)
                x += tw
        lines.append(line)
    ok, png = cv2.imencode(".png", cv2.cvtColor(np.concatenate(lines, axis=0), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - cv2 always encodes uint8 images
        raise DillError(f"{path}: PNG encoding failed")
    with atomic_output(path) as tmp:
        tmp.write_bytes(png.tobytes())
