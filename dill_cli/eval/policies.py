"""What ``--policy`` names — a trained checkpoint, ``expert``, ``view-follower``, ``hesitator``, a policy
server (``ws://HOST:PORT``) or a plug-in (``py:MODULE:FACTORY``, see :mod:`dill_cli.remote`) — as controllers.

The main process checks the argument once (:func:`resolve_policy`: a missing or bad file is
one clear error before any worker starts); each worker process then builds its controller
once and keeps it (:func:`controller_for`), a trained policy loaded with one torch thread
(the worker owns one core). The picklable spec itself is :class:`~dill_cli.eval.spec.PolicySpec`.
"""

from __future__ import annotations

from pathlib import Path

from dill_cli.config import EvaluateConfig
from dill_cli.errors import DataError, DillError
from dill_cli.eval.external import build_external, is_external, resolve_external
from dill_cli.eval.spec import EXTERNAL, SCRIPTED, PolicySpec
from dill_cli.interface import RecedingHorizon

_INFERENCE = "dill_cli.inference"

_LOADED: dict[str, object] = {}
_CONTROLLERS: dict[PolicySpec, RecedingHorizon] = {}


def load_trained(path: str):
    """The trained policy at ``path`` (``dill_cli.inference.load_policy``), once per process."""
    if path not in _LOADED:
        try:
            from dill_cli.inference import load_policy
        except ModuleNotFoundError as e:
            if e.name != _INFERENCE:
                raise
            raise DillError(f"cannot load trained policies: {_INFERENCE} is not available") from None
        import torch

        torch.set_num_threads(1)  # one core per worker: more threads would fight the renderer
        _LOADED[path] = load_policy(path)
    return _LOADED[path]


def resolve_policy(arg: str, cfg: EvaluateConfig, protocol: str | None = None) -> tuple[PolicySpec, dict]:
    """(spec, description for the metrics file) of ``--policy arg``; DataError for a missing or bad file.
    ``protocol="colour_view"``: the scripted policies run on the colour suite with that protocol's
    view ranges and red <-> blue pairing."""
    ranges = dict(left_range=tuple(cfg.shortcut.left_range), right_range=tuple(cfg.shortcut.right_range),
                  suite=cfg.suite)
    if protocol == "colour_view":
        from dill_cli.eval.protocols import COLOUR_VIEW_PAIRING

        ranges = dict(left_range=tuple(cfg.colour_view.left_range), right_range=tuple(cfg.colour_view.right_range),
                      suite="colour", pairing=COLOUR_VIEW_PAIRING)
    if arg in SCRIPTED:
        return PolicySpec(arg, None, cfg.scripted_replan_every, cfg.resolution, **ranges), {"kind": arg}
    if is_external(arg):
        return resolve_external(arg, cfg, ranges)
    path = Path(arg)
    if not path.is_file():
        raise DataError(f"policy file not found: {path} (or --policy {' / '.join(SCRIPTED)} / ws://HOST:PORT / "
                        f"py:MODULE:FACTORY)")
    policy = load_trained(str(path.resolve()))
    replan, resolution = getattr(policy, "replan_every", None), getattr(policy, "resolution", None)
    if resolution == 0:  # a checkpoint that does not say: the suite's image size
        resolution = cfg.resolution
    if not isinstance(replan, int) or replan < 1 or not isinstance(resolution, int) or resolution < 16:
        raise DataError(f"{path}: the loaded policy reports replan_every={replan!r}, resolution={resolution!r}")
    meta = dict(getattr(policy, "meta", {}) or {})
    spec = PolicySpec("checkpoint", str(path.resolve()), replan, resolution, **ranges,
                      variant=str(meta.get("variant") or ""))
    return spec, {"kind": "checkpoint", "path": str(path), "replan_every": replan, "resolution": resolution,
                  "meta": meta}


def controller_for(spec: PolicySpec) -> RecedingHorizon:
    """The step-by-step controller of ``spec``, built once per process (reset it per episode)."""
    if spec not in _CONTROLLERS:
        if spec.kind == "expert":
            from dill_cli.sim.suites import get_suite

            policy = get_suite(spec.suite).make_expert()
        elif spec.kind == "view-follower":
            from dill_cli.eval.calibration import ViewFollower

            policy = ViewFollower(list(spec.left_range), list(spec.right_range), spec.suite, dict(spec.pairing))
        elif spec.kind == "hesitator":
            from dill_cli.eval.calibration import Hesitator

            policy = Hesitator()
        elif spec.kind in EXTERNAL:
            policy = build_external(spec)
        else:
            policy = load_trained(spec.path)
        _CONTROLLERS[spec] = RecedingHorizon(policy, spec.replan_every)
    return _CONTROLLERS[spec]


def close_policies() -> None:
    """Forget every controller and loaded policy of this process (closing remote connections)."""
    for controller in _CONTROLLERS.values():
        close = getattr(controller.policy, "close", None)
        if callable(close):
            close()
    _CONTROLLERS.clear()
    _LOADED.clear()
