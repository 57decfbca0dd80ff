"""The params loader: reading a params file (and the profile overlays it names), ``--set`` overrides,
building a section's dataclass from the raw YAML with strict checks, and the section as plain data.

A stage reads its section with :func:`load_section`. The file is read by :func:`read_params`; a
*profile overlay* names its base params file on its first key and holds only its differences::

    base: ../params.yaml      # relative to the directory of the file that names it
    collect:
      resolution: 32          # why the profile differs, next to the value

The base is read first (it may be an overlay itself: a chain, which must not loop) and the overlay
is deep-merged over it: mappings merge key by key, lists and scalars replace. A mapping tagged
``!replace`` replaces the base's mapping whole instead (``per_split: !replace {}`` drops the base's
per-split keys). ``--set a.b.c=value`` overrides are applied to the merged YAML next (the value
parsed as YAML, so ``--set collect.workers=1`` is an int; an override replaces, it never merges),
then the result is checked against the section's dataclass: unknown keys and values of the wrong
type raise :class:`ConfigError` naming the key. The section keeps which of its keys ``--set`` gave
(:func:`overridden`): an explicit override wins over a more specific key of the file
(``finetune.per_split``).

The sections themselves live in the modules beside this one (one per stage, ``dill_cli.config``'s
``__init__`` imports them all), each registered under its params.yaml name by :func:`params_section`;
this module knows none of them. It imports only the bottom modules ``names`` and ``errors``.
"""

from __future__ import annotations

import dataclasses
import os
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import yaml

from dill_cli import names
from dill_cli.errors import ConfigError

T = TypeVar("T")

#: field metadata of a key that its section gained after runs had recorded the section in their
#: checkpoints (``dill_cli.train.loop.recorded_config``, which ``--resume`` compares):
#: :func:`recorded_dict` leaves it out while it holds its default, so that those checkpoints still resume
ADDED_LATER: dict[str, Any] = {"added_later": True}


def added_later(recorded_absent: Any) -> dict[str, Any]:
    """:data:`ADDED_LATER` for a key whose default is no longer the value that the runs recorded before
    it existed had: :func:`recorded_dict` leaves it out while it holds ``recorded_absent`` (what those
    runs did), whatever its default, so that their checkpoints still resume."""
    return {**ADDED_LATER, "recorded_absent": recorded_absent}


#: the sections of a params file, name -> dataclass, in the order the sections' modules register them
#: (:func:`params_section`; ``dill_cli/config/__init__.py`` imports them in the params.yaml order)
SECTIONS: dict[str, type] = {}


def params_section(name: str) -> Callable[[type[T]], type[T]]:
    """Class decorator: register a dataclass as the params section ``name`` (:data:`SECTIONS`)."""
    def register(cls: type[T]) -> type[T]:
        if name in SECTIONS:
            raise TypeError(f"params section {name!r} registered twice ({SECTIONS[name].__name__}, {cls.__name__})")
        SECTIONS[name] = cls
        return cls
    return register


# --- checks the sections share -------------------------------------------------------------------

def check_transform_types(values: list[str] | tuple[str, ...] | str) -> None:
    """Raise :class:`ConfigError` naming the first unknown transform type in ``values``
    (what ``dill_cli.transforms.check_types`` does, from the name list alone)."""
    for t in [values] if isinstance(values, str) else values:
        if t not in names.TRANSFORM_TYPES:
            raise ConfigError(f"unknown transform {t!r} (known: {', '.join(names.TRANSFORM_TYPES)})")


def check_variant(name: str) -> str:
    """``name`` if it is a policy variant, else :class:`ConfigError` listing them
    (what ``dill_cli.train.variants.check_variant`` does, from the name list alone)."""
    if name not in names.VARIANTS:
        raise ConfigError(f"unknown variant '{name}' (known: {', '.join(names.VARIANTS)})")
    return name


def _require(ok: bool, key: str, why: str) -> None:
    if not ok:
        raise ConfigError(f"bad value for '{key}': {why}")


def _check_loop(section: str, grad_clip: float, ema: float) -> None:
    """The training loop's options (``dill_cli.train.loop``): both off at 0."""
    _require(grad_clip >= 0, f"{section}.grad_clip", "must be >= 0 (0: no clipping)")
    _require(0 <= ema < 1, f"{section}.ema", "must be in [0, 1) (0: no moving average)")


