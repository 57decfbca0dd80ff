"""The colour suite (our LIBERO-Goal stand-in): one robosuite tabletop, a Panda, five cubes.

Ten language tasks, indexed 0..9: 0-4 "pick up the {colour} cube", 5-9 "point at the
{colour} cube" for red, green, blue, yellow, purple. The cube layout is a pure function of
the episode seed (:func:`cube_layout`). :class:`ExecutedTaskDetector` says which of the
ten tasks an episode actually executed (only coherent executions count); success of task
k is "the detector says k".

Cameras: :func:`suite_camera` places a third-person camera on a circle around the
workspace (azimuth in degrees, :class:`~dill_cli.sim.base.CameraPose` convention).

The suite is :data:`SUITE`, a :class:`ColourSuite` (:class:`~dill_cli.sim.suites.base.Suite`):
the task table, groups, pairing, camera and episode sources are the base's; the module-level
names (:data:`SUITE_TASKS`, :func:`task_by_name`, :func:`paired_task`, :func:`suite_camera`,
:func:`make_env`, :func:`make_source`, ...) are the suite's own attributes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from dill_cli.sim.base import CameraPose
from dill_cli.sim.experts import SuiteExpert
from dill_cli.sim.outcome import EpisodeOutcome
from dill_cli.sim.robosuite.adapter import RobosuiteAdapter, import_robosuite, set_free_pose, tabletop_scene_class
from dill_cli.sim.robosuite.adapter import make_env as _robosuite_env
from dill_cli.sim.suites.base import TASK_L, TASK_R, Suite, SuiteScene  # noqa: F401 - TASK_L/R re-exported

COLOURS: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.1, 0.1, 1.0),
    "green": (0.1, 0.7, 0.15, 1.0),
    "blue": (0.1, 0.25, 0.9, 1.0),
    "yellow": (0.95, 0.85, 0.1, 1.0),
    "purple": (0.55, 0.15, 0.75, 1.0),
}
COLOUR_NAMES = list(COLOURS)
CUBE_HALF = 0.025  # 5 cm cubes: >= ~5 px wide at 64x64 from the default camera
TABLE_TOP_Z = 0.8

#: Cube centres are sampled in this box (world x, y), in the Panda's easy reach (its base
#: stands at x = -0.56), with at least MIN_SEPARATION between centres.
LAYOUT_X = (-0.17, 0.13)
LAYOUT_Y = (-0.2, 0.2)
MIN_SEPARATION = 0.10
MAX_YAW = np.pi / 6

#: Detector thresholds (metres, control steps).
LIFT_HEIGHT = 0.05  # a cube counts as lifted when its centre rose this much above its rest height
DOWN_TOLERANCE = 0.02  # every other cube must stay within this of its rest height
POINT_RADIUS = 0.025  # horizontal distance of the end-effector tip from the cube centre
POINT_HEIGHT = (0.005, 0.06)  # tip height above the cube's top face
POINT_HOLD_STEPS = 4
APPROACH_RADIUS = 0.06  # "approached" a cube: the tip came this close horizontally ...
APPROACH_HEIGHT = 0.10  # ... while at most this high above its top face

#: Default third-person camera (the circle the azimuth moves on).
CAMERA_TARGET = (-0.08, 0.0, 0.9)
CAMERA_ELEVATION = 38.0
CAMERA_DISTANCE = 1.0
CAMERA_FOVY = 44.0
NOMINAL_AZIMUTH = 40.0

#: Control steps per episode (10 Hz); experts finish in ~25 (pick) / ~12 (point).
MAX_STEPS = {"pick": 50, "point": 30}
SETTLE_STEPS = 2


@dataclass(frozen=True)
class SuiteTask:
    index: int
    name: str  # e.g. "pick_red"
    verb: str  # "pick" or "point"
    colour: str
    instruction: str

    @property
    def target(self) -> str:
        """The object the task acts on: pick and point at one colour act on the same cube."""
        return self.colour


class ColourSuite(Suite):
    """The colour suite: five cubes at random places, "pick up / point at the {colour} cube"."""

    name, family = "colour", "suite"
    max_steps, settle_steps = MAX_STEPS, SETTLE_STEPS
    camera_target, camera_elevation, camera_distance, camera_fovy = (CAMERA_TARGET, CAMERA_ELEVATION,
                                                                     CAMERA_DISTANCE, CAMERA_FOVY)
    nominal_azimuth = NOMINAL_AZIMUTH

    def make_env(self, task: int | str = 0, resolution: int = 64,
                 cameras: dict[str, CameraPose] | None = None) -> "SuiteEnv":
        """A live colour-suite scene."""
        return SuiteEnv(task, resolution=resolution, cameras=cameras)

    def make_expert(self, chunk_size: int = 1):
        """The colour suite's scripted expert (a :class:`~dill_cli.interface.ChunkPolicy`)."""
        return SuiteExpert(chunk_size=chunk_size)


