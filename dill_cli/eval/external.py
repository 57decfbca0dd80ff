"""``--policy ws://HOST:PORT`` and ``--policy py:MODULE:FACTORY`` in the evaluator.

:func:`resolve_external` checks the argument once in the main process (the server answers with
metadata that fits, or the plug-in imports and builds), and fixes what the workers need in a
picklable :class:`~dill_cli.eval.spec.PolicySpec`: the URL or plug-in, ``replan_every``,
the image size and the timeouts. Each worker then builds its own policy (:func:`build_external`:
its own connection, its own plug-in instance).

Failures of these policies are the policy's, not the evaluation's:
:func:`~dill_cli.eval.rollout.run_episode_recorded` turns any exception of an episode into an
:class:`~dill_cli.eval.rollout.EpisodeResult` with an ``error`` (one line), so the evaluation
finishes, and the results files list the failed episodes (``--resume`` re-runs them).
"""

from __future__ import annotations

import numpy as np

from dill_cli.config import EvaluateConfig
from dill_cli.eval.spec import PolicySpec
from dill_cli.interface import INTERFACE_VERSION

#: replan_every of a policy that says nothing: execute its whole chunk, then ask again
WHOLE_CHUNK = 2**31 - 1
_PREFIXES = ("ws://", "wss://", "py:")


def is_external(arg: str) -> bool:
    return arg.startswith(_PREFIXES)


def _jsonable(value, depth: int = 0):
    """Server metadata as JSON for the metrics file (arrays summarised, nesting bounded)."""
    if isinstance(value, dict) and depth < 4:
        return {str(k): _jsonable(v, depth + 1) for k, v in list(value.items())[:64]}
    if isinstance(value, (list, tuple)) and depth < 4:
        return [_jsonable(v, depth + 1) for v in list(value)[:64]]
    if isinstance(value, np.ndarray):
        return value.tolist() if value.size <= 16 else f"array {value.dtype} {list(value.shape)}"
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):
        return f"{len(value)} bytes"
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)[:200]


def resolve_external(arg: str, cfg: EvaluateConfig, ranges: dict) -> tuple[PolicySpec, dict]:
    """(spec, description for the metrics file) of a ``ws://`` or ``py:`` policy; one-line DillError if
    the server does not answer with fitting metadata or the plug-in does not load."""
    ex = cfg.external
    if arg.startswith("py:"):
        from dill_cli.remote.plugin import canonical, load_plugin, policy_settings

        kind, arg = "python", canonical(arg)
        own_replan, own_resolution = policy_settings(load_plugin(arg), arg)
        info = {"kind": kind, "plugin": arg, "interface_version": INTERFACE_VERSION}
    else:
        from dill_cli.remote.client import probe_server

        kind = "remote"
        meta = probe_server(arg, ex.connect_timeout, ex.wait_for_server)
        own_replan, own_resolution = meta.get("replan_every"), meta.get("image_resolution")
        info = {"kind": kind, "url": arg, "metadata": _jsonable(meta)}
    replan = ex.replan_every or (int(own_replan) if own_replan else WHOLE_CHUNK)
    resolution = ex.resolution or (int(own_resolution) if own_resolution else cfg.resolution)
    spec = PolicySpec(kind, arg, replan, resolution, **ranges, timeouts=(ex.connect_timeout, ex.response_timeout))
    info.update(replan_every="whole chunk" if replan == WHOLE_CHUNK else replan, resolution=resolution)
    if kind == "remote":
        info.update(connect_timeout=ex.connect_timeout, response_timeout=ex.response_timeout)
    return spec, info


def build_external(spec: PolicySpec):
    """This process's policy of ``spec``: a fresh connection, or the plug-in behind the public observation."""
    if spec.kind == "remote":
        from dill_cli.remote.client import RemoteChunkPolicy

        return RemoteChunkPolicy(spec.path, *spec.timeouts, primary_camera="main")
    from dill_cli.remote.plugin import PublicView, load_plugin

    return PublicView(load_plugin(spec.path))
