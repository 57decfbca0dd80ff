"""ManiSkill3 source tasks solved by ManiSkill's own motion planners, re-rendered from many views.

``generate(seed, cameras, resolution)`` works in two passes, because rendering dominates
the cost on a CPU:

1. **Plan** without rendering: ManiSkill's screw-motion solution for the task drives the
   env in ``pd_joint_pos`` (as the solvers require), and a thin wrapper records the
   simulator state, TCP pose and gripper command after every control step (20 Hz).
2. **Render** only every k-th state (``TaskSpec.subsample``, chosen per task so that an
   episode keeps ~30-60 frames; the last state is always kept), from every requested
   camera, by restoring each state with ``set_state``.

Actions are recomputed between *stored* steps in the common convention:
``actions[t] = [p[t+1] - p[t], axis-angle(R[t+1] @ R[t].T), gripper]`` with TCP position
``p`` and rotation ``R`` in the world frame, and the gripper command = the negated
ManiSkill command (ManiSkill 1 = open) of the last control step in that interval. The
final action has zero motion and repeats the last gripper command. Replaying them in
:class:`~dill_cli.sim.maniskill.adapter.ManiSkillAdapter` with ``substeps=k`` spreads
each over the k control steps it came from (``attrs["subsample"]``).

The planners are deterministic (screw motions, no sampling) and ManiSkill seeds each
episode from ``seed``, so ``seed -> episode`` is a pure function.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from typing import Callable

from dill_cli.sim.maniskill.adapter import ManiSkillAdapter  # first: it silences ManiSkill's warnings

import gymnasium as gym
import numpy as np
from scipy.spatial.transform import Rotation

from dill_cli.sim.base import CameraPose
from dill_cli.sim.recording import CameraTrack, EpisodeRecord, render_states


@dataclass(frozen=True)
class TaskSpec:
    """A task, what to tell the policy, and the subsampling that keeps ~30-60 frames."""

    instruction: str
    solver: str  # attribute of mani_skill.examples.motionplanning.panda.solutions
    subsample: int  # store every k-th control step (episode length / k ~ 30-60)


#: Measured planner episode lengths (control steps, seeds 0-9): PickCube 49-88,
#: PushCube 62-77, PullCube 63-79, StackCube 94-120, LiftPegUpright 169-197,
#: PlaceSphere 102-137.
SPECS: dict[str, TaskSpec] = {
    "PickCube-v1": TaskSpec("pick up the red cube and move it to the green goal", "solvePickCube", 2),
    "PushCube-v1": TaskSpec("push the blue cube to the red and white target", "solvePushCube", 2),
    "PullCube-v1": TaskSpec("pull the blue cube back to the red and white target", "solvePullCube", 2),
    "StackCube-v1": TaskSpec("stack the red cube on top of the green cube", "solveStackCube", 3),
    "LiftPegUpright-v1": TaskSpec("lift the peg and stand it upright", "solveLiftPegUpright", 4),
    "PlaceSphere-v1": TaskSpec("place the blue sphere into the bin", "solvePlaceSphere", 3),
}
TASKS: list[str] = list(SPECS)

#: Default camera sphere: centred between the robot base (x=-0.615) and the objects
#: (around the origin, table top at z=0), far enough to show the whole arm.
DEFAULT_TARGET = (-0.15, 0.0, 0.15)
DEFAULT_ELEVATION = 32.0
DEFAULT_DISTANCE = 1.15
DEFAULT_FOVY = 45.0


class _Recorder(gym.Wrapper):
    """Records state, TCP pose and gripper command after the reset and after every step."""

    def __init__(self, adapter: ManiSkillAdapter):
        super().__init__(adapter.env)
        self.adapter = adapter
        self.clear()

    def clear(self) -> None:
        self.states, self.pos, self.rot, self.grip, self.proprio = [], [], [], [], []

    def _record(self, grip: float) -> None:
        p, r = self.adapter.ee_pose()
        self.states.append(self.adapter.get_state())
        self.pos.append(p)
        self.rot.append(r)
        self.grip.append(grip)
        self.proprio.append(self.adapter.proprio())

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self.clear()
        self._record(-1.0)  # planners start with the gripper open
        return out

    def step(self, action):
        out = self.env.step(action)
        self._record(-float(np.asarray(action).reshape(-1)[-1]))  # ManiSkill 1 = open -> common -1
        return out


def tcp_actions(pos: np.ndarray, rot: np.ndarray, grip: np.ndarray) -> np.ndarray:
    """Common-convention actions between consecutive TCP poses.

    ``pos`` (T, 3), ``rot`` (T, 3, 3) world-frame TCP poses at the stored steps, ``grip``
    (T,) the gripper command (common convention) applied *after* each stored step.
    Returns (T, 7) float32; the last action has zero motion.
    """
    t = len(pos)
    actions = np.zeros((t, 7), dtype=np.float64)
    actions[:-1, :3] = pos[1:] - pos[:-1]
    rel = np.einsum("tij,tkj->tik", rot[1:], rot[:-1])  # R[t+1] @ R[t].T: world-frame delta
    if t > 1:
        actions[:-1, 3:6] = Rotation.from_matrix(rel).as_rotvec()
    actions[:, 6] = grip
    return actions.astype(np.float32)


class ManiSkillSource:
    """An :class:`~dill_cli.sim.recording.EpisodeSource` for one ManiSkill task."""

    simulator = "maniskill"

    def __init__(self, task: str, render_backend: str = "cpu"):
        if task not in SPECS:
            raise ValueError(f"unknown ManiSkill task '{task}' (known: {', '.join(TASKS)})")
        self.task_id = task
        self.render_backend = render_backend  # "cpu" (lavapipe) or "gpu" (SAPIEN on CUDA); physics: CPU
        self.spec = SPECS[task]
        self.instruction = self.spec.instruction
        self._adapter: ManiSkillAdapter | None = None  # built lazily: the first render compiles shaders

    @property
    def adapter(self) -> ManiSkillAdapter:
        if self._adapter is None:
            self._adapter = ManiSkillAdapter(self.task_id, self.instruction, 64, {}, control_mode="pd_joint_pos",
                                             render_backend=self.render_backend)
        return self._adapter

    def _solver(self) -> Callable:
        from mani_skill.examples.motionplanning.panda import solutions  # imports mplib: only when planning

        return getattr(solutions, self.spec.solver)

    def camera_pose(self, azimuth: float, elevation: float | None = None, distance: float | None = None,
                    roll: float = 0.0) -> CameraPose:
        """A camera on the default sphere around the workspace (see ``DEFAULT_*``)."""
        return CameraPose(azimuth=float(azimuth),
                          elevation=DEFAULT_ELEVATION if elevation is None else float(elevation),
                          distance=DEFAULT_DISTANCE if distance is None else float(distance),
                          roll=float(roll), fovy=DEFAULT_FOVY, target=DEFAULT_TARGET)

    def plan(self, seed: int) -> tuple[_Recorder, bool, str]:
        """Run the motion planner from ``seed`` without rendering; returns the recording."""
        rec = _Recorder(self.adapter)
        status = "ok"
        # the solvers print planner failures to stdout; keep them out of the CLI's output
        with contextlib.redirect_stdout(io.StringIO()) as out:
            try:
                result = self._solver()(rec, seed=int(seed), debug=False, vis=False)
            except Exception as exc:  # noqa: BLE001 - a failed plan is a failed episode, not a crash
                result, status = -1, f"planner error: {type(exc).__name__}: {exc}"
        if isinstance(result, int) and result == -1 and status == "ok":
            status = "planner failed: " + (out.getvalue().strip().splitlines() or ["no plan"])[-1]
        success = status == "ok" and self.adapter.success()
        return rec, bool(success), status

    def generate(self, seed: int, cameras: dict[str, CameraPose], resolution: int) -> EpisodeRecord:
        """Plan from ``seed``, then render every k-th state from every camera (see module doc)."""
        if not cameras:
            raise ValueError("generate needs at least one camera")
        rec, success, status = self.plan(seed)
        k = self.spec.subsample
        n = len(rec.states)
        keep = list(range(0, n, k))
        if keep[-1] != n - 1:
            keep.append(n - 1)  # always show the final (achieved) state
        # gripper command of the last control step inside each stored interval
        grip = np.array([rec.grip[keep[i + 1]] if i + 1 < len(keep) else rec.grip[-1] for i in range(len(keep))])
        actions = tcp_actions(np.asarray(rec.pos)[keep], np.asarray(rec.rot)[keep], grip)

        ad = self.adapter
        states = np.stack([rec.states[i] for i in keep]).astype(np.float64)
        names = list(cameras)
        record = EpisodeRecord(
            simulator=self.simulator, task_id=self.task_id, instruction=self.instruction, seed=int(seed),
            success=success, actions=actions,
            proprio=np.stack([rec.proprio[i] for i in keep]).astype(np.float32),
            states=states, cameras=render_states(ad, states, cameras, resolution),
            segmentation_labels=ad.segmentation_labels, view_azimuth=float(cameras[names[0]].azimuth),
            attrs={"subsample": k, "control_steps": n - 1, "control_freq": int(ad._u.control_freq),
                   "planner_status": status, "planner_control_mode": "pd_joint_pos"},
        )
        record.validate()
        return record

    def render_states(self, states: np.ndarray, cameras: dict[str, CameraPose], resolution: int) -> dict[str, CameraTrack]:
        """Re-render stored states of this task from ``cameras``."""
        return render_states(self.adapter, states, cameras, resolution)

    def close(self) -> None:
        if self._adapter is not None:
            self._adapter.close()
            self._adapter = None


def make_source(task: str, render_backend: str = "cpu") -> ManiSkillSource:
    """The episode source for ManiSkill task ``task`` (one of :data:`TASKS`), rendered with
    ``render_backend`` ("cpu" or "gpu"; the planners always simulate on the CPU)."""
    return ManiSkillSource(task, render_backend)