SUITE = ColourSuite(
    [SuiteTask(i, f"pick_{c}", "pick", c, f"pick up the {c} cube") for i, c in enumerate(COLOUR_NAMES)]
    + [SuiteTask(5 + i, f"point_{c}", "point", c, f"point at the {c} cube") for i, c in enumerate(COLOUR_NAMES)])
#: the suite's task table and its helpers, by their module-level names
SUITE_TASKS: list[SuiteTask] = SUITE.tasks
TASKS: list[str] = SUITE.task_names
task_by_name = SUITE.task_by_name  # the task called ``pick_red`` ... ``point_purple``
paired_task = SUITE.paired_task  # Task-L[i] <-> Task-R[i] (the view-follower's substitution)
suite_camera = SUITE.camera  # the suite's third-person camera at an azimuth (None: the suite defaults)
make_env = SUITE.make_env
make_expert = SUITE.make_expert
make_source = SUITE.make_source  # episode source of one task (the registry's family interface)


def cube_name(colour: str) -> str:
    return f"{colour}_cube"


def cube_layout(seed: int) -> np.ndarray:
    """(5, 3) array of cube (x, y, yaw), a pure function of ``seed``, cubes well separated."""
    rng = np.random.default_rng([int(seed), 5])
    while True:  # rejection sampling; the box is roomy enough that this ends fast
        xy = np.column_stack([rng.uniform(*LAYOUT_X, size=5), rng.uniform(*LAYOUT_Y, size=5)])
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(5)
        if d.min() >= MIN_SEPARATION:
            return np.column_stack([xy, rng.uniform(-MAX_YAW, MAX_YAW, size=5)])


# --- the robosuite environment ---------------------------------------------------------------
def _scene_class():
    """robosuite environment class of the suite scene (built lazily: importing robosuite is slow):
    table, Panda, five coloured cubes placed by :func:`cube_layout` of the env's ``layout_seed``."""
    import_robosuite()
    from robosuite.models.objects import BoxObject

    def build(env) -> list:
        env.layout_seed = getattr(env, "layout_seed", 0)
        env.cubes = [BoxObject(name=cube_name(c), size=[CUBE_HALF] * 3, rgba=COLOURS[c]) for c in COLOUR_NAMES]
        return env.cubes

    def place(env) -> None:
        for (x, y, yaw), cube in zip(cube_layout(env.layout_seed), env.cubes):
            set_free_pose(env, cube, x, y, TABLE_TOP_Z + CUBE_HALF, yaw)

    return tabletop_scene_class("SuiteScene", TABLE_TOP_Z, build, place)


