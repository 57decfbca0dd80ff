"""A procedural, seeded texture pool for mask-based background replacement.

The paper composites Poly Haven table/floor textures and SDXL wall/background images into the
segmentation masks (92 + 163 + 604 assets). Here every texture is made by code: texture ``i`` of
region ``r`` is a pure function of ``(seed, r, i, size)``, so an eta that names a texture id
means the same picture on every machine, and a pool built with larger counts contains the
smaller one. Each region has its own styles and palettes (wood and stone tables; tiles, planks,
concrete and carpet floors; paint, brick, wallpaper and cluttered-room walls).
"""

from __future__ import annotations

import colorsys
import json
import os
import zipfile
from pathlib import Path
from typing import Callable, Mapping

import cv2
import numpy as np

from dill_cli.atomic import atomic_output
from dill_cli.errors import DataError
from dill_cli.transforms._common import value_noise

POOL_VERSION = 1
DEFAULT_COUNTS: dict[str, int] = {"table": 200, "floor": 250, "wall": 400}
REGION_LABELS: dict[str, int] = {"wall": 0, "floor": 1, "table": 2}  # SEMANTIC_LABELS ids


# ----------------------------------------------------------------------------- colour helpers

def _hsv(h: float, s: float, v: float) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(h % 1.0, min(max(s, 0.0), 1.0), min(max(v, 0.0), 1.0)), np.float32)


def _mix(p: np.ndarray, c0: np.ndarray, c1: np.ndarray) -> np.ndarray:
    """Colour ramp: scalar field ``p`` in [0,1] (h,w) -> (h,w,3) between ``c0`` and ``c1``."""
    return c0 + p[..., None] * (c1 - c0)


def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    return xx / n, yy / n


