"""What every benchmark suite shares: the :class:`Suite` base, its task table, and the scene mixin.

A suite is one object (a subclass of :class:`Suite` in ``sim/suites/<name>.py``, one instance
per process, registered in :data:`dill_cli.sim.suites.SUITES`). The base holds the code that
both suites used to repeat:

* the **task table** (:meth:`Suite.__init__`): the ten tasks in index order, their names and
  instructions (each unique), looked up by index, name (:meth:`Suite.task`,
  :meth:`Suite.task_by_name`) or instruction (:meth:`Suite.task_for_instruction`);
* the **groups** Task-L / Task-R (:data:`TASK_L`, :data:`TASK_R`, the same in every suite) and
  the pairing Task-L[i] <-> Task-R[i] (:meth:`Suite.paired_task`);
* the **camera** on the suite's circle (:meth:`Suite.camera`, from the class's ``camera_*``
  constants) and the **episode sources** (:meth:`Suite.make_source`, a
  :class:`SuiteTaskSource`; registry name :meth:`Suite.source_name`);
* the live **scene** protocol (:class:`SuiteScene`, mixed into each suite's adapter): the
  commanded task, the detector fed at every step, success = the commanded task completed.

A subclass sets ``name``, ``family``, ``max_steps`` and the camera constants, builds its task
list, and implements :meth:`Suite.make_env` and :meth:`Suite.make_expert`; its module also
exposes ``TASKS`` and ``make_source`` (the registry's family interface).
"""

from __future__ import annotations

import importlib
from typing import Callable, ClassVar, Protocol, Sequence

import numpy as np

from dill_cli import names
from dill_cli.sim.base import CameraPose, SimAdapter
from dill_cli.sim.outcome import EpisodeOutcome
from dill_cli.sim.recording import ExpertSource

#: the task groups, the same in every suite (:data:`dill_cli.names.TASK_GROUPS`)
TASK_L: tuple[int, ...] = tuple(names.TASK_GROUPS["L"])
TASK_R: tuple[int, ...] = tuple(names.TASK_GROUPS["R"])


class TaskRecord(Protocol):
    """What the base reads of a suite's task record (each suite has its own dataclass)."""

    index: int
    name: str
    verb: str  # the key of the suite's ``max_steps``
    instruction: str

    @property
    def target(self) -> str:
        """The object the task acts on (two tasks with the same target act on the same object)."""


