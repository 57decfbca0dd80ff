"""Visual degradation (paper Table 5): blur, weather, compression, pixelation, corruptions.

Severities are set for 64x64 frames: clearly visible, object and gripper still recognisable.
Static effects (fog layer, dead pixels, elastic field) are drawn once from the seed and shared
by every frame of a chunk; dynamic ones (rain, snow, impulse noise) get a fresh pattern per frame
from (seed, frame index).
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from dill_cli.transforms._common import (ApplyContext, TransformDef, clip_rng, per_frame,
                                         readonly, uni, value_noise)
from dill_cli.transforms.eta import TransformSpec

_BORDER = cv2.BORDER_REFLECT_101


def _seed_rng(seed: int, salt: int) -> np.random.Generator:
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, 1000 + salt])


# ----------------------------------------------------------------------------- blurs

def _sample_gaussian(rng, ctx):
    return {"sigma": uni(rng, 0.7, 1.8)}


def _apply_gaussian(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    s = float(spec.param("sigma"))
    return per_frame(rgb, lambda im: cv2.GaussianBlur(im, (0, 0), s, borderType=_BORDER)), seg


def _sample_motion(rng, ctx):
    return {"length": int(rng.integers(3, 10)), "angle_deg": uni(rng, 0.0, 180.0, 1)}


@functools.lru_cache(maxsize=256)
def _line_kernel(length: int, angle_deg: float) -> np.ndarray:
    """A normalised line of ``length`` px through the centre (supersampled, so it is smooth)."""
    k = length if length % 2 else length + 1
    ss = 8
    canvas = np.zeros((k * ss, k * ss), np.float32)
    c = (k * ss - 1) / 2.0
    dx, dy = math.cos(math.radians(angle_deg)) * (length * ss - 1) / 2, math.sin(math.radians(angle_deg)) * (length * ss - 1) / 2
    cv2.line(canvas, (int(round(c - dx)), int(round(c - dy))), (int(round(c + dx)), int(round(c + dy))), 1.0, ss)
    ker = cv2.resize(canvas, (k, k), interpolation=cv2.INTER_AREA)
    return readonly(ker / ker.sum())


def _apply_motion(rgb, seg, spec, ctx):
    ker = _line_kernel(int(spec.param("length")), float(spec.param("angle_deg")))
    return per_frame(rgb, lambda im: cv2.filter2D(im, -1, ker, borderType=_BORDER)), seg


def _sample_defocus(rng, ctx):
    return {"radius": uni(rng, 1.0, 2.8)}


@functools.lru_cache(maxsize=256)
def _disk_kernel(radius: float) -> np.ndarray:
    """An anti-aliased disk (the circle of confusion of an out-of-focus lens)."""
    k = 2 * int(math.ceil(radius)) + 1
    ss = 8
    yy, xx = np.mgrid[0:k * ss, 0:k * ss].astype(np.float32)
    c = (k * ss - 1) / 2.0
    disk = ((xx - c) ** 2 + (yy - c) ** 2 <= (radius * ss) ** 2).astype(np.float32)
    ker = cv2.resize(disk, (k, k), interpolation=cv2.INTER_AREA)
    return readonly(ker / ker.sum())


def _apply_defocus(rgb, seg, spec, ctx):
    ker = _disk_kernel(float(spec.param("radius")))
    return per_frame(rgb, lambda im: cv2.filter2D(im, -1, ker, borderType=_BORDER)), seg


# ----------------------------------------------------------------------------- weather

def _sample_fog(rng, ctx):
    return {"density": uni(rng, 0.3, 0.6), "brightness": uni(rng, 0.7, 0.95), "scale": uni(rng, 1.5, 4.0)}


@functools.lru_cache(maxsize=128)
def _fog_field(params, seed, h, w):
    p = dict(params)
    noise = value_noise(_seed_rng(seed, 1), h, w, p["scale"], 3)
    yy = np.linspace(1.0, 0.6, h, dtype=np.float32)[:, None]  # thicker towards the top (farther away)
    f = np.clip(p["density"] * (0.55 + 0.9 * noise) * yy, 0, 0.92)
    return readonly(np.repeat(f[..., None], 3, axis=2).astype(np.float32))


def _apply_fog(rgb, seg, spec, ctx):
    h, w = rgb.shape[1:3]
    f = _fog_field(spec.params, spec.seed, h, w)
    x = rgb.astype(np.float32)
    x += (np.float32(255.0 * spec.param("brightness")) - x) * f
    return (x + 0.5).astype(np.uint8), seg


def _sparse_points(seed: int, salt: int, t: int, h: int, w: int, density: float, lo: float) -> np.ndarray:
    """(T,H,W) float32: about ``density * H * W`` points per frame with values in [lo, 1].

    Drawing positions instead of thresholding a uniform per pixel needs ~50x fewer random
    numbers; frame i uses the i-th fixed-size block of the draw, so it depends on (seed, i) only.
    """
    n = max(1, int(round(density * h * w)))
    u = clip_rng(seed, salt).random((t, 2, n))
    out = np.zeros((t, h * w), np.float32)
    pos = np.minimum((u[:, 0] * (h * w)).astype(np.int64), h * w - 1)
    np.put_along_axis(out, pos, (lo + (1 - lo) * u[:, 1]).astype(np.float32), axis=1)
    return out.reshape(t, h, w)


def _sample_rain(rng, ctx):
    return {"density": uni(rng, 0.008, 0.03), "length": int(rng.integers(4, 11)), "angle_deg": uni(rng, 60.0, 120.0, 1),
            "intensity": uni(rng, 0.5, 0.85), "darken": uni(rng, 0.8, 0.95)}


def _apply_rain(rgb, seg, spec, ctx):
    t, h, w = rgb.shape[:3]
    dens = float(spec.param("density"))
    # new drops in every frame: frame i's pattern is the i-th fixed-size draw from the seed
    drops = _sparse_points(spec.seed, 1, t, h, w, dens, 0.6)
    ker = _line_kernel(int(spec.param("length")), float(spec.param("angle_deg"))) * int(spec.param("length"))
    streaks = per_frame(drops, lambda d: cv2.filter2D(d, -1, ker, borderType=cv2.BORDER_CONSTANT))
    a = np.clip(streaks * np.float32(spec.param("intensity")), 0, 1)[..., None]
    x = rgb.astype(np.float32) * np.float32(spec.param("darken"))
    x += (np.float32(235.0) - x) * a  # streaks lighten towards pale grey
    return (x + 0.5).astype(np.uint8), seg


def _sample_snow(rng, ctx):
    return {"density": uni(rng, 0.01, 0.035), "flake_sigma": uni(rng, 0.5, 1.1), "haze": uni(rng, 0.1, 0.3)}


def _apply_snow(rgb, seg, spec, ctx):
    t, h, w = rgb.shape[:3]
    dens, sig = float(spec.param("density")), float(spec.param("flake_sigma"))
    flakes = _sparse_points(spec.seed, 2, t, h, w, dens, 0.5)
    # a Gaussian spreads each flake; rescale so that a flake centre is about as bright as its value
    soft = per_frame(flakes, lambda f: cv2.GaussianBlur(f, (0, 0), sig)) * np.float32(2 * math.pi * sig * sig * 0.6 + 0.4)
    a = np.clip(soft, 0, 1)[..., None]
    x = rgb.astype(np.float32)
    x += (np.float32(230.0) - x) * np.float32(spec.param("haze"))  # a whitish snowy haze
    x += (np.float32(255.0) - x) * a
    return (x + 0.5).astype(np.uint8), seg


# ----------------------------------------------------------------------------- compression, pixelation

def _sample_jpeg(rng, ctx):
    return {"quality": int(rng.integers(8, 31))}


def _apply_jpeg(rgb, seg, spec, ctx):
    q = [cv2.IMWRITE_JPEG_QUALITY, int(spec.param("quality"))]
    out = np.empty_like(rgb)
    for i, f in enumerate(rgb):  # cv2 codes BGR: convert so luminance/chroma are computed right
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(f, cv2.COLOR_RGB2BGR), q)
        if not ok:  # pragma: no cover - cv2 always encodes uint8 RGB
            raise RuntimeError("JPEG encoding failed")
        out[i] = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return out, seg


def _sample_pixelate(rng, ctx):
    return {"factor": uni(rng, 2.5, 6.0)}


def _apply_pixelate(rgb, seg, spec, ctx):
    h, w = rgb.shape[1:3]
    f = float(spec.param("factor"))
    sw, sh = max(1, int(round(w / f))), max(1, int(round(h / f)))
    # frame by frame: cv2's INTER_AREA takes at most 4 channels for non-integer factors
    out = np.empty_like(rgb)
    for i, fr in enumerate(rgb):
        out[i] = cv2.resize(cv2.resize(fr, (sw, sh), interpolation=cv2.INTER_AREA), (w, h),
                            interpolation=cv2.INTER_NEAREST)
    return out, seg


# ----------------------------------------------------------------------------- corruptions

def _sample_contrast(rng, ctx):
    return {"factor": uni(rng, 0.3, 0.6)}


def _apply_contrast(rgb, seg, spec, ctx):
    c = float(spec.param("factor"))
    m = float(rgb.mean())  # the chunk's mean: one affine map for all frames of the chunk
    t, h, w, _ = rgb.shape
    out = cv2.convertScaleAbs(np.ascontiguousarray(rgb).reshape(t * h, w * 3), alpha=c, beta=m * (1 - c))
    return out.reshape(t, h, w, 3), seg


def _sample_dead(rng, ctx):
    return {"fraction": uni(rng, 0.004, 0.015)}


@functools.lru_cache(maxsize=128)
def _dead_pattern(fraction: float, seed: int, h: int, w: int):
    r = _seed_rng(seed, 2)
    n = max(1, int(round(fraction * h * w)))
    flat = r.choice(h * w, size=n, replace=False)
    kind = r.integers(3, size=n)  # 0 dead (black), 1 hot (white), 2 stuck on one colour channel
    vals = np.zeros((n, 3), np.uint8)
    vals[kind == 1] = 255
    stuck = np.flatnonzero(kind == 2)
    vals[stuck, r.integers(3, size=len(stuck))] = 255
    return readonly(flat // w), readonly(flat % w), readonly(vals)


def _apply_dead(rgb, seg, spec, ctx):
    h, w = rgb.shape[1:3]
    ys, xs, vals = _dead_pattern(float(spec.param("fraction")), spec.seed, h, w)
    out = rgb.copy()
    out[:, ys, xs] = vals  # a sensor defect: the same pixels in every frame
    return out, seg


def _sample_impulse(rng, ctx):
    return {"amount": uni(rng, 0.01, 0.04)}


def _apply_impulse(rgb, seg, spec, ctx):
    t, h, w, _ = rgb.shape
    amount = float(spec.param("amount"))
    out = rgb.copy()
    u = clip_rng(spec.seed, 3).random((t, h, w, 3), dtype=np.float32)  # frame i: the i-th draw
    out[u < amount / 2] = 0
    out[u > 1 - amount / 2] = 255
    return out, seg


def _sample_elastic(rng, ctx):
    return {"alpha": uni(rng, 2.0, 4.0), "sigma": uni(rng, 2.5, 5.0)}


@functools.lru_cache(maxsize=128)
def _elastic_maps(params, seed, h, w):
    p = dict(params)
    r = _seed_rng(seed, 3)
    d = r.uniform(-1, 1, (2, h, w)).astype(np.float32)
    d = np.stack([cv2.GaussianBlur(c, (0, 0), p["sigma"]) for c in d])
    d *= p["alpha"] / max(float(np.abs(d).max()), 1e-6)  # alpha = the largest displacement, in pixels
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    m1, m2 = cv2.convertMaps(xx + d[0], yy + d[1], cv2.CV_16SC2)
    return readonly(m1), readonly(m2)


def _apply_elastic(rgb, seg, spec, ctx):
    h, w = rgb.shape[1:3]
    m1, m2 = _elastic_maps(spec.params, spec.seed, h, w)
    # an image-quality corruption, not a viewpoint change: the masks are left as they are
    return per_frame(rgb, lambda im: cv2.remap(im, m1, m2, cv2.INTER_LINEAR, borderMode=_BORDER)), seg


TRANSFORMS: tuple[TransformDef, ...] = (
    TransformDef("gaussian_blur", "degradation", _sample_gaussian, _apply_gaussian, doc="sigma 0.7-1.8 px"),
    TransformDef("motion_blur", "degradation", _sample_motion, _apply_motion,
                 doc="line kernel of 3-9 px at 0-180 deg"),
    TransformDef("defocus_blur", "degradation", _sample_defocus, _apply_defocus, doc="disk radius 1.0-2.8 px"),
    TransformDef("fog", "degradation", _sample_fog, _apply_fog, seeded=True,
                 doc="density 0.3-0.6 (noisy layer from seed, thicker at the top), brightness 0.7-0.95"),
    TransformDef("rain", "degradation", _sample_rain, _apply_rain, seeded=True,
                 doc="drop density 0.008-0.03/px, streaks 4-10 px at 60-120 deg, intensity 0.5-0.85, "
                     "darken 0.8-0.95; new drops each frame"),
    TransformDef("snow", "degradation", _sample_snow, _apply_snow, seeded=True,
                 doc="flake density 0.01-0.035/px, flake sigma 0.5-1.1 px, haze 0.1-0.3; new flakes each frame"),
    TransformDef("jpeg", "degradation", _sample_jpeg, _apply_jpeg, doc="JPEG quality 8-30"),
    TransformDef("pixelate", "degradation", _sample_pixelate, _apply_pixelate, doc="downsample by 2.5-6, nearest up"),
    TransformDef("contrast_loss", "degradation", _sample_contrast, _apply_contrast,
                 doc="contrast towards the chunk mean, factor 0.3-0.6"),
    TransformDef("dead_pixels", "degradation", _sample_dead, _apply_dead, seeded=True,
                 doc="0.4-1.5% of pixels dead/hot/stuck, positions from seed, same in every frame"),
    TransformDef("impulse_noise", "degradation", _sample_impulse, _apply_impulse, seeded=True,
                 doc="salt-and-pepper on 1-4% of the values, new pattern each frame"),
    TransformDef("elastic", "degradation", _sample_elastic, _apply_elastic, seeded=True,
                 doc="smooth random displacement, max 2-4 px, smoothness sigma 2.5-5 px"),
)
