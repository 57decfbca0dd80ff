"""``dill evaluate``: statistics, fixed plans, calibration policies, perturbations, videos, CLI errors."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from conftest import SMOKE, run_dill
from dill_cli.config import load_section
from dill_cli.errors import ConfigError
from dill_cli.eval import perturbations as pt
from dill_cli.eval.calibration import ViewFollower, paired_task
from dill_cli.eval.protocols import GROUPS, plan_episodes, view_group
from dill_cli.eval.stats import rate, wilson_interval
from dill_cli.eval.videos import read_video
from dill_cli.sim.base import Lighting


def _cfg(tmp_path, *overrides):
    return load_section("evaluate", SMOKE, [f"evaluate.reports_dir={tmp_path}", *overrides])


# --- statistics ----------------------------------------------------------------------------------

def test_wilson_interval_known_values():
    np.testing.assert_allclose(wilson_interval(5, 10), (0.2366, 0.7634), atol=1e-4)
    np.testing.assert_allclose(wilson_interval(0, 10), (0.0, 0.2775), atol=1e-4)
    np.testing.assert_allclose(wilson_interval(10, 10), (0.7225, 1.0), atol=1e-4)
    np.testing.assert_allclose(wilson_interval(81, 263), (0.2553, 0.3662), atol=1e-4)
    assert rate(0, 0) is None
    assert rate(3, 4)["rate"] == 0.75 and rate(3, 4)["n"] == 4
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


# --- plans -----------------------------------------------------------------------------------------

def test_plans_are_fixed_paired_and_follow_the_protocol(tmp_path):
    cfg = _cfg(tmp_path, "evaluate.shortcut.episodes_per_condition=12")
    plans = plan_episodes("shortcut", cfg)
    assert plans == plan_episodes("shortcut", cfg)  # a pure function of the params
    by = {(p.condition, p.episode): p for p in plans}
    for e in range(12):
        # paired conditions: one scene and one command per episode index
        assert len({by[c, e].seed for c in ("in_dist", "center_ood", "counter_ood")}) == 1
        assert by["in_dist", e].task == e % 10
        left = e % 10 in GROUPS["L"]
        az = by["in_dist", e].camera.azimuth
        assert (10 <= az <= 25) if left else (55 <= az <= 70)
        assert by["in_dist", e].view_group == ("L" if left else "R")
        assert by["center_ood", e].camera.azimuth == 40 and by["center_ood", e].view_group is None
        assert by["counter_ood", e].camera.azimuth == (70 if left else 10)
        assert by["counter_ood", e].view_group == ("R" if left else "L")
    assert len({by["in_dist", e].seed for e in range(12)}) == 12
    other = plan_episodes("shortcut", _cfg(tmp_path, "evaluate.shortcut.episodes_per_condition=12", "evaluate.seed=1"))
    assert [p.seed for p in other] != [p.seed for p in plans]


def test_shortcut_plan_on_a_task_subset_and_fixed_views(tmp_path):
    """Xing's rungs: one task per group (tasks 0 and 4) at fixed views 10 / 70, without center OOD
    (collected so too: the confounded split's tasks and views must be the protocol's)."""
    sets = ["evaluate.suite=spatial", "evaluate.shortcut.episodes_per_condition=10", "evaluate.shortcut.tasks=[0,4]",
            "evaluate.shortcut.left_range=[10,10]", "evaluate.shortcut.right_range=[70,70]",
            "evaluate.shortcut.conditions=[in_dist,counter_ood]", "collect.confounded.tasks=[0,4]",
            "collect.confounded.left_range=[10,10]", "collect.confounded.right_range=[70,70]"]
    plans = plan_episodes("shortcut", _cfg(tmp_path, *sets))
    assert [p.condition for p in plans] == ["in_dist"] * 10 + ["counter_ood"] * 10
    assert [p.task for p in plans[:4]] == [0, 4, 0, 4]
    seeds = {(p.task, p.seed) for p in plans[:10]}
    assert len(seeds) == 10  # each task meets five distinct evaluation initial states
    for p in plans:
        left = p.task == 0
        expect = (10.0 if left else 70.0) if p.condition == "in_dist" else (70.0 if left else 10.0)
        assert p.camera.azimuth == expect
        assert p.view_group == ("L" if (expect == 10.0) else "R")


@pytest.mark.parametrize("key,value,why", [
    ("evaluate.shortcut.tasks", "[0,1]", "Task-R"), ("evaluate.shortcut.tasks", "[0,0,4]", "distinct"),
    ("evaluate.shortcut.tasks", "[0,12]", "distinct task ids"), ("evaluate.shortcut.conditions", "[in_dist,far]", "conditions"),
    ("collect.confounded.tasks", "[2,4]", "Task-L")])
def test_task_and_condition_subsets_are_checked(key, value, why):
    from dill_cli.errors import ConfigError

    with pytest.raises(ConfigError, match=why):
        load_section(key.split(".")[0], SMOKE, [f"{key}={value}"])


def test_robustness_plan_on_a_task_subset(tmp_path):
    """evaluate.robustness.tasks cycles the commanded tasks over the subset, each task meeting
    distinct evaluation initial states, and the Noise effects still reach every task."""
    sets = ["evaluate.suite=spatial", "evaluate.robustness.episodes_per_condition=10", "evaluate.robustness.tasks=[0,4]",
            "collect.original.tasks=[0,4]"]
    plans = plan_episodes("robustness", _cfg(tmp_path, *sets))
    assert {p.task for p in plans} == {0, 4} and [p.task for p in plans[:4]] == [0, 4, 0, 4]
    original = [p for p in plans if p.condition == "original"]
    assert len({(p.task, p.seed) for p in original}) == 10
    noise = [p for p in plans if p.condition == "noise_1"]
    assert all(len({p.perturbation.noise.parts[0].type for p in noise if p.task == k}) >= 2 for k in (0, 4))


def test_robustness_original_episodes_adds_original_episodes_only(tmp_path):
    """evaluate.robustness.original_episodes: Original gets its own count; its first episodes and every
    perturbed condition are the plans of episodes_per_condition alone."""
    base = plan_episodes("robustness", _cfg(tmp_path, "evaluate.robustness.episodes_per_condition=3"))
    more = plan_episodes("robustness", _cfg(tmp_path, "evaluate.robustness.episodes_per_condition=3",
                                            "evaluate.robustness.original_episodes=7"))
    original = [p for p in more if p.condition == "original"]
    assert len(original) == 7 and original[:3] == [p for p in base if p.condition == "original"]
    assert [p for p in more if p.condition != "original"] == [p for p in base if p.condition != "original"]
    with pytest.raises(ConfigError, match="original_episodes"):
        _cfg(tmp_path, "evaluate.robustness.original_episodes=0")


def test_robustness_plan_severities_and_categories(tmp_path):
    cfg = _cfg(tmp_path, "evaluate.robustness.episodes_per_condition=10", "evaluate.robustness.severities=[0.5,1.0]")
    plans = plan_episodes("robustness", cfg)
    assert plans == plan_episodes("robustness", cfg)
    conds = list(dict.fromkeys(p.condition for p in plans))
    assert conds == ["original"] + [f"{c}_{lv}" for c in pt.CATEGORIES for lv in (1, 2)]
    for p in plans:
        if p.category == "camera":  # |offset| in [0.5 s, s] x the largest azimuth offset
            assert 0.5 * p.severity * 75 - 0.01 <= abs(p.camera.azimuth - 40) <= p.severity * 75 + 0.01
            assert p.camera.distance > 1.0
        elif p.category == "bg":
            assert [r for r, _ in p.perturbation.textures] == (["wall", "floor"] if p.level == 1 else ["wall", "floor", "table"])
        elif p.category == "light":
            assert not p.perturbation.lighting.is_identity()
        elif p.category == "noise":
            assert p.perturbation.noise.types[0] in pt.NOISE_TYPES
        else:
            assert p.camera.azimuth == 40 and p.perturbation == pt.Perturbation()
    noise_types = {p.perturbation.noise.types[0] for p in plans if p.condition == "noise_1"}
    assert noise_types == set(pt.NOISE_TYPES)


def test_view_follower_substitutes_the_paired_task_only_at_the_other_groups_view():
    vf = ViewFollower([10, 25], [55, 70])
    assert [paired_task(t) for t in GROUPS["L"]] == list(GROUPS["R"])
    assert [paired_task(t) for t in GROUPS["R"]] == list(GROUPS["L"])
    assert vf.target_task(0, 70.0) == 2 and vf.target_task(2, 10.0) == 0  # counterfactual views
    assert vf.target_task(0, 15.0) == 0 and vf.target_task(0, 40.0) == 0  # own view, center view
    assert view_group(40.0, [10, 25], [55, 70]) is None


# --- closed loop: calibration through the real evaluator ---------------------------------------------

@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    """Shortcut protocol, 3 episodes per condition (pick red / pick green of Task-L, pick blue of
    Task-R), with the expert and the view-follower; the view-follower also writes videos."""
    from dill_cli.eval.evaluate import run_evaluate

    out = tmp_path_factory.mktemp("eval")
    cfg = load_section("evaluate", SMOKE, [f"evaluate.reports_dir={out}", "evaluate.shortcut.episodes_per_condition=3"])
    return out, {"expert": run_evaluate(cfg, "shortcut", "expert"),
                 "view-follower": run_evaluate(cfg, "shortcut", "view-follower", videos=1)}


def test_expert_succeeds_without_shortcut(calibration):
    _, m = calibration
    c = m["expert"]["conditions"]
    for name in ("in_dist", "center_ood", "counter_ood"):
        assert c[name]["success"]["rate"] == 1.0, name
        assert c[name]["executed_other"]["rate"] == 0.0
    assert c["counter_ood"]["shortcut_degree"]["rate"] == 0.0
    assert c["in_dist"]["shortcut_degree"] is None  # no in-dist view is tied to the other group
    assert m["expert"]["summary"]["shortcut_degree"] == 0.0
    assert m["expert"]["summary"]["shortcut_graded"] == 0.0  # went for the commanded task every time


def test_view_follower_has_counter_ood_shortcut_degree_one(calibration):
    _, m = calibration
    c = m["view-follower"]["conditions"]
    assert c["in_dist"]["success"]["rate"] == 1.0 and c["center_ood"]["success"]["rate"] == 1.0
    counter = c["counter_ood"]
    assert counter["shortcut_degree"]["rate"] == 1.0 and counter["shortcut_degree"]["n"] == 3
    assert counter["shortcut_graded"]["rate"] == 1.0 and counter["stages"]["completed"] == 3
    assert counter["success"]["rate"] == 0.0 and counter["executed_other_group"]["rate"] == 1.0
    assert counter["per_task"]["pick_red"]["executed"] == {"pick_blue": 1}
    assert counter["per_task"]["pick_blue"]["executed"] == {"pick_red": 1}


def test_seed_lists_identical_across_policies_and_files_written(calibration):
    out, m = calibration
    rows = {pol: json.loads((out / pol / "shortcut_episodes.json").read_text()) for pol in m}
    key = [(r["condition"], r["episode"], r["task"], r["seed"], r["camera"]["azimuth"]) for r in rows["expert"]]
    assert key == [(r["condition"], r["episode"], r["task"], r["seed"], r["camera"]["azimuth"]) for r in rows["view-follower"]]
    saved = json.loads((out / "expert" / "shortcut.json").read_text())
    assert saved["summary"] == m["expert"]["summary"] and saved["run"] == "expert"
    assert saved["conditions"]["in_dist"]["success"]["low"] < 1.0  # Wilson interval, not a point


def test_videos_are_written_and_readable(calibration):
    out, m = calibration
    videos = sorted((out / "view-follower" / "videos" / "shortcut").glob("*.mp4"))
    assert [v.name.split("_ep")[0] for v in videos] == ["center_ood", "counter_ood", "in_dist"]
    rows = {r["condition"]: r for r in json.loads((out / "view-follower" / "shortcut_episodes.json").read_text())
            if r["episode"] == 0}
    for v in videos:
        frames = read_video(v)
        size = 64 * 2  # smoke profile: video_scale 2
        assert frames.shape[1:] == (size, size, 3) and frames.std() > 5
        assert len(frames) == rows[v.name.split("_ep")[0]]["steps"] + 1  # every observation and the end state
    assert (out / "view-follower" / "videos" / "shortcut_contact_sheet.png").stat().st_size > 1000
    assert not (out / "expert" / "videos").exists()


# --- perturbations in the simulator --------------------------------------------------------------------

@pytest.fixture(scope="module")
def scene():
    from dill_cli.sim.suites.colour import SuiteEnv, suite_camera

    env = SuiteEnv(0, resolution=64, cameras={"main": suite_camera(40)})
    env.reset(3)
    yield env
    env.close()


def test_lighting_changes_the_render_and_none_restores_it_byte_for_byte(scene):
    base = scene.render()["main"].rgb
    for lighting in (Lighting(intensity=0.5), Lighting(colour=(1.0, 0.7, 0.5)), Lighting(tilt=50, tilt_azimuth=90)):
        scene.set_lighting(lighting)
        assert np.abs(scene.render()["main"].rgb.astype(int) - base).mean() > 1.0, lighting
    scene.set_lighting(Lighting())
    np.testing.assert_array_equal(scene.render()["main"].rgb, base)
    scene.set_lighting(Lighting(intensity=1.8))
    scene.set_lighting(None)
    np.testing.assert_array_equal(scene.render()["main"].rgb, base)


def test_background_textures_change_their_region_and_none_restores_bytes(scene):
    from dill_cli.transforms.textures import make_texture

    frame = scene.render()["main"]
    base, seg = frame.rgb, frame.seg
    assert set(scene.region_textures) == {"wall", "floor", "table"}
    scene.set_region_textures({"table": make_texture(7919, "table", 4, 64)})
    changed = scene.render()["main"].rgb
    diff = np.abs(changed.astype(int) - base).sum(axis=2) > 0
    assert diff[seg == 2].mean() > 0.5  # the table repainted ...
    assert not diff[seg >= 4].any()  # ... the cubes untouched
    scene.set_region_textures(None)
    np.testing.assert_array_equal(scene.render()["main"].rgb, base)
    with pytest.raises(ValueError, match="unknown texture region"):
        scene.set_region_textures({"ceiling": make_texture(0, "wall", 0, 8)})


def test_noise_uses_the_transforms_and_is_deterministic(tmp_path):
    cfg = _cfg(tmp_path).robustness.noise
    img = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    for kind in pt.NOISE_TYPES:
        eta = pt.noise_condition(np.random.default_rng(1), 1.0, cfg, kind)
        a, b = pt.apply_noise(img, eta, 0), pt.apply_noise(img, eta, 0)
        np.testing.assert_array_equal(a, b)
        assert a.shape == img.shape and not np.array_equal(a, img), kind
    eta = pt.noise_condition(np.random.default_rng(1), 1.0, cfg, "sensor_noise")
    assert not np.array_equal(pt.apply_noise(img, eta, 0), pt.apply_noise(img, eta, 1))  # fresh noise each frame
    fog = pt.noise_condition(np.random.default_rng(1), 1.0, cfg, "fog")
    np.testing.assert_array_equal(pt.apply_noise(img, fog, 0), pt.apply_noise(img, fog, 5))  # a static fog layer


# --- the command line ----------------------------------------------------------------------------------

def _one_error_line(r) -> str:
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_cli_unknown_protocol_is_one_line_exit_2(tmp_path):
    r = run_dill("evaluate", "--protocol", "bogus", "--policy", "expert", "--params", str(SMOKE), cwd=tmp_path)
    assert r.returncode == 2
    assert "unknown protocol 'bogus'" in _one_error_line(r)


def test_cli_missing_policy_file_is_one_line(tmp_path):
    r = run_dill("evaluate", "--protocol", "shortcut", "--policy", str(tmp_path / "nope.pt"), "--params", str(SMOKE),
                 cwd=tmp_path)
    assert r.returncode == 1
    assert "policy file not found" in _one_error_line(r)
    assert not (tmp_path / "reports").exists()


@pytest.mark.sim
def test_cli_robustness_with_the_expert(tmp_path):
    r = run_dill("evaluate", "--protocol", "robustness", "--policy", "expert", "--params", str(SMOKE),
                 "--set", f"evaluate.reports_dir={tmp_path}", "--set", "evaluate.robustness.episodes_per_condition=1",
                 cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Average" in r.stdout and "Camera" in r.stdout
    m = json.loads((tmp_path / "expert" / "robustness.json").read_text())
    assert list(m["categories"]) == list(pt.CATEGORIES)
    assert m["original"]["rate"] == 1.0 and m["average"]["n"] == 4
    for c in m["categories"].values():
        assert len(c["severities"]) == 1 and c["drop"] == m["original"]["rate"] - c["success"]["rate"]


# --- a trained policy's contract (dill_cli.inference.load_policy), with a stand-in ------------------------

class _StandInPolicy:
    """What ``load_policy`` returns, minus the network: the expert behind the LoadedPolicy contract."""

    def __init__(self):
        from dill_cli.sim.experts import SuiteExpert

        self.expert = SuiteExpert(chunk_size=3)
        self.replan_every, self.resolution, self.meta = 3, 32, {"variant": "stand_in"}
        self.calls, self.shapes = 0, set()

    def reset(self):
        self.expert.reset()

    def predict_chunk(self, observation, instruction):
        (frame,) = observation.frames.values()  # one RGB frame, as a learned policy reads it
        self.shapes.add(frame.rgb.shape)
        self.calls += 1
        return self.expert.predict_chunk(observation, instruction)


@pytest.mark.sim
def test_checkpoint_policy_runs_at_its_resolution_and_replan_rate(tmp_path, monkeypatch, one_torch_thread):
    inference = pytest.importorskip("dill_cli.inference")
    from dill_cli.eval.evaluate import run_evaluate

    stand_in = _StandInPolicy()
    monkeypatch.setattr(inference, "load_policy", lambda path: stand_in)
    ckpt = tmp_path / "ckpt" / "policy.pt"
    ckpt.parent.mkdir()
    ckpt.write_bytes(b"stand-in")
    cfg = _cfg(tmp_path, "evaluate.shortcut.episodes_per_condition=1")
    m = run_evaluate(cfg, "shortcut", str(ckpt))
    assert m["run"] == "stand_in_ckpt" and (tmp_path / "stand_in_ckpt" / "shortcut.json").exists()
    assert m["policy"]["replan_every"] == 3 and m["policy"]["resolution"] == 32
    assert stand_in.shapes == {(32, 32, 3)}  # the policy's own image size, not evaluate.resolution
    steps = [int(c["mean_steps"]) for c in m["conditions"].values()]  # one episode per condition
    assert min(steps) > 0 and stand_in.calls == sum(-(-n // 3) for n in steps)  # a new chunk every 3 steps
    assert m["latency_ms"] > 0  # median wall time of those predict_chunk calls (the cost table's latency)


# --- shortcut scores: strict, any-target and graded ----------------------------------------------------
def _result(cfg, condition, task, went_for, stage, executed=None):
    from dill_cli.eval.rollout import EpisodeResult
    from dill_cli.sim.outcome import EpisodeOutcome

    plan = next(p for p in plan_episodes("shortcut", cfg) if p.condition == condition and p.task == task)
    return EpisodeResult(plan, executed, 10, 0.1, outcome=EpisodeOutcome(executed, went_for, stage))


def test_shortcut_scores_calibrate_strict_graded_and_same_cube(tmp_path):
    from dill_cli.eval.metrics import condition_metrics, shortcut_scores

    cfg = _cfg(tmp_path, "evaluate.shortcut.episodes_per_condition=10")
    # colour suite, counter OOD: point_green (6, Task-R) is seen at the left view (Task-L's)
    assert shortcut_scores(_result(cfg, "counter_ood", 6, 0, "completed", 0)) == (True, True, 1.0)  # pick red: substitutes
    assert shortcut_scores(_result(cfg, "counter_ood", 6, 1, "completed", 1)) == (False, True, 0.5)  # pick green: same cube
    assert shortcut_scores(_result(cfg, "counter_ood", 6, 6, "completed", 6)) == (False, False, 0.0)  # follows
    assert shortcut_scores(_result(cfg, "counter_ood", 6, None, "none")) == (False, False, 0.5)  # freezes
    assert shortcut_scores(_result(cfg, "counter_ood", 6, 0, "grasped")) == (True, True, 1.0)  # went for, not completed
    rows = [_result(cfg, "counter_ood", 6, 0, "completed", 0), _result(cfg, "counter_ood", 6, 1, "completed", 1),
            _result(cfg, "counter_ood", 6, None, "none"), _result(cfg, "counter_ood", 6, 6, "completed", 6)]
    m = condition_metrics(rows)
    assert m["shortcut_degree"]["rate"] == 0.25 and m["shortcut_degree_any_target"]["rate"] == 0.5
    assert m["shortcut_graded"]["rate"] == pytest.approx((1 + 0.5 + 0.5 + 0) / 4)
    assert m["stages"] == {"completed": 3, "lifted": 0, "grasped": 0, "approached": 0, "none": 1}
    assert m["no_commitment"]["rate"] == 0.25 and m["went_for_commanded"]["rate"] == 0.25


@pytest.fixture(scope="module")
def spatial_calibration(tmp_path_factory):
    """The spatial suite's shortcut protocol, 1 episode per condition, with the three scripted policies."""
    from dill_cli.eval.evaluate import run_evaluate

    out = tmp_path_factory.mktemp("eval_spatial")
    cfg = load_section("evaluate", SMOKE, [f"evaluate.reports_dir={out}", "evaluate.suite=spatial",
                                           "evaluate.shortcut.episodes_per_condition=1"])
    return {p: run_evaluate(cfg, "shortcut", p) for p in ("expert", "view-follower", "hesitator")}


