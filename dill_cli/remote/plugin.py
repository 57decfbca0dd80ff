"""``py:MODULE:FACTORY`` — an in-process policy from any importable module or ``.py`` file.

``MODULE`` is a dotted module name (imported with the current directory first on ``sys.path``,
as ``python -m`` would) or a path to a ``.py`` file; ``FACTORY`` is a callable in it that takes
no arguments and returns an object with the :class:`~dill_cli.interface.ChunkPolicy` contract
(the public interface of :mod:`dill_cli.interface`, version ``INTERFACE_VERSION``). The factory
runs once in every process that runs episodes (each evaluation worker, each served connection).
Plug-ins see the public part of an observation only: camera RGB and proprioception.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import zlib
from pathlib import Path
from typing import Any, Callable

import numpy as np

from dill_cli.errors import DataError
from dill_cli.interface import INTERFACE_VERSION, ChunkPolicy, Frame, Observation

PREFIX = "py:"


def parse(arg: str) -> tuple[str, str]:
    """(module, factory) of ``py:MODULE:FACTORY``; DataError for anything else."""
    body = arg[len(PREFIX):] if arg.startswith(PREFIX) else arg
    module, sep, factory = body.rpartition(":")
    if not sep or not module or not factory or not factory.isidentifier():
        raise DataError(f"bad plug-in policy {arg!r}: expected py:MODULE:FACTORY (e.g. py:my_policy:make_policy)")
    return module, factory


def _import(module: str, arg: str):
    if module.endswith(".py"):
        path = Path(module).resolve()
        if not path.is_file():
            raise DataError(f"plug-in policy {arg!r}: no file {module}")
        name = f"dill_plugin_{zlib.crc32(str(path).encode()):08x}"
        if name in sys.modules:
            return sys.modules[name]
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        try:
            spec.loader.exec_module(mod)
        except BaseException:
            sys.modules.pop(name, None)
            raise
        return mod
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)  # `dill` (the console script) as `python -m` would: the current directory first
    return importlib.import_module(module)


def load_factory(arg: str) -> Callable[[], Any]:
    """The factory named by ``py:MODULE:FACTORY``; DataError (one line) if it cannot be imported."""
    module, factory = parse(arg)
    try:
        mod = _import(module, arg)
    except DataError:
        raise
    except ModuleNotFoundError as e:
        raise DataError(f"plug-in policy {arg!r}: cannot import {module} (no module named {e.name!r})") from None
    except Exception as e:
        raise DataError(f"plug-in policy {arg!r}: importing {module} failed "
                        f"({type(e).__name__}: {_line(e)})") from None
    fn = getattr(mod, factory, None)
    if not callable(fn):
        raise DataError(f"plug-in policy {arg!r}: {module} has no callable {factory!r}")
    return fn


def _line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return text[0][:200] if text else ""


def policy_settings(policy: Any, arg: str) -> tuple[int | None, int | None]:
    """(replan_every, resolution) that ``policy`` declares (None where it does not); DataError
    if it lacks the ChunkPolicy contract or declares a newer interface version or bad values."""
    if not isinstance(policy, ChunkPolicy):
        raise DataError(f"plug-in policy {arg!r}: the factory returned a {type(policy).__name__}, which lacks "
                        f"reset() and predict_chunk(observation, instruction) (dill_cli.interface.ChunkPolicy)")
    version = getattr(policy, "interface_version", INTERFACE_VERSION)
    if not isinstance(version, int) or version > INTERFACE_VERSION:
        raise DataError(f"plug-in policy {arg!r}: written for interface version {version!r}; this dill "
                        f"provides {INTERFACE_VERSION}")
    out = []
    for key, low in (("replan_every", 1), ("resolution", 16)):
        v = getattr(policy, key, None)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < low):
            raise DataError(f"plug-in policy {arg!r}: {key}={v!r} must be an integer >= {low}")
        out.append(v)
    return out[0], out[1]


class PublicView:
    """A plug-in behind the public observation: RGB frames and proprioception, no simulator ground
    truth (``seg`` all zeros, ``privileged`` empty) — what a remote policy gets over the protocol."""

    def __init__(self, policy: ChunkPolicy):
        self.policy = policy
        self._zeros: dict[tuple, np.ndarray] = {}

    def reset(self) -> None:
        self.policy.reset()

    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        frames = {}
        for name, f in observation.frames.items():
            shape = f.rgb.shape[:2]
            if shape not in self._zeros:
                self._zeros[shape] = np.zeros(shape, np.uint8)
            frames[name] = Frame(rgb=f.rgb, seg=self._zeros[shape])
        return self.policy.predict_chunk(Observation(frames=frames, proprio=observation.proprio), instruction)


def build(fn: Callable[[], Any], arg: str) -> Any:
    """``fn()``, checked by :func:`policy_settings`; DataError (one line) if the factory raises."""
    try:
        policy = fn()
    except Exception as e:
        raise DataError(f"plug-in policy {arg!r}: the factory raised {type(e).__name__}: {_line(e)}") from None
    policy_settings(policy, arg)
    return policy


def canonical(arg: str) -> str:
    """``arg`` with a ``.py`` file's path made absolute (worker processes may start elsewhere)."""
    module, factory = parse(arg)
    if module.endswith(".py"):
        module = str(Path(module).resolve())
    return f"{PREFIX}{module}:{factory}"


_PLUGINS: dict[str, Any] = {}


def load_plugin(arg: str) -> Any:
    """The policy of ``py:MODULE:FACTORY``, built once per process (checked by :func:`policy_settings`)."""
    if arg not in _PLUGINS:
        _PLUGINS[arg] = build(load_factory(arg), arg)
    return _PLUGINS[arg]


def close_plugins() -> None:
    _PLUGINS.clear()
