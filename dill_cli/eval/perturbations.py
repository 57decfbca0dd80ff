"""The robustness protocol's perturbation categories, drawn at a severity in (0, 1].

LIBERO-Plus style (paper Sec. 4.2, App. B.3). Camera, Light and BG are made in the simulator;
Noise is not zero-shot: it reuses the domain transforms that source augmentation trains on.

* **Camera** — the third-person camera moved off the nominal pose (azimuth, elevation,
  distance, roll), re-rendered by the simulator;
* **Light** — the scene's MuJoCo lights dimmed or brightened, tinted and turned
  (:class:`~dill_cli.sim.base.Lighting`);
* **BG** — wall / floor / table textures repainted in the simulator with procedural textures
  of a seed that the training pool does not use;
* **Noise** — sensor effects on the rendered image, by the existing domain transforms
  (sensor noise, Gaussian and motion blur, fog, JPEG): the same types that the source
  augmentation of ``base_sa`` / ``dill`` and the encoder's pair mining train on.

At severity ``s`` every continuous change has magnitude ``s * u * max`` with ``u`` drawn
from U(0.5, 1) per episode (and a random sign where a change has two directions): levels
stay distinct while episodes of one level still differ. All draws come from the episode's
own generator (:func:`dill_cli.eval.protocols.condition_rng`), never from the policy.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass, replace

import numpy as np

from dill_cli.config import BackgroundShiftConfig, CameraShiftConfig, LightShiftConfig, NoiseShiftConfig
from dill_cli.sim.base import CameraPose, Lighting
from dill_cli.transforms import Chunk, DomainCondition, TransformSpec, apply, family_of
from dill_cli.transforms.camera import sensor_noise_params

#: the robustness categories, in report order
CATEGORIES: tuple[str, ...] = ("camera", "light", "bg", "noise")
CATEGORY_TITLES: dict[str, str] = {"camera": "Camera", "light": "Light", "bg": "BG", "noise": "Noise"}
#: image effects of the Noise category (names of ``dill_cli.transforms`` types)
from dill_cli.names import NOISE_TYPES  # noqa: E402  (the list lives in the leaf module dill_cli.config validates with)
#: effects that draw a fresh pattern every frame (the others are static within an episode)
_PER_FRAME_NOISE = ("sensor_noise",)


@dataclass(frozen=True)
class Perturbation:
    """What an episode changes in the scene besides the camera (the default: nothing).

    ``textures`` lists (region, texture id) pairs repainted with
    ``make_texture(texture_seed, region, id, texture_size)``; ``noise`` is applied to every
    rendered frame before the policy sees it.
    """

    lighting: Lighting | None = None
    textures: tuple[tuple[str, int], ...] = ()
    texture_seed: int = 0
    texture_size: int = 128
    noise: DomainCondition | None = None

    def to_dict(self) -> dict:
        out: dict = {}
        if self.lighting is not None:
            out["lighting"] = self.lighting.to_dict()
        if self.textures:
            out["textures"] = {r: int(i) for r, i in self.textures}
            out["texture_seed"] = self.texture_seed
        if self.noise is not None:
            out["noise"] = self.noise.to_dict()
        return out


def _magnitude(rng: np.random.Generator, severity: float) -> float:
    return float(severity * rng.uniform(0.5, 1.0))


def _signed(rng: np.random.Generator, severity: float) -> float:
    sign = 1.0 if rng.random() < 0.5 else -1.0
    return sign * _magnitude(rng, severity)


def camera_shift(rng: np.random.Generator, severity: float, cfg: CameraShiftConfig, nominal: CameraPose) -> CameraPose:
    """The nominal camera with every pose parameter offset (farther away only, as LIBERO-Plus)."""
    return replace(
        nominal,
        azimuth=round(nominal.azimuth + _signed(rng, severity) * cfg.azimuth, 2),
        elevation=round(nominal.elevation + _signed(rng, severity) * cfg.elevation, 2),
        distance=round(nominal.distance * (1.0 + _magnitude(rng, severity) * (cfg.distance_scale - 1.0)), 4),
        roll=round(nominal.roll + _signed(rng, severity) * cfg.roll, 2),
    )


def light_shift(rng: np.random.Generator, severity: float, cfg: LightShiftConfig) -> Lighting:
    """Brighter or dimmer (by the same factor either way), tinted towards a random hue, turned."""
    factor = (1.0 + _magnitude(rng, severity) * cfg.intensity) ** (1 if rng.random() < 0.5 else -1)
    hue = colorsys.hsv_to_rgb(float(rng.random()), 1.0, 1.0)
    tint = _magnitude(rng, severity) * cfg.colour
    colour = tuple(round(1.0 - tint + tint * c, 4) for c in hue)
    return Lighting(intensity=round(factor, 4), colour=colour, tilt=round(_magnitude(rng, severity) * cfg.tilt, 2),
                    tilt_azimuth=round(float(rng.uniform(0.0, 360.0)), 1))


def bg_shift(rng: np.random.Generator, severity: float, cfg: BackgroundShiftConfig) -> Perturbation:
    """The first ``round(severity * len(regions))`` (at least one) regions repainted, each with a
    random texture of the held-out pool."""
    k = min(len(cfg.regions), max(1, int(round(severity * len(cfg.regions)))))
    textures = tuple((r, int(rng.integers(cfg.textures_per_region))) for r in cfg.regions[:k])
    return Perturbation(textures=textures, texture_seed=cfg.texture_seed, texture_size=cfg.texture_size)


def _between(pair: list[float], s: float) -> float:
    return pair[0] + s * (pair[1] - pair[0])


def noise_condition(rng: np.random.Generator, severity: float, cfg: NoiseShiftConfig,
                    type_name: str) -> DomainCondition:
    """The domain condition of one Noise effect at ``severity`` (parameters from the config ranges)."""
    s = float(severity)
    if type_name == "sensor_noise":
        lo, hi = math.log(cfg.iso[0]), math.log(cfg.iso[1])
        params = sensor_noise_params(round(math.exp(lo + s * (hi - lo)), 1))
    elif type_name == "gaussian_blur":
        params = {"sigma": round(_between(cfg.blur_sigma, s), 3)}
    elif type_name == "motion_blur":
        params = {"length": max(2, int(round(_between(cfg.motion_length, s)))),
                  "angle_deg": round(float(rng.uniform(0.0, 180.0)), 1)}
    elif type_name == "fog":
        params = {"density": round(_between(cfg.fog_density, s), 3), "brightness": 0.85, "scale": 2.5}
    elif type_name == "jpeg":
        params = {"quality": int(np.clip(round(_between(cfg.jpeg_quality, s)), 1, 100))}
    else:
        raise ValueError(f"unknown noise type {type_name!r} (known: {', '.join(NOISE_TYPES)})")
    spec = TransformSpec(family=family_of(type_name), type=type_name, params=params,
                         seed=int(rng.integers(0, 2 ** 31 - 1)))
    return DomainCondition((spec,))


def noise_type_for(episode: int, types: list[str], num_tasks: int) -> str:
    """The Noise effect of episode ``episode``: cycles so that every task meets every effect
    (tasks cycle with period ``num_tasks``, effects shift by one each task cycle)."""
    return types[(episode + episode // num_tasks) % len(types)]


def apply_noise(rgb: np.ndarray, noise: DomainCondition, step: int) -> np.ndarray:
    """``rgb`` (H, W, 3) under the Noise condition at control step ``step``."""
    parts = tuple(replace(p, seed=(p.seed + 7919 * step) & 0x7FFFFFFF) if p.type in _PER_FRAME_NOISE else p
                  for p in noise.parts)
    chunk = Chunk(rgb=rgb[None], seg=np.zeros(rgb.shape[:2], np.uint8)[None])
    return apply(DomainCondition(parts), chunk)[0]