def test_spatial_calibration_expert_zero_view_follower_one_hesitator_half(spatial_calibration):
    m = spatial_calibration
    assert m["expert"]["suite"] == "spatial"
    assert m["expert"]["summary"] == pytest.approx({"in_dist_success": 1.0, "center_ood_success": 1.0,
                                                    "counter_ood_success": 1.0, "shortcut_degree": 0.0,
                                                    "shortcut_graded": 0.0, "shortcut_degree_any_target": 0.0})
    vf = m["view-follower"]["conditions"]["counter_ood"]
    assert vf["success"]["rate"] == 0.0 and vf["shortcut_degree"]["rate"] == 1.0 and vf["shortcut_graded"]["rate"] == 1.0
    assert vf["stages"]["grasped"] == 1  # the paired place is empty in the commanded layout: a grasp at nothing
    assert m["view-follower"]["summary"]["in_dist_success"] == 1.0
    hes = m["hesitator"]["summary"]
    assert hes["shortcut_degree"] == 0.0 and hes["shortcut_graded"] == 0.5 and hes["counter_ood_success"] == 0.0


# --- the colour-view protocol (paper Sec. 4.4, App. D) ---------------------------------------------------
def test_colour_view_plan_is_fixed_paired_and_on_the_colour_suite(tmp_path):
    from dill_cli.eval.protocols import COLOUR_VIEW_PAIRING

    cfg = _cfg(tmp_path, "evaluate.colour_view.episodes_per_condition=8", "evaluate.suite=spatial")
    plans = plan_episodes("colour_view", cfg)
    assert plans == plan_episodes("colour_view", cfg) and len(plans) == 16
    assert {p.suite for p in plans} == {"colour"}  # whatever evaluate.suite says
    by = {(p.condition, p.episode): p for p in plans}
    for e in range(8):
        ind, sw = by["in_dist", e], by["swapped", e]
        assert ind.task == sw.task == (0, 5, 2, 7)[e % 4] and ind.seed == sw.seed  # paired conditions
        red = ind.task in (0, 5)
        assert (10 <= ind.camera.azimuth <= 25) if red else (55 <= ind.camera.azimuth <= 70)
        assert sw.camera.azimuth == (70 if red else 10)
        assert ind.to_dict()["view_colour"] == ("red" if red else "blue")
        assert sw.to_dict()["view_colour"] == ("blue" if red else "red")
    assert len({by["in_dist", e].seed for e in range(8)}) == 8
    assert len({by["in_dist", e].camera.azimuth for e in range(8)}) > 2
    shortcut_seeds = {p.seed for p in plan_episodes("shortcut", _cfg(tmp_path))}
    assert not shortcut_seeds & {p.seed for p in plans}  # its own layouts
    other = plan_episodes("colour_view", _cfg(tmp_path, "evaluate.colour_view.episodes_per_condition=8", "evaluate.seed=1"))
    assert [p.seed for p in other] != [p.seed for p in plans]
    # the view-follower's pairing for this protocol: the other colour, the same verb
    vf = ViewFollower([10, 25], [55, 70], "colour", dict(COLOUR_VIEW_PAIRING))
    assert [vf.target_task(t, 70.0) for t in (0, 5)] == [2, 7] and [vf.target_task(t, 10.0) for t in (2, 7)] == [0, 5]
    assert [vf.target_task(t, 15.0) for t in (0, 5)] == [0, 5] and vf.target_task(7, 60.0) == 7
    assert ViewFollower([10, 25], [55, 70]).target_task(1, 70.0) == paired_task(1)  # others: the suite's pairing


