"""A smoke `dill collect` through the real simulators, and the collection's invariants."""

import json

import numpy as np
import pytest
from conftest import SMOKE

from dill_cli.config import load_section
from dill_cli.data.collect import episode_seed, plan_jobs, run_job
from dill_cli.data.store import EpisodeStore
from dill_cli.sim.suites import colour as suite

def test_plan_is_deterministic_and_confounded():
    cfg = load_section("collect", SMOKE, ["collect.confounded.episodes_per_task=3"])
    jobs = plan_jobs(cfg, "confounded")
    assert jobs == plan_jobs(cfg, "confounded")
    assert len(jobs) == 3 * len(suite.SUITE_TASKS)
    for j in jobs:
        (az,) = j.azimuths
        lo, hi = (10, 25) if j.task_pos in suite.TASK_L else (55, 70)
        assert lo <= az <= hi
    assert len({j.azimuths for j in jobs}) > 3  # views vary within a range
    assert {j.azimuths for j in plan_jobs(cfg, "original")} == {(40.0,)}


def test_confounded_plan_on_a_task_subset_is_the_full_plans_episodes():
    """collect.confounded.tasks keeps those tasks' jobs, unchanged (same views, same initial states)."""
    sets = ["collect.suite=spatial", "collect.confounded.episodes_per_task=3"]
    subset = ["collect.confounded.tasks=[0,4]", "evaluate.shortcut.tasks=[0,4]"]  # the protocol's subset too
    full = plan_jobs(load_section("collect", SMOKE, sets), "confounded")
    sub = plan_jobs(load_section("collect", SMOKE, [*sets, *subset]), "confounded")
    assert sub == [j for j in full if j.task_pos in (0, 4)] and len(sub) == 6
    orig = plan_jobs(load_section("collect", SMOKE, [*sets, *subset]), "original")
    assert len({j.task_pos for j in orig}) == 10  # the subset is the confounded split's only


def test_original_plan_on_a_task_subset_is_the_full_plans_episodes():
    """collect.original.tasks keeps those tasks' jobs at the nominal view, unchanged."""
    sets = ["collect.suite=spatial", "collect.original.episodes_per_task=3"]
    subset = ["collect.original.tasks=[0,4]", "evaluate.robustness.tasks=[0,4]"]
    full = plan_jobs(load_section("collect", SMOKE, sets), "original")
    sub = plan_jobs(load_section("collect", SMOKE, [*sets, *subset]), "original")
    assert sub == [j for j in full if j.task_pos in (0, 4)] and len(sub) == 6
    assert {j.azimuths for j in sub} == {(40.0,)}


def test_colour_view_plan_red_left_blue_right_on_the_colour_suite():
    cfg = load_section("collect", SMOKE, ["collect.colour_view.episodes_per_task=5", "collect.suite=spatial"])
    jobs = plan_jobs(cfg, "colour_view")
    assert jobs == plan_jobs(cfg, "colour_view") and len(jobs) == 4 * 5
    assert [j.source for j in jobs[::5]] == ["suite/pick_red", "suite/pick_blue", "suite/point_red", "suite/point_blue"]
    for j in jobs:
        (az,) = j.azimuths
        assert (10 <= az <= 25) if j.task_pos in (0, 5) else (55 <= az <= 70)
        assert j.split == "colour_view" and j.fixed_seeds is None  # the colour suite's hashed seeds
    assert len({j.azimuths for j in jobs}) > 4
    assert episode_seed(0, "colour_view", 0, 0, 0) not in {episode_seed(0, s, 0, 0, 0) for s in ("confounded", "original")}


def test_seeds_differ_per_coordinate():
    seeds = {episode_seed(0, s, t, e, a) for s in ("source", "confounded") for t in range(3) for e in range(3) for a in range(2)}
    assert len(seeds) == 2 * 3 * 3 * 2