def _check_view_ranges(left: list[float], right: list[float], key: str) -> None:
    """Two view ranges [low, high], the left one wholly left of the right one."""
    for name, r in (("left_range", left), ("right_range", right)):
        _require(len(r) == 2 and r[0] <= r[1], f"{key}.{name}", "must be [low, high] with low <= high")
    _require(left[1] < right[0], key, "left_range must lie left of right_range")


def _check_task_subset(tasks: list[int] | None, key: str) -> None:
    """None (every task) or distinct suite task ids with at least one task of each group."""
    if tasks is None:
        return
    _require(len(set(tasks)) == len(tasks) and all(0 <= k < names.SUITE_TASK_COUNT for k in tasks), key,
             f"must be distinct task ids in 0..{names.SUITE_TASK_COUNT - 1} (null: all)")
    for g, members in names.TASK_GROUPS.items():
        _require(any(k in members for k in tasks), key, f"needs at least one Task-{g} task ({list(members)})")


# --- values that two sections must share -----------------------------------------------------------

def _task_set(tasks: list[int] | None) -> list[int]:
    # None means every suite task; the order only sets evaluate's cycling, not which tasks
    return sorted(range(names.SUITE_TASK_COUNT) if tasks is None else set(tasks))


#: values that two sections both hold and that must be equal: what one stage produces with and
#: another reads back (the encoder's D_z as the policy's target size; the confounded split's view
#: groups and task subset as the shortcut protocol's; the original split's view and task subset as the
#: robustness protocol's). Each entry: (key, key, how a value is compared; None: as it is).
AGREEING_KEYS: tuple[tuple[str, str, Any], ...] = (
    ("policy.d_z", "pretrain_encoder.model.d_z", None),
    ("collect.confounded.left_range", "evaluate.shortcut.left_range", None),
    ("collect.confounded.right_range", "evaluate.shortcut.right_range", None),
    ("collect.original.azimuth", "evaluate.robustness.nominal_azimuth", None),
    ("collect.confounded.tasks", "evaluate.shortcut.tasks", _task_set),
    ("collect.original.tasks", "evaluate.robustness.tasks", _task_set),
)


def _value(configs: dict[str, Any], key: str) -> Any:
    section, *path = key.split(".")
    value = configs[section]
    for name in path:
        value = getattr(value, name)
    return value


def check_agreement(configs: dict[str, Any]) -> None:
    """Raise :class:`ConfigError` naming both keys of the first :data:`AGREEING_KEYS` pair that
    disagrees; a pair is checked only when ``configs`` (section name -> built section) has both
    of its sections."""
    for a, b, compared in AGREEING_KEYS:
        if a.split(".")[0] not in configs or b.split(".")[0] not in configs:
            continue
        va, vb = _value(configs, a), _value(configs, b)
        same = compared or (lambda v: v)
        if same(va) != same(vb):
            shown = ["null" if v is None else v for v in (va, vb)]
            raise ConfigError(f"'{a}' ({shown[0]}) and '{b}' ({shown[1]}) disagree: they must be equal")


# --- reading a params file and its overlays ------------------------------------------------------------

#: the first key of a profile overlay: the path of its base params file, relative to the overlay's directory
BASE_KEY = "base"


class _Replace:
    """A mapping tagged ``!replace`` in an overlay: it replaces the base's mapping instead of merging into it."""

    def __init__(self, value: dict) -> None:
        self.value = value


class _ParamsLoader(yaml.SafeLoader):
    """YAML's safe loader plus the overlays' ``!replace`` tag."""


def _construct_replace(loader: yaml.SafeLoader, node: yaml.Node) -> _Replace:
    if not isinstance(node, yaml.MappingNode):
        raise yaml.constructor.ConstructorError(None, None, "!replace marks a mapping (lists and scalars replace "
                                                "anyway)", node.start_mark)
    return _Replace(loader.construct_mapping(node, deep=True))


_ParamsLoader.add_constructor("!replace", _construct_replace)


