"""The robosuite adapter: determinism, replay, segmentation, cameras, robosuite source tasks."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from dill_cli.sim.base import FIRST_OBJECT_LABEL, SEMANTIC_LABELS
from dill_cli.sim.robosuite import tasks as robosuite_tasks
from dill_cli.sim.suites import colour as suite


@pytest.fixture(scope="module")
def env():
    e = suite.SuiteEnv(0, resolution=48, cameras={"a": suite.suite_camera(10.0), "b": suite.suite_camera(70.0)})
    yield e
    e.close()


def test_same_seed_same_initial_state_and_images(env):
    env.reset(4)
    s1, f1 = env.get_state(), env.render()
    env.reset(9)
    assert not np.allclose(env.get_state(), s1)
    env.reset(4)
    np.testing.assert_array_equal(env.get_state(), s1)
    f2 = env.render()
    for cam in f1:
        np.testing.assert_array_equal(f1[cam].rgb, f2[cam].rgb)
        np.testing.assert_array_equal(f1[cam].seg, f2[cam].seg)


def test_frames_are_upright_uint8(env):
    env.reset(0)
    f = env.render(["a"])["a"]
    assert f.rgb.shape == (48, 48, 3) and f.rgb.dtype == np.uint8
    assert f.seg.shape == (48, 48) and f.seg.dtype == np.uint8
    # Upright: the table (label 2) fills the bottom row, background/wall is at the top.
    assert (f.seg[-1] == 2).mean() > 0.5
    assert (f.seg[0] == 2).mean() < 0.5


def test_set_state_replay_reproduces_images(env):
    env.reset(1)
    states, frames = [], []
    for t in range(6):
        states.append(env.get_state())
        frames.append(env.render())
        env.step(np.array([0.03, -0.02, -0.03, 0.0, 0.0, 0.1, 1.0 if t > 2 else -1.0]))
    env.reset(2)  # somewhere else entirely
    for s, f in zip(states[::-1], frames[::-1]):
        env.set_state(s)
        g = env.render()
        for cam in f:
            np.testing.assert_array_equal(f[cam].rgb, g[cam].rgb)
            np.testing.assert_array_equal(f[cam].seg, g[cam].seg)


def test_segmentation_has_table_robot_and_every_cube(env):
    env.reset(0)
    labels = env.segmentation_labels
    assert labels[2] == "table" and labels[3] == "robot" and labels[FIRST_OBJECT_LABEL] == "red_cube"
    assert set(SEMANTIC_LABELS) <= set(labels)
    for cam, f in env.render().items():
        ids = set(np.unique(f.seg).tolist())
        assert {2, 3} <= ids, cam
        assert set(range(FIRST_OBJECT_LABEL, FIRST_OBJECT_LABEL + 5)) <= ids, cam
        # The red cube's pixels really are red.
        red = f.rgb[f.seg == FIRST_OBJECT_LABEL].astype(int)
        assert (red[:, 0] > red[:, 1] + 40).mean() > 0.8


def test_set_camera_moves_the_view(env):
    env.reset(0)
    before = env.render(["a"])["a"].rgb
    env.set_camera("a", suite.suite_camera(40.0))
    moved = env.render(["a"])["a"].rgb
    env.set_camera("a", suite.suite_camera(10.0))
    back = env.render(["a"])["a"].rgb
    assert np.abs(before.astype(int) - moved).mean() > 5
    np.testing.assert_array_equal(before, back)
    env.set_camera("new", suite.suite_camera(25.0))
    assert "new" in env.cameras and env.render(["new"])["new"].rgb.shape == (48, 48, 3)
    del env.cameras["new"]


def test_action_convention_moves_the_tip_in_world_metres(env):
    env.reset(0)
    p0 = env.ee_pose()[0]
    for _ in range(8):
        env.step(np.array([0.0, 0.03, 0.0, 0.0, 0.0, 0.0, -1.0]))
    d = env.ee_pose()[0] - p0
    # OSC is a spring towards (achieved pose + delta): the tip covers ~40-60% of each delta per step.
    assert d[1] > 0.08 and abs(d[0]) < 0.02 and abs(d[2]) < 0.02


def test_proprio_and_privileged(env):
    env.reset(0)
    pro = env.proprio()
    assert pro.dtype == np.float32 and pro.shape == (15,)
    p = env.privileged()
    np.testing.assert_allclose(p["ee_pos"], env.ee_pose()[0])
    for c in suite.COLOUR_NAMES:
        assert p[f"{c}_cube_pos"][2] == pytest.approx(suite.TABLE_TOP_Z + suite.CUBE_HALF, abs=0.005)


@pytest.mark.sim
@pytest.mark.parametrize("task", robosuite_tasks.TASKS)
def test_robosuite_task_expert_succeeds_with_masks(task):
    src = robosuite_tasks.make_source(task)
    try:
        cams = {f"c{i}": src.camera_pose(az) for i, az in enumerate((0.0, 30.0, 60.0, 90.0))}
        rec = src.generate(3, cams, 32)
    finally:
        src.close()
    assert rec.success, task
    assert len(rec.cameras) == 4
    n_obj = len(rec.segmentation_labels) - FIRST_OBJECT_LABEL
    ids = set(np.unique(rec.cameras["c1"].seg).tolist())
    assert {2, 3} <= ids and set(range(FIRST_OBJECT_LABEL, FIRST_OBJECT_LABEL + n_obj)) <= ids


@pytest.mark.sim
def test_scene_build_is_reproducible_across_instances():
    """Two fresh Lift sources give the same episode for a seed (the cube size is drawn at build)."""
    from dill_cli.sim.registry import make_source

    recs = []
    for _ in range(2):
        src = make_source("robosuite/Lift")
        try:
            recs.append(src.generate(5, {"a": src.camera_pose(20.0)}, 16))
        finally:
            src.close()
    np.testing.assert_array_equal(recs[0].states, recs[1].states)
    np.testing.assert_array_equal(recs[0].cameras["a"].rgb, recs[1].cameras["a"].rgb)


# --- the fast control step (dill_cli.sim.robosuite.control) ------------------------------------------

def _physics(env) -> bytes:
    """Every simulator quantity a step leaves behind that the next step or a reading depends on, as bytes
    (bytes: -0.0 and 0.0 differ, as they would for a bit-identical computation)."""
    d = env.data
    return b"".join(np.ascontiguousarray(a).tobytes() for a in (
        env.get_state(), d.ctrl, d.act, d.qacc_warmstart, d.qacc, d.qfrc_actuator, d.xpos, d.xquat, d.site_xpos))


@pytest.mark.sim
@pytest.mark.parametrize("suite_name, task, seed", [("colour", 0, 1000), ("spatial", 4, 1001)])
def test_fast_control_is_robosuites_step_bit_for_bit(suite_name, task, seed):
    """A whole expert pick (gripper closing on a cube, contacts, a lift) with noise on its actions, stepped
    through robosuite's own env.step and through the fast control step: identical after every step."""
    from dill_cli.interface import Observation, RecedingHorizon
    from dill_cli.sim.suites import get_suite

    s = get_suite(suite_name)
    env = s.make_env(task, cameras={})
    try:
        assert env.use_fast_control(True), "the suites' robosuite configuration is the one the fast path covers"
        rng = np.random.default_rng(0)
        runs = {}
        for fast in (False, True):
            env.use_fast_control(fast)
            env.reset(seed)
            ctl = RecedingHorizon(s.make_expert(), 1)
            ctl.reset()
            actions, trace = (runs[False][0] if fast else []), []
            for t in range(45):
                if not fast:
                    a = ctl.act(Observation({}, env.proprio(), env.privileged()), env.instruction).astype(np.float64)
                    actions.append(a + rng.normal(0.0, 0.01, 7) * (t % 3 == 0))
                env.step(actions[t])
                trace.append(_physics(env))
            runs[fast] = (actions, trace, env.outcome())
        assert runs[False][2].stage in ("completed", "lifted")  # the episode really grasped and lifted
        for t, (a, b) in enumerate(zip(runs[False][1], runs[True][1])):
            assert a == b, f"step {t}"
        assert runs[False][2] == runs[True][2]
    finally:
        env.close()


def test_render_without_segmentation_is_the_same_rgb(env):
    env.reset(5)
    env.step(np.array([0.02, 0.01, -0.02, 0.0, 0.0, 0.1, 1.0]))
    full = env.render()
    rgb_only = env.render(segmentation=False)
    again = env.render()
    for cam in full:
        np.testing.assert_array_equal(rgb_only[cam].rgb, full[cam].rgb)
        assert rgb_only[cam].seg.shape == full[cam].seg.shape and not rgb_only[cam].seg.any()
        np.testing.assert_array_equal(again[cam].seg, full[cam].seg)  # skipping a pass leaves no trace
    obs = env.observe(())
    assert obs.frames == {} and obs.proprio.shape == (15,) and "ee_pos" in obs.privileged
