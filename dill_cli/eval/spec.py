"""The picklable description of a ``--policy``: what the main process resolves once and every
worker process rebuilds its controller from.

It sits below the modules that use it — :mod:`~dill_cli.eval.external` (``ws://`` and ``py:``
policies), :mod:`~dill_cli.eval.policies` (every kind, turned into controllers) and
:mod:`~dill_cli.eval.rollout` (the episodes) — and imports none of them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

SCRIPTED: tuple[str, ...] = ("expert", "view-follower", "hesitator")
#: kinds whose failures are recorded per episode instead of stopping the evaluation
EXTERNAL: tuple[str, ...] = ("remote", "python")


@dataclass(frozen=True)
class PolicySpec:
    """A policy in a form that a worker process can rebuild (picklable, hashable)."""

    kind: str  # "expert", "view-follower", "hesitator", "checkpoint", "remote" or "python"
    path: str | None  # the checkpoint file, the server's URL (remote) or py:MODULE:FACTORY (python)
    replan_every: int  # actions of each chunk executed before re-planning
    resolution: int  # the image size it is shown
    left_range: tuple[float, float] = (10.0, 25.0)  # the view-follower's view groups
    right_range: tuple[float, float] = (55.0, 70.0)
    variant: str = ""  # a checkpoint's variant (its metadata), for the default run name
    suite: str = "colour"  # the benchmark suite (the scripted policies' expert and task pairing)
    pairing: tuple[tuple[int, int], ...] = ()  # the view-follower's protocol-specific pairs (wins over the suite's)
    timeouts: tuple[float, float] = (10.0, 30.0)  # remote: (connect, response) seconds

    @property
    def default_run(self) -> str:
        """The run name when ``--run`` is not given: the scripted policy's name, ``remote_<host>_<port>``
        or ``py_<module>_<factory>`` (:func:`external_run`), or the checkpoint's folder, prefixed with
        its variant (training writes ``<variant>/<split>/policy.pt``, so the folder alone would give
        every variant of a split the same run)."""
        if self.kind in EXTERNAL:
            return external_run(self)
        if self.kind != "checkpoint":
            return self.kind
        folder = Path(self.path).parent.name
        return folder if not self.variant or self.variant == folder else f"{self.variant}_{folder}"


def external_run(spec: PolicySpec) -> str:
    """``remote_<host>_<port>`` or ``py_<module>_<factory>``: a folder name of safe characters."""
    if spec.kind == "remote":
        parts = urlsplit(spec.path)
        name = f"remote_{parts.hostname}_{parts.port}"
    else:
        from dill_cli.remote.plugin import parse

        module, factory = parse(spec.path)
        stem = module.rsplit("/", 1)[-1].removesuffix(".py").rsplit(".", 1)[-1]
        name = f"py_{stem}_{factory}"
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)