def _read_yaml(path: Path) -> dict:
    """One params file as YAML (a mapping of sections), ``!replace`` marks kept; errors as one line."""
    try:
        data = yaml.load(path.read_text(), Loader=_ParamsLoader) or {}  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as e:  # where the parser gave up, as file:line:column (editors jump there)
        mark = e.problem_mark or e.context_mark
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
        what = " ".join(x for x in (e.context, e.problem) if x) or str(e).splitlines()[0]
        raise ConfigError(f"{where}: not valid YAML ({what})") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of sections")
    return data


def _plain(value: Any) -> Any:
    """``value`` with every ``!replace`` mark taken off (the marked mappings as they are)."""
    if isinstance(value, _Replace):
        value = value.value
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def merge_params(base: dict, overlay: dict) -> dict:
    """``overlay`` deep-merged over ``base`` (neither is changed): mappings merge key by key, lists and
    scalars replace, and a mapping marked ``!replace`` replaces the base's whole."""
    out = dict(base)
    for key, value in overlay.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_params(out[key], value)
        else:
            out[key] = _plain(value)
    return out


def read_params(path: str | Path) -> dict:
    """The params file at ``path`` as a mapping of sections: its profile overlays resolved
    (its ``base:``, that one's ``base:``, ...; see the module's docstring)."""
    return _read_params(Path(path), ())


