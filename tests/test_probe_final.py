"""`dill probe --repr final`: observation plan, pair construction, linear probes, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import SMOKE, run_dill, save_tiny_policy

from dill_cli.config import load_section
from dill_cli.errors import ConfigError, DataError
from dill_cli.probe.final import (LIGHTS, View, build_probe_sets, default_run, final_similarities, load_probe_policy,
                                  policy_latents, probe_scenes, similarity_conditions, training_seeds)
from dill_cli.probe.linear import chance_accuracy, cross_task_probe, mean_probe, probe_accuracy
from dill_cli.sim.suites.colour import TASK_L, TASK_R


def _cfg(tmp_path, *overrides):
    return load_section("probe", SMOKE, [f"probe.reports_dir={tmp_path / 'reports'}", *overrides])


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory):
    """A random-weight policy at the smoke profile's size, saved the way training saves it."""
    return save_tiny_policy(tmp_path_factory.mktemp("policy") / "dill" / "confounded" / "policy.pt")


@pytest.fixture(scope="module")
def probe_scene():
    """One suite scene at the tiny policy's resolution, shared by the rendering tests."""
    from dill_cli.probe.final import ProbeScene

    scene = ProbeScene(32)
    yield scene
    scene.close()


# --- the plan ------------------------------------------------------------------------------------------
def test_scenes_are_fresh_deterministic_and_alternate_task_groups(tmp_path):
    cfg = _cfg(tmp_path, "probe.final.scenes=6")
    scenes = probe_scenes(cfg)
    assert scenes == probe_scenes(cfg)  # a pure function of the params
    assert [s.group for s in scenes] == ["L", "R"] * 3
    assert {s.task for s in scenes if s.group == "L"} <= set(TASK_L) and {s.task for s in scenes[1::2]} <= set(TASK_R)
    assert len({s.seed for s in scenes}) == 6
    # a training split's seed is never a probe scene's: the next candidate takes its place
    fresh = probe_scenes(cfg, exclude={scenes[0].seed})
    assert scenes[0].seed not in {s.seed for s in fresh} and fresh[0].seed == scenes[1].seed
    assert probe_scenes(_cfg(tmp_path, "probe.seed=7", "probe.final.scenes=6"))[0].seed != scenes[0].seed
    assert training_seeds(tmp_path) == set()  # no split files: nothing to avoid


def test_similarity_conditions_are_unseen_and_physical(tmp_path):
    cfg = _cfg(tmp_path, "probe.final.conditions=5")
    conds = similarity_conditions(cfg)
    assert len(conds) == 5 and conds == similarity_conditions(cfg)
    lo, hi = cfg.final.azimuth_range
    for c in conds:
        assert lo <= c.view.azimuth <= hi and c.view.lighting is not None and c.view.textures
        assert len(c.image.parts) == 1
        assert c.image.parts[0].type not in ("rendered_view", "background_replacement", "lighting")
        json.dumps(c.to_dict(cfg.final.texture_seed))
    assert len({c.view for c in conds}) == 5


def test_renders_restore_item_states_and_scene_defaults(tmp_path, probe_scene):
    cfg = _cfg(tmp_path, "probe.final.scenes=2")
    items = probe_scene.record(probe_scenes(cfg), [0, 3])
    assert items.scene.tolist() == [0, 0, 1, 1] and items.steps.tolist() == [0, 3, 0, 3]
    v, lit = View(40.0), View(40.0, LIGHTS["dim"], (("wall", 3), ("table", 5)))
    out = probe_scene.render(items, [(0, v), (0, lit), (2, v), (0, v), (1, v)], cfg.final.texture_seed)
    assert out.shape == (5, 32, 32, 3) and out.dtype == np.uint8
    assert np.array_equal(out[0], out[3])  # the same item and view: the same image, whatever came between
    assert not np.array_equal(out[0], out[1])  # lights and textures change it
    assert not np.array_equal(out[0], out[2])  # another scene
    assert not np.array_equal(out[0], out[4])  # the expert moved the arm


