"""Names of every episode source, resolved lazily so that importing one simulator never
imports the other (SAPIEN and MuJoCo each take seconds and memory to load).

Names are ``<family>/<task>``: ``maniskill/PickCube-v1``, ``robosuite/Lift``,
``suite/pick_red`` (the colour suite, :mod:`dill_cli.sim.suites.colour`), ``spatial/blue_behind``
(the spatial suite, :mod:`dill_cli.sim.suites.spatial`).
"""

from __future__ import annotations

import importlib

from dill_cli.errors import ConfigError
from dill_cli.sim.recording import EpisodeSource

#: family -> module exposing ``TASKS: list[str]`` and ``make_source(task: str) -> EpisodeSource``
FAMILIES = {
    "maniskill": "dill_cli.sim.maniskill.tasks",
    "robosuite": "dill_cli.sim.robosuite.tasks",
    "suite": "dill_cli.sim.suites.colour",
    "spatial": "dill_cli.sim.suites.spatial",
}


class UnknownSourceError(ConfigError):
    """A task name in params that no simulator family knows (exit code 2)."""


def _module(family: str):
    if family not in FAMILIES:
        raise UnknownSourceError(f"unknown simulator family '{family}' (known: {', '.join(FAMILIES)})")
    return importlib.import_module(FAMILIES[family])


def split_name(name: str) -> tuple[str, str]:
    family, sep, task = name.partition("/")
    if not sep or not task:
        raise UnknownSourceError(f"source '{name}' is not of the form <family>/<task> (families: {', '.join(FAMILIES)})")
    return family, task


def check_source(name: str) -> None:
    """Raise UnknownSourceError unless ``name`` names a known task (imports that family)."""
    family, task = split_name(name)
    tasks = _module(family).TASKS
    if task not in tasks:
        raise UnknownSourceError(f"unknown {family} task '{task}' (known: {', '.join(tasks)})")


def make_source(name: str, render_backend: str = "cpu") -> EpisodeSource:
    """Build the episode source ``<family>/<task>``. ``render_backend="gpu"`` renders the
    ManiSkill family with SAPIEN on the CUDA device; MuJoCo (robosuite, the suite) renders
    through ``MUJOCO_GL`` whatever the setting."""
    check_source(name)
    family, task = split_name(name)
    if render_backend != "cpu" and family == "maniskill":
        return _module(family).make_source(task, render_backend=render_backend)
    return _module(family).make_source(task)


_CACHE: dict[object, EpisodeSource] = {}


def cached_source(name: str, render_backend: str = "cpu") -> EpisodeSource:
    """One live simulator scene per process: switching to another task closes the previous one
    (each scene holds hundreds of MB and a renderer)."""
    key = name if render_backend == "cpu" else (name, render_backend)
    if key not in _CACHE:
        source = make_source(name, render_backend)
        if hasattr(source, "adopt_scene"):  # the suite's ten tasks share one scene: no rebuild between tasks
            for old in _CACHE.values():
                source.adopt_scene(old)
        close_cached_sources()
        _CACHE[key] = source
    return _CACHE[key]


def close_cached_sources() -> None:
    for src in _CACHE.values():
        src.close()
    _CACHE.clear()
