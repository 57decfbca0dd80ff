"""The benchmark suites, one :class:`~dill_cli.sim.suites.base.Suite` object each, so that collection and
evaluation hold a suite, not a module name.

* ``spatial`` (:mod:`dill_cli.sim.suites.spatial`, LIBERO-Spatial-style): one goal, the task is
  where the target starts; every task has its own fixed layout and 50 + 50 initial states.
  The shortcut diagnostic's home.
* ``colour`` (:mod:`dill_cli.sim.suites.colour`, LIBERO-Goal-style): five cubes at random places,
  "pick up / point at the {colour} cube"; only the words tell the task.

Both subclass :class:`~dill_cli.sim.suites.base.Suite`, which holds their shared task-table code:
ten tasks with the same groups (Task-L = {0,1,3,5,8}, Task-R = {2,4,6,7,9}) and pairing, a
third-person camera on a circle (azimuth in degrees), episode sources; each adds its scene, a
scripted expert and a detector that gives each episode an
:class:`~dill_cli.sim.outcome.EpisodeOutcome`. A suite is registered here by name (:data:`SUITES`,
:data:`FAMILIES`); its module is imported on the first :func:`get_suite` of it, so importing this
package costs nothing.
"""

from __future__ import annotations

import importlib

from dill_cli.sim.suites.base import Suite

#: suite name -> the module whose ``SUITE`` is the suite (imported lazily)
SUITES: dict[str, str] = {"colour": "dill_cli.sim.suites.colour", "spatial": "dill_cli.sim.suites.spatial"}
#: registry family of each suite's episode sources (``<family>/<task>``, :mod:`dill_cli.sim.registry`;
#: the suite's ``family``)
FAMILIES: dict[str, str] = {"colour": "suite", "spatial": "spatial"}


def get_suite(suite: str | Suite) -> Suite:
    """The suite called ``suite``, the same object at every call (ValueError for another name); a
    :class:`Suite` is returned as it is."""
    if isinstance(suite, Suite):
        return suite
    if suite not in SUITES:
        raise ValueError(f"unknown suite '{suite}' (known: {', '.join(SUITES)})")
    return importlib.import_module(SUITES[suite]).SUITE
