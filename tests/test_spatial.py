"""The spatial suite: task table, layouts and initial states, the went-for detector, experts, calibration."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from dill_cli.eval.calibration import Hesitator, ViewFollower
from dill_cli.interface import Observation, RecedingHorizon
from dill_cli.sim.suites import spatial
from dill_cli.sim.suites import get_suite

Z = spatial.TABLE_TOP_Z
REST = Z + spatial.CUBE_HALF


# --- tasks, layouts, initial states ----------------------------------------------------------------
def test_task_table_groups_sit_on_opposite_halves():
    assert [t.index for t in spatial.SUITE_TASKS] == list(range(10))
    assert all(spatial.SUITE_TASKS[k].place[1] > 0.05 for k in spatial.TASK_L)
    assert all(spatial.SUITE_TASKS[k].place[1] < -0.05 for k in spatial.TASK_R)
    instructions = [t.instruction for t in spatial.SUITE_TASKS]
    assert len(set(instructions)) == 10 and all(i.endswith("place it on the plate") for i in instructions)
    for k in range(10):  # mirror pairs, and the distractor on the other half
        p = spatial.paired_task(k)
        assert spatial.paired_task(p) == k
        assert np.allclose(spatial.SUITE_TASKS[k].place, np.array(spatial.SUITE_TASKS[p].place) * [1, -1])
        assert (spatial.distractor_of(k) in spatial.TASK_L) != (k in spatial.TASK_L)


def test_every_task_has_its_own_layout():
    layouts = {frozenset([spatial.SUITE_TASKS[k].place, spatial.SUITE_TASKS[spatial.distractor_of(k)].place])
               for k in range(10)}
    assert len(layouts) == 10


def test_initial_states_are_fixed_jittered_and_train_eval_disjoint():
    for k in (0, 7):
        train = np.stack([spatial.initial_state(k, s) for s in spatial.TRAIN_SEEDS])
        evals = np.stack([spatial.initial_state(k, s) for s in spatial.EVAL_SEEDS])
        np.testing.assert_array_equal(train, np.stack([spatial.initial_state(k, s) for s in spatial.TRAIN_SEEDS]))
        assert len(train) == len(evals) == 50
        assert not set(map(bytes, train)) & set(map(bytes, evals))
        nominal = np.array([spatial.SUITE_TASKS[k].place, spatial.SUITE_TASKS[spatial.distractor_of(k)].place])
        off = np.concatenate([train, evals])[:, :, :2] - nominal
        assert np.abs(off).max() <= spatial.JITTER and np.abs(off).max() > spatial.JITTER / 2
        assert np.abs(np.concatenate([train, evals])[:, :, 2]).max() <= spatial.MAX_YAW
    assert {spatial.train_seed(e, a) for e in range(50) for a in range(3)} <= set(spatial.TRAIN_SEEDS)
    assert spatial.eval_seed(0, 0) == spatial.eval_seed(0, 9) != spatial.eval_seed(0, 10)


def test_random_layouts_spread_the_target_keep_clear_of_avoided_places_and_are_pure():
    layout = spatial.RandomLayout(0.08, avoid=(0, 4))
    for k in (1, 3, 6):  # blue_behind, blue_edge (next to the avoided blue_front), yellow_front
        place = np.asarray(spatial.SUITE_TASKS[k].place)
        states = np.stack([spatial.initial_state(k, s, layout) for s in range(200)])
        np.testing.assert_array_equal(states, np.stack([spatial.random_initial_state(k, s, layout) for s in range(200)]))
        target, other = states[:, 0, :2], states[:, 1, :2]
        off = np.linalg.norm(target - place, axis=1)
        assert off.max() <= 0.08 and off.max() > 0.06  # the whole disc, far beyond the fixed layouts' jitter
        for a in layout.avoid:
            assert np.linalg.norm(target - np.asarray(spatial.SUITE_TASKS[a].place), axis=1).min() >= spatial.AVOID_MARGIN
        assert np.linalg.norm(target - spatial.PLATE_XY, axis=1).min() >= spatial.PLATE_CLEARANCE
        assert np.linalg.norm(other - place, axis=1).min() > layout.target_radius  # the expert finds one cube only
        assert np.linalg.norm(other - target, axis=1).min() >= spatial.CUBE_CLEARANCE
    assert not np.array_equal(spatial.initial_state(1, 3, layout), spatial.initial_state(1, 3))
    with pytest.raises(ValueError, match="spread"):
        spatial.RandomLayout(0.0)


# --- the detector on synthetic state sequences -----------------------------------------------------
def _state(tip, cube1, cube2):
    return {"ee_pos": np.asarray(tip, float), "cube_1_pos": np.asarray(cube1, float),
            "cube_2_pos": np.asarray(cube2, float), "table_z": np.array([Z])}


def _detect(task, steps):
    return spatial.episode_outcome(task, steps)


TASK = 1  # blue_behind; its layout's second cube is at distractor_of(1)
P1 = np.array(spatial.SUITE_TASKS[TASK].place)
P2 = np.array(spatial.SUITE_TASKS[spatial.distractor_of(TASK)].place)
C1, C2 = np.r_[P1, REST], np.r_[P2, REST]
PLATE = np.r_[spatial.PLATE_XY, Z + 2 * spatial.PLATE_HALF + spatial.CUBE_HALF]


def _descend(xy, z_from, z_to, n, cube1=C1, cube2=C2):
    return [_state(np.r_[xy, z], cube1, cube2) for z in np.linspace(z_from, z_to, n)]


def test_slow_descent_then_lift_and_place_is_completed():
    steps = _descend(P1, Z + 0.3, Z + 0.02, 30)  # slow: 30 steps down to grasp height
    steps += [_state(np.r_[P1, Z + 0.02 + h], C1 + [0, 0, h], C2) for h in np.linspace(0, 0.12, 8)]
    steps += [_state(PLATE + [0, 0, 0.0], PLATE, C2)] * 3
    o = _detect(TASK, steps)
    assert (o.executed, o.went_for, o.stage) == (TASK, TASK, "completed")


def test_slow_descent_without_lift_is_a_grasp_not_a_completion():
    o = _detect(TASK, _descend(P1, Z + 0.3, Z + 0.02, 30) + [_state(np.r_[P1, Z + 0.02], C1, C2)] * 5)
    assert (o.executed, o.went_for, o.stage) == (None, TASK, "grasped")


def test_two_cubes_touched_the_lifted_one_wins():
    steps = _descend(P2, Z + 0.2, Z + 0.02, 10)  # grasp at the distractor first ...
    steps += _descend(P1, Z + 0.2, Z + 0.02, 10)  # ... then at the target, and lift it
    steps += [_state(np.r_[P1, Z + 0.02 + h], C1 + [0, 0, h], C2) for h in np.linspace(0, 0.1, 6)]
    o = _detect(TASK, steps)
    assert (o.went_for, o.stage) == (TASK, "lifted")


def test_hover_then_lift_the_distractor_went_for_its_task():
    steps = [_state(np.r_[P1, Z + 0.12], C1, C2)] * 10  # hovers over the target, never descends
    steps += _descend(P2, Z + 0.12, Z + 0.02, 6)
    steps += [_state(np.r_[P2, Z + 0.02 + h], C1, C2 + [0, 0, h]) for h in np.linspace(0, 0.1, 6)]
    o = _detect(TASK, steps)
    assert (o.executed, o.went_for, o.stage) == (None, spatial.distractor_of(TASK), "lifted")


def test_a_nudged_cube_is_no_commitment():
    steps = [_state(np.r_[P1 + [0.05, 0], Z + 0.07], C1 + [0.015 * i / 10, 0, 0], C2) for i in range(10)]
    o = _detect(TASK, steps)
    assert o.went_for is None and o.stage == "approached" and o.approached == TASK


def test_a_grasp_at_an_empty_place_is_went_for_that_task():
    empty = spatial.paired_task(TASK)
    steps = _descend(spatial.SUITE_TASKS[empty].place, Z + 0.25, Z + 0.02, 12)
    steps += [_state(np.r_[spatial.SUITE_TASKS[empty].place, Z + 0.02 + h], C1, C2) for h in np.linspace(0, 0.1, 5)]
    o = _detect(TASK, steps)
    assert (o.executed, o.went_for, o.stage) == (None, empty, "grasped")


def test_freezing_high_is_nothing():
    o = _detect(TASK, [_state([-0.1, 0.0, Z + 0.3], C1, C2)] * 20)
    assert (o.executed, o.went_for, o.stage, o.approached) == (None, None, "none", None)


# --- the simulator ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def env():
    e = spatial.make_env(0, cameras={})
    yield e
    e.close()


def _run(env, policy, seed, azimuth=None):
    ctl = RecedingHorizon(policy, 1)
    ctl.reset()
    env.reset(seed)
    for _ in range(spatial.MAX_STEPS["place"]):
        p = env.privileged()
        if azimuth is not None:
            p["camera_azimuth"] = np.array([azimuth])
        env.step(ctl.act(Observation({}, env.proprio(), p), env.instruction))
        if env.success():
            break
    return env.outcome()


@pytest.mark.parametrize("task", [0, 9])
def test_expert_places_the_commanded_cube(env, task):
    env.set_task(task)
    env.reset(spatial.EVAL_SEEDS[3])
    start = env.privileged()["cube_1_pos"][:2]
    assert np.linalg.norm(start - spatial.SUITE_TASKS[task].place) <= spatial.JITTER * np.sqrt(2) + 1e-9
    o = _run(env, spatial.make_expert(), spatial.EVAL_SEEDS[3])
    assert env.success() and (o.executed, o.went_for, o.stage) == (task, task, "completed")


def test_view_follower_grasps_at_the_empty_paired_place(env):
    env.set_task(2)  # a Task-R task seen at a left view
    o = _run(env, ViewFollower([10, 25], [55, 70], "spatial"), spatial.EVAL_SEEDS[0], azimuth=10.0)
    assert not env.success()
    assert o.went_for == spatial.paired_task(2) and o.stage == "grasped"


def test_hesitator_commits_to_nothing(env):
    env.set_task(4)
    o = _run(env, Hesitator(), spatial.EVAL_SEEDS[1])
    assert o.went_for is None and o.stage in ("none", "approached")


def test_the_expert_completes_a_random_layout_whose_target_is_far_from_its_place():
    layout, k = spatial.RandomLayout(0.08, avoid=(0, 4)), spatial.task_by_name("yellow_between").index
    seed = next(s for s in range(100)  # a target the fixed layouts' 5 cm look-up would miss
                if np.linalg.norm(spatial.initial_state(k, s, layout)[0, :2] - spatial.SUITE_TASKS[k].place) > 0.06)
    src = get_suite("spatial").module.make_source("yellow_between")
    src.layout = layout
    try:
        rec = src.generate(seed, {"main": src.camera_pose(40.0)}, 32)
    finally:
        src.close()
    assert rec.success and rec.attrs["executed_task"] == k and rec.attrs["layout_spread"] == 0.08


def test_source_records_a_demo_from_a_training_initial_state():
    src = get_suite("spatial").module.make_source("yellow_edge")
    try:
        rec = src.generate(spatial.TRAIN_SEEDS[4], {"main": src.camera_pose(60.0)}, 32)
    finally:
        src.close()
    assert rec.success and rec.attrs["executed_task"] == 7 and rec.attrs["task_index"] == 7
    labels = set(rec.segmentation_labels.values())
    assert {"cube_1", "cube_2", "plate", "blue_box", "yellow_box"} <= labels
    seg = rec.cameras["main"].seg[0]
    assert len(np.unique(seg)) >= 7  # both cubes, plate and boxes are visible at 32 px
