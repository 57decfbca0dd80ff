"""Shared pieces of the transform modules: the registry record, contexts and numeric helpers."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol

import cv2
import numpy as np

from dill_cli.transforms.chunk import Chunk
from dill_cli.transforms.eta import TransformSpec

# (cv2's thread count is left to the application: at 64x64 it made no measurable difference.)


@dataclass(frozen=True)
class SampleContext:
    """What sampling may depend on: the other cameras available and the texture pool size."""

    views: tuple[str, ...] = ()
    texture_counts: Mapping[str, int] = field(default_factory=dict)


class Textures(Protocol):
    """What applying reads of a texture pool (:class:`dill_cli.transforms.textures.TexturePool` is
    one; named here only in words, as textures.py imports this module for its noise)."""

    def get_resized(self, region: str, texture_id: int, h: int, w: int) -> np.ndarray:
        """Texture ``texture_id`` of ``region`` as an (h, w, 3) image."""
        ...


@dataclass(frozen=True)
class ApplyContext:
    """What applying may read besides the frames: the chunk's other views and the texture pool."""

    chunk: Chunk
    pool: Textures | None
    need_seg: bool = True  # False once no later part reads the masks: geometric parts skip warping them


Params = dict[str, Any]
Frames = np.ndarray  # (T, H, W, 3) uint8
Seg = np.ndarray  # (T, H, W) uint8


@dataclass(frozen=True)
class TransformDef:
    """One transform type: how to sample its parameters and how to apply them to a chunk.

    ``apply(rgb, seg, spec, ctx)`` must not modify its inputs and returns new ``(rgb, seg)``;
    ``seeded`` says whether the output depends on ``spec.seed``; ``uses_seg`` whether it reads
    the masks (so earlier geometric transforms must warp them).
    """

    name: str
    family: str
    sample: Callable[[np.random.Generator, SampleContext], Params]
    apply: Callable[[Frames, Seg, TransformSpec, ApplyContext], tuple[Frames, Seg]]
    seeded: bool = False
    uses_seg: bool = False
    doc: str = ""


# ----------------------------------------------------------------------------- sampling helpers

def uni(rng: np.random.Generator, lo: float, hi: float, nd: int = 4) -> float:
    """Uniform in [lo, hi], rounded so that etas stay short and readable in JSON."""
    return round(float(rng.uniform(lo, hi)), nd)


def loguni(rng: np.random.Generator, lo: float, hi: float, nd: int = 4) -> float:
    """Log-uniform in [lo, hi] (for scale-like parameters: zoom 0.8 is as far as 1.25)."""
    return round(float(np.exp(rng.uniform(np.log(lo), np.log(hi)))), nd)


def signed_uni(rng: np.random.Generator, lo: float, hi: float, nd: int = 4) -> float:
    """Magnitude uniform in [lo, hi] with a random sign (keeps the change visible)."""
    return round(float(rng.uniform(lo, hi) * rng.choice((-1.0, 1.0))), nd)


def clip_rng(seed: int, salt: int = 0) -> np.random.Generator:
    """One generator for a chunk's per-frame patterns, drawn frame after frame with a fixed
    size: frame ``t``'s pattern is then a function of (seed, t) alone, for one Generator build."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, 7919, int(salt)])


# ----------------------------------------------------------------------------- image helpers

def per_frame(frames: np.ndarray, fn: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Apply a 2-D cv2 operation to every frame (into one preallocated array).

    Frame by frame rather than frames-as-channels: at 64x64 the transposes that stacking needs
    cost as much as the cv2 calls themselves, and some cv2 paths take at most 4 channels.
    """
    first = fn(frames[0])
    out = np.empty((frames.shape[0],) + first.shape, first.dtype)
    out[0] = first
    for i in range(1, frames.shape[0]):
        out[i] = fn(frames[i])
    return out


def value_noise(rng: np.random.Generator, h: int, w: int, cells: float, octaves: int = 3,
                persistence: float = 0.5) -> np.ndarray:
    """Smooth fractal noise in [0, 1] of shape (h, w): random grids upsampled and summed."""
    out = np.zeros((h, w), np.float32)
    amp, total, c = 1.0, 0.0, float(cells)
    for _ in range(octaves):
        gh, gw = max(2, int(round(c * h / max(h, w)))) + 1, max(2, int(round(c * w / max(h, w)))) + 1
        grid = rng.random((gh, gw), dtype=np.float32)
        out += amp * cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
        total += amp
        amp *= persistence
        c *= 2.0
    out /= total
    lo, hi = float(out.min()), float(out.max())
    return (out - lo) / max(hi - lo, 1e-6)


# sRGB <-> linear, with the tone curve of Brooks et al. "Unprocessing images" (smoothstep).
def _inv_smoothstep(y: np.ndarray) -> np.ndarray:
    y = np.clip(y, 0.0, 1.0)
    return 0.5 - np.sin(np.arcsin(1.0 - 2.0 * y) / 3.0)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    return 3.0 * x ** 2 - 2.0 * x ** 3


