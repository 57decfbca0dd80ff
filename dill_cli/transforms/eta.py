"""The domain condition ``eta``: a frozen, JSON-serialisable record of the transforms to apply.

An ``eta`` is a tuple of :class:`TransformSpec` parts (family, type, sampled parameters, seed).
It is the *whole* description of a visual domain: ``T_eta(chunk)`` depends on nothing else
(apart from the texture pool, whose textures the parameters name by id), so two clips under the
same ``eta`` share a domain (domain positives) and the record can be logged, compared and replayed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Mapping

from dill_cli.errors import ConfigError

#: Canonical application order of the families (paper Table 5). Geometry first, so that the
#: appearance transforms see masks that were warped with the image; degradation last, since
#: blur/noise/compression act on the final picture the camera would deliver.
FAMILY_ORDER: tuple[str, ...] = ("viewpoint", "appearance", "camera", "degradation")

#: types that show the clip from another camera (they need ``chunk.views``, only sampled when views are given)
VIEW_TYPES: tuple[str, ...] = ("rendered_view",)
#: Within the viewpoint family, a re-rendered view replaces the source image, so it must come
#: before any image-space warp of that view.
_FIRST_IN_FAMILY = VIEW_TYPES


def _normalise_value(value: Any) -> Any:
    """Make a parameter value hashable and JSON-stable: lists -> tuples, numpy scalars -> Python."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)):
        return tuple(_normalise_value(v) for v in value)
    # numpy scalars (np.float32, np.int64, ...) expose .item(); convert so JSON and == work.
    if hasattr(value, "item") and not isinstance(value, (int, float)):
        value = value.item()
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"parameter value {value!r} is not finite")
        return float(value)
    raise ValueError(f"parameter value {value!r} of type {type(value).__name__} is not JSON-able")


def _to_jsonable(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_to_jsonable(v) for v in value]
    return value


@dataclass(frozen=True)
class TransformSpec:
    """One transform with its sampled parameters.

    ``params`` is kept as sorted ``(name, value)`` pairs (values normalised: lists become
    tuples, numpy scalars Python numbers), so that specs are hashable and compare by value.
    ``seed`` drives any randomness inside the transform (noise patterns, crop offset, ...).
    """

    family: str
    type: str
    params: tuple[tuple[str, Any], ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        if self.family not in FAMILY_ORDER:
            raise ConfigError(f"unknown transform family {self.family!r} (known: {', '.join(FAMILY_ORDER)})")
        items = self.params.items() if isinstance(self.params, Mapping) else self.params
        pairs = tuple(sorted((str(k), _normalise_value(v)) for k, v in items))
        names = [k for k, _ in pairs]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate parameter names in {names}")
        object.__setattr__(self, "params", pairs)
        object.__setattr__(self, "seed", int(self.seed))

    def param(self, name: str) -> Any:
        """The value of parameter ``name`` (KeyError naming the transform if absent)."""
        for k, v in self.params:
            if k == name:
                return v
        raise KeyError(f"transform {self.type!r} has no parameter {name!r}")

    def param_dict(self) -> dict[str, Any]:
        return dict(self.params)

    def to_dict(self) -> dict[str, Any]:
        return {"family": self.family, "type": self.type,
                "params": {k: _to_jsonable(v) for k, v in self.params}, "seed": self.seed}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "TransformSpec":
        try:
            return cls(family=d["family"], type=d["type"], params=tuple(dict(d.get("params", {})).items()),
                       seed=int(d.get("seed", 0)))
        except (KeyError, TypeError, AttributeError) as e:
            raise ValueError(f"not a transform spec: {d!r} ({e})") from e


def _canonical_key(spec: TransformSpec) -> tuple[int, int]:
    return FAMILY_ORDER.index(spec.family), 0 if spec.type in _FIRST_IN_FAMILY else 1


@dataclass(frozen=True)
class DomainCondition:
    """``eta``: one or several transforms, possibly from several families.

    Parts are stored in canonical application order (family order of :data:`FAMILY_ORDER`,
    stable within a family, ``rendered_view`` first), so ``==`` compares what will be applied.
    """

    parts: tuple[TransformSpec, ...] = ()

    def __post_init__(self) -> None:
        parts = tuple(self.parts)
        for p in parts:
            if not isinstance(p, TransformSpec):
                raise TypeError(f"DomainCondition parts must be TransformSpec, got {type(p).__name__}")
        object.__setattr__(self, "parts", tuple(sorted(parts, key=_canonical_key)))

    @property
    def types(self) -> tuple[str, ...]:
        """The transform type names, in application order."""
        return tuple(p.type for p in self.parts)

    @property
    def moves_camera(self) -> bool:
        """Whether the condition shows the clip from another camera (re-renders it)."""
        return any(p.type in VIEW_TYPES for p in self.parts)

    @property
    def families(self) -> tuple[str, ...]:
        """The distinct families involved, in canonical order."""
        return tuple(f for f in FAMILY_ORDER if any(p.family == f for p in self.parts))

    def to_dict(self) -> dict[str, Any]:
        """A plain dict of lists/str/numbers (what :meth:`to_json` serialises)."""
        return {"parts": [p.to_dict() for p in self.parts]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "DomainCondition":
        """Inverse of :meth:`to_dict` (ValueError on a malformed record)."""
        if not isinstance(d, Mapping) or "parts" not in d:
            raise ValueError(f"not a domain condition: {d!r}")
        return cls(tuple(TransformSpec.from_dict(p) for p in d["parts"]))

    def to_json(self) -> str:
        """Compact, key-sorted JSON; ``from_json(to_json())`` gives back an equal condition."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)

    @classmethod
    def from_json(cls, s: str) -> "DomainCondition":
        """Parse :meth:`to_json` output (ValueError on bad JSON)."""
        return cls.from_dict(json.loads(s))

    def __str__(self) -> str:
        return "+".join(self.types) or "identity"
