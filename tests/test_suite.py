"""The benchmark suite: experts, the executed-task detector, layout determinism."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from dill_cli.interface import Observation, RecedingHorizon
from dill_cli.sim.suites import colour as suite
from dill_cli.sim.experts import SuiteExpert, parse_instruction


@pytest.fixture(scope="module")
def env():
    e = suite.SuiteEnv(0, cameras={})  # no cameras: these tests only need the state
    yield e
    e.close()


def _rollout(env, seed: int, instruction: str, max_steps: int) -> None:
    """Run the expert for ``instruction`` in ``env`` (whatever task ``env`` is commanded)."""
    ctl = RecedingHorizon(SuiteExpert(), replan_every=1)
    ctl.reset()
    env.reset(seed)
    for _ in range(max_steps):
        env.step(ctl.act(Observation({}, env.proprio(), env.privileged()), instruction))
        if env.executed_task() is not None:
            break


def test_task_table():
    assert [t.index for t in suite.SUITE_TASKS] == list(range(10))
    assert suite.TASKS[0] == "pick_red" and suite.TASKS[5] == "point_red" and suite.TASKS[9] == "point_purple"
    assert sorted(suite.TASK_L + suite.TASK_R) == list(range(10))
    assert parse_instruction("pick up the blue cube") == ("pick", ["blue"])
    assert parse_instruction("point at the yellow cube") == ("point", ["yellow"])
    assert parse_instruction("stack the red cube on the green cube") == ("stack", ["red", "green"])


def test_layout_is_pure_and_separated():
    a, b = suite.cube_layout(7), suite.cube_layout(7)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, suite.cube_layout(8))
    for seed in range(50):
        xy = suite.cube_layout(seed)[:, :2]
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(5)
        assert d.min() >= suite.MIN_SEPARATION


@pytest.mark.parametrize("task", range(10))
def test_expert_solves_every_task(env, task):
    env.set_task(task)
    for seed in (11, 12):
        _rollout(env, seed, env.instruction, suite.MAX_STEPS[suite.SUITE_TASKS[task].verb])
        assert env.success(), f"{env.task.name} seed {seed}: executed {env.executed_task()}"


@pytest.mark.parametrize("commanded,done", [(0, 3), (7, 1), (2, 9)])
def test_detector_reports_the_task_actually_executed(env, commanded, done):
    env.set_task(commanded)
    wrong = suite.SUITE_TASKS[done]
    _rollout(env, 21, wrong.instruction, suite.MAX_STEPS[wrong.verb])
    assert env.executed_task() == done
    assert not env.success()


def test_hovering_between_cubes_executes_nothing(env):
    env.set_task(5)
    env.reset(3)
    p = env.privileged()
    pos = np.stack([p[f"{c}_cube_pos"] for c in suite.COLOUR_NAMES])
    d = np.linalg.norm(pos[:, None, :2] - pos[None, :, :2], axis=-1) + 9 * np.eye(5)
    i, j = np.unravel_index(np.argmin(d), d.shape)
    goal = (pos[i] + pos[j]) / 2 + np.array([0, 0, suite.CUBE_HALF + 0.03])
    for _ in range(25):
        delta = np.clip(1.5 * (goal - env.privileged()["ee_pos"]), -0.05, 0.05)
        env.step(np.concatenate([delta, np.zeros(3), [1.0]]))
    assert np.linalg.norm(env.privileged()["ee_pos"] - goal) < 0.02  # it did hover there
    assert env.executed_task() is None and not env.success()


@pytest.mark.sim
def test_source_generates_a_successful_recorded_episode():
    src = suite.make_source("point_green")
    try:
        rec = src.generate(5, {"front": src.camera_pose(40.0)}, 32)
    finally:
        src.close()
    assert rec.success and rec.attrs["executed_task"] == 6 and rec.attrs["task_index"] == 6
    assert rec.cameras["front"].rgb.shape[1:] == (32, 32, 3)
    assert rec.num_steps < suite.MAX_STEPS["point"]


# --- the whole-episode decision on synthetic state sequences -----------------------------------------
def _colour_state(tip, moved: dict | None = None):
    """Privileged state: cubes on a row at y = 0.1 * i - 0.2, ``moved`` colour -> new position."""
    p = {"ee_pos": np.asarray(tip, float)}
    for i, c in enumerate(suite.COLOUR_NAMES):
        p[f"{c}_cube_pos"] = np.array([0.0, 0.1 * i - 0.2, suite.TABLE_TOP_Z + suite.CUBE_HALF])
    for c, pos in (moved or {}).items():
        p[f"{c}_cube_pos"] = np.asarray(pos, float)
    return p


def _cube(c):
    return _colour_state([0, 0, 2])[f"{c}_cube_pos"]


def test_a_slow_pick_passing_the_pointing_band_is_a_pick_not_a_point():
    red = _cube("red")
    top = red[2] + suite.CUBE_HALF
    steps = [_colour_state(red + [0, 0, suite.CUBE_HALF + 0.03])] * 8  # lingers in the pointing band
    steps += [_colour_state([red[0], red[1], z]) for z in np.linspace(top + 0.03, red[2], 10)]
    steps += [_colour_state([red[0], red[1], red[2] + h], {"red": red + [0, 0, h]}) for h in np.linspace(0, 0.1, 8)]
    o = suite.episode_outcome(steps)
    assert (o.executed, o.went_for, o.stage) == (0, 0, "completed")  # pick_red, although a point latched first


def test_a_pick_still_in_progress_is_never_a_point():
    blue = _cube("blue")
    steps = [_colour_state(blue + [0, 0, suite.CUBE_HALF + 0.03])] * 8
    steps += [_colour_state([blue[0], blue[1], z]) for z in np.linspace(blue[2] + 0.05, blue[2], 6)]
    o = suite.episode_outcome(steps)  # the episode ends with the fingers around the cube, not yet lifted
    assert o.executed is None and (o.went_for, o.stage) == (2, "grasped")


def test_a_held_point_is_a_point():
    green = _cube("green")
    o = suite.episode_outcome([_colour_state(green + [0, 0, suite.CUBE_HALF + 0.03])] * 8)
    assert (o.executed, o.went_for, o.stage) == (6, 6, "completed")


def test_two_cubes_lifted_is_no_pick():
    red, green = _cube("red"), _cube("green")
    steps = [_colour_state(red + [0, 0, 0.1], {"red": red + [0, 0, 0.08], "green": green + [0, 0, 0.08]})] * 3
    o = suite.episode_outcome(steps)
    assert o.executed is None