def unprocess(frames: np.ndarray) -> np.ndarray:
    """uint8 sRGB frames -> float32 linear RGB of the same shape (a new array).

    cv2.LUT with a float table is ~4x faster than numpy fancy indexing here.
    """
    flat = np.ascontiguousarray(frames).reshape(-1, frames.shape[-1] * (frames.shape[-2] if frames.ndim > 2 else 1))
    return cv2.LUT(flat, unprocess_lut()).reshape(frames.shape)


@functools.lru_cache(maxsize=1)
def unprocess_lut() -> np.ndarray:
    """uint8 sRGB -> linear RGB in [0,1] (inverse tone curve, then gamma 2.2 expansion)."""
    y = np.arange(256, dtype=np.float64) / 255.0
    lin = np.maximum(_inv_smoothstep(y), 1e-8) ** 2.2
    out = lin.astype(np.float32)
    out.flags.writeable = False
    return out


LIN_LEVELS = 16384  # size of the linear -> uint8 output LUT


@functools.lru_cache(maxsize=512)
def process_lut(gamma: float = 2.2, tone: float = 1.0) -> np.ndarray:
    """LUT index -> uint8 for linear values: gamma compression then a tone curve blended with
    identity by ``tone`` (1 = the full smoothstep of the unprocessing model).

    The index is ``sqrt(linear) * (LIN_LEVELS - 1)``: the square root spreads the dark values
    (which the inverse tone curve and gamma squeeze towards 0) over many entries, so that
    unprocess -> process reproduces every uint8 level.
    """
    x = (np.arange(LIN_LEVELS, dtype=np.float64) / (LIN_LEVELS - 1)) ** 2
    g = np.maximum(x, 1e-12) ** (1.0 / gamma)
    y = (1.0 - tone) * g + tone * _smoothstep(g)
    out = np.clip(np.round(y * 255.0), 0, 255).astype(np.uint8)
    out.flags.writeable = False
    return out


def encode_linear(lin: np.ndarray, gamma: float = 2.2, tone: float = 1.0) -> np.ndarray:
    """Linear float32 image -> uint8 through :func:`process_lut` (values clipped to [0, 1]).

    Overwrites ``lin`` when it is a writeable float32 array (callers pass temporaries).
    """
    x = np.clip(lin, 0.0, 1.0, out=lin if lin.dtype == np.float32 and lin.flags.writeable else None)
    np.sqrt(x, out=x)
    x *= LIN_LEVELS - 1
    x += 0.5
    return np.take(process_lut(float(gamma), float(tone)), x.astype(np.uint16))


_MASK64 = (1 << 64) - 1


def mix_hash(*keys: int) -> int:
    """A 64-bit hash of integers (splitmix64 steps): cheap per-frame offsets without the ~40 us
    of building a numpy Generator for every frame."""
    h = 0x9E3779B97F4A7C15
    for k in keys:
        h = (h ^ (int(k) & _MASK64)) * 0xBF58476D1CE4E5B9 & _MASK64
        h ^= h >> 31
        h = (h * 0x94D049BB133111EB) & _MASK64
        h ^= h >> 29
    return h


@functools.lru_cache(maxsize=16)
def _normal_bank(h: int, w: int, c: int) -> np.ndarray:
    return readonly(np.random.default_rng(0x5EED).standard_normal((2 * h, 2 * w, c), dtype=np.float32))


def normal_pattern(seed: int, frame: int, h: int, w: int, c: int = 3, salt: int = 0) -> np.ndarray:
    """A standard-normal (h, w, c) float32 pattern, a function of (seed, frame, salt) only.

    A window at a hashed offset into a fixed bank of twice the size, with a hashed sign: about
    8 h w distinct patterns per size, at the cost of a view instead of drawing h*w*c normals
    (which costs more than the rest of a noise transform at 64x64).
    """
    bank = _normal_bank(h, w, c)
    k = mix_hash(seed, frame, salt, 0x0157)
    dy, dx, sign = k % h, (k >> 20) % w, 1.0 if (k >> 40) & 1 else -1.0
    win = bank[dy:dy + h, dx:dx + w]
    return win if sign > 0 else -win


def to_u8(x: np.ndarray) -> np.ndarray:
    """Float image in [0,1] -> uint8 (rounded, clipped)."""
    return np.clip(x * 255.0 + 0.5, 0, 255).astype(np.uint8)


def lut3(frames: np.ndarray, lut: np.ndarray) -> np.ndarray:
    """Per-channel 256-entry LUTs ``lut`` (256, 3) uint8 applied to (T,H,W,3) uint8 frames."""
    t, h, w, _ = frames.shape
    flat = np.ascontiguousarray(frames).reshape(t * h, w, 3)
    return cv2.LUT(flat, np.ascontiguousarray(lut.reshape(256, 1, 3))).reshape(t, h, w, 3)


def readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a
