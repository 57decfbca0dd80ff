"""robosuite's control step without its per-substep Python plumbing, bit for bit.

A 10 Hz control step of a robosuite environment is 50 physics substeps, and at each one
robosuite's controller stack (robot -> composite controller -> OSC arm and gripper
controllers) looks sites up by name, recomputes the constant action limits three times,
queries each site Jacobian twice, indexes with Python lists, updates every observable, and
at the end builds the observation dict. Measured on the 2-core CPU (mid-episode, with
contacts) ``env.step`` costs ~21 ms, of which MuJoCo's 50 substeps are ~3.7 ms; this step
costs ~11 ms (MuJoCo ~3.7, the 49 fused controller substeps ~4.3, the goal-setting first
substep through robosuite's own code ~0.8).

:class:`FastControl` takes the same step with the same numbers. The first substep, where the
action becomes the controllers' goal (``set_goal``, once per control step), runs robosuite's
own ``env._pre_action``. Every other substep computes what robosuite's
``FixedBaseRobot.control(policy_step=False)`` computes — ``OperationalSpaceController.update``
and ``run_controller``, ``SimpleGripController.update`` and ``run_controller``, the clip to the
actuators' control ranges — with the same arithmetic on the same values: the same MuJoCo
calls, robosuite's own compiled kernels (``opspace_matrices``, ``nullspace_torques``,
``orientation_error``) on arrays of the same shapes, dtypes and layouts, the same matrix
products on operands of the same layouts, and the same element-wise operations in the same
order; what differs is only how values are copied (slices instead of index lists, arrays
filled in place, constants such as the gains' slices and the gripper's scaling taken once).
Layouts matter: robosuite's ``mass_matrix[idx, :][:, idx]`` comes out Fortran-ordered, and
with a C-ordered copy the compiled kernels round differently (1e-12 after a step, growing).
Nothing is approximated: ``tests/test_robosuite_adapter.py`` checks that qpos, qvel, ctrl, act,
the solver's warm start and the body poses stay bit-identical to ``env.step`` over whole
episodes of both suites. Left out is only what no simulation result reads: the per-substep
updates of robosuite's observables and the observation dict ``env.step`` returns (the adapter
never reads it; :meth:`FastControl.step` returns nothing).

It applies to the configuration it reproduces and nothing else — one fixed-base robot with
robosuite's BASIC composite controller, one world-frame delta OSC_POSE arm controller (fixed
impedance, no interpolators, no limits, lite physics) and one SimpleGrip gripper controller
with action scaling and no interpolator, no viewer: :func:`fast_control_for` returns None for
anything else, and the adapter then steps through ``env.step``. The controllers are re-checked
whenever robosuite rebuilds them (at every ``env.reset()``).
"""

from __future__ import annotations

import numpy as np

try:  # the ufunc that np.clip calls for arrays, without np.clip's Python layers (~3 us a call)
    from numpy._core.umath import clip as _clip
except ImportError:
    try:
        from numpy.core.umath import clip as _clip
    except ImportError:
        _clip = np.clip


def _unsupported(env) -> str | None:
    """Why ``env`` is not the configuration :class:`FastControl` reproduces (None: it is)."""
    from robosuite.controllers.composite.composite_controller import CompositeController
    from robosuite.controllers.parts.arm.osc import OperationalSpaceController
    from robosuite.controllers.parts.gripper.simple_grip import SimpleGripController
    from robosuite.robots.fixed_base_robot import FixedBaseRobot

    if len(env.robots) != 1 or type(env.robots[0]) is not FixedBaseRobot:
        return "not one fixed-base robot"
    if not env.lite_physics or env.viewer is not None or getattr(env, "has_renderer", False):
        return "not lite physics without a viewer"
    robot = env.robots[0]
    if type(robot.composite_controller) is not CompositeController:
        return "not the BASIC composite controller"
    parts = list(robot.composite_controller.part_controllers.items())
    if len(parts) != 2 or [n for n, _ in parts] != [robot.arms[0], robot.get_gripper_name(robot.arms[0])]:
        return "not one arm and its gripper"
    (arm_name, osc), (grip_name, grip) = parts
    if type(osc) is not OperationalSpaceController or type(grip) is not SimpleGripController:
        return "not OSC + SimpleGrip"
    if not all(robot._enabled_parts.get(n, False) for n in (arm_name, grip_name)):
        return "a part is disabled"
    if not (osc.impedance_mode == "fixed" and osc.input_type == "delta" and osc.input_ref_frame == "world"
            and osc.use_ori and osc.uncoupling and osc.lite_physics and osc.num_ref_sites == 1
            and osc.interpolator_pos is None and osc.interpolator_ori is None and osc.position_limits is None):
        return "an OSC setting this fast path does not reproduce"
    if not (grip.use_action_scaling and grip.interpolator is None):
        return "a gripper setting this fast path does not reproduce"
    indexes = [osc.qpos_index, osc.qvel_index, grip.qpos_index, grip.qvel_index,
               robot._ref_actuators_indexes_dict[arm_name], robot._ref_actuators_indexes_dict[grip_name]]
    if any(_range(ix) is None for ix in indexes):
        return "joint or actuator indexes that are not contiguous ranges"
    return None


