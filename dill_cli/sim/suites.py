"""The two benchmark suites behind one handle, so collection and evaluation name a suite, not a module.

* ``spatial`` (:mod:`dill_cli.sim.spatial`, LIBERO-Spatial-style): one goal, the task is
  where the target starts; every task has its own fixed layout and 50 + 50 initial states.
  The shortcut diagnostic's home.
* ``colour`` (:mod:`dill_cli.sim.suite`, LIBERO-Goal-style): five cubes at random places,
  "pick up / point at the {colour} cube"; only the words tell the task.

Both have ten tasks with the same groups (Task-L = {0,1,3,5,8}, Task-R = {2,4,6,7,9}), a
third-person camera on a circle (azimuth in degrees), a scripted expert and a detector
that gives each episode an :class:`~dill_cli.sim.outcome.EpisodeOutcome`. Modules are
imported lazily: importing this one costs nothing.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import lru_cache

SUITES: dict[str, str] = {"colour": "dill_cli.sim.suite", "spatial": "dill_cli.sim.spatial"}
#: registry family of each suite's episode sources (``<family>/<task>``, :mod:`dill_cli.sim.registry`)
FAMILIES: dict[str, str] = {"colour": "suite", "spatial": "spatial"}


@dataclass(frozen=True)
class Suite:
    """One benchmark suite: its tasks, groups, camera, scene, expert and initial states."""

    name: str

    @property
    def module(self):
        return importlib.import_module(SUITES[self.name])

    @property
    def tasks(self) -> list:
        """The ten tasks (``index``, ``name``, ``verb``, ``instruction``, ``target``)."""
        return self.module.SUITE_TASKS

    @property
    def groups(self) -> dict[str, tuple[int, ...]]:
        return {"L": tuple(self.module.TASK_L), "R": tuple(self.module.TASK_R)}

    def group_of(self, task: int) -> str:
        return "L" if task in self.module.TASK_L else "R"

    def camera(self, azimuth: float, elevation: float | None = None, distance: float | None = None, roll: float = 0.0):
        return self.module.suite_camera(azimuth, elevation, distance, roll)

    def make_env(self, task: int = 0, resolution: int = 64, cameras: dict | None = None):
        return self.module.make_env(task, resolution=resolution, cameras=cameras)

    def make_expert(self):
        return self.module.make_expert()

    def paired_task(self, task: int) -> int:
        return self.module.paired_task(task)

    def source_name(self, task: int) -> str:
        """The registry name of task ``task``'s episode source."""
        return f"{FAMILIES[self.name]}/{self.tasks[task].name}"

    def task_for_instruction(self, instruction: str) -> int:
        for t in self.tasks:
            if t.instruction == instruction:
                return t.index
        raise ValueError(f"not an instruction of the {self.name} suite: {instruction!r}")

    @property
    def fixed_initial_states(self) -> bool:
        """Whether the suite draws episodes from fixed per-task lists of initial states (spatial)."""
        return hasattr(self.module, "EVAL_SEEDS")


@lru_cache(maxsize=None)
def get_suite(name: str) -> Suite:
    """The suite called ``name`` (ValueError for another name)."""
    if name not in SUITES:
        raise ValueError(f"unknown suite '{name}' (known: {', '.join(SUITES)})")
    return Suite(name)
