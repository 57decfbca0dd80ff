"""ManiSkill3 behind :class:`~dill_cli.sim.base.SimAdapter` (CPU physics, CPU rendering).

Design choices, and why:

* **One env, no sensor observations.** The env is built with ``obs_mode="none"`` so
  that ``step`` never renders; our cameras are plain SAPIEN cameras that we add to the
  scene ourselves and render only when :meth:`render` is called. ManiSkill fixes its
  own sensors at env creation (``sensor_configs`` can only modify the task's default
  cameras), whereas a camera added to the scene can be added or moved at any time, so
  :meth:`set_camera` never rebuilds the env (which would cost a reset and, the first
  time, ~10 s of shader compilation).
* **Shader ``minimal``** (ManiSkill's default for sensors): one ``Color`` and one
  ``PositionSegmentation`` texture per camera, the cheapest way to get RGB + ids.
* **Common action -> ``pd_ee_target_delta_pose``.** The common action is a world-frame
  delta position (m), a world-frame axis-angle rotation delta (rad) and a gripper
  command in [-1 open, 1 closed]. We use the *target* variant of ManiSkill's delta-pose
  controller: each delta moves a virtual target pose, so a sequence of deltas moves the
  TCP by their sum (measured: ~100% of a commanded 1 cm/step), whereas plain
  ``pd_ee_delta_pose`` re-bases every delta on the lagging current pose and realises
  only ~40% of it per step (PD lag at 20 Hz), which would make actions computed from
  TCP motion inconsistent with what they do. The controller (frame
  ``root_translation:root_aligned_body_rotation``) takes, in the robot *root* frame, a
  delta position normalised by ``pos_upper`` (0.1 m for the Panda) and a delta rotation
  as XYZ Euler angles normalised by ``rot_upper`` (0.1 rad), left-multiplied onto the
  current TCP orientation; its gripper is 1 = open, -1 = closed. :meth:`step` rotates the
  deltas into the root frame, converts axis-angle to those Euler angles, normalises,
  clips (translation per axis, rotation by norm, as the controller itself does) and
  negates the gripper. With ``substeps=k`` one common action is spread evenly over k
  control steps (for actions recorded from a trajectory subsampled every k steps).
* **Semantic segmentation** maps ManiSkill's per-actor / per-link ids
  (``per_scene_id``) through a lookup table: ``ground`` -> floor (1), ``table-workspace``
  -> table (2), every link of every articulation (the robot) -> robot (3), every other
  actor -> a task object (4, 5, ... in the order of :attr:`object_names`), and pixels
  that hit nothing -> background (0). Goal markers (e.g. PickCube's ``goal_site``,
  which ManiSkill hides from its own sensors) are shown and labelled as objects, since
  instructions such as "move it to the goal" refer to them.
"""

from __future__ import annotations

import logging
import math
import warnings
from typing import Sequence

import numpy as np

from dill_cli.sim.base import FIRST_OBJECT_LABEL, CameraPose, Frame, SimAdapter, StepResult

# ManiSkill, SAPIEN and gymnasium print several benign warnings per env (no CUDA render
# device, actors without initial poses, wrapper attribute access); keep a CLI readable.
warnings.filterwarnings("ignore", module=r"gymnasium(\..*)?")
warnings.filterwarnings("ignore", module=r"mani_skill(\..*)?")
warnings.filterwarnings("ignore", module=r"sapien(\..*)?")
warnings.filterwarnings("ignore", message=r".*env\.\w+ to get variables from other wrappers.*")

import gymnasium as gym  # noqa: E402
import sapien  # noqa: E402
import torch  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

import mani_skill.envs  # noqa: E402,F401 - registers the ManiSkill tasks with gymnasium
from mani_skill.utils import common  # noqa: E402
from mani_skill.render.shaders import PREBUILT_SHADER_CONFIGS, set_shader_pack  # noqa: E402
from mani_skill.utils.geometry.rotation_conversions import matrix_to_euler_angles  # noqa: E402

