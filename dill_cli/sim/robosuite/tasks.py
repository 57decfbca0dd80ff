"""robosuite source tasks (standard ``Lift`` and ``Stack``) as episode sources.

The environments are robosuite's own, built with the fast settings of
:mod:`dill_cli.sim.robosuite.adapter`; success is robosuite's ``_check_success``. The
scripted expert is :class:`dill_cli.sim.experts.SuiteExpert`, which parses the
instruction ("lift the red cube", "stack the red cube on the green cube"). Segmentation
uses the shared labels, each task object with its own id from ``FIRST_OBJECT_LABEL``.
"""

from __future__ import annotations

from dill_cli.sim.base import CameraPose
from dill_cli.sim.recording import ExpertSource
from dill_cli.sim.robosuite.adapter import RobosuiteAdapter, make_env

TASKS: list[str] = ["Lift", "Stack"]

#: robosuite env name, instruction, {our object name: attribute of the env holding it}
_SPECS = {
    "Lift": ("lift the red cube", {"red_cube": "cube"}),
    "Stack": ("stack the red cube on the green cube", {"red_cube": "cubeA", "green_cube": "cubeB"}),
}
#: Control-step budgets (10 Hz); the expert needs ~25 (Lift) and ~50 (Stack).
MAX_STEPS = {"Lift": 50, "Stack": 90}
SETTLE_STEPS = 2

#: Default camera sphere: centred just above the table centre, where the cubes are.
CAMERA_TARGET = (0.0, 0.0, 0.85)
CAMERA_ELEVATION = 35.0
CAMERA_DISTANCE = 1.0
CAMERA_FOVY = 45.0


def _check(task: str) -> None:
    if task not in _SPECS:
        raise ValueError(f"unknown robosuite task '{task}' (known: {', '.join(TASKS)})")


def camera_pose(azimuth: float, elevation: float | None = None, distance: float | None = None,
                roll: float = 0.0) -> CameraPose:
    """A camera on the sphere around the robosuite tabletop (None: the defaults above)."""
    return CameraPose(azimuth=float(azimuth), elevation=CAMERA_ELEVATION if elevation is None else float(elevation),
                      distance=CAMERA_DISTANCE if distance is None else float(distance), roll=float(roll),
                      fovy=CAMERA_FOVY, target=CAMERA_TARGET)


def make_adapter(task: str, cameras: dict[str, CameraPose] | None = None, resolution: int = 64,
                 robot_render: str = "collision") -> RobosuiteAdapter:
    """The robosuite task ``task`` behind the common adapter (success: robosuite's own check)."""
    _check(task)
    instruction, objects = _SPECS[task]
    env = make_env(task, use_object_obs=False, reward_shaping=False)
    cams = {"view": camera_pose(30.0)} if cameras is None else cameras
    return RobosuiteAdapter(env, task, instruction, resolution, cams,
                            objects={name: getattr(env, attr) for name, attr in objects.items()},
                            success_fn=lambda ad: bool(ad.env._check_success()), robot_render=robot_render)


class RobosuiteSource(ExpertSource):
    """Expert episodes of one robosuite task (an :class:`~dill_cli.sim.recording.EpisodeSource`)."""

    simulator = "robosuite"
    settle_steps = SETTLE_STEPS

    def __init__(self, task: str):
        super().__init__()
        _check(task)
        self.task_id = task
        self.instruction = _SPECS[task][0]
        self.max_steps = MAX_STEPS[task]

    def camera_pose(self, azimuth: float, elevation: float | None = None, distance: float | None = None,
                    roll: float = 0.0) -> CameraPose:
        return camera_pose(azimuth, elevation, distance, roll)

    def _make_adapter(self, cameras: dict[str, CameraPose], resolution: int) -> RobosuiteAdapter:
        return make_adapter(self.task_id, cameras=cameras, resolution=resolution)

    def _expert(self):
        from dill_cli.interface import RecedingHorizon
        from dill_cli.sim.experts import SuiteExpert

        controller = RecedingHorizon(SuiteExpert(), replan_every=1)
        controller.reset()
        return controller.act

    def _episode_attrs(self, env) -> dict:
        return {"executed_task": -1, "task_index": -1}


def make_source(task: str) -> RobosuiteSource:
    """Episode source for robosuite task ``task`` (see :data:`TASKS`)."""
    return RobosuiteSource(task)
