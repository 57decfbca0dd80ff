"""Environment appearance (paper Table 5): mask-based background replacement, lighting, colour.

Background replacement only ever writes pixels whose semantic id is a replaced region
(wall/background 0, floor 1, table 2): the robot (3) and the objects (>= 4) carry the task and
are left exactly as they are.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from dill_cli.transforms._common import ApplyContext, SampleContext, TransformDef, loguni, readonly, signed_uni, uni
from dill_cli.transforms.eta import TransformSpec
from dill_cli.transforms.textures import DEFAULT_COUNTS, REGION_LABELS, TexturePool

BG_REGIONS = ("table", "floor", "wall")
BG_MODES = ("replace", "blend", "shade")


# ----------------------------------------------------------------------------- background replacement

def _sample_background(rng: np.random.Generator, ctx: SampleContext) -> dict:
    counts = ctx.texture_counts or DEFAULT_COUNTS
    k = int(rng.choice([1, 2, 3], p=[0.35, 0.35, 0.3]))
    picked = set(rng.choice(BG_REGIONS, size=k, replace=False).tolist())
    regions = tuple(r for r in BG_REGIONS if r in picked)  # canonical order: equal sets, equal etas
    ids = tuple(int(rng.integers(counts[r])) for r in regions)
    mode = str(rng.choice(BG_MODES, p=[0.5, 0.25, 0.25]))
    alpha = 1.0 if mode == "replace" else uni(rng, 0.55, 0.85)
    return {"regions": regions, "texture_ids": ids, "mode": mode, "alpha": alpha}


@functools.lru_cache(maxsize=1)
def default_pool() -> TexturePool:
    """The pool used when ``apply`` gets none: seed 0, default counts (built once, ~1 s)."""
    return TexturePool.build(0)


def _apply_background(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    pool = ctx.pool if ctx.pool is not None else default_pool()
    regions, ids = spec.param("regions"), spec.param("texture_ids")
    if len(regions) != len(ids):
        raise ValueError(f"background_replacement: {len(regions)} regions but {len(ids)} texture ids")
    mode, alpha = spec.param("mode"), float(spec.param("alpha"))
    if mode not in BG_MODES:
        raise ValueError(f"background_replacement: unknown mode {mode!r} (known: {', '.join(BG_MODES)})")
    t, h, w = rgb.shape[:3]
    out = rgb.copy()
    lum = None
    for region, tid in zip(regions, ids):
        if region not in REGION_LABELS:
            raise ValueError(f"background_replacement: unknown region {region!r} (known: {', '.join(BG_REGIONS)})")
        tex = pool.get_resized(region, tid, h, w)  # (H,W,3), the same on every frame
        mask = seg == REGION_LABELS[region]  # (T,H,W)
        if not mask.any():
            continue
        if mode == "replace":
            mixed = np.broadcast_to(tex, rgb.shape)
        elif mode == "blend":
            mixed = np.stack([cv2.addWeighted(tex, alpha, f, 1.0 - alpha, 0.0) for f in rgb])
        else:
            # "shade" keeps the scene's shading (shadows of the arm and objects) on the new
            # texture: texture * (1 - alpha + alpha * luminance / mean luminance of the region)
            if lum is None:
                lum = np.stack([cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in rgb]).astype(np.float32)
            gain = lum * np.float32(alpha / max(float(lum[mask].mean()), 1.0)) + np.float32(1.0 - alpha)
            mixed = np.clip(tex[None].astype(np.float32) * gain[..., None] + 0.5, 0, 255).astype(np.uint8)
        m8 = mask.view(np.uint8)
        for i in range(t):  # cv2.copyTo with a mask: ~10x faster than numpy's masked copy here
            out[i] = cv2.copyTo(np.ascontiguousarray(mixed[i]), m8[i], out[i])
    return out, seg


# ----------------------------------------------------------------------------- lighting

def _sample_lighting(rng, ctx):
    return {"brightness": signed_uni(rng, 0.05, 0.22), "contrast": loguni(rng, 0.7, 1.35),
            "gradient": uni(rng, 0.2, 0.6), "angle_deg": uni(rng, 0.0, 360.0, 1),
            "light": str(rng.choice(("directional", "spot"))), "spot_x": uni(rng, 0.15, 0.85),
            "spot_y": uni(rng, 0.15, 0.85), "tint": tuple(uni(rng, 0.9, 1.1) for _ in range(3))}


@functools.lru_cache(maxsize=256)
def _shading(params, h, w):
    """(H,W,3) multiplicative light field: a directional ramp or a spot, times the light tint."""
    p = dict(params)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    xn, yn = xx / max(w - 1, 1) - 0.5, yy / max(h - 1, 1) - 0.5
    g = p["gradient"]
    if p["light"] == "spot":
        d2 = (xn - (p["spot_x"] - 0.5)) ** 2 + (yn - (p["spot_y"] - 0.5)) ** 2
        field = (1 - g) + 2 * g * np.exp(-d2 / 0.08)
    else:
        a = math.radians(p["angle_deg"])
        field = 1 + g * 1.4 * (xn * math.cos(a) + yn * math.sin(a))
    return readonly((np.maximum(field, 0.1)[..., None] * np.array(p["tint"], np.float32)).astype(np.float32))


def _apply_lighting(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    h, w = rgb.shape[1:3]
    c, b = float(spec.param("contrast")), float(spec.param("brightness"))
    # contrast about mid-grey and brightness as one affine map, then the light field
    x = rgb.astype(np.float32) * (c / 255.0) + (0.5 - 0.5 * c + b)
    x *= _shading(spec.params, h, w)
    return np.clip(x * 255.0 + 0.5, 0, 255).astype(np.uint8), seg


# ----------------------------------------------------------------------------- colour shift

def _sample_colour(rng, ctx):
    return {"hue_deg": signed_uni(rng, 8.0, 45.0, 2), "saturation": loguni(rng, 0.5, 1.6),
            "gains": tuple(uni(rng, 0.85, 1.15) for _ in range(3))}


@functools.lru_cache(maxsize=256)
def colour_matrix(hue_deg: float, saturation: float, gains: tuple[float, ...]) -> np.ndarray:
    """3x3 matrix M (out = M @ rgb): hue rotation about the grey axis, saturation about the
    luminance, then per-channel gains -- one matrix, so the whole transform is one matmul."""
    a = math.radians(hue_deg)
    k = np.ones(3) / math.sqrt(3)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    rot = np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx  # Rodrigues
    lum = np.array([0.299, 0.587, 0.114])
    sat = saturation * np.eye(3) + (1 - saturation) * np.outer(np.ones(3), lum)
    return readonly((np.diag(gains) @ sat @ rot).astype(np.float32))


def _apply_colour(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    m = colour_matrix(float(spec.param("hue_deg")), float(spec.param("saturation")), tuple(spec.param("gains")))
    t, h, w, _ = rgb.shape
    # cv2.transform: per-pixel 3x3 matrix on uint8 with rounding and saturation, in one pass
    out = cv2.transform(np.ascontiguousarray(rgb).reshape(t * h, w, 3), m)
    return out.reshape(t, h, w, 3), seg


TRANSFORMS: tuple[TransformDef, ...] = (
    TransformDef("background_replacement", "appearance", _sample_background, _apply_background, uses_seg=True,
                 doc="1-3 of table/floor/wall masks get pool textures (ids recorded); mode replace "
                     "(alpha 1) / blend / shade (alpha 0.55-0.85)"),
    TransformDef("lighting", "appearance", _sample_lighting, _apply_lighting,
                 doc="brightness +-(0.05-0.22), contrast 0.7-1.35, directional ramp or spot of strength "
                     "0.2-0.6, light tint 0.9-1.1 per channel"),
    TransformDef("colour_shift", "appearance", _sample_colour, _apply_colour,
                 doc="hue rotation +-(8-45) deg, saturation 0.5-1.6, channel gains 0.85-1.15"),
)