# ManiSkill's logger is really named "mani_skill " (trailing space) and set to INFO on import
logging.getLogger("mani_skill ").setLevel(logging.ERROR)

#: Scene actors with a fixed semantic label; everything else is a task object.
FLOOR_ACTORS = ("ground",)
TABLE_ACTORS = ("table-workspace",)
EE_CONTROL_MODE = "pd_ee_target_delta_pose"
SHADER = "minimal"
#: Rotation from SAPIEN camera axes (x forward, y left, z up) to OpenGL camera axes
#: (x right, y up, looking along -z): columns are SAPIEN's axes written in OpenGL's.
_GL_FROM_SAPIEN = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])


def sapien_camera_pose(pose: CameraPose) -> sapien.Pose:
    """The SAPIEN entity pose of a camera at ``pose`` (OpenGL cam-to-world -> x-forward frame)."""
    gl = pose.cam_to_world()
    rot = gl[:3, :3] @ _GL_FROM_SAPIEN
    x, y, z, w = Rotation.from_matrix(rot).as_quat()
    return sapien.Pose(p=gl[:3, 3].astype(np.float32), q=np.array([w, x, y, z], dtype=np.float32))


def make_env(task_id: str, control_mode: str, obs_mode: str = "none", render_backend: str = "cpu",
             **kwargs) -> gym.Env:
    """A single CPU-simulated ManiSkill env with an effectively unlimited horizon, rendered on
    the CPU (``render_backend="cpu"``, lavapipe) or by SAPIEN on the CUDA device ("gpu")."""
    return gym.make(task_id, obs_mode=obs_mode, control_mode=control_mode, sim_backend="cpu",
                    render_backend=render_backend, num_envs=1, render_mode=None, max_episode_steps=1_000_000,
                    **kwargs)


