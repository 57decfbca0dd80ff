"""The spatial suite (LIBERO-Spatial-style): one goal, ten tasks told apart by where the target starts.

Every task has the same goal, "place the cube on the plate". The scene holds two identical
brown cubes, a plate (the goal) and two landmarks, a blue box on one half of the table
(world y > 0) and a yellow box on the other. A task is defined by the target cube's start
place, named in the instruction by its relation to the landmarks ("pick up the cube behind
the blue box and place it on the plate"), as LIBERO-Spatial names its bowls' places.

* **Places.** Five places on each half, mirrored: in front of / behind the box, between the
  box and the plate, at the front edge, next to the plate. Task-L = {0,1,3,5,8} start on the
  blue half, Task-R = {2,4,6,7,9} on the yellow half; Task-L[i] and Task-R[i] are mirror
  images (the *paired* tasks).
* **Layouts.** Task k's layout puts the target at its place and the second cube at the place
  of task ``distractor_of(k)`` on the other half (the pair of the next task of k's group), so
  every task has its own layout (as in LIBERO-Spatial) and both halves hold a cube.
* **Initial states.** Per task a fixed list of 50 training initial states (seeds 0..49) and a
  disjoint list of 50 evaluation ones (seeds 1000..1049): the layout jittered by up to
  +-:data:`JITTER` m in x and y and +-:data:`MAX_YAW` rad of yaw per cube, a pure function of
  (task, seed) (:func:`initial_state`), as LIBERO's init files jitter theirs by a few cm.
* **Random layouts** (source episodes only, :class:`RandomLayout`): the target starts anywhere
  within ``spread`` of its task's place, never within :data:`AVOID_MARGIN` of the places named in
  ``avoid`` (the protocol's tasks, whose cubes it must not stand in for), and the second cube
  anywhere else on the table; the instruction, and so the task label, stays the commanded task's.
* **Detector** (:class:`SpatialDetector`): which task an episode *went for*, from the whole
  episode: a cube placed on the plate (completed) beats a cube lifted, which beats a grasp at
  a task's place (the gripper down at table height there, whether or not a cube is there: a
  policy replaying another task's motor program grasps at an empty place), which beats a mere
  approach. The task of a cube is the task whose place it started at.

The suite is :data:`SUITE`, a :class:`SpatialSuite` (:class:`~dill_cli.sim.suites.base.Suite`):
the task table, groups, pairing, camera and episode sources are the base's; the module-level
names (:data:`SUITE_TASKS`, :func:`task_by_name`, :func:`paired_task`, :func:`suite_camera`,
:func:`make_env`, :func:`make_source`, ...) are the suite's own attributes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dill_cli.interface import ACTION_DIM, Observation
from dill_cli.sim.base import CameraPose
from dill_cli.sim.experts import SuiteExpert, _quat_to_mat
from dill_cli.sim.outcome import EpisodeOutcome
from dill_cli.sim.robosuite.adapter import RobosuiteAdapter, import_robosuite, set_free_pose, tabletop_scene_class
from dill_cli.sim.robosuite.adapter import make_env as _robosuite_env
from dill_cli.sim.suites.base import TASK_L, TASK_R, Suite, SuiteScene

TABLE_TOP_Z = 0.8
CUBE_HALF = 0.025
CUBE_RGBA = (0.55, 0.32, 0.15, 1.0)  # both cubes alike: only their place tells them apart
PLATE_XY = (0.10, 0.0)
PLATE_RADIUS = 0.06
PLATE_HALF = 0.005
PLATE_RGBA = (0.2, 0.6, 0.3, 1.0)
BOX_HALF = (0.03, 0.03, 0.035)
LANDMARKS: dict[str, tuple[tuple[float, float], tuple[float, float, float, float]]] = {
    "blue": ((-0.04, 0.20), (0.15, 0.3, 0.9, 1.0)),
    "yellow": ((-0.04, -0.20), (0.95, 0.8, 0.1, 1.0)),
}
#: The five places of the blue half (world x, y; the robot stands at -x) and how the
#: instruction names them; the yellow half mirrors y.
PLACES: tuple[tuple[str, tuple[float, float], str], ...] = (
    ("front", (-0.16, 0.20), "in front of the {box}"),
    ("behind", (0.08, 0.20), "behind the {box}"),
    ("between", (0.04, 0.10), "between the {box} and the plate"),
    ("edge", (-0.14, 0.07), "at the front edge on the {box} side"),
    ("plate", (0.13, 0.12), "next to the plate on the {box} side"),
)
JITTER = 0.015
MAX_YAW = 0.1
#: random layouts: the table region a cube may start in (world x, y), the clearance of a cube's centre
#: from the plate's and a landmark box's, and a target's from an avoided place (a cube's width plus the
#: avoided task's own jitter: its cube's footprint is never covered)
TABLE_REGION = ((-0.19, 0.16), (-0.25, 0.25))
PLATE_CLEARANCE = 0.10
BOX_CLEARANCE = 0.08
AVOID_MARGIN = 0.07
CUBE_CLEARANCE = 0.08  # between the two cubes' centres
TARGET_RADIUS = 0.05  # the expert takes the cube within this of the commanded place (fixed layouts)
TRAIN_SEEDS = tuple(range(50))
EVAL_SEEDS = tuple(range(1000, 1050))

#: Detector thresholds (metres, control steps).
LIFT_HEIGHT = 0.04
ON_PLATE_RADIUS = PLATE_RADIUS - 0.015  # the cube's centre within this of the plate's
ON_PLATE_Z = 0.012  # ... and resting within this of a cube standing on the plate
GRASP_RADIUS = 0.03  # tip within this of a place, horizontally ...
GRASP_HEIGHT = 2 * CUBE_HALF - 0.005  # ... and below this above the table (fingers down at cube height)
GRASP_STEPS = 2
APPROACH_RADIUS = 0.06
APPROACH_HEIGHT = 0.15

#: Default third-person camera: the colour suite's circle.
CAMERA_TARGET = (-0.04, 0.0, 0.88)
CAMERA_ELEVATION = 38.0
CAMERA_DISTANCE = 1.0
CAMERA_FOVY = 46.0
NOMINAL_AZIMUTH = 40.0

#: Control steps per episode (10 Hz); the expert needs ~45.
MAX_STEPS = {"place": 80}
SETTLE_STEPS = 2
CUBES = ("cube_1", "cube_2")  # cube_1 starts at the commanded task's place, cube_2 at the distractor's


@dataclass(frozen=True)
class RandomLayout:
    """A source episode's random layout: the target within ``spread`` m of its task's place, at least
    :data:`AVOID_MARGIN` from the places of the tasks in ``avoid``; the second cube anywhere else."""

    spread: float
    avoid: tuple[int, ...] = ()

    def __post_init__(self):
        if not 0.0 < self.spread <= 0.15:
            raise ValueError(f"a random layout's spread must be in (0, 0.15] m, got {self.spread}")

    @property
    def target_radius(self) -> float:
        """How far from the commanded place the expert looks for the target."""
        return self.spread + 0.01


@dataclass(frozen=True)
class SpatialTask:
    index: int
    name: str  # e.g. "blue_behind"
    verb: str  # always "place": one shared goal
    side: str  # "blue" (Task-L) or "yellow" (Task-R)
    place: tuple[float, float]  # nominal start of the target cube (world x, y)
    instruction: str

    @property
    def target(self) -> str:
        """What the task acts on (tasks act on the same object only when they are the same task)."""
        return self.name


def _make_tasks() -> list[SpatialTask]:
    tasks: list[SpatialTask | None] = [None] * 10
    for side, group, sign in (("blue", TASK_L, 1.0), ("yellow", TASK_R, -1.0)):
        for i, (slot, (x, y), relation) in enumerate(PLACES):
            k = group[i]
            where = relation.format(box=f"{side} box")
            tasks[k] = SpatialTask(k, f"{side}_{slot}", "place", side, (x, sign * y),
                                   f"pick up the cube {where} and place it on the plate")
    return [t for t in tasks if t is not None]


class SpatialSuite(Suite):
    """The spatial suite: one goal, the task is where the target cube starts (module docstring)."""

    name, family = "spatial", "spatial"
    max_steps, settle_steps = MAX_STEPS, SETTLE_STEPS
    camera_target, camera_elevation, camera_distance, camera_fovy = (CAMERA_TARGET, CAMERA_ELEVATION,
                                                                     CAMERA_DISTANCE, CAMERA_FOVY)
    nominal_azimuth = NOMINAL_AZIMUTH
    fixed_initial_states = True
    random_layouts = True

    def make_env(self, task: int | str = 0, resolution: int = 64,
                 cameras: dict[str, CameraPose] | None = None) -> "SpatialEnv":
        """A live spatial scene (a :class:`~dill_cli.sim.robosuite.adapter.RobosuiteAdapter`)."""
        return SpatialEnv(task, resolution=resolution, cameras=cameras)

    def make_expert(self, chunk_size: int = 1, layout: RandomLayout | None = None) -> "SpatialExpert":
        """The spatial suite's scripted expert (a :class:`~dill_cli.interface.ChunkPolicy`); with a
        random ``layout`` it looks for the target as far from the commanded place as the layout puts it."""
        return SpatialExpert(chunk_size=chunk_size,
                             target_radius=TARGET_RADIUS if layout is None else layout.target_radius)

    @staticmethod
    def train_seed(episode: int, attempt: int = 0) -> int:
        """The training initial state of a task's ``episode``-th demo (a retry takes another one)."""
        return TRAIN_SEEDS[(int(episode) + 7 * int(attempt)) % len(TRAIN_SEEDS)]

    @staticmethod
    def eval_seed(base: int, episode: int, tasks: int = 10) -> int:
        """The evaluation initial state of episode ``episode`` (task ``episode % tasks``), rotated by ``base``."""
        return EVAL_SEEDS[(int(episode) // tasks + int(base)) % len(EVAL_SEEDS)]


SUITE = SpatialSuite(_make_tasks())
#: the suite's task table and its helpers, by their module-level names
SUITE_TASKS: list[SpatialTask] = SUITE.tasks
TASKS: list[str] = SUITE.task_names
task_by_name = SUITE.task_by_name  # the task called ``blue_front`` ... ``yellow_plate``
paired_task = SUITE.paired_task  # Task-L[i] <-> Task-R[i] (mirror images)
suite_camera = SUITE.camera  # the suite's third-person camera at an azimuth (None: the suite defaults)
train_seed = SUITE.train_seed
eval_seed = SUITE.eval_seed
make_env = SUITE.make_env
make_expert = SUITE.make_expert
make_source = SUITE.make_source  # episode source of one task (the registry's family interface)


def task_for_instruction(instruction: str) -> SpatialTask:
    """The task an instruction commands (ValueError for another text)."""
    return SUITE_TASKS[SUITE.task_for_instruction(instruction)]


def distractor_of(task: int) -> int:
    """The task at whose place the second cube of ``task``'s layout starts (on the other half)."""
    group = TASK_L if task in TASK_L else TASK_R
    return paired_task(group[(group.index(task) + 1) % len(group)])


def initial_state(task: int, seed: int, layout: RandomLayout | None = None) -> np.ndarray:
    """(2, 3) array of (x, y, yaw) of cube_1 (the target) and cube_2, a pure function of (task, seed)
    (and the random ``layout``, if any: :func:`random_initial_state`)."""
    if layout is not None:
        return random_initial_state(task, seed, layout)
    rng = np.random.default_rng([int(seed), int(task), 0x5A7])
    nominal = np.array([SUITE_TASKS[task].place, SUITE_TASKS[distractor_of(task)].place])
    jitter = rng.uniform(-JITTER, JITTER, size=(2, 2))
    return np.column_stack([nominal + jitter, rng.uniform(-MAX_YAW, MAX_YAW, size=2)])


def _clear_of_scenery(xy: np.ndarray) -> bool:
    (x0, x1), (y0, y1) = TABLE_REGION
    return bool(x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1
                and np.linalg.norm(xy - np.asarray(PLATE_XY)) >= PLATE_CLEARANCE
                and all(np.linalg.norm(xy - np.asarray(b)) >= BOX_CLEARANCE for b, _ in LANDMARKS.values()))


def random_initial_state(task: int, seed: int, layout: RandomLayout) -> np.ndarray:
    """A random layout of ``task`` (:class:`RandomLayout`), a pure function of (task, seed, layout):
    rejection sampling, the target uniform in the disc of radius ``spread`` around its place, the
    second cube uniform on the table farther from the commanded place than the expert looks."""
    rng = np.random.default_rng([int(seed), int(task), 0x1A7])
    place = np.asarray(SUITE_TASKS[task].place)
    avoided = [np.asarray(SUITE_TASKS[k].place) for k in layout.avoid]
    for _ in range(10_000):
        r, a = layout.spread * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        target = place + r * np.array([np.cos(a), np.sin(a)])
        if _clear_of_scenery(target) and all(np.linalg.norm(target - p) >= AVOID_MARGIN for p in avoided):
            break
    else:
        raise ValueError(f"no random layout of task {task} clears the scenery and the avoided places")
    (x0, x1), (y0, y1) = TABLE_REGION
    for _ in range(10_000):
        other = rng.uniform([x0, y0], [x1, y1])
        if (_clear_of_scenery(other) and np.linalg.norm(other - target) >= CUBE_CLEARANCE
                and np.linalg.norm(other - place) > layout.target_radius + 0.02):
            break
    else:
        raise ValueError(f"no place for the second cube of task {task}'s random layout")
    return np.column_stack([np.stack([target, other]), rng.uniform(-MAX_YAW, MAX_YAW, size=2)])


# --- which task an episode went for ----------------------------------------------------------------
class SpatialDetector:
    """Which task an episode completed / went for, from privileged state per step (module docstring).

    ``reset(task, starts)`` with the commanded task and the (2, 2) start positions of
    cube_1 and cube_2 (or None: the first update's); then ``update(privileged)`` every step;
    ``outcome()`` at any time is the decision over the steps so far.
    """

    def __init__(self):
        self.reset(0)

    def reset(self, task: int, starts: np.ndarray | None = None) -> None:
        self._cube_task = (int(task), distractor_of(int(task)))
        self._places = np.array([t.place for t in SUITE_TASKS], np.float64)
        self._starts = None if starts is None else np.asarray(starts, np.float64)[:, :2]
        self._rest_z: np.ndarray | None = None
        self._completed: int | None = None
        self._lifted: int | None = None
        self._grasped: int | None = None
        self._low = np.zeros(len(SUITE_TASKS), dtype=int)
        self._nearest = np.full(len(SUITE_TASKS), np.inf)

    def update(self, privileged: dict[str, np.ndarray]) -> None:
        pos = np.stack([np.asarray(privileged[f"{c}_pos"], np.float64) for c in CUBES])
        table_z = float(np.asarray(privileged.get("table_z", [TABLE_TOP_Z])).reshape(-1)[0])
        if self._rest_z is None:
            self._rest_z = pos[:, 2].copy()
            if self._starts is None:
                self._starts = pos[:, :2].copy()
            for i, k in enumerate(self._cube_task):  # an occupied place is where its cube really is
                self._places[k] = self._starts[i]
        plate_z = table_z + 2 * PLATE_HALF + CUBE_HALF
        on_plate = ((np.linalg.norm(pos[:, :2] - np.asarray(PLATE_XY), axis=1) <= ON_PLATE_RADIUS)
                    & (np.abs(pos[:, 2] - plate_z) <= ON_PLATE_Z))
        if self._completed is None and on_plate.any():
            self._completed = self._cube_task[int(np.flatnonzero(on_plate)[0])]
        lifted = pos[:, 2] - self._rest_z >= LIFT_HEIGHT
        if self._lifted is None and lifted.any():
            self._lifted = self._cube_task[int(np.flatnonzero(lifted)[0])]
        tip = np.asarray(privileged["ee_pos"], np.float64)
        horiz = np.linalg.norm(self._places - tip[None, :2], axis=1)
        height = tip[2] - table_z
        self._low = np.where((horiz <= GRASP_RADIUS) & (height <= GRASP_HEIGHT), self._low + 1, 0)
        if self._grasped is None and (self._low >= GRASP_STEPS).any():
            self._grasped = int(np.argmax(self._low))
        if height <= APPROACH_HEIGHT:
            self._nearest = np.minimum(self._nearest, horiz)

    def outcome(self) -> EpisodeOutcome:
        if self._completed is not None:
            return EpisodeOutcome(self._completed, self._completed, "completed")
        if self._lifted is not None:
            return EpisodeOutcome(None, self._lifted, "lifted")
        if self._grasped is not None:
            return EpisodeOutcome(None, self._grasped, "grasped")
        k = int(np.argmin(self._nearest))
        if self._nearest[k] <= APPROACH_RADIUS:
            return EpisodeOutcome(None, None, "approached", k)
        return EpisodeOutcome()


def episode_outcome(task: int, privileged_sequence) -> EpisodeOutcome:
    """The outcome of a whole episode's privileged states commanding ``task``."""
    det = SpatialDetector()
    det.reset(task)
    for p in privileged_sequence:
        det.update(p)
    return det.outcome()


# --- the expert ---------------------------------------------------------------------------------------
class SpatialExpert(SuiteExpert):
    """Pick the cube at the commanded task's place and put it on the plate.

    With no cube at that place (a view-follower replaying another task's motor program),
    it runs the same program at the empty place: descend, close on nothing, lift, carry.
    """

    def __init__(self, chunk_size: int = 1, target_radius: float = TARGET_RADIUS):
        self.target_radius = float(target_radius)
        super().__init__(chunk_size=chunk_size)

    def reset(self) -> None:
        super().reset()
        self._target: str | None = None
        self._grip_offset: np.ndarray | None = None

    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        p = observation.privileged
        task = task_for_instruction(instruction)
        ee, ee_quat = np.asarray(p["ee_pos"], np.float64), np.asarray(p["ee_quat"], np.float64)
        table_z = float(np.asarray(p.get("table_z", [TABLE_TOP_Z])).reshape(-1)[0])
        if self._key != instruction:
            self._key, self._phase, self._count, self._grip_offset = instruction, "approach", 0, None
            starts = {c: np.asarray(p[f"{c}_pos"], np.float64) for c in CUBES}
            dist = {c: float(np.linalg.norm(s[:2] - np.asarray(task.place))) for c, s in starts.items()}
            near = min(dist, key=dist.get)
            self._target = near if dist[near] <= self.target_radius else None
            if self._target is not None:
                self._yaw = self._target_yaw(p, self._target, ee_quat)
            else:  # an empty place: the nominal cube's yaw (0), the closest mod 90 deg to the current one
                m = _quat_to_mat(ee_quat)
                self._yaw = float(np.round(np.arctan2(m[1, 0], m[0, 0]) / (np.pi / 2)) * np.pi / 2)
        if self._target is not None:
            pos = np.asarray(p[f"{self._target}_pos"], np.float64)
            obj = self._target
        else:  # an empty place: a virtual cube that follows the fingers once they closed
            obj = "empty"
            if self._grip_offset is not None:
                pos = ee - self._grip_offset
            else:
                pos = np.array([task.place[0], task.place[1], table_z + CUBE_HALF])
        self._rest_z.setdefault(obj, table_z + CUBE_HALF)
        place = np.array([PLATE_XY[0], PLATE_XY[1], table_z + 2 * PLATE_HALF + CUBE_HALF + 0.005])
        target, grip = self._pick(ee, ee_quat, pos, CUBE_HALF, obj, float(p["gripper_opening"][0]), place)
        if obj == "empty" and self._grip_offset is None and self._phase == "lift":
            self._grip_offset = ee - pos
        self._count += 1
        return np.asarray([self._action(ee, ee_quat, target, grip)], np.float32).reshape(-1, ACTION_DIM)


# --- the robosuite scene ---------------------------------------------------------------------------
def _scene_class():
    """robosuite environment class of the spatial scene (built lazily: importing robosuite is slow):
    table, Panda, two cubes placed by :func:`initial_state` of the env's ``task_index``,
    ``layout_seed`` and ``random_layout``, a plate and two landmark boxes fixed in the model."""
    import_robosuite()
    from robosuite.models.objects import BoxObject, CylinderObject

    def build(env) -> list:
        env.task_index, env.layout_seed = getattr(env, "task_index", 0), getattr(env, "layout_seed", 0)
        env.random_layout = getattr(env, "random_layout", None)
        env.cubes = [BoxObject(name=c, size=[CUBE_HALF] * 3, rgba=CUBE_RGBA) for c in CUBES]
        env.plate = CylinderObject(name="plate", size=[PLATE_RADIUS, PLATE_HALF], rgba=PLATE_RGBA, joints=None)
        env.boxes = [BoxObject(name=f"{side}_box", size=list(BOX_HALF), rgba=rgba, joints=None)
                     for side, (_, rgba) in LANDMARKS.items()]
        fixed = [(env.plate, (*PLATE_XY, TABLE_TOP_Z + PLATE_HALF))]
        fixed += [(b, (*xy, TABLE_TOP_Z + BOX_HALF[2])) for b, (xy, _) in zip(env.boxes, LANDMARKS.values())]
        for obj, xyz in fixed:  # static scenery: no joint, placed once in the model
            obj.get_obj().set("pos", " ".join(f"{v:.4f}" for v in xyz))
        return env.cubes + [env.plate] + env.boxes

    def place(env) -> None:
        for (x, y, yaw), cube in zip(initial_state(env.task_index, env.layout_seed, env.random_layout),
                                        env.cubes):
            set_free_pose(env, cube, x, y, TABLE_TOP_Z + CUBE_HALF, yaw)

    return tabletop_scene_class("SpatialScene", TABLE_TOP_Z, build, place)


class SpatialEnv(SuiteScene, RobosuiteAdapter):
    """The spatial scene for one commanded task, with cameras and the detector.

    ``reset(seed)`` lays out the commanded task's initial state ``seed`` (training seeds
    0..49, evaluation seeds 1000..1049); ``success()`` is the commanded task completed.
    """

    suite = SUITE

    def __init__(self, task: int | str = 0, resolution: int = 64, cameras: dict[str, CameraPose] | None = None,
                 robot_render: str = "collision"):
        self.task = SUITE.task(task)
        env = _robosuite_env(_scene_class())
        cams = {"view": suite_camera(NOMINAL_AZIMUTH)} if cameras is None else cameras
        objects = {c: cube for c, cube in zip(CUBES, env.cubes)}
        objects["plate"] = env.plate
        objects.update({b.name: b for b in env.boxes})
        super().__init__(env, self.task.name, self.task.instruction, resolution, cams, objects=objects,
                         robot_render=robot_render)
        self.detector = SpatialDetector()

    def _lay_out(self, seed: int) -> None:
        # the commanded task's initial state (fixed or random)
        self.env.task_index, self.env.layout_seed, self.env.random_layout = self.task.index, seed, self.layout

    def _reset_detector(self) -> None:
        self.detector.reset(self.task.index)