def _rotate(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One of the 8 square symmetries, so oriented patterns run every way."""
    k = int(rng.integers(8))
    img = np.rot90(img, k % 4)
    return np.ascontiguousarray(img[:, ::-1] if k >= 4 else img)


def _wood_colours(rng):
    h = rng.uniform(0.04, 0.11)
    v = rng.uniform(0.3, 0.85)
    return _hsv(h, rng.uniform(0.45, 0.8), v * 0.6), _hsv(h + rng.uniform(-0.01, 0.02), rng.uniform(0.35, 0.7), v)


def _any_colour(rng, s=(0.2, 0.8), v=(0.3, 0.95)):
    return _hsv(rng.random(), rng.uniform(*s), rng.uniform(*v))


def _neutral(rng, v=(0.2, 0.95)):
    return _hsv(rng.random(), rng.uniform(0.0, 0.12), rng.uniform(*v))


# ----------------------------------------------------------------------------- styles
# Each style: (rng, n) -> float32 (n, n, 3) in [0, 1].

def _wood(rng, n):
    xx, yy = _grid(n)
    c0, c1 = _wood_colours(rng)
    cx, cy = rng.uniform(-2, 3), rng.uniform(-6, -2)  # ring centre far outside: long grain
    d = np.sqrt(((xx - cx) * rng.uniform(0.3, 1.0)) ** 2 + (yy - cy) ** 2)
    turb = value_noise(rng, n, n, rng.uniform(2, 5), 3)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (d * rng.uniform(6, 18) + turb * rng.uniform(0.5, 2.0)))
    streak = cv2.resize(rng.random((n, 4), dtype=np.float32), (n, n), interpolation=cv2.INTER_LINEAR)
    p = np.clip(0.65 * rings ** rng.uniform(0.6, 2.0) + 0.35 * streak, 0, 1)
    return _rotate(_mix(p, c0, c1), rng)


def _planks(rng, n):
    img = _wood(rng, n)
    rows = int(rng.choice([2, 3, 4, 5, 6]))
    out = img.copy()
    ph = n / rows
    for r in range(rows):
        y0, y1 = int(round(r * ph)), int(round((r + 1) * ph))
        out[y0:y1] *= rng.uniform(0.8, 1.15)
        out[y0:min(y0 + 1, n)] *= 0.45  # seam between planks
        x = int(rng.integers(n // 4, n))  # a butt joint per plank, staggered
        out[y0:y1, x:x + 1] *= 0.5
    return np.clip(out, 0, 1)


def _tiles(rng, n):
    k = int(rng.choice([2, 3, 4, 4, 5, 6, 8]))
    xx, yy = _grid(n)
    c0 = _any_colour(rng, (0.0, 0.6), (0.4, 0.95))
    c1 = c0 if rng.random() < 0.5 else _any_colour(rng, (0.0, 0.6), (0.2, 0.95))
    grout = _neutral(rng, (0.25, 0.8))
    if rng.random() < 0.3:  # diamond layout
        xx, yy = (xx + yy) / 1.4142, (xx - yy + 1) / 1.4142
    ix, iy = np.floor(xx * k).astype(np.int32), np.floor(yy * k).astype(np.int32)
    checker = ((ix + iy) % 2).astype(np.float32)
    jitter = rng.uniform(0.85, 1.15, (2 * k + 4, 2 * k + 4)).astype(np.float32)[iy + k, ix + k]
    img = _mix(checker, c0, c1) * jitter[..., None]
    fx, fy = (xx * k) % 1.0, (yy * k) % 1.0
    g = rng.uniform(0.04, 0.1)
    line = (fx < g) | (fy < g)
    img[line] = grout
    img += (value_noise(rng, n, n, 8, 2)[..., None] - 0.5) * 0.08
    return np.clip(img, 0, 1)


def _checker(rng, n):
    k = int(rng.choice([4, 6, 8, 10, 16]))
    xx, yy = _grid(n)
    c0, c1 = _any_colour(rng, (0.0, 0.9), (0.1, 0.5)), _any_colour(rng, (0.0, 0.5), (0.6, 1.0))
    p = ((np.floor(xx * k) + np.floor(yy * k)) % 2).astype(np.float32)
    return np.clip(_mix(p, c0, c1) + (value_noise(rng, n, n, 6, 2)[..., None] - 0.5) * 0.06, 0, 1)


def _marble(rng, n):
    xx, yy = _grid(n)
    if rng.random() < 0.6:
        c0, c1 = _neutral(rng, (0.75, 1.0)), _neutral(rng, (0.2, 0.6))
    else:
        c0, c1 = _any_colour(rng, (0.1, 0.5), (0.15, 0.5)), _neutral(rng, (0.7, 1.0))
    a = rng.uniform(0, np.pi)
    turb = value_noise(rng, n, n, rng.uniform(2, 4), 4, 0.6)
    v = np.abs(np.sin(2 * np.pi * ((xx * np.cos(a) + yy * np.sin(a)) * rng.uniform(1, 3) + turb * rng.uniform(1, 3))))
    p = 1.0 - v ** rng.uniform(0.15, 0.5)
    return _mix(p, c0, c1)


def _stripes(rng, n):
    xx, yy = _grid(n)
    k = int(rng.choice([3, 4, 6, 8, 12]))
    cols = [_any_colour(rng) for _ in range(int(rng.integers(2, 4)))]
    pos = xx if rng.random() < 0.5 else (xx + yy) / 2
    idx = np.floor(pos * k * len(cols)).astype(np.int32) % len(cols)
    img = np.stack(cols)[idx]
    return np.clip(_rotate(img, rng) * (0.9 + 0.1 * value_noise(rng, n, n, 4, 2))[..., None], 0, 1)


def _fabric(rng, n):
    xx, yy = _grid(n)
    f = rng.uniform(10, 24)
    weave = 0.5 + 0.25 * (np.sin(2 * np.pi * xx * f) + np.sin(2 * np.pi * yy * f))
    fine = rng.random((n, n), dtype=np.float32)
    c0 = _any_colour(rng, (0.2, 0.8), (0.2, 0.6))
    c1 = np.clip(c0 * rng.uniform(1.2, 1.6), 0, 1)
    p = np.clip(0.6 * weave + 0.4 * fine, 0, 1)
    if rng.random() < 0.4:  # gingham: two overlaid stripe sets
        k = rng.uniform(3, 8)
        g = ((np.floor(xx * k) % 2) + (np.floor(yy * k) % 2)) / 2.0
        p = np.clip(0.5 * p + 0.5 * g, 0, 1)
    return _mix(p, c0, c1)


def _carpet(rng, n):
    c = _any_colour(rng, (0.1, 0.7), (0.2, 0.7))
    blot = value_noise(rng, n, n, rng.uniform(3, 8), 3)
    fine = rng.random((n, n), dtype=np.float32)
    return np.clip(c * (0.7 + 0.3 * blot + 0.25 * (fine - 0.5))[..., None], 0, 1)


def _brick(rng, n):
    rows = int(rng.choice([4, 5, 6, 8]))
    bh = n / rows
    bw = bh * rng.uniform(1.8, 2.6)
    c = _hsv(rng.uniform(0.0, 0.08), rng.uniform(0.4, 0.75), rng.uniform(0.35, 0.75))
    if rng.random() < 0.25:
        c = _neutral(rng, (0.5, 0.9))  # painted brick
    mortar = _neutral(rng, (0.5, 0.85))
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    row = np.floor(yy / bh).astype(np.int32)
    xs = xx + (row % 2) * bw / 2
    col = np.floor(xs / bw).astype(np.int32)
    tone = rng.uniform(0.8, 1.15, (rows + 1, int(n / bw) + 3)).astype(np.float32)[row, col]
    img = c * tone[..., None] * (0.9 + 0.2 * value_noise(rng, n, n, 10, 2))[..., None]
    m = ((yy % bh) < 1.2) | ((xs % bw) < 1.2)
    img[m] = mortar
    return np.clip(img, 0, 1)


def _concrete(rng, n):
    c = _neutral(rng, (0.35, 0.8))
    p = value_noise(rng, n, n, rng.uniform(3, 8), 4, 0.6)
    speck = (rng.random((n, n)) < 0.03).astype(np.float32) * rng.uniform(-0.3, 0.3)
    return np.clip(c * (0.8 + 0.35 * p + speck)[..., None], 0, 1)


def _metal(rng, n):
    c = _hsv(rng.uniform(0.5, 0.65), rng.uniform(0.0, 0.15), rng.uniform(0.45, 0.85))
    brushed = cv2.resize(rng.random((n, 3), dtype=np.float32), (n, n), interpolation=cv2.INTER_LINEAR)
    brushed = 0.7 * brushed + 0.3 * cv2.resize(rng.random((n, 12), dtype=np.float32), (n, n))
    xx, yy = _grid(n)
    sheen = 1 - 0.4 * np.abs(xx + yy - rng.uniform(0.5, 1.5))
    return _rotate(np.clip(c * (0.75 + 0.3 * brushed)[..., None] * sheen[..., None], 0, 1), rng)


def _laminate(rng, n):
    c = _neutral(rng, (0.1, 0.98)) if rng.random() < 0.6 else _any_colour(rng, (0.2, 0.6), (0.3, 0.9))
    p = value_noise(rng, n, n, rng.uniform(2, 6), 3)
    return np.clip(c * (0.92 + 0.12 * p)[..., None], 0, 1)


def _paint(rng, n):
    c = _any_colour(rng, (0.05, 0.6), (0.4, 0.95))
    p = value_noise(rng, n, n, rng.uniform(2, 5), 3)
    xx, yy = _grid(n)
    light = 1 - rng.uniform(0, 0.35) * np.abs(xx - rng.uniform(0, 1))
    return np.clip(c * (0.9 + 0.12 * p)[..., None] * light[..., None], 0, 1)


def _gradient(rng, n):
    xx, yy = _grid(n)
    c0, c1 = _any_colour(rng), _any_colour(rng)
    if rng.random() < 0.5:
        a = rng.uniform(0, 2 * np.pi)
        p = (xx - 0.5) * np.cos(a) + (yy - 0.5) * np.sin(a) + 0.5
    else:
        p = np.sqrt((xx - rng.uniform(0, 1)) ** 2 + (yy - rng.uniform(0, 1)) ** 2)
    return np.clip(_mix(np.clip(p, 0, 1), c0, c1), 0, 1)


def _dots(rng, n):
    xx, yy = _grid(n)
    k = rng.uniform(4, 10)
    bg, fg = _any_colour(rng, (0.05, 0.5), (0.5, 0.95)), _any_colour(rng)
    fx, fy = (xx * k) % 1 - 0.5, (yy * k + 0.5 * (np.floor(xx * k) % 2)) % 1 - 0.5
    r = rng.uniform(0.15, 0.35)
    p = (np.sqrt(fx ** 2 + fy ** 2) < r).astype(np.float32)
    return _mix(cv2.GaussianBlur(p, (0, 0), 0.6), bg, fg)


def _panels(rng, n):
    c = _any_colour(rng, (0.0, 0.4), (0.3, 0.9))
    k = int(rng.integers(2, 5))
    xx, yy = _grid(n)
    img = c * (0.95 + 0.1 * value_noise(rng, n, n, 3, 2))[..., None]
    seam = ((xx * k) % 1 < 0.03) | ((yy * rng.integers(1, 3)) % 1 < 0.03)
    img[seam] *= 0.6
    return np.clip(img, 0, 1)


def _room(rng, n):
    """A cluttered room seen out of focus (factory, kitchen, lab, workspace, loading dock,
    server room -- the paper's SDXL wall prompts): a wall colour, a floor line, and boxes,
    shelves, windows and cabinets as soft-edged rectangles."""
    kind = int(rng.integers(3))
    img = np.empty((n, n, 3), np.float32)
    img[:] = _any_colour(rng, (0.0, 0.4), (0.3, 0.85))
    horizon = int(rng.uniform(0.55, 0.85) * n)
    img[horizon:] = _neutral(rng, (0.2, 0.6))
    if kind == 2:  # server room: racks of dark units with small lights
        img[:] = _neutral(rng, (0.05, 0.25))
        for x0 in range(int(rng.integers(0, 6)), n, int(rng.integers(12, 20))):
            w = int(rng.integers(8, 12))
            rack = img[2:horizon, x0:x0 + w]  # a view: may be narrower than w at the right edge
            rack[:] = _neutral(rng, (0.08, 0.2))
            rack[rng.random(rack.shape[:2]) < 0.04] = _hsv(rng.choice([0.33, 0.6, 0.0]), 0.9, 1.0)
    else:
        for _ in range(int(rng.integers(3, 9))):
            w, h = int(rng.integers(6, n // 2)), int(rng.integers(4, n // 2))
            x0, y0 = int(rng.integers(-4, n - 4)), int(rng.integers(0, max(1, horizon - 4)))
            img[max(y0, 0):y0 + h, max(x0, 0):x0 + w] = (_hsv(rng.uniform(0.05, 0.12), 0.5, rng.uniform(0.4, 0.8))
                                                           if kind == 0 else _any_colour(rng))
        if kind == 1:  # kitchen/lab: a bright window and a counter band
            x0 = int(rng.integers(0, n // 2))
            img[4:horizon // 2, x0:x0 + n // 3] = _hsv(0.58, 0.15, 0.98)
    img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.6, 1.6))
    return np.clip(img * (0.9 + 0.15 * value_noise(rng, n, n, 4, 2))[..., None], 0, 1)


Style = Callable[[np.random.Generator, int], np.ndarray]

#: Region -> styles; texture ``i`` uses ``styles[i % len(styles)]``, so every style appears.
REGION_STYLES: dict[str, tuple[tuple[str, Style], ...]] = {
    "table": (("wood", _wood), ("planks", _planks), ("marble", _marble), ("laminate", _laminate),
              ("metal", _metal), ("fabric", _fabric), ("concrete", _concrete), ("checker", _checker)),
    "floor": (("planks", _planks), ("tiles", _tiles), ("checker", _checker), ("concrete", _concrete),
              ("carpet", _carpet), ("marble", _marble), ("wood", _wood), ("fabric", _fabric)),
    "wall": (("paint", _paint), ("brick", _brick), ("stripes", _stripes), ("gradient", _gradient),
             ("room", _room), ("panels", _panels), ("dots", _dots), ("tiles", _tiles), ("concrete", _concrete),
             ("room", _room)),
}

_REGION_SALT = {"table": 1, "floor": 2, "wall": 3}


def make_texture(seed: int, region: str, texture_id: int, size: int = 64) -> np.ndarray:
    """Texture ``texture_id`` of ``region``: (size, size, 3) uint8, a pure function of its args."""
    styles = REGION_STYLES[region]
    _, style = styles[texture_id % len(styles)]
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, _REGION_SALT[region], int(texture_id), int(size)])
    img = style(rng, size)
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------- the pool

class TexturePool:
    """Region-specific textures (table / floor / wall), addressed by per-region integer ids."""

    REGIONS = ("table", "floor", "wall")

    def __init__(self, textures: Mapping[str, np.ndarray], seed: int, size: int):
        for r in self.REGIONS:
            a = textures.get(r)
            if a is None or a.ndim != 4 or a.shape[1:] != (size, size, 3) or a.dtype != np.uint8 or len(a) == 0:
                raise DataError(f"texture pool: region {r!r} must be a non-empty (N,{size},{size},3) uint8 array")
        self._tex = {r: np.ascontiguousarray(textures[r]) for r in self.REGIONS}
        for a in self._tex.values():
            a.flags.writeable = False  # shared by every apply(): nobody may modify it
        self.seed, self.size = int(seed), int(size)
        self._resized: dict[tuple[str, int, int, int], np.ndarray] = {}

    @property
    def counts(self) -> dict[str, int]:
        return {r: len(self._tex[r]) for r in self.REGIONS}

    @classmethod
    def build(cls, seed: int, counts: Mapping[str, int] | None = None, size: int = 64) -> "TexturePool":
        """Make the textures procedurally (deterministic in ``seed``, ``counts`` and ``size``)."""
        counts = dict(DEFAULT_COUNTS if counts is None else counts)
        unknown = set(counts) - set(cls.REGIONS)
        if unknown or any(int(counts.get(r, 0)) < 1 for r in cls.REGIONS):
            raise ValueError(f"counts must give >= 1 texture for each of {cls.REGIONS}, got {counts}")
        tex = {r: np.stack([make_texture(seed, r, i, size) for i in range(int(counts[r]))]) for r in cls.REGIONS}
        return cls(tex, seed, size)

    @classmethod
    def ensure(cls, path: str | os.PathLike, seed: int, counts: Mapping[str, int] | None = None,
               size: int = 64) -> "TexturePool":
        """Load the cache at ``path`` if it was built with these parameters; else build and save it
        atomically (a foreign, stale or damaged cache is rebuilt: it is derived data)."""
        counts = dict(DEFAULT_COUNTS if counts is None else counts)
        path = Path(path)
        if path.exists():
            try:
                pool = cls.load(path)
                if pool.seed == int(seed) and pool.size == int(size) and pool.counts == {r: int(counts[r]) for r in cls.REGIONS}:
                    return pool
            except DataError:
                pass
        pool = cls.build(seed, counts, size)
        pool.save(path)
        return pool

    def save(self, path: str | os.PathLike) -> None:
        """Write one .npz (version, build params, one array per region), atomically."""
        meta = json.dumps({"version": POOL_VERSION, "seed": self.seed, "size": self.size, "counts": self.counts})
        with atomic_output(path) as tmp:
            with open(tmp, "wb") as f:  # a file object: np.savez would otherwise append ".npz"
                np.savez(f, meta=np.frombuffer(meta.encode(), np.uint8), **self._tex)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "TexturePool":
        """Read a pool written by :meth:`save`; DataError naming the file on anything else."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(bytes(z["meta"]).decode())
                if meta.get("version") != POOL_VERSION:
                    raise DataError(f"{path}: texture pool version {meta.get('version')!r}, expected {POOL_VERSION}")
                tex = {r: z[r] for r in cls.REGIONS}
        except DataError:
            raise
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as e:
            raise DataError(f"{path}: not a readable texture pool ({type(e).__name__}: {e})") from e
        pool = cls(tex, meta["seed"], meta["size"])
        if pool.counts != {r: int(meta["counts"][r]) for r in cls.REGIONS}:
            raise DataError(f"{path}: texture counts {pool.counts} disagree with the header {meta['counts']}")
        return pool

    def ids(self, region: str) -> list[int]:
        """The texture ids of ``region`` (0 .. count-1)."""
        self._check_region(region)
        return list(range(len(self._tex[region])))

    def get(self, region: str, texture_id: int) -> np.ndarray:
        """Texture ``texture_id`` of ``region``: (size, size, 3) uint8, read-only."""
        self._check_region(region)
        n = len(self._tex[region])
        if not 0 <= int(texture_id) < n:
            raise KeyError(f"texture pool has no {region} texture {texture_id} (ids 0..{n - 1})")
        return self._tex[region][int(texture_id)]

    def get_resized(self, region: str, texture_id: int, h: int, w: int) -> np.ndarray:
        """The texture stretched to (h, w) (cached: frames of one dataset share a size)."""
        key = (region, int(texture_id), int(h), int(w))
        out = self._resized.get(key)
        if out is None:
            tex = self.get(region, texture_id)
            out = tex if (h, w) == tex.shape[:2] else cv2.resize(tex, (w, h), interpolation=cv2.INTER_LINEAR)
            out = np.ascontiguousarray(out)
            out.flags.writeable = False
            if len(self._resized) > 4096:
                self._resized.clear()
            self._resized[key] = out
        return out

    def _check_region(self, region: str) -> None:
        if region not in self._tex:
            raise KeyError(f"unknown texture region {region!r} (known: {', '.join(self.REGIONS)})")

    def __len__(self) -> int:
        return sum(len(a) for a in self._tex.values())

    def __repr__(self) -> str:
        return f"TexturePool(seed={self.seed}, size={self.size}, counts={self.counts})"