def _read_params(path: Path, chain: tuple[Path, ...]) -> dict:
    if not path.exists():
        if chain:
            raise ConfigError(f"{chain[-1]}: base file not found: {path}")
        raise ConfigError(f"params file not found: {path}")
    here = path.resolve()
    if here in (p.resolve() for p in chain):
        loop = " -> ".join(str(p) for p in (*chain, path))
        raise ConfigError(f"{chain[-1]}: the base chain loops back to {path} ({loop})")
    data = _read_yaml(path)
    if BASE_KEY not in data:
        return _plain(data)
    if next(iter(data)) != BASE_KEY:
        raise ConfigError(f"{path}: '{BASE_KEY}' must be the first key of a profile overlay")
    base = data.pop(BASE_KEY)
    if not isinstance(base, str) or not base.strip():
        raise ConfigError(f"{path}: '{BASE_KEY}' must be the path of the params file this profile overlays "
                          f"(relative to {path.parent}), got {base!r}")
    base_path = Path(os.path.normpath(path.parent / base))
    return merge_params(_read_params(base_path, (*chain, path)), data)


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``key.path=value`` strings to a nested dict (values parsed as YAML)."""
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set expects key=value, got '{item}'")
        try:
            value = yaml.safe_load(raw) if raw.strip() else None
        except yaml.YAMLError:
            value = raw
        node = data
        parts = key.strip().split(".")
        for i, part in enumerate(parts[:-1]):
            nxt = node.get(part) if isinstance(node, dict) else None
            if nxt is None and isinstance(node, dict):
                nxt = node[part] = {}
            if not isinstance(nxt, dict):
                raise ConfigError(f"unknown parameter '{key}' ('{'.'.join(parts[:i + 1])}' is not a section)")
            node = nxt
        node[parts[-1]] = value
    return data


def _overridden_keys(data: dict, overrides: list[str]) -> dict[str, frozenset[str]]:
    """Section name -> the keys in it that ``overrides`` set, dotted from the section (``steps``,
    ``per_split.original.steps``; a section set whole: each key of its top level)."""
    out: dict[str, set[str]] = {}
    for item in overrides:
        section, *path = item.partition("=")[0].strip().split(".")
        if path:
            out.setdefault(section, set()).add(".".join(path))
        elif isinstance(data.get(section), dict):
            out.setdefault(section, set()).update(data[section])
    return {k: frozenset(v) for k, v in out.items()}


# --- building a section ---------------------------------------------------------------------------

def _check_value(value: Any, tp: Any, key: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _check_value(value, a, key)
            except ConfigError as e:
                errors.append(e)
        raise errors[0]
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"bad value for '{key}': expected a mapping, got {value!r}")
        return _build(tp, value, key)
    if origin is list:
        (inner,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise ConfigError(f"bad value for '{key}': expected a list, got {value!r}")
        return [_check_value(v, inner, f"{key}[{i}]") for i, v in enumerate(value)]
    if origin is tuple:  # tuple[X, ...]: a YAML list, kept as a tuple
        inner, *rest = typing.get_args(tp)
        if rest != [Ellipsis]:
            raise TypeError(f"{key}: only variadic tuple[X, ...] fields are supported, not {tp}")
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"bad value for '{key}': expected a list, got {value!r}")
        return tuple(_check_value(v, inner, f"{key}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"bad value for '{key}': expected a mapping, got {value!r}")
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"bad value for '{key}': expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"bad value for '{key}': expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"bad value for '{key}': expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"bad value for '{key}': expected a string, got {value!r}")
        return value
    return value


def _build(cls: type[T], data: dict, prefix: str) -> T:
    hints = typing.get_type_hints(cls)
    fields = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"unknown parameter '{prefix}.{unknown[0]}' (known in '{prefix}': {', '.join(fields)})")
    kwargs = {k: _check_value(v, hints[k], f"{prefix}.{k}") for k, v in data.items()}
    return cls(**kwargs)


def load_section(section: str, params: str | Path = "params.yaml", overrides: list[str] | None = None) -> Any:
    """The validated config of ``section`` from ``params`` (its overlays resolved) with ``overrides`` applied.

    Overrides name keys from the top of the file (``collect.resolution=32``); an override
    of another section is checked against that section too, so typos never pass silently.
    Every section in the file is built (the model sections, ``EncoderConfig`` and
    ``PolicyConfig``, check their values as they are), and values that two of them
    must share (:data:`AGREEING_KEYS`) are checked against each other. The config returned
    remembers the keys in it that ``overrides`` set (:func:`overridden`).
    """
    if section not in SECTIONS:
        raise ConfigError(f"unknown section '{section}'")
    overrides = list(overrides or [])
    data = apply_overrides(read_params(params), overrides)
    for key in data:
        if key not in SECTIONS:
            raise ConfigError(f"unknown parameter section '{key}' in {params} (known: {', '.join(SECTIONS)})")
    configs = {name: _build(cls, data.get(name) or {}, name) for name, cls in SECTIONS.items() if name in data or name == section}
    cfg = configs[section]
    mark_overridden(cfg, _overridden_keys(data, overrides).get(section, frozenset()))
    if hasattr(cfg, "validate"):
        cfg.validate()
    check_agreement({name: c for name, c in configs.items() if name in data})
    return cfg


#: the attribute (not a field: it is no part of the config's data) where a section keeps its ``--set`` keys
_OVERRIDDEN = "_overridden"


def mark_overridden(cfg: Any, keys: frozenset[str] | set[str]) -> None:
    """Record on ``cfg`` the keys in it that ``--set`` gave (:func:`overridden` reads them). Not a field:
    :func:`to_dict`, equality and the recorded config never see it."""
    object.__setattr__(cfg, _OVERRIDDEN, frozenset(keys))  # frozen dataclasses too


def overridden(cfg: Any) -> frozenset[str]:
    """The keys in ``cfg`` that ``--set`` gave when :func:`load_section` built it, dotted from the section
    (``steps``, ``per_split.original.steps``; none for a config built otherwise): an explicit override
    wins over the file's more specific keys."""
    return getattr(cfg, _OVERRIDDEN, frozenset())


def to_dict(cfg: Any) -> dict:
    """A config as plain data (for metadata and metrics files)."""
    return dataclasses.asdict(cfg)


def recorded_dict(cfg: Any) -> dict:
    """:func:`to_dict` less the fields marked :data:`ADDED_LATER` that hold their default (or the value
    :func:`added_later` names), at any depth."""
    out = to_dict(cfg)
    _drop_added_later(cfg, out)
    return out


def _drop_added_later(cfg: Any, data: dict) -> None:
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if f.metadata.get("added_later"):
            if "recorded_absent" in f.metadata:
                absent = f.metadata["recorded_absent"]
            else:
                absent = f.default_factory() if f.default is dataclasses.MISSING else f.default  # type: ignore[misc]
            if value == absent:
                del data[f.name]
                continue
        if dataclasses.is_dataclass(value):
            _drop_added_later(value, data[f.name])