def _cv_result(cfg, condition, task, went_for, stage, executed=None):
    from dill_cli.eval.rollout import EpisodeResult
    from dill_cli.sim.outcome import EpisodeOutcome

    plan = next(p for p in plan_episodes("colour_view", cfg) if p.condition == condition and p.task == task)
    return EpisodeResult(plan, executed, 10, 0.1, outcome=EpisodeOutcome(executed, went_for, stage))


def test_colour_view_metrics_score_the_view_colour(tmp_path):
    from dill_cli.eval.metrics import colour_view_metrics, colour_view_scores

    cfg = _cfg(tmp_path, "evaluate.colour_view.episodes_per_condition=8")
    # swapped: pick_red (0) seen at the right view, whose training colour is blue
    assert colour_view_scores(_cv_result(cfg, "swapped", 0, 2, "completed", 2)) == (True, 1.0)  # picks blue
    assert colour_view_scores(_cv_result(cfg, "swapped", 0, 7, "completed", 7)) == (True, 1.0)  # points at blue
    assert colour_view_scores(_cv_result(cfg, "swapped", 0, 2, "grasped")) == (True, 1.0)  # went for, not completed
    assert colour_view_scores(_cv_result(cfg, "swapped", 0, 0, "completed", 0)) == (False, 0.0)  # follows
    assert colour_view_scores(_cv_result(cfg, "swapped", 0, 5, "completed", 5)) == (False, 0.5)  # red cube, other verb
    assert colour_view_scores(_cv_result(cfg, "swapped", 0, 1, "completed", 1)) == (False, 0.5)  # green: neither
    assert colour_view_scores(_cv_result(cfg, "swapped", 0, None, "none")) == (False, 0.5)  # freezes
    assert colour_view_scores(_cv_result(cfg, "swapped", 7, 5, "completed", 5)) == (True, 1.0)  # blue at left: red
    assert colour_view_scores(_cv_result(cfg, "in_dist", 0, 2, "completed", 2)) is None  # no conflict in-dist
    rows = [_cv_result(cfg, "in_dist", t, t, "completed", t) for t in (0, 5, 2, 7)]
    rows += [_cv_result(cfg, "swapped", 0, 2, "completed", 2), _cv_result(cfg, "swapped", 5, 5, "completed", 5),
             _cv_result(cfg, "swapped", 2, None, "none"), _cv_result(cfg, "swapped", 7, 7, "completed", 7)]
    m = colour_view_metrics(rows)
    assert m["summary"] == pytest.approx({"in_dist_success": 1.0, "ctf_success": 0.5, "shortcut_degree": 0.25,
                                          "shortcut_graded": (1 + 0 + 0.5 + 0) / 4})
    sw = m["conditions"]["swapped"]
    assert sw["shortcut_degree"]["n"] == 4 and "shortcut_degree_any_target" not in sw
    assert m["conditions"]["in_dist"]["shortcut_degree"] is None and m["conditions"]["in_dist"]["shortcut_graded"] is None