# --- pairs -----------------------------------------------------------------------------------------------
def test_pairs_task_pairs_share_the_item_domain_pairs_share_the_condition(tmp_path, probe_scene):
    """Latents made of one-hot codes of the item, the condition and the scene: the cosine of a
    pair says exactly what its two observations share."""
    cfg = _cfg(tmp_path, "probe.final.scenes=3", "probe.final.conditions=3")
    items = probe_scene.record(probe_scenes(cfg), [0, 2])
    sets = build_probe_sets(cfg, probe_scene, items, similarity_conditions(cfg))
    K, D = len(items.states), 3
    s = sets.slices["similarity"]
    assert s.stop - s.start == K * D and len(sets.images) == len(sets.item)
    item, cond = sets.item[s], sets.labels["similarity"]
    a, b, c = 1.0, 2.0, 0.5
    z = np.zeros((len(sets.images), K + D + len(items.scenes)))
    z[np.arange(s.start, s.stop), item] = a
    z[np.arange(s.start, s.stop), K + cond] = b
    z[np.arange(s.start, s.stop), K + D + items.scene[item]] = c
    task, domain = final_similarities(z, sets, items)
    n2 = a * a + b * b + c * c
    np.testing.assert_allclose(task, (a * a + c * c) / n2)  # same item (scene, state, instruction), other condition
    np.testing.assert_allclose(domain, b * b / n2)  # same condition, another scene
    assert task.size == K * D * (D - 1) // 2
    other_scene_pairs = sum(items.scene[i] != items.scene[j] for i in range(K) for j in range(i + 1, K))
    assert domain.size == D * other_scene_pairs
    # every probe observation is an item under one setting, all settings for every item
    for name, n_settings in (("viewpoint", 2), ("lighting", 2), ("noise", 2)):
        sl = sets.slices[name]
        assert sets.item[sl].tolist() == np.repeat(np.arange(K), n_settings).tolist()
        assert sorted(sets.labels[name].tolist()) == sorted(list(range(n_settings)) * K)


def test_similarity_numbers_are_cosines(tmp_path, probe_scene, tiny_policy):
    cfg = _cfg(tmp_path, "probe.final.scenes=2")
    policy = load_probe_policy(tiny_policy)
    items = probe_scene.record(probe_scenes(cfg), [0])
    sets = build_probe_sets(cfg, probe_scene, items, similarity_conditions(cfg))
    z = policy_latents(policy, sets.images, [items.instructions[k] for k in sets.item], items.proprio[sets.item],
                       batch=7)
    assert z.shape == (len(sets.images), 2 * load_section("policy", SMOKE).d_z) and np.isfinite(z).all()
    # batching does not change the latent: each one is what LoadedPolicy.latent gives
    from dill_cli.interface import Frame, Observation

    for n in (0, len(z) - 1):
        k = sets.item[n]
        obs = Observation(frames={"main": Frame(rgb=sets.images[n], seg=np.zeros((32, 32), np.uint8))},
                          proprio=items.proprio[k], privileged={})
        np.testing.assert_allclose(policy.latent(obs, items.instructions[k]), z[n], atol=1e-4)
    for centre in (False, True):
        task, domain = final_similarities(z, sets, items, centre=centre)
        assert task.size and domain.size
        assert np.all(np.abs(task) <= 1 + 1e-9) and np.all(np.abs(domain) <= 1 + 1e-9)
    with pytest.raises(DataError, match="trained on 32x32"):
        policy_latents(policy, np.zeros((1, 16, 16, 3), np.uint8), ["pick up the red cube"], items.proprio[:1])


# --- linear probes -----------------------------------------------------------------------------------------
def _synthetic(n_per_group=200, classes=4, dim=32, seed=0):
    rng = np.random.default_rng(seed)
    n = 2 * n_per_group
    y = rng.integers(0, classes, n)
    groups = np.array(["L"] * n_per_group + ["R"] * n_per_group)
    return rng.normal(size=(n, dim)), y, groups


def test_probe_reads_a_label_the_latent_encodes():
    x, y, groups = _synthetic(dim=16)
    x[:, 5] = y  # one dimension is the viewpoint bin
    r = cross_task_probe(x, y, groups)
    assert r["L_to_R"]["accuracy"] >= 0.98 and r["R_to_L"]["accuracy"] >= 0.98
    assert r["num_classes"] == 4 and r["L_to_R"]["train"] == r["L_to_R"]["test"] == 200
    assert r == cross_task_probe(x, y, groups)  # deterministic
    # a label spread over a latent, each class its own offset (how a policy would carry it)
    x, y, groups = _synthetic(dim=64, seed=1)
    x += np.random.default_rng(9).normal(size=(4, 64))[y]
    assert cross_task_probe(x, y, groups)["accuracy"] >= 0.98