def fast_control_for(env) -> "FastControl | None":
    """The fast control step of robosuite environment ``env``, or None where it does not apply."""
    try:
        return None if _unsupported(env) else FastControl(env)
    except (ImportError, AttributeError):  # another robosuite version: its own step
        return None


def _range(indexes) -> slice | None:
    """The slice of an index list that is a contiguous ascending range (None: it is not)."""
    ix = [int(i) for i in indexes]
    return slice(ix[0], ix[0] + len(ix)) if ix and ix == list(range(ix[0], ix[0] + len(ix))) else None


class FastControl:
    """``env.step(action)`` of a supported robosuite environment, minus what nobody reads (module docstring)."""

    def __init__(self, env):
        import mujoco
        from robosuite.utils.control_utils import nullspace_torques, opspace_matrices, orientation_error

        self._mj = mujoco
        self._opspace, self._nullspace, self._ori_error = opspace_matrices, nullspace_torques, orientation_error
        self.env = env
        self.model, self.data = env.sim.model._model, env.sim.data._data
        self.robot = env.robots[0]
        self._substeps = int(env.control_timestep / env.model_timestep)  # env.step's own loop count
        nv = self.model.nv
        self._jac = [np.zeros((3, nv)) for _ in range(4)]  # reference site jacp, jacr; arm base jacp, jacr
        self._composite = None
        self._bind()

    def _bind(self) -> None:
        """Take the robot's current controllers (robosuite builds new ones at every ``env.reset()``) and
        views of the MuJoCo arrays they read and write (mjData's buffers never move)."""
        why = _unsupported(self.env)
        if why is not None:
            raise RuntimeError(f"the robosuite environment changed under the fast control step: {why}")
        robot, sim, d = self.robot, self.env.sim, self.data
        self._composite = robot.composite_controller
        (arm, osc), (grip_name, grip) = self._composite.part_controllers.items()
        self.osc, self.grip = osc, grip
        ref = sim.model.site_name2id(osc.ref_name)
        base = sim.model.site_name2id(f"{osc.naming_prefix}{osc.part_name}_center")
        self._ref_site, self._base_site = ref, base
        self._ref_xpos, self._ref_xmat = d.site_xpos[ref], d.site_xmat[ref].reshape([3, 3])
        self._base_xpos, self._base_xmat = d.site_xpos[base], d.site_xmat[base].reshape([3, 3])
        self._qvel, self._qM = d.qvel, d.qM
        arm_v = _range(osc.qvel_index)
        self._arm_v = arm_v
        self._mass = np.zeros((self.model.nv, self.model.nv))
        self._arm_qpos, self._arm_qvel = d.qpos[_range(osc.qpos_index)], d.qvel[arm_v]
        self._arm_bias = d.qfrc_bias[arm_v]
        self._grip_qpos, self._grip_qvel = d.qpos[_range(grip.qpos_index)], d.qvel[_range(grip.qvel_index)]
        # the gains' slices that run_controller takes at every substep (fixed impedance: constants)
        self._kp_pos, self._kp_ori = np.array(osc.kp[0:3]), np.array(osc.kp[3:6])
        self._kd_pos, self._kd_ori = osc.kd[0:3], osc.kd[3:6]
        # FixedBaseRobot.control's clip to the actuators' control ranges (model constants)
        ctrlrange = sim.model.actuator_ctrlrange
        self._actuators = []
        for name in (arm, grip_name):
            idx = robot._ref_actuators_indexes_dict[name]
            self._actuators.append((d.ctrl[_range(idx)], ctrlrange[idx, 0], ctrlrange[idx, 1]))
        # SimpleGripController.run_controller's action scaling (constants of the controller)
        ctrl = np.stack([grip.actuator_min, grip.actuator_max], axis=-1)
        self._grip_bias = 0.5 * (ctrl[:, 1] + ctrl[:, 0])
        self._grip_weight = 0.5 * (ctrl[:, 1] - ctrl[:, 0])

    def step(self, action: np.ndarray) -> None:
        """One control step of ``action`` (robosuite's action vector), as ``env.step`` takes it."""
        env, mj, m, d = self.env, self._mj, self.model, self.data
        if env.done:
            raise ValueError("executing action in terminated episode")
        if self.robot.composite_controller is not self._composite:
            self._bind()
        env.timestep += 1
        for i in range(self._substeps):
            mj.mj_step1(m, d)
            if i == 0:
                env._pre_action(action, True)  # the action becomes the goal: robosuite's own code
            else:
                self._control()
            mj.mj_step2(m, d)
        env.cur_time += env.control_timestep
        env._post_action(action)

    def _control(self) -> None:
        """``FixedBaseRobot.control(action, policy_step=False)`` of robosuite, value for value."""
        mj, m, d, osc, grip = self._mj, self.model, self.data, self.osc, self.grip
        qvel, dot, multiply = self._qvel, np.dot, np.multiply
        jacp, jacr, base_jacp, base_jacr = self._jac

        # CompositeController.update_state(): the arm's origin (a world-frame OSC does not use it)
        osc.update_origin(self._base_xpos.copy(), self._base_xmat.copy())

        # OperationalSpaceController.run_controller() -> update() (lite physics: no forward pass)
        if osc.new_update:
            arm_v = self._arm_v
            mj.mj_jacSite(m, d, jacp, jacr, self._ref_site)  # mj_jac clears both outputs first
            osc.ref_pos[:] = self._ref_xpos
            osc.ref_ori_mat[:, :] = self._ref_xmat
            osc.ref_pos_vel[:] = dot(jacp, qvel)
            osc.ref_ori_vel[:] = dot(jacr, qvel)
            osc.J_pos[:, :] = jacp[:, arm_v]
            osc.J_ori[:, :] = jacr[:, arm_v]
            osc.J_full[:3], osc.J_full[3:] = osc.J_pos, osc.J_ori
            osc.joint_pos = self._arm_qpos.copy()
            osc.joint_vel = self._arm_qvel.copy()
            mass_matrix = self._mass
            mj.mj_fullM(m, mass_matrix, self._qM)  # writes every entry
            # robosuite's mass_matrix[idx, :][:, idx] comes out Fortran-ordered, and the compiled
            # kernels below take another code path (other rounding) for a C-ordered matrix
            osc.mass_matrix = mass_matrix[arm_v, arm_v].copy(order="F")
            osc.new_update = False
        ori_error = self._ori_error(osc.goal_ori, osc.ref_ori_mat)
        position_error = osc.goal_pos - osc.ref_pos
        mj.mj_jacSite(m, d, base_jacp, base_jacr, self._base_site)
        vel_pos_error = -(osc.ref_pos_vel - dot(base_jacp, qvel))
        desired_force = multiply(position_error, self._kp_pos) + multiply(vel_pos_error, self._kd_pos)
        vel_ori_error = -(osc.ref_ori_vel - dot(base_jacr, qvel))
        desired_torque = multiply(ori_error, self._kp_ori) + multiply(vel_ori_error, self._kd_ori)
        lambda_full, lambda_pos, lambda_ori, nullspace_matrix = self._opspace(
            osc.mass_matrix, osc.J_full, osc.J_pos, osc.J_ori)
        decoupled_wrench = np.concatenate([dot(lambda_pos, desired_force), dot(lambda_ori, desired_torque)])
        osc.torques = dot(osc.J_full.T, decoupled_wrench) + self._arm_bias
        osc.torques += self._nullspace(osc.mass_matrix, nullspace_matrix, osc.initial_joint, osc.joint_pos,
                                       osc.joint_vel)
        osc.new_update = True

        # SimpleGripController.run_controller() -> update()
        if grip.goal_qvel is None:
            grip.set_goal(np.zeros(grip.control_dim))
        if grip.new_update:
            grip.joint_pos = self._grip_qpos.copy()
            grip.joint_vel = self._grip_qvel.copy()
            grip.new_update = False
        grip.vels = self._grip_bias + self._grip_weight * np.array(grip.goal_qvel)
        grip.new_update = True

        # FixedBaseRobot.control(): clip to the actuators' ranges, write the controls
        (arm_ctrl, arm_low, arm_high), (grip_ctrl, grip_low, grip_high) = self._actuators
        arm_ctrl[:] = _clip(osc.torques, arm_low, arm_high)
        grip_ctrl[:] = _clip(grip.vels, grip_low, grip_high)