@pytest.mark.sim
def test_run_job_is_reproducible():
    cfg = load_section("collect", SMOKE)
    job = plan_jobs(cfg, "confounded")[0]
    a, b = run_job(job), run_job(job)
    assert a.record is not None and a.record.success
    np.testing.assert_array_equal(a.record.actions, b.record.actions)
    np.testing.assert_array_equal(a.record.cameras["main"].rgb, b.record.cameras["main"].rgb)


def test_smoke_collect_writes_valid_splits(smoke_collect):
    out, r = smoke_collect
    assert "dill collect" in r.stdout and "expert success" in r.stdout
    with EpisodeStore(out / "source.h5") as s:
        assert len(s) == 4 and {i.simulator for i in s.infos} == {"maniskill", "robosuite"}
        for info in s.infos:
            assert info.success and info.cameras == ("az000", "az090")
            rgb, seg = s.frames(info.index, "az090")
            assert rgb.shape[1:] == (32, 32, 3) and rgb.dtype == np.uint8 and seg.shape == rgb.shape[:3]
    with EpisodeStore(out / "confounded.h5") as s:
        assert len(s) == len(suite.SUITE_TASKS)
        for info in s.infos:
            k = info.extra["task_index"]
            assert info.success and info.extra["executed_task"] == k
            assert (10 <= info.view_azimuth <= 25) if k in suite.TASK_L else (55 <= info.view_azimuth <= 70)
    with EpisodeStore(out / "original.h5") as s:
        assert {i.view_azimuth for i in s.infos} == {40.0}
    metrics = json.loads((out / "reports" / "collect" / "source.json").read_text())
    assert metrics["episodes"] == 4 and 0 < metrics["expert_success_rate"] <= 1


@pytest.mark.sim
@pytest.mark.parametrize("name", ["suite/pick_red", "maniskill/PickCube-v1", "robosuite/Lift"])
def test_render_states_reproduces_recorded_frames(name):
    """Re-rendering stored states from the recording camera gives the recorded images back,
    and another camera gives a different view of the same states."""
    from dill_cli.sim.registry import make_source

    src = make_source(name)
    try:
        cams = {"a": src.camera_pose(20.0)}
        rec = src.generate(7, cams, 32)
        tracks = src.render_states(rec.states, cams, 32)
        np.testing.assert_array_equal(tracks["a"].rgb, rec.cameras["a"].rgb)
        np.testing.assert_array_equal(tracks["a"].seg, rec.cameras["a"].seg)
        other = src.render_states(rec.states[:3], {"b": src.camera_pose(70.0, roll=5.0)}, 32)
        assert other["b"].rgb.shape == (3, 32, 32, 3)
        assert not np.array_equal(other["b"].rgb, rec.cameras["a"].rgb[:3])
    finally:
        src.close()


def test_suite_probe_plan_sees_each_protocol_task_at_both_training_views():
    cfg = load_section("collect", "params.yaml")
    jobs = plan_jobs(cfg, "suite_probe")
    assert {j.source for j in jobs} == {"spatial/blue_front", "spatial/yellow_behind"}  # confounded.tasks [0, 4]
    assert len(jobs) == 2 * cfg.suite_probe.episodes_per_task
    assert all(j.camera_names == ("left", "right") and j.azimuths == (10.0, 70.0) for j in jobs)
    assert all(j.fixed_seeds is None for j in jobs)  # hashed seeds: not the 50 training initial states