class Suite:
    """One benchmark suite: its tasks, groups, camera, scene, expert and episode sources."""

    #: the suite's name (``collect.suite``, ``evaluate.suite``)
    name: ClassVar[str] = ""
    #: registry family of its episode sources (``<family>/<task>``, :mod:`dill_cli.sim.registry`);
    #: the suite's tasks share one scene, so this is also its sources' ``scene_key``
    family: ClassVar[str] = ""
    task_l: ClassVar[tuple[int, ...]] = TASK_L
    task_r: ClassVar[tuple[int, ...]] = TASK_R
    #: control steps per episode by task verb, and steps recorded after the first success
    max_steps: ClassVar[dict[str, int]] = {}
    settle_steps: ClassVar[int] = 2
    #: the third-person camera's circle (azimuth in degrees, :class:`~dill_cli.sim.base.CameraPose`)
    camera_target: ClassVar[tuple[float, float, float]] = (0.0, 0.0, 0.0)
    camera_elevation: ClassVar[float] = 38.0
    camera_distance: ClassVar[float] = 1.0
    camera_fovy: ClassVar[float] = 45.0
    nominal_azimuth: ClassVar[float] = 40.0
    #: whether episodes start from fixed per-task lists of initial states (then the subclass
    #: implements ``train_seed`` and ``eval_seed``)
    fixed_initial_states: ClassVar[bool] = False
    #: whether source episodes can start from random layouts (then the subclass's scene reads
    #: ``SuiteScene.layout`` and its ``make_expert`` takes ``layout``)
    random_layouts: ClassVar[bool] = False

    def __init__(self, tasks: Sequence[TaskRecord]):
        self.tasks: list = list(tasks)
        if [t.index for t in self.tasks] != list(range(len(self.tasks))):
            raise ValueError(f"{self.name} suite: task indices must be 0..{len(self.tasks) - 1} in order")
        self.task_names: list[str] = [t.name for t in self.tasks]
        self._by_name = {t.name: t for t in self.tasks}
        self._by_instruction = {t.instruction: t for t in self.tasks}
        if len(self._by_name) != len(self.tasks) or len(self._by_instruction) != len(self.tasks):
            raise ValueError(f"{self.name} suite: task names and instructions must be unique")
        if sorted(self.task_l + self.task_r) != list(range(len(self.tasks))):
            raise ValueError(f"{self.name} suite: Task-L and Task-R must split the tasks")

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}: {len(self.tasks)} tasks>"

    def __reduce__(self):  # a pickled suite comes back as this process's own instance
        return _registered_suite, (type(self).__module__,)

    @property
    def module(self):
        """The module that defines the suite (its scene constants, detector and adapter)."""
        return importlib.import_module(type(self).__module__)

    # --- the task table -----------------------------------------------------------------------
    def task_by_name(self, name: str):
        """The task called ``name`` (ValueError for another name)."""
        if name not in self._by_name:
            raise ValueError(f"unknown {self.family} task '{name}' (known: {', '.join(self.task_names)})")
        return self._by_name[name]

    def task(self, task: int | str):
        """The task with index ``task`` or called ``task``."""
        return self.tasks[task] if isinstance(task, (int, np.integer)) else self.task_by_name(task)

    def task_for_instruction(self, instruction: str) -> int:
        """The index of the task that ``instruction`` commands (ValueError for another text)."""
        if instruction not in self._by_instruction:
            raise ValueError(f"not an instruction of the {self.name} suite: {instruction!r}")
        return self._by_instruction[instruction].index

    @property
    def groups(self) -> dict[str, tuple[int, ...]]:
        return {"L": tuple(self.task_l), "R": tuple(self.task_r)}

    def group_of(self, task: int) -> str:
        return "L" if task in self.task_l else "R"

    def paired_task(self, task: int) -> int:
        """Task-L[i] <-> Task-R[i] (the view-follower's substitution)."""
        return self.task_r[self.task_l.index(task)] if task in self.task_l else self.task_l[self.task_r.index(task)]

    # --- camera, scene, expert, sources ------------------------------------------------------------
    def camera(self, azimuth: float, elevation: float | None = None, distance: float | None = None,
               roll: float = 0.0) -> CameraPose:
        """The suite's third-person camera at ``azimuth`` degrees (None: the suite defaults)."""
        return CameraPose(azimuth=float(azimuth),
                          elevation=self.camera_elevation if elevation is None else float(elevation),
                          distance=self.camera_distance if distance is None else float(distance), roll=float(roll),
                          fovy=self.camera_fovy, target=self.camera_target)

    def make_env(self, task: int | str = 0, resolution: int = 64, cameras: dict[str, CameraPose] | None = None):
        """A live scene commanding ``task`` (a :class:`SuiteScene` adapter)."""
        raise NotImplementedError

    def make_expert(self, chunk_size: int = 1):
        """The suite's scripted expert (a :class:`~dill_cli.interface.ChunkPolicy`)."""
        raise NotImplementedError

    def source_name(self, task: int) -> str:
        """The registry name of task ``task``'s episode source."""
        return f"{self.family}/{self.tasks[task].name}"

    def make_source(self, task_name: str) -> "SuiteTaskSource":
        """Episode source for task ``task_name``; the suite's tasks share one scene."""
        return SuiteTaskSource(self, task_name)


def _registered_suite(module: str) -> Suite:
    return importlib.import_module(module).SUITE