def test_one_c_value_is_used_as_is():
    x, y, groups = _synthetic(dim=16)
    r = cross_task_probe(x, y, groups, cs=[0.5])
    assert r["L_to_R"]["C"] == r["R_to_L"]["C"] == 0.5


@pytest.mark.parametrize("dim", [16, 64])
def test_probe_stays_near_chance_on_a_random_latent(dim):
    x, y, groups = _synthetic(dim=dim)
    r = cross_task_probe(x, y, groups)
    assert abs(r["accuracy"] - r["chance"]) < 0.1
    assert 0.25 <= r["chance"] < 0.35 and r["above_chance"] == pytest.approx(r["accuracy"] - r["chance"])


def test_probe_is_cross_task():
    """A code that names the label differently in each task group helps within a group, not across."""
    x, y, groups = _synthetic(dim=16)
    x[:, 0] = np.where(groups == "L", y, (y + 1) % 4) * 3.0
    within = probe_accuracy(x[:100], y[:100], x[100:200], y[100:200])
    assert within["accuracy"] > 0.95
    assert cross_task_probe(x, y, groups)["accuracy"] < 0.6


def test_chance_is_the_test_majority_class_and_the_mean():
    assert chance_accuracy(np.array([0, 0, 0, 1])) == 0.75
    r = probe_accuracy(np.zeros((4, 2)), np.array([1, 1, 1, 1]), np.zeros((3, 2)), np.array([1, 0, 0]))
    assert r["accuracy"] == pytest.approx(1 / 3) and r["chance"] == pytest.approx(2 / 3)  # one training class
    m = mean_probe([{"accuracy": 0.5, "chance": 0.25}, {"accuracy": 1.0, "chance": 0.5}])
    assert m == {"accuracy": 0.75, "chance": 0.375, "above_chance": 0.375}
    with pytest.raises(DataError, match="both task groups"):
        cross_task_probe(np.zeros((4, 2)), np.array([0, 1, 0, 1]), np.array(["L"] * 4))


