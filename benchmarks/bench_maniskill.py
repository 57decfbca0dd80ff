"""Adapter overhead on ManiSkill3: plain env vs :class:`ManiSkillAdapter`, same simulator work.

Both run PickCube-v1 on the CPU backend, the ``pd_ee_target_delta_pose`` controller, one
square camera at the same pose and field of view with the ``minimal`` shader, and
per step: one control step, one render, one read-back of RGB and segmentation ids to
numpy. The plain version lets ManiSkill render its own sensor through
``obs_mode="rgb+segmentation"``; the adapter steps with ``obs_mode="none"`` and renders
its own camera in ``render()``. Shader compilation (first render) is excluded.

    python benchmarks/bench_maniskill.py 100
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from dill_cli.sim.maniskill.adapter import EE_CONTROL_MODE, ManiSkillAdapter, make_env, sapien_camera_pose
from dill_cli.sim.maniskill.tasks import make_source

TASK = "PickCube-v1"
WARMUP = 3


def _camera():
    return make_source(TASK).camera_pose(30.0)


def _action(i: int) -> np.ndarray:
    """A small back-and-forth motion, the same native action for both runs."""
    return np.array([0.05 * math.sin(i / 5.0), 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], dtype=np.float32)


def raw_throughput(n_steps: int, resolution: int = 64) -> float:
    """Frames/s of plain ManiSkill: ``env.step`` with one rgb+segmentation sensor, to numpy."""
    pose = _camera()
    env = make_env(TASK, EE_CONTROL_MODE, obs_mode="rgb+segmentation",
                   sensor_configs=dict(base_camera=dict(pose=sapien_camera_pose(pose), width=resolution,
                                                        height=resolution, fov=math.radians(pose.fovy))))
    try:
        env.reset(seed=0)
        for i in range(WARMUP):
            env.step(_action(i))
        start = time.perf_counter()
        for i in range(n_steps):
            obs = env.step(_action(i))[0]
            cam = obs["sensor_data"]["base_camera"]
            rgb, seg = cam["rgb"][0].numpy(), cam["segmentation"][0, ..., 0].numpy()
        elapsed = time.perf_counter() - start
        assert rgb.shape == (resolution, resolution, 3) and seg.shape == (resolution, resolution)
    finally:
        env.close()
    return n_steps / elapsed


def adapter_throughput(n_steps: int, resolution: int = 64) -> float:
    """Frames/s of the same work through the adapter: ``step(action)`` + ``render()``."""
    adapter = ManiSkillAdapter(TASK, "benchmark", resolution, {"cam": _camera()})
    try:
        adapter.reset(0)
        # the same native action as raw_throughput: common = world delta in metres, gripper negated
        scale = adapter._pos_scale

        def common(i: int) -> np.ndarray:
            a = _action(i).astype(np.float64)
            return np.array([a[0] * scale, a[1] * scale, a[2] * scale, 0.0, 0.0, 0.0, -a[6]])

        for i in range(WARMUP):
            adapter.step(common(i))
            adapter.render()
        start = time.perf_counter()
        for i in range(n_steps):
            adapter.step(common(i))
            frame = adapter.render()["cam"]
        elapsed = time.perf_counter() - start
        assert frame.rgb.shape == (resolution, resolution, 3)
    finally:
        adapter.close()
    return n_steps / elapsed


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    res = int(sys.argv[2]) if len(sys.argv) > 2 else 64
    raw = raw_throughput(n, res)
    ada = adapter_throughput(n, res)
    print(f"{TASK} {res}x{res}, one rgb+segmentation camera, {n} steps")
    print(f"  plain ManiSkill : {raw:6.1f} frames/s")
    print(f"  dill adapter    : {ada:6.1f} frames/s  (overhead {100 * (1 - ada / raw):+.1f}%)")