class SuiteTaskSource(ExpertSource):
    """Expert demonstrations of one task of a :class:`Suite` (its task table, step budgets, camera,
    scene and expert). The suite's tasks share one scene (``scene_key``, the suite's family):
    switching task retargets the live adapter instead of building another."""

    simulator = "robosuite"

    def __init__(self, suite: Suite, task_name: str):
        super().__init__()
        self.suite, self.scene_key = suite, suite.family
        self.task = suite.task_by_name(task_name)
        self.task_id, self.instruction = self.task.name, self.task.instruction
        self.max_steps = suite.max_steps[self.task.verb]
        self.settle_steps = suite.settle_steps
        #: the random layout of the next episodes (None: the task's own layout); set by the caller
        self.layout = None

    def generate(self, seed: int, cameras: dict[str, CameraPose], resolution: int):
        if self.layout is not None and not self.suite.random_layouts:
            raise ValueError(f"the {self.suite.name} suite has no random layouts")
        self.adapter_for(cameras, resolution).layout = self.layout
        return super().generate(seed, cameras, resolution)

    def camera_pose(self, azimuth: float, elevation: float | None = None, distance: float | None = None,
                    roll: float = 0.0) -> CameraPose:
        return self.suite.camera(azimuth, elevation, distance, roll)

    def _make_adapter(self, cameras: dict[str, CameraPose], resolution: int) -> SimAdapter:
        # camera slots stay bound between episodes; configure_cameras picks the ones rendered
        return self.suite.make_env(self.task.index, resolution=resolution, cameras=cameras)

    def _retarget(self, env) -> None:
        env.set_task(self.task.index)

    def _expert(self) -> Callable:
        from dill_cli.interface import RecedingHorizon

        expert = self.suite.make_expert(layout=self.layout) if self.layout is not None else self.suite.make_expert()
        controller = RecedingHorizon(expert, replan_every=1)
        controller.reset()
        return controller.act

    def _episode_attrs(self, env) -> dict:
        executed = env.executed_task()
        attrs = {"executed_task": -1 if executed is None else int(executed), "task_index": self.task.index}
        if self.layout is not None:  # a fixed layout's episodes keep the attributes they always had
            attrs["layout_spread"] = float(self.layout.spread)
        return attrs


class SuiteScene:
    """The live scene of a suite for one commanded task, mixed in before the simulator adapter
    (``class ColourEnv(SuiteScene, RobosuiteAdapter)``).

    The subclass sets ``suite`` (its :class:`Suite`) and, in ``__init__``, ``task`` and
    ``detector`` (``update(privileged)`` every step, ``outcome()`` the decision so far); it lays
    out the scene for a seed in :meth:`_lay_out` and re-arms the detector in
    :meth:`_reset_detector`. ``success()`` is the commanded task completed; ``executed_task()``
    is what was completed (None: nothing).
    """

    suite: ClassVar[Suite]
    task: TaskRecord
    detector: object
    #: the random layout of the next resets (None: the commanded task's own; suites with ``random_layouts``)
    layout: object = None

    def set_task(self, task: int | str) -> None:
        """Command another task in the same scene (no rebuild; a new layout appears at the next reset)."""
        self.task = self.suite.task(task)
        self.task_id, self.instruction = self.task.name, self.task.instruction

    def _lay_out(self, seed: int) -> None:
        """Tell the scene which layout its next reset places (the env's own attributes)."""
        raise NotImplementedError

    def _reset_detector(self) -> None:
        raise NotImplementedError

    def reset(self, seed: int) -> None:
        self._lay_out(int(seed))
        super().reset(seed)
        self._reset_detector()
        self.detector.update(self.privileged())

    def step(self, action: np.ndarray):
        result = super().step(action)
        self.detector.update(self.privileged())
        result.success = self.success()
        result.info["executed_task"] = self.executed_task()
        return result

    def outcome(self) -> EpisodeOutcome:
        return self.detector.outcome()

    def executed_task(self) -> int | None:
        return self.outcome().executed

    def success(self) -> bool:
        return self.outcome().executed == self.task.index