# --- params, policy file ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("override, message", [
    ("probe.final.scenes=1", "probe.final.scenes"),
    ("probe.final.conditions=1", "probe.final.conditions"),
    ("probe.final.expert_steps=[5, 2]", "probe.final.expert_steps"),
    ("probe.final.view_bins=[10, 70]", "probe.final.view_bins"),
    ("probe.final.lights=[nominal, sunset]", "probe.final.lights"),
    ("probe.final.noises=[clean, clean]", "probe.final.noises"),
    ("probe.final.image_types=[lighting]", "probe.final.image_types"),
    ("probe.final.image_types=[no_such]", "unknown transform"),
    ("probe.final.severity_range=[0, 1]", "probe.final.severity_range"),
    ("probe.final.bogus=1", "unknown parameter 'probe.final.bogus'"),
])
def test_bad_params(tmp_path, override, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[")):
        _cfg(tmp_path, override)


def test_default_params_load_and_run_name(tiny_policy):
    cfg = load_section("probe", SMOKE.parents[1] / "params.yaml")
    assert cfg.policy == "data/policy/dill/confounded/policy.pt" and cfg.final.scenes >= 10
    assert default_run(load_probe_policy(tiny_policy), tiny_policy) == "dill_confounded"
    with pytest.raises(DataError, match="policy file not found"):
        load_probe_policy(tiny_policy.parent / "nope.pt")


# --- the CLI ----------------------------------------------------------------------------------------------
@pytest.mark.sim
def test_cli_end_to_end_writes_json_and_png(tmp_path, tiny_policy):
    r = run_dill("probe", "--repr", "final", "--policy", str(tiny_policy), "--params", str(SMOKE),
                 "--set", f"probe.reports_dir={tmp_path}", "--set", f"probe.data_dir={tmp_path}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "cross-task linear probes" in r.stdout and "dill_confounded" in r.stdout
    report = json.loads((tmp_path / "final_dill_confounded.json").read_text())
    png = tmp_path / "final_dill_confounded_hist.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for key in ("task_pair_mean", "domain_pair_mean", "gap", "task_pairs", "domain_pairs", "similarity_centered",
                "linear_probes", "linear_probe_mean", "policy", "held_out_scenes", "similarity_conditions", "seconds"):
        assert key in report, key
    assert report["repr"] == "final" and report["run"] == "dill_confounded" and report["policy"]["resolution"] == 32
    for key in ("task_pair_mean", "domain_pair_mean"):
        assert -1 <= report[key] <= 1 and -1 <= report["similarity_centered"][key] <= 1
    assert report["gap"] == pytest.approx(report["task_pair_mean"] - report["domain_pair_mean"])
    assert set(report["linear_probes"]) == {"viewpoint", "lighting", "noise"}
    for p in report["linear_probes"].values():
        assert 0 <= p["accuracy"] <= 1 and p["chance"] == 0.5 and p["num_classes"] == 2
        assert {"L_to_R", "R_to_L", "classes", "above_chance"} <= set(p)


def _main(monkeypatch, capsys, *args) -> tuple[int, str]:
    """``dill ARGS`` in this process (no interpreter start-up): (exit code, stderr)."""
    import sys

    from dill_cli.cli import main

    monkeypatch.setattr(sys, "argv", ["dill", *args])
    threads = torch.get_num_threads()
    try:
        main()
        code = 0
    except SystemExit as e:
        code = int(e.code or 0)
    finally:
        torch.set_num_threads(threads)  # the stage sets probe.threads
    return code, capsys.readouterr().err


@pytest.mark.sim
def test_cli_run_option_names_the_report(tmp_path, tiny_policy, monkeypatch, capsys):
    code, err = _main(monkeypatch, capsys, "probe", "--repr", "final", "--policy", str(tiny_policy), "--run", "mine",
                      "--params", str(SMOKE), "--set", f"probe.reports_dir={tmp_path}",
                      "--set", f"probe.data_dir={tmp_path}", "--set", "probe.final.scenes=2",
                      "--set", "probe.final.noises=[clean, jpeg]")
    assert code == 0, err[-3000:]
    report = json.loads((tmp_path / "final_mine.json").read_text())
    assert report["run"] == "mine" and report["linear_probes"]["noise"]["classes"] == ["clean", "jpeg"]
    assert (tmp_path / "final_mine_hist.png").exists()


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err[-2000:]
    return lines[0]


@pytest.mark.slow
def test_cli_errors_are_one_line(tmp_path, tiny_policy, monkeypatch, capsys):
    base = ["probe", "--repr", "final", "--params", str(SMOKE), "--set", f"probe.reports_dir={tmp_path}"]
    foreign, garbage = tmp_path / "foreign.pt", tmp_path / "garbage.pt"
    torch.save({"kind": "encoder", "model": {}}, foreign)
    garbage.write_text("not a checkpoint")
    cases = [
        (base + ["--policy", str(tmp_path / "nope.pt")], 1, "policy file not found"),
        (base + ["--policy", str(foreign)], 1, "not a dill policy checkpoint"),
        (base + ["--policy", str(garbage)], 1, "not a readable checkpoint"),
        (base + ["--policy", str(tiny_policy), "--set", "probe.final.lights=[nominal, sunset]"], 2, "probe.final.lights"),
        (base + ["--policy", str(tiny_policy), "--set", "probe.final.scenes=1"], 2, "probe.final.scenes"),
        (["probe", "--repr", "everything", "--params", str(SMOKE)], 2, "unknown representation 'everything'"),
        (["probe", "--repr", "task", "--policy", str(tiny_policy), "--params", str(SMOKE)], 2, "--repr final only"),
    ]
    for args, code, needle in cases:
        got, err = _main(monkeypatch, capsys, *args)
        assert got == code and needle in _one_error_line(err), (args, got, err[-1000:])
    assert not list(tmp_path.glob("final_*.json"))
    # and through a real interpreter, as users and DVC run it
    r = run_dill(*base, "--policy", str(tmp_path / "nope.pt"), cwd=tmp_path)
    assert r.returncode == 1 and "policy file not found" in _one_error_line(r.stderr)


def test_centring_removes_a_shared_offset():
    """Latents that differ only around a large common offset look alike until centred."""
    from dill_cli.probe.similarity import pair_similarities

    g = torch.Generator().manual_seed(0)
    z = torch.randn(4, 3, 8, generator=g) + 50.0  # 4 clips x 3 conditions, one shared offset
    task, domain = pair_similarities(z, np.arange(4))
    assert task.min() > 0.99 and domain.min() > 0.99
    task_c, domain_c = pair_similarities(z, np.arange(4), centre=True)
    assert abs(task_c.mean()) < 0.5 and abs(domain_c.mean()) < 0.5