class ManiSkillAdapter(SimAdapter):
    """A ManiSkill3 task on the CPU backend with the common action and our own cameras.

    ``control_mode`` is ``pd_ee_target_delta_pose`` for :meth:`step`; motion planners need
    ``pd_joint_pos`` and drive :attr:`env` (or :meth:`step_native`) directly.
    """

    simulator = "maniskill"

    def __init__(self, task_id: str, instruction: str, resolution: int, cameras: dict[str, CameraPose],
                 control_mode: str = EE_CONTROL_MODE, substeps: int = 1, render_backend: str = "cpu"):
        super().__init__(task_id, instruction, resolution, {})
        if substeps < 1:
            raise ValueError("substeps must be >= 1")
        self.control_mode = control_mode
        self.substeps = int(substeps)
        self.env = make_env(task_id, control_mode, render_backend=render_backend)
        self.env.reset(seed=0)  # builds the scene so that ids, links and poses exist
        self._u = self.env.unwrapped
        self._scene = self._u.scene
        self._cams: dict[str, object] = {}  # name -> sapien RenderCameraComponent
        self._objects, self._lut = self._segmentation_table()
        self._base_rot = self._pose_rot(self._u.agent.robot.pose)
        if control_mode == EE_CONTROL_MODE:
            arm = self._u.agent.controller.controllers["arm"].config
            self._pos_scale = float(np.max(arm.pos_upper))
            self._rot_scale = float(np.max(arm.rot_upper))
        for name, pose in cameras.items():
            self.set_camera(name, pose)

    # --- helpers -----------------------------------------------------------------
    @staticmethod
    def _pose_rot(pose) -> np.ndarray:
        w, x, y, z = pose.q[0].cpu().numpy().astype(np.float64)
        return Rotation.from_quat([x, y, z, w]).as_matrix()

    def _segmentation_table(self) -> tuple[list, np.ndarray]:
        """Task objects (actors) and a per_scene_id -> semantic id lookup table."""
        ids: dict[int, int] = {}
        objects = []
        for name, actor in self._scene.actors.items():
            sid = int(actor._objs[0].per_scene_id)
            if name in FLOOR_ACTORS:
                ids[sid] = 1
            elif name in TABLE_ACTORS:
                ids[sid] = 2
            else:
                ids[sid] = FIRST_OBJECT_LABEL + len(objects)
                objects.append((name, actor))
        for art in self._scene.articulations.values():
            for link in art.links:
                ids[int(link._objs[0].entity.per_scene_id)] = 3
        lut = np.zeros(max(ids) + 2, dtype=np.uint8)  # last entry: any id we do not know
        for sid, label in ids.items():
            lut[sid] = label
        return objects, lut

    # --- episode -------------------------------------------------------------------
    def reset(self, seed: int) -> None:
        """ManiSkill seeds its episode RNG from ``seed``: the initial state is a function of it."""
        self.env.reset(seed=int(seed))

    def _ee_action(self, action: np.ndarray, fraction: float) -> tuple[np.ndarray, bool]:
        """The normalised native arm+gripper action for ``fraction`` of a common action."""
        dpos = self._base_rot.T @ (action[:3].astype(np.float64) * fraction)
        rot_world = Rotation.from_rotvec(action[3:6].astype(np.float64) * fraction).as_matrix()
        rot_root = self._base_rot.T @ rot_world @ self._base_rot
        euler = matrix_to_euler_angles(torch.as_tensor(rot_root), "XYZ").numpy()
        pos_n, rot_n = dpos / self._pos_scale, euler / self._rot_scale
        clipped = bool(np.any(np.abs(pos_n) > 1.0) or np.linalg.norm(rot_n) > 1.0)
        pos_n = np.clip(pos_n, -1.0, 1.0)
        norm = np.linalg.norm(rot_n)
        if norm > 1.0:  # the controller clips rotations by norm; do the same, visibly
            rot_n = rot_n / norm
        grip = -float(np.clip(action[6], -1.0, 1.0))  # ManiSkill: 1 open, -1 closed
        return np.concatenate([pos_n, rot_n, [grip]]).astype(np.float32), clipped

    def step(self, action: np.ndarray) -> StepResult:
        """Apply a common 7-D action through ``pd_ee_target_delta_pose`` (see the module docstring)."""
        if self.control_mode != EE_CONTROL_MODE:
            raise RuntimeError(f"step() needs control_mode={EE_CONTROL_MODE!r}; use step_native() in {self.control_mode!r}")
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (7,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be 7 finite numbers, got shape {action.shape}")
        clipped = False
        info: dict = {}
        for _ in range(self.substeps):
            native, c = self._ee_action(action, 1.0 / self.substeps)
            clipped |= c
            info = self.env.step(native)[4]
        return StepResult(success=bool(info["success"]), info={"clipped": clipped})

    def step_native(self, action: np.ndarray) -> dict:
        """One env step with an action in the env's own control mode; returns ManiSkill's info."""
        return self.env.step(np.asarray(action, dtype=np.float32))[4]

    def success(self) -> bool:
        return bool(self._u.evaluate()["success"])

    # --- observation -------------------------------------------------------------
    def render(self, cameras: Sequence[str] | None = None, segmentation: bool = True) -> dict[str, Frame]:
        """RGB (H, W, 3) uint8 + semantic ids (H, W) uint8 of the named cameras (all zeros: ``segmentation=False``)."""
        names = list(self.cameras) if cameras is None else list(cameras)
        unknown = [n for n in names if n not in self._cams]
        if unknown:
            raise KeyError(f"unknown camera(s) {unknown}; configured: {list(self._cams)}")
        self._scene.sub_scenes[0].update_render()
        for n in names:  # queue every camera before reading any back
            self._cams[n].take_picture()
        frames = {}
        for n in names:
            cam = self._cams[n]
            rgb = np.ascontiguousarray(cam.get_picture("Color")[..., :3])
            if segmentation:
                ids = cam.get_picture("PositionSegmentation")[..., 3].astype(np.int64)
                seg = self._lut[np.clip(ids, 0, len(self._lut) - 1)]
            else:
                seg = np.zeros(rgb.shape[:2], np.uint8)
            frames[n] = Frame(rgb=rgb, seg=seg)
        return frames

    def privileged(self) -> dict[str, np.ndarray]:
        """World poses [x, y, z, qw, qx, qy, qz] of every task object and of the TCP."""
        out = {}
        for name, actor in self._objects:
            out[name] = np.concatenate([actor.pose.p[0].cpu().numpy(), actor.pose.q[0].cpu().numpy()]).astype(np.float64)
        tcp = self._u.agent.tcp.pose
        out["tcp_pose"] = np.concatenate([tcp.p[0].cpu().numpy(), tcp.q[0].cpu().numpy()]).astype(np.float64)
        return out

    def proprio(self) -> np.ndarray:
        """TCP position (3), quaternion wxyz (4), gripper opening in m (1), joint positions (9)."""
        tcp = self._u.agent.tcp.pose
        qpos = self._u.agent.robot.get_qpos()[0].cpu().numpy()
        return np.concatenate([tcp.p[0].cpu().numpy(), tcp.q[0].cpu().numpy(), [qpos[-2:].sum()], qpos]).astype(np.float32)

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        tcp = self._u.agent.tcp.pose
        return tcp.p[0].cpu().numpy().astype(np.float64), self._pose_rot(tcp)

    @property
    def object_names(self) -> list[str]:
        return [name for name, _ in self._objects]

    # --- cameras -------------------------------------------------------------------
    def set_camera(self, name: str, pose: CameraPose) -> None:
        """Add camera ``name`` at ``pose`` (square, :attr:`resolution` pixels) or move it there."""
        sp = sapien_camera_pose(pose)
        cam = self._cams.get(name)
        if cam is not None and cam.width != self.resolution:
            self._remove_camera(name)
            cam = None
        if cam is None:
            set_shader_pack(PREBUILT_SHADER_CONFIGS[SHADER])  # the shader is chosen when a camera is made
            cam = self._scene.add_camera(name=f"dill_{name}", pose=sp, width=self.resolution, height=self.resolution,
                                         near=0.01, far=100.0, fovy=math.radians(pose.fovy))._render_cameras[0]
            self._cams[name] = cam
        else:
            cam.set_local_pose(sp)
            cam.set_fovy(math.radians(pose.fovy), compute_x=True)
        self.cameras[name] = pose

    def _remove_camera(self, name: str) -> None:
        cam = self._cams.pop(name)
        self._scene.sub_scenes[0].remove_entity(cam.entity)
        self.cameras.pop(name, None)

    def set_resolution(self, resolution: int) -> None:
        """Change the image size; existing cameras are rebuilt at their poses."""
        if int(resolution) == self.resolution:
            return
        self.resolution = int(resolution)
        for name, pose in list(self.cameras.items()):
            self.set_camera(name, pose)

    def keep_cameras(self, names: Sequence[str]) -> None:
        """Remove every camera not in ``names`` (so that render() renders only those)."""
        for name in [n for n in self._cams if n not in names]:
            self._remove_camera(name)

    # --- replay --------------------------------------------------------------------
    def get_state(self) -> np.ndarray:
        """The flat simulator state: every actor's pose and velocity, the robot's root pose, qpos, qvel.

        The controller's virtual target is left out, so that states recorded in one
        control mode (the planners' ``pd_joint_pos``) load in another; :meth:`set_state`
        re-bases the controller on the restored pose instead.
        """
        return common.flatten_state_dict(self._scene.get_sim_state(), use_torch=True)[0].cpu().numpy().astype(np.float64)

    def set_state(self, state: np.ndarray) -> None:
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        expected = int(common.flatten_state_dict(self._scene.get_sim_state(), use_torch=True).shape[1])
        if state.shape != (expected,):
            raise ValueError(f"state has {state.size} numbers, expected {expected}")
        self._u.set_state(torch.as_tensor(state[None], dtype=torch.float32))
        self._u.agent.controller.reset()  # drive targets := the restored pose, not the old target

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None
