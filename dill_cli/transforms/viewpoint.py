"""Viewpoint changes (paper Table 5): rendered camera view, random crop, intrinsics change,
radial distortion, perspective and affine warps.

Every geometric transform warps the semantic masks with the image (nearest neighbour), so that
a later appearance transform of the same eta replaces the right regions. Warps depend only on
(parameters, seed, image size) and are cached, so a domain-positive pair or a whole batch under
one eta pays for the map once.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from dill_cli.transforms._common import (ApplyContext, SampleContext, TransformDef, loguni, per_frame,
                                         readonly, signed_uni, uni)
from dill_cli.transforms.eta import TransformSpec

# Reflection keeps image statistics natural where a zoom-out or warp needs pixels from outside
# the frame; the masks are reflected the same way so they stay aligned with the image.
_BORDER = cv2.BORDER_REFLECT_101


# ----------------------------------------------------------------------------- rendered view

def _sample_rendered_view(rng: np.random.Generator, ctx: SampleContext) -> dict:
    if not ctx.views:
        raise ValueError("rendered_view needs at least one other camera view")
    return {"camera": str(ctx.views[int(rng.integers(len(ctx.views)))])}


def _apply_rendered_view(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    camera = spec.param("camera")
    if camera not in ctx.chunk.views:
        raise ValueError(f"rendered_view: camera {camera!r} is not among the chunk's views "
                         f"({', '.join(sorted(ctx.chunk.views)) or 'none'})")
    vrgb, vseg = (np.ascontiguousarray(a) for a in ctx.chunk.views[camera])
    t, h, w = rgb.shape[:3]
    if vrgb.shape[1:3] != (h, w):  # a view rendered at another resolution: bring it to the chunk's size
        vrgb = np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA) for f in vrgb])
        vseg = np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_NEAREST) for f in vseg])
    return vrgb, vseg


# ----------------------------------------------------------------------------- warp machinery

def _warp(rgb, seg, need_seg: bool, kind: str, warp):
    """Apply a cached warp (affine 2x3 or perspective 3x3 inverse matrix, or remap maps)."""
    h, w = rgb.shape[1:3]

    def run(img, interp):
        if kind == "affine":
            return cv2.warpAffine(img, warp, (w, h), flags=interp | cv2.WARP_INVERSE_MAP, borderMode=_BORDER)
        if kind == "perspective":
            return cv2.warpPerspective(img, warp, (w, h), flags=interp | cv2.WARP_INVERSE_MAP, borderMode=_BORDER)
        return cv2.remap(img, warp[0], warp[1], interp, borderMode=_BORDER)

    out = per_frame(rgb, lambda img: run(img, cv2.INTER_LINEAR))
    out_seg = per_frame(seg, lambda img: run(img, cv2.INTER_NEAREST)) if need_seg else seg
    return out, out_seg


def _geometric(kind: str, builder, seeded: bool = False):
    """Wrap a warp builder (params, seed, h, w) -> warp into a transform ``apply``."""
    cached = functools.lru_cache(maxsize=512)(builder)

    def apply(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
        h, w = rgb.shape[1:3]
        # unseeded warps ignore the seed: leave it out of the cache key so equal params share a map
        seed = spec.seed if seeded else 0
        return _warp(rgb, seg, ctx.need_seg, kind, cached(spec.params, seed, h, w))

    return apply


# ----------------------------------------------------------------------------- random crop

def _sample_random_crop(rng, ctx):
    return {"scale": uni(rng, 0.5, 0.85), "aspect": loguni(rng, 0.8, 1.25)}


def _crop_warp(params, seed, h, w):
    p = dict(params)
    cw = min(w, w * math.sqrt(p["scale"] * p["aspect"]))
    ch = min(h, h * math.sqrt(p["scale"] / p["aspect"]))
    # The crop position is the "crop seed" of paper Table 5: drawn from the seed, not stored.
    ox, oy = np.random.default_rng([int(seed) & 0xFFFFFFFF, 17]).random(2)
    x0, y0 = ox * (w - cw), oy * (h - ch)
    sx, sy = cw / w, ch / h
    # output pixel centre u maps to source x0 + (u + 0.5) * sx - 0.5
    return readonly(np.array([[sx, 0, x0 + 0.5 * sx - 0.5], [0, sy, y0 + 0.5 * sy - 0.5]], np.float64))


# ----------------------------------------------------------------------------- focal change

def _sample_focal_change(rng, ctx):
    # zoom in up to 1.5x or out to 0.8x, never ~1 (invisible); a small principal point shift
    s = loguni(rng, 1.12, 1.5) if rng.random() < 0.6 else loguni(rng, 0.8, 0.9)
    return {"focal_scale": s, "cx_shift": uni(rng, -0.06, 0.06), "cy_shift": uni(rng, -0.06, 0.06)}


def _focal_warp(params, seed, h, w):
    p = dict(params)
    s = p["focal_scale"]
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    # new intrinsics K' = [[s f, 0, cx + dx], [0, s f, cy + dy]]: source = (u - cx - dx) / s + cx
    dx, dy = p["cx_shift"] * w, p["cy_shift"] * h
    return readonly(np.array([[1 / s, 0, cx - (cx + dx) / s], [0, 1 / s, cy - (cy + dy) / s]], np.float64))


# ----------------------------------------------------------------------------- radial distortion

def _sample_radial(rng, ctx):
    return {"k1": signed_uni(rng, 0.15, 0.4), "k2": uni(rng, -0.1, 0.1)}


def _radial_maps(params, seed, h, w):
    p = dict(params)
    k1, k2 = p["k1"], p["k2"]
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    f = math.hypot(w, h) / 2.0  # normalise by the half diagonal: r <= 1 inside the frame
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    xn, yn = (xx - cx) / f, (yy - cy) / f
    r2 = xn * xn + yn * yn
    factor = 1 + k1 * r2 + k2 * r2 * r2
    # rescale so the middle of the image edges maps onto itself: the frame stays filled
    # (only the corners reach outside for barrel-type k1 > 0) and the scene does not shrink.
    rm2 = (min(w, h) / 2.0 / f) ** 2
    factor = factor / (1 + k1 * rm2 + k2 * rm2 * rm2)
    mx = (cx + xn * factor * f).astype(np.float32)
    my = (cy + yn * factor * f).astype(np.float32)
    m1, m2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)  # fixed-point maps: remap is ~2x faster
    return readonly(m1), readonly(m2)


# ----------------------------------------------------------------------------- perspective warp

def _sample_perspective(rng, ctx):
    return {"corners": tuple(uni(rng, -0.12, 0.12) for _ in range(8))}


def _perspective_warp(params, seed, h, w):
    d = np.array(dict(params)["corners"], np.float64).reshape(4, 2) * (w, h)
    out = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], np.float64)
    # the output corner i shows the source point corner_i + d_i
    m = cv2.getPerspectiveTransform(out.astype(np.float32), (out + d).astype(np.float32))
    return readonly(m)


# ----------------------------------------------------------------------------- affine warp

def _sample_affine(rng, ctx):
    return {"rotation_deg": signed_uni(rng, 3.0, 15.0), "scale": loguni(rng, 0.9, 1.15),
            "shear_deg": uni(rng, -8.0, 8.0), "tx": uni(rng, -0.08, 0.08), "ty": uni(rng, -0.08, 0.08)}


def _affine_warp(params, seed, h, w):
    p = dict(params)
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    a = math.radians(p["rotation_deg"])
    sh = math.tan(math.radians(p["shear_deg"]))
    s = p["scale"]
    lin = s * np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) @ np.array([[1, sh], [0, 1]])
    t = np.array([cx + p["tx"] * w, cy + p["ty"] * h]) - lin @ np.array([cx, cy])
    fwd = np.vstack([np.hstack([lin, t[:, None]]), [0, 0, 1]])
    return readonly(np.linalg.inv(fwd)[:2].copy())  # inverse map, like the other affine warps


TRANSFORMS: tuple[TransformDef, ...] = (
    TransformDef("rendered_view", "viewpoint", _sample_rendered_view, _apply_rendered_view,
                 doc="a real re-render of the same timesteps from another camera (params: camera)"),
    TransformDef("random_crop", "viewpoint", _sample_random_crop, _geometric("affine", _crop_warp, seeded=True), seeded=True,
                 doc="crop box (area scale 0.5-0.85, aspect 0.8-1.25, position from seed) resized back"),
    TransformDef("focal_change", "viewpoint", _sample_focal_change, _geometric("affine", _focal_warp),
                 doc="focal scale 0.8-0.9 (40%) or 1.12-1.5 (60%) about the principal point, shifted by +-6%"),
    TransformDef("radial_distortion", "viewpoint", _sample_radial, _geometric("remap", _radial_maps),
                 doc="k1 +-(0.15-0.4), k2 in [-0.1, 0.1] (half-diagonal normalised radius)"),
    TransformDef("perspective_warp", "viewpoint", _sample_perspective, _geometric("perspective", _perspective_warp),
                 doc="homography moving each corner by up to 12% of the frame"),
    TransformDef("affine_warp", "viewpoint", _sample_affine, _geometric("affine", _affine_warp),
                 doc="rotation +-(3-15) deg, scale 0.9-1.15, shear +-8 deg, shift +-8%"),
)
