"""The transform registry, ``T_eta`` (:func:`apply`) and the samplers of domain conditions."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from dill_cli.errors import ConfigError
from dill_cli.transforms import appearance, camera, degradation, viewpoint
from dill_cli.transforms._common import ApplyContext, SampleContext, TransformDef
from dill_cli.transforms.chunk import Chunk
from dill_cli.transforms.eta import FAMILY_ORDER, VIEW_TYPES, DomainCondition, TransformSpec
from dill_cli.transforms.textures import DEFAULT_COUNTS, TexturePool

_ALL: tuple[TransformDef, ...] = viewpoint.TRANSFORMS + appearance.TRANSFORMS + camera.TRANSFORMS + degradation.TRANSFORMS
REGISTRY: dict[str, TransformDef] = {d.name: d for d in _ALL}
assert len(REGISTRY) == len(_ALL), "duplicate transform names"

#: family -> transform type names (paper Table 5 grouping), in canonical family order
FAMILIES: dict[str, tuple[str, ...]] = {f: tuple(d.name for d in _ALL if d.family == f) for f in FAMILY_ORDER}
#: every transform type name
TRANSFORM_TYPES: tuple[str, ...] = tuple(d.name for d in _ALL)
#: types whose output depends on ``TransformSpec.seed`` (noise patterns, crop position, ...)
SEEDED_TYPES: tuple[str, ...] = tuple(d.name for d in _ALL if d.seeded)


def check_types(names: Sequence[str]) -> None:
    """Raise :class:`ConfigError` naming the first unknown transform type in ``names``."""
    if isinstance(names, str):
        names = [names]
    for n in names:
        if n not in REGISTRY:
            raise ConfigError(f"unknown transform {n!r} (known: {', '.join(TRANSFORM_TYPES)})")


def transform_def(name: str) -> TransformDef:
    """The registry record of type ``name`` (ConfigError if unknown)."""
    check_types([name])
    return REGISTRY[name]


def family_of(name: str) -> str:
    """The family of transform type ``name``."""
    return transform_def(name).family


# ----------------------------------------------------------------------------- T_eta

def apply(eta: DomainCondition, chunk: Chunk, pool: TexturePool | None = None) -> np.ndarray:
    """``T_eta(chunk)``: the chunk's frames under domain condition ``eta``, (T,H,W,3) uint8.

    Pure: the result depends only on ``eta``, the chunk (and its views) and the pool's textures;
    nothing is drawn from a global RNG and the inputs are never modified. The parts are applied
    in canonical family order (viewpoint, appearance, camera, degradation); geometric parts warp
    the masks too, so a later background replacement uses the right regions. ``pool`` defaults
    to the seed-0 pool of default size (built on first use).
    """
    defs = [transform_def(p.type) for p in eta.parts]
    for p, d in zip(eta.parts, defs):
        if p.family != d.family:
            raise ValueError(f"transform {p.type!r} belongs to family {d.family!r}, not {p.family!r}")
    rgb, seg = np.ascontiguousarray(chunk.rgb), np.ascontiguousarray(chunk.seg)  # cv2 needs contiguous frames
    for i, (p, d) in enumerate(zip(eta.parts, defs)):
        ctx = ApplyContext(chunk=chunk, pool=pool, need_seg=any(dd.uses_seg for dd in defs[i + 1:]))
        try:
            rgb, seg = d.apply(rgb, seg, p, ctx)
        except KeyError as e:  # a missing parameter or texture id: say which transform
            raise ValueError(f"{p.type}: {e.args[0] if e.args else e}") from e
    # never hand out the caller's own arrays (identity eta, rendered_view alone): the result
    # is the caller's to modify
    sources = [chunk.rgb] + [v[0] for v in chunk.views.values()]
    if any(np.may_share_memory(rgb, s) for s in sources):
        rgb = rgb.copy()
    if rgb.shape != chunk.rgb.shape or rgb.dtype != np.uint8:  # pragma: no cover - a transform bug
        raise AssertionError(f"{eta}: output {rgb.shape} {rgb.dtype}, input {chunk.rgb.shape}")
    return np.ascontiguousarray(rgb)


# ----------------------------------------------------------------------------- sampling

def _sample_ctx(views: Sequence[str], pool: TexturePool | None) -> SampleContext:
    return SampleContext(views=tuple(views), texture_counts=pool.counts if pool is not None else dict(DEFAULT_COUNTS))


def _spec(rng: np.random.Generator, name: str, ctx: SampleContext) -> TransformSpec:
    d = REGISTRY[name]
    params = d.sample(rng, ctx)
    return TransformSpec(family=d.family, type=name, params=tuple(params.items()),
                         seed=int(rng.integers(0, 2 ** 31 - 1)))


def sample_type_condition(rng: np.random.Generator, type_name: str, views: Sequence[str] = (),
                          pool: TexturePool | None = None) -> DomainCondition:
    """A domain condition of exactly one transform of type ``type_name``, parameters drawn from
    ``rng`` (ConfigError for an unknown type, ValueError for ``rendered_view`` without views)."""
    check_types([type_name])
    if type_name in VIEW_TYPES and not views:
        raise ValueError(f"{type_name} needs at least one other camera view")
    return DomainCondition((_spec(rng, type_name, _sample_ctx(views, pool)),))


def sample_condition(rng: np.random.Generator, types: Sequence[str] | None = None, max_parts: int = 2,
                     views: Sequence[str] = (), pool: TexturePool | None = None,
                     require: str | None = None) -> DomainCondition:
    """A random domain condition of 1..``max_parts`` distinct transform types from ``types``
    (default: all).

    Families are drawn first (uniformly among those with an allowed type, preferring families
    not used yet), then a type within the family: this balances the four families however many
    types each has, and makes multi-part conditions mix families as in the paper.
    ``rendered_view`` is only possible when ``views`` names other cameras. ``require`` names a
    type that is always part of the condition (its first part); the rest are drawn as above.
    """
    allowed = list(TRANSFORM_TYPES if types is None else types)
    check_types(allowed)
    if not views:
        allowed = [t for t in allowed if t not in VIEW_TYPES]
    allowed = list(dict.fromkeys(allowed))
    if not allowed:
        raise ValueError("no transform type to sample from (rendered_view alone needs views)")
    if max_parts < 1:
        raise ValueError(f"max_parts must be >= 1, got {max_parts}")
    if require is not None and require not in allowed:
        raise ValueError(f"required transform {require!r} is not among the allowed types"
                         + (" (it needs views)" if require in VIEW_TYPES and not views else ""))
    ctx = _sample_ctx(views, pool)
    k = int(rng.integers(1, min(max_parts, len(allowed)) + 1))
    chosen: list[str] = [] if require is None else [require]
    for _ in range(k - len(chosen)):
        left = [t for t in allowed if t not in chosen]
        used = {REGISTRY[t].family for t in chosen}
        fams = [f for f in FAMILY_ORDER if any(REGISTRY[t].family == f and f not in used for t in left)]
        if not fams:
            fams = [f for f in FAMILY_ORDER if any(REGISTRY[t].family == f for t in left)]
        fam = fams[int(rng.integers(len(fams)))]
        cands = [t for t in left if REGISTRY[t].family == fam]
        chosen.append(cands[int(rng.integers(len(cands)))])
    return DomainCondition(tuple(_spec(rng, t, ctx) for t in chosen))
