"""robosuite throughput: plain MuJoCo step + render vs. the same work through the adapter.

Both functions build the suite scene with the same fast settings (soft resets, OSC at
10 Hz, collision-mesh robot, 64x64 single-sampled buffer, no shadows/reflections) and do
exactly the same simulator work per step: one ``env.step`` of the same action and one
RGB + segmentation render of one camera. ``raw_throughput`` drives robosuite and MuJoCo
directly; ``adapter_throughput`` goes through :class:`dill_cli.sim.suites.colour.SuiteEnv`
(action checks, detector update, label mapping, Frame objects). Their ratio is the
adapter's overhead.

    python benchmarks/bench_robosuite.py [n_steps]
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

_ACTION = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


def _suite_env(resolution: int):
    from dill_cli.sim.suites.colour import SuiteEnv, suite_camera

    return SuiteEnv(0, resolution=resolution, cameras={"view": suite_camera(40.0)})


def raw_throughput(n_steps: int, resolution: int = 64) -> float:
    """Frames/s of robosuite ``env.step`` + a direct MuJoCo RGB + segmentation render of one camera."""
    import mujoco

    adapter = _suite_env(resolution)  # only to build the identical scene and model edits
    env, model, data = adapter.env, adapter.model, adapter.data
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "dill_cam0")
    model.vis.global_.offwidth = model.vis.global_.offheight = resolution
    model.vis.quality.offsamples = 0
    gl = mujoco.GLContext(resolution, resolution)
    gl.make_current()
    ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
    mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
    scn = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
    for f in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX,
              mujoco.mjtRndFlag.mjRND_FOG, mujoco.mjtRndFlag.mjRND_HAZE):
        scn.flags[f] = 0
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[1] = 1
    opt.sitegroup[:] = 0
    mcam = mujoco.MjvCamera()
    mcam.type, mcam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cam
    pert, rect = mujoco.MjvPerturb(), mujoco.MjrRect(0, 0, resolution, resolution)
    rgb = np.empty((resolution, resolution, 3), np.uint8)
    ids = np.empty_like(rgb)
    adapter.reset(0)

    def render():
        mujoco.mjv_updateScene(model, data, opt, pert, mcam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        mujoco.mjr_render(rect, scn, ctx)
        mujoco.mjr_readPixels(rgb, None, rect, ctx)
        scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        mujoco.mjr_render(rect, scn, ctx)
        mujoco.mjr_readPixels(ids, None, rect, ctx)
        scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0

    render()  # warm-up
    t0 = time.perf_counter()
    for _ in range(n_steps):
        env.step(_ACTION)
        mujoco.mj_forward(model, data)  # make kinematics match qpos after robosuite's lite physics
        render()
    fps = n_steps / (time.perf_counter() - t0)
    ctx.free()
    gl.free()
    adapter.close()
    return fps


def adapter_throughput(n_steps: int, resolution: int = 64) -> float:
    """Frames/s of ``SuiteEnv.step`` + ``render()`` (one camera, RGB + semantic segmentation)."""
    adapter = _suite_env(resolution)
    adapter.reset(0)
    adapter.render()  # warm-up (creates the GL context)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        adapter.step(_ACTION)
        adapter.render()
    fps = n_steps / (time.perf_counter() - t0)
    adapter.close()
    return fps


def render_ms(n_frames: int = 200, resolution: int = 64) -> float:
    """Milliseconds per adapter frame (RGB + segmentation, one camera), no physics."""
    adapter = _suite_env(resolution)
    adapter.reset(0)
    adapter.render()
    t0 = time.perf_counter()
    for _ in range(n_frames):
        adapter.render()
    ms = (time.perf_counter() - t0) / n_frames * 1000
    adapter.close()
    return ms


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    raw, ada = raw_throughput(n), adapter_throughput(n)
    print(f"raw      {raw:6.1f} steps/s (step + rgb+seg render, 64x64)")
    print(f"adapter  {ada:6.1f} steps/s  overhead {100 * (raw / ada - 1):+.1f}%")
    print(f"render   {render_ms():6.2f} ms/frame (rgb+seg, 64x64)")