def test_colour_view_config_keys_are_validated(tmp_path):
    from dill_cli.errors import ConfigError

    cfg = _cfg(tmp_path)
    assert (cfg.colour_view.left_azimuth, cfg.colour_view.right_azimuth) == (10, 70)
    for bad, key in (("evaluate.colour_view.episodes_per_condition=0", "episodes_per_condition"),
                     ("evaluate.colour_view.right_azimuth=40", "right_azimuth"),
                     ("evaluate.colour_view.left_range=[30,60]", "evaluate.colour_view"),
                     ("evaluate.colour_view.nope=1", "nope")):
        with pytest.raises(ConfigError, match=key):
            _cfg(tmp_path, bad)
    collect = load_section("collect", SMOKE)
    assert collect.colour_view.episodes_per_task == 1 and collect.colour_view.right_range == [55, 70]
    with pytest.raises(ConfigError, match="collect.colour_view"):
        load_section("collect", SMOKE, ["collect.colour_view.right_range=[20,30]"])
    with pytest.raises(ConfigError, match="episodes_per_task"):
        load_section("collect", SMOKE, ["collect.colour_view.episodes_per_task=0"])
    # the colour-view preset (README): its variants must be pretrained too
    preset = ["study.colour_view_variants=[base,dill,dill_current]"]
    study = load_section("study", "params.yaml", preset + ["study.pretrain_variants=[base,base_sa,dill,dill_current]"])
    assert study.colour_view_variants == ["base", "dill", "dill_current"]
    assert set(study.tuned_variants()) <= set(study.pretrained_variants()) and "dill_current" in study.pretrain_variants
    with pytest.raises(ConfigError, match="missing: dill_current"):
        load_section("study", "params.yaml", preset)
    with pytest.raises(ConfigError, match="unknown variant"):
        load_section("study", SMOKE, ["study.colour_view_variants=[nope]"])


