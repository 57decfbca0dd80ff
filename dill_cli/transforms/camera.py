"""Camera heterogeneity (paper Table 5): another camera pipeline, sensor noise, colour response,
lens vignetting.

Following Brooks et al., "Unprocessing Images for Learned Raw Denoising" (CVPR 2019), an sRGB
frame is unprocessed to linear RGB (inverse smoothstep tone curve, gamma 2.2 expansion), then
passed through a different camera: its sensor colour matrix (a random convex mix of real
cameras' XYZ->camera matrices), white-balance gains with an estimation error, exposure, and
its own gamma and tone curve. Sensor noise is added in linear space (shot noise proportional to
the signal, read noise constant, both set by the ISO as in Brooks et al.).
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from dill_cli.transforms._common import (ApplyContext, SampleContext, TransformDef, encode_linear, loguni, lut3,
                                         normal_pattern, readonly, uni, unprocess)
from dill_cli.transforms.eta import TransformSpec

# XYZ -> camera matrices of four cameras, as in Brooks et al.'s unprocess.py
_XYZ2CAMS = np.array([
    [[1.0234, -0.2969, -0.2266], [-0.5625, 1.6328, -0.0469], [-0.0703, 0.2188, 0.6406]],
    [[0.4913, -0.0541, -0.0202], [-0.613, 1.3513, 0.2906], [-0.1564, 0.2151, 0.7183]],
    [[0.838, -0.263, -0.0639], [-0.2887, 1.0725, 0.2496], [-0.0627, 0.1427, 0.5438]],
    [[0.6596, -0.2079, -0.0562], [-0.4782, 1.3016, 0.1933], [-0.097, 0.1581, 0.5181]],
])
_RGB2XYZ = np.array([[0.4124564, 0.3575761, 0.1804375],
                     [0.2126729, 0.7151522, 0.0721750],
                     [0.0193339, 0.1191920, 0.9503041]])


def random_rgb2cam(rng: np.random.Generator) -> np.ndarray:
    """A plausible sRGB -> camera-raw matrix: random convex mix of the four cameras, rows
    normalised to sum to 1 (white stays white before white balance)."""
    w = rng.uniform(1e-8, 1.0, 4)
    w /= w.sum()
    m = np.tensordot(w, _XYZ2CAMS, axes=1) @ _RGB2XYZ
    return m / m.sum(axis=1, keepdims=True)


# ----------------------------------------------------------------------------- camera pipeline

def _sample_pipeline(rng: np.random.Generator, ctx: SampleContext) -> dict:
    # The frame is treated as what camera A (the simulator's ideal sRGB camera) delivered; the
    # new camera B sees the scene through its raw response and corrects it only partly (its
    # CCM is designed for another sensor), which tints and desaturates/saturates colours.
    raw = random_rgb2cam(rng)
    strength = rng.uniform(0.4, 1.0)
    ccm = (1 - strength) * np.eye(3) + strength * raw
    wb = (loguni(rng, 0.75, 1.3), 1.0, loguni(rng, 0.75, 1.3))
    return {"ccm": tuple(round(float(v), 4) for v in ccm.ravel()), "wb_gains": wb,
            "exposure": loguni(rng, 0.75, 1.35),
            # gamma and tone on a coarse grid: each pair's output LUT (~0.1 ms to build) is cached
            "gamma": round(round(rng.uniform(1.8, 2.6) / 0.05) * 0.05, 2), "tone": round(float(rng.uniform(0, 1)), 1)}


@functools.lru_cache(maxsize=256)
def _pipeline_matrix(ccm: tuple, wb: tuple, exposure: float) -> np.ndarray:
    m = exposure * np.diag(wb) @ np.array(ccm, np.float64).reshape(3, 3)
    return readonly(m.astype(np.float32))


def _apply_pipeline(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    t, h, w, _ = rgb.shape
    lin = unprocess(rgb).reshape(t * h, w, 3)  # float32, a new array
    m = _pipeline_matrix(spec.param("ccm"), spec.param("wb_gains"), float(spec.param("exposure")))
    lin = cv2.transform(lin, m)
    out = encode_linear(lin, float(spec.param("gamma")), float(spec.param("tone")))
    return out.reshape(t, h, w, 3), seg


# ----------------------------------------------------------------------------- sensor noise

def sensor_noise_params(iso: float, read_log_offset: float = 0.0) -> dict:
    """``sensor_noise`` parameters of a camera at ``iso`` (``read_log_offset``: the read noise's
    log-space scatter around the fit, 0 for the typical camera)."""
    # shot noise grows with the analogue gain; Brooks et al. sample log(shot) in
    # [log 1e-4, log 1.2e-2] and log(read) = 2.18 log(shot) + 1.2 + N(0, 0.26)
    shot = 1.2e-2 * (iso / 6400.0) ** 1.15
    read = math.exp(2.18 * math.log(shot) + 1.2 + read_log_offset)
    return {"iso": iso, "shot": round(shot, 7), "read": float(f"{read:.4g}")}


def _sample_noise(rng, ctx):
    iso = loguni(rng, 800.0, 6400.0, 1)
    return sensor_noise_params(iso, rng.normal(0.0, 0.26))


def _apply_noise(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    t, h, w, _ = rgb.shape
    shot, read = float(spec.param("shot")), float(spec.param("read"))
    lin = unprocess(rgb)  # (T,H,W,3) float32
    std = lin * np.float32(shot)
    std += np.float32(read)
    np.sqrt(std, out=std)
    for i in range(t):  # a fresh pattern per frame, a function of (seed, frame index)
        std[i] *= normal_pattern(spec.seed, i, h, w, 3)
    lin += std  # heteroscedastic Gaussian: variance = shot * signal + read
    return encode_linear(lin), seg


# ----------------------------------------------------------------------------- colour response

def _sample_response(rng, ctx):
    return {"gains": tuple(uni(rng, 0.8, 1.2) for _ in range(3)),
            "gammas": tuple(loguni(rng, 0.7, 1.4) for _ in range(3)),
            "black": uni(rng, 0.0, 0.08), "white": uni(rng, 0.85, 1.0)}


@functools.lru_cache(maxsize=256)
def _response_lut(gains: tuple, gammas: tuple, black: float, white: float) -> np.ndarray:
    """(256, 3) uint8: per-channel gain and gamma, a lifted black level and a compressed white."""
    x = np.arange(256, dtype=np.float64)[:, None] / 255.0
    y = np.clip(x * np.array(gains), 0, 1) ** np.array(gammas)
    y = black + (white - black) * y
    return readonly(np.clip(np.round(y * 255.0), 0, 255).astype(np.uint8))


def _apply_response(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    lut = _response_lut(spec.param("gains"), spec.param("gammas"), float(spec.param("black")),
                        float(spec.param("white")))
    return lut3(rgb, lut), seg


# ----------------------------------------------------------------------------- vignetting

def _sample_vignetting(rng, ctx):
    return {"strength": uni(rng, 0.4, 0.8), "power": uni(rng, 1.5, 3.0),
            "cx": uni(rng, -0.1, 0.1), "cy": uni(rng, -0.1, 0.1)}


@functools.lru_cache(maxsize=256)
def _vignette(params, h, w):
    p = dict(params)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r = np.sqrt(((xx + 0.5) / w - 0.5 - p["cx"]) ** 2 + ((yy + 0.5) / h - 0.5 - p["cy"]) ** 2) / math.sqrt(0.5)
    return readonly(np.repeat((1 - p["strength"] * np.clip(r, 0, 1) ** p["power"])[..., None], 3, axis=2)
                    .astype(np.float32))


def _apply_vignetting(rgb, seg, spec: TransformSpec, ctx: ApplyContext):
    h, w = rgb.shape[1:3]
    # lens shading acts on light, i.e. in linear space
    lin = unprocess(rgb)
    lin *= _vignette(spec.params, h, w)
    return encode_linear(lin), seg


TRANSFORMS: tuple[TransformDef, ...] = (
    TransformDef("camera_pipeline", "camera", _sample_pipeline, _apply_pipeline,
                 doc="unprocess to linear; colour matrix lerp(I, random camera rgb2cam, 0.4-1.0); "
                     "WB gains R,B 0.75-1.3; exposure 0.75-1.35; gamma 1.8-2.6 (step 0.05); "
                     "tone-curve weight 0-1 (step 0.1)"),
    TransformDef("sensor_noise", "camera", _sample_noise, _apply_noise, seeded=True,
                 doc="ISO 800-6400 -> shot 1.1e-3..1.2e-2, read from Brooks' log-linear law; "
                     "per-frame pattern from (seed, frame)"),
    TransformDef("colour_response", "camera", _sample_response, _apply_response,
                 doc="per-channel gains 0.8-1.2 and gammas 0.7-1.4, black level 0-0.08, white 0.85-1"),
    TransformDef("vignetting", "camera", _sample_vignetting, _apply_vignetting,
                 doc="lens shading 1 - s r^p, s 0.4-0.8, p 1.5-3, centre offset +-0.1"),
)