# --- which task was executed --------------------------------------------------------------------
class ExecutedTaskDetector:
    """Which of the ten suite tasks an episode executed, decided from the whole episode.

    Per step it records, from privileged state:

    * a **pick** of cube k: cube k's centre rose >= :data:`LIFT_HEIGHT` above its rest height
      while every other cube stayed within :data:`DOWN_TOLERANCE` of its own (the first such
      cube is kept);
    * a **point** at cube k: the end-effector tip stayed within :data:`POINT_RADIUS`
      horizontally of cube k and :data:`POINT_HEIGHT` above its top face for
      :data:`POINT_HOLD_STEPS` consecutive steps with no cube lifted;
    * a **grasp attempt** at cube k: the tip went down beside cube k, below its top face
      (fingers around it), within :data:`POINT_RADIUS` horizontally.

    The decision (:meth:`outcome`) has an explicit priority: a pick (completed) beats a point,
    and a point counts only if the tip never went down into a grasp at that cube (a pick in
    progress passes through the pointing band: it is never a point); a grasp attempt without
    a lift is "went for pick k"; otherwise the nearest cube the tip came low over is
    "approached". Nothing is latched for good: the episode runs on until the commanded task
    succeeds or the step limit.
    """

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self._rest_z: np.ndarray | None = None
        self._hold = np.zeros(len(COLOUR_NAMES), dtype=int)
        self._pick: int | None = None
        self._point: int | None = None
        self._attempt: int | None = None
        self._attempted = np.zeros(len(COLOUR_NAMES), dtype=bool)
        self._nearest = np.full(len(COLOUR_NAMES), np.inf)

    def update(self, privileged: dict[str, np.ndarray]) -> int | None:
        """Feed one step's privileged state; returns ``executed()`` so far."""
        pos = np.stack([np.asarray(privileged[f"{cube_name(c)}_pos"], np.float64) for c in COLOUR_NAMES])
        if self._rest_z is None:
            self._rest_z = pos[:, 2].copy()
        rise = pos[:, 2] - self._rest_z
        lifted = rise >= LIFT_HEIGHT
        if self._pick is None and lifted.sum() == 1:
            k = int(np.flatnonzero(lifted)[0])
            if np.all(np.delete(np.abs(rise), k) <= DOWN_TOLERANCE):
                self._pick = k  # pick tasks are 0..4 in colour order
        tip = np.asarray(privileged["ee_pos"], np.float64)
        horiz = np.linalg.norm(pos[:, :2] - tip[None, :2], axis=1)
        above = tip[2] - (pos[:, 2] + CUBE_HALF)
        down = (horiz <= POINT_RADIUS) & (above < 0) & ~lifted
        self._attempted |= down
        if self._attempt is None and down.any():
            self._attempt = int(np.argmin(np.where(down, horiz, np.inf)))
        if above.min() <= APPROACH_HEIGHT:
            self._nearest = np.minimum(self._nearest, np.where(above <= APPROACH_HEIGHT, horiz, np.inf))
        if lifted.any():
            self._hold[:] = 0
            return self.executed()
        near = (horiz <= POINT_RADIUS) & (above >= POINT_HEIGHT[0]) & (above <= POINT_HEIGHT[1])
        self._hold = np.where(near, self._hold + 1, 0)
        held = np.flatnonzero(self._hold >= POINT_HOLD_STEPS)
        if self._point is None and len(held) == 1:
            self._point = int(held[0])
        return self.executed()

    def outcome(self) -> EpisodeOutcome:
        """The decision over the steps so far (class docstring)."""
        if self._pick is not None:
            return EpisodeOutcome(self._pick, self._pick, "completed")
        if self._point is not None and not self._attempted[self._point]:
            k = len(COLOUR_NAMES) + self._point
            return EpisodeOutcome(k, k, "completed")
        if self._attempt is not None:
            return EpisodeOutcome(None, self._attempt, "grasped")
        k = int(np.argmin(self._nearest))
        if self._nearest[k] <= APPROACH_RADIUS:
            return EpisodeOutcome(None, None, "approached", k)
        return EpisodeOutcome()

    def executed(self) -> int | None:
        """Index of the executed task, or None while nothing coherent has been done."""
        return self.outcome().executed


def executed_task(privileged_sequence: Sequence[dict[str, np.ndarray]]) -> int | None:
    """The task executed over a whole episode's privileged states (None: nothing coherent)."""
    return episode_outcome(privileged_sequence).executed


def episode_outcome(privileged_sequence: Sequence[dict[str, np.ndarray]]) -> EpisodeOutcome:
    """The outcome of a whole episode's privileged states."""
    det = ExecutedTaskDetector()
    for p in privileged_sequence:
        det.update(p)
    return det.outcome()


# --- the adapter ------------------------------------------------------------------------------------
class SuiteEnv(SuiteScene, RobosuiteAdapter):
    """The suite scene for one commanded task, with cameras and the executed-task detector.

    ``task`` is a task index or name. ``success()`` is True when the detector reports the
    commanded task; ``executed_task()`` is what was actually executed (None: nothing).
    """

    suite = SUITE

    def __init__(self, task: int | str = 0, resolution: int = 64, cameras: dict[str, CameraPose] | None = None,
                 robot_render: str = "collision", control_freq: int | None = None):
        self.task = SUITE.task(task)
        kwargs = {} if control_freq is None else {"control_freq": control_freq}
        env = _robosuite_env(_scene_class(), **kwargs)
        cams = {"view": suite_camera(NOMINAL_AZIMUTH)} if cameras is None else cameras
        super().__init__(env, self.task.name, self.task.instruction, resolution, cams,
                         objects={cube_name(c): cube for c, cube in zip(COLOUR_NAMES, env.cubes)},
                         robot_render=robot_render)
        self.detector = ExecutedTaskDetector()

    def _lay_out(self, seed: int) -> None:
        self.env.layout_seed = seed  # the cubes' layout is a pure function of the seed

    def _reset_detector(self) -> None:
        self.detector.reset()