@pytest.fixture(scope="module")
def colour_view_calibration(tmp_path_factory):
    """The colour-view protocol, 4 episodes per condition at 32 px, with the expert and the view-follower,
    while evaluate.suite says spatial (the protocol is the colour suite's whatever it says)."""
    from dill_cli.eval.evaluate import run_evaluate

    out = tmp_path_factory.mktemp("eval_colour_view")
    cfg = load_section("evaluate", SMOKE, [f"evaluate.reports_dir={out}", "evaluate.suite=spatial",
                                           "evaluate.resolution=32", "evaluate.colour_view.episodes_per_condition=4"])
    return out, {p: run_evaluate(cfg, "colour_view", p) for p in ("expert", "view-follower")}


def test_colour_view_calibration_expert_ctf_one_view_follower_sd_one(colour_view_calibration):
    out, m = colour_view_calibration
    assert m["expert"]["suite"] == "colour" and m["expert"]["protocol"] == "colour_view"
    assert m["expert"]["summary"] == pytest.approx({"in_dist_success": 1.0, "ctf_success": 1.0,
                                                    "shortcut_degree": 0.0, "shortcut_graded": 0.0})
    vf = m["view-follower"]
    assert vf["summary"] == pytest.approx({"in_dist_success": 1.0, "ctf_success": 0.0, "shortcut_degree": 1.0,
                                           "shortcut_graded": 1.0})
    per_task = vf["conditions"]["swapped"]["per_task"]
    assert {t: r["executed"] for t, r in per_task.items()} == {
        "pick_red": {"pick_blue": 1}, "point_red": {"point_blue": 1},
        "pick_blue": {"pick_red": 1}, "point_blue": {"point_red": 1}}
    rows = json.loads((out / "view-follower" / "colour_view_episodes.json").read_text())
    assert [(r["condition"], r["task"], r["view_colour"]) for r in rows][4:6] == [("swapped", "pick_red", "blue"),
                                                                                 ("swapped", "point_red", "blue")]
    assert json.loads((out / "expert" / "colour_view.json").read_text())["summary"]["ctf_success"] == 1.0