def test_source_suite_part_never_holds_the_protocols_tasks():
    from dill_cli.errors import ConfigError

    sets = ["collect.source.suite_tasks=[1,2,3,5,6,7,8,9]", "collect.source.suite_episodes_per_task=2"]
    cfg = load_section("collect", "params.yaml", sets)
    jobs = plan_jobs(cfg, "source")
    suite = [j for j in jobs if j.source.startswith("spatial/")]
    assert len(suite) == 16 and len(jobs) == 16 + len(cfg.source.tasks) * cfg.source.episodes_per_task
    assert all(j.camera_names == jobs[0].camera_names for j in jobs)  # one camera set for every source episode
    assert len({j.task_pos for j in suite}) == 8  # every task its own seeds
    with pytest.raises(ConfigError, match="protocol's tasks"):
        load_section("collect", "params.yaml", ["collect.source.suite_tasks=[0,1]"])
    many = load_section("collect", "params.yaml", ["collect.source.azimuths=[0,20,40,60,80,100,120,140,160]"])
    with pytest.raises(ConfigError, match="at most 8"):  # before any simulator starts (it was a traceback)
        plan_jobs(many, "source")
    named = load_section("collect", "params.yaml", ["collect.source.tasks=[spatial/yellow_behind]"])
    with pytest.raises(ConfigError, match="yellow_behind"):
        plan_jobs(named, "source")


def test_source_task_episodes_counts_named_tasks_and_refuses_the_colour_view_protocol():
    """collect.source.task_episodes gives named source tasks their own episode count (the colour suite's
    other tabletop tasks); the colour-view protocol's tasks never enter the encoder's source."""
    from dill_cli.errors import ConfigError

    tasks = "[maniskill/PickCube-v1,suite/pick_green,suite/point_purple]"
    cfg = load_section("collect", "params.yaml", [f"collect.source.tasks={tasks}",
                                                   "collect.source.task_episodes={suite/pick_green: 3}"])
    jobs = plan_jobs(cfg, "source")
    per = {s: sum(j.source == s for j in jobs) for s in cfg.source.tasks}
    assert per == {"maniskill/PickCube-v1": cfg.source.episodes_per_task, "suite/pick_green": 3,
                   "suite/point_purple": cfg.source.episodes_per_task}
    assert len({(j.task_pos, j.episode) for j in jobs}) == len(jobs)  # every episode its own seed
    with pytest.raises(ConfigError, match="not in collect.source.tasks"):
        load_section("collect", "params.yaml", ["collect.source.task_episodes={suite/pick_green: 3}"])
    with pytest.raises(ConfigError, match="int >= 1"):
        load_section("collect", "params.yaml", [f"collect.source.tasks={tasks}",
                                                 "collect.source.task_episodes={suite/pick_green: 0}"])
    held = load_section("collect", "params.yaml", ["collect.source.tasks=[suite/pick_green,suite/point_blue]"])
    with pytest.raises(ConfigError, match="point_blue, a task of the colour-view protocol"):
        plan_jobs(held, "source")


def test_source_random_layouts_follow_the_fixed_ones_with_seeds_of_their_own_and_avoid_the_protocol():
    from dill_cli.errors import ConfigError
    from dill_cli.sim.suites.spatial import RandomLayout

    sets = ["collect.source.suite_tasks=[1,2,3,5,6,7,8,9]", "collect.source.suite_episodes_per_task=2",
            "collect.source.suite_random_layouts=3", "collect.source.suite_layout_spread=0.06"]
    jobs = [j for j in plan_jobs(load_section("collect", "params.yaml", sets), "source") if j.source.startswith("spatial/")]
    fixed, rand = jobs[:16], jobs[16:]
    assert len(rand) == 24 and all(j.layout is None for j in fixed)
    assert {j.layout for j in rand} == {RandomLayout(0.06, (0, 4))}  # clear of the protocol's tasks 0 and 4
    assert not {j.task_pos for j in fixed} & {j.task_pos for j in rand}  # other seeds than the fixed episodes'
    for bad, match in ((["collect.source.suite_random_layouts=-1"], ">= 0"),
                       (["collect.source.suite_layout_spread=0.3"], r"\(0, 0.15\]"),
                       (["collect.suite=colour", "collect.source.suite_random_layouts=2"], "collect.suite=spatial")):
        with pytest.raises(ConfigError, match=match):
            load_section("collect", "params.yaml", bad)
