"""`dill pretrain-policy` / `dill finetune` on the smoke profile: variants, checkpoints, resume."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
import torch
from conftest import SMOKE, run_dill

from dill_cli.config import load_section
from dill_cli.train.policy import run_dir, run_finetune, run_pretrain_policy
from dill_cli.inference import load_controller, load_policy, read_policy
from dill_cli.train.variants import VARIANTS

# Every variant also has the small backbone's grounding auxiliary (the smoke profile turns it on).
EXPECTED_TERMS = {v: sorted(t + ["ground"]) for v, t in {
    "base": ["act"], "base_sa": ["act"], "entangled_la": ["act", "look"], "dill_wo_ch": ["act", "look"],
    "dill_wo_la": ["act", "dis"], "dill": ["act", "dis", "look"], "dill_current": ["act", "dis", "look"],
    "dill_oracle": ["act", "dis", "look"]}.items()}


def _sets(data, out, extra=()):
    return [f"{sec}.{k}={v}" for sec in ("pretrain_policy", "finetune")
            for k, v in (("data_dir", data), ("encoder", data / "encoder" / "encoder.pt"),
                         ("entangled_encoder", data / "encoder_entangled" / "encoder.pt"),
                         ("out_dir", out / "policy"), ("reports_dir", out / "reports"))] + list(extra)


def _cfgs(data, out, *extra):
    sets = _sets(data, out, extra)
    return (load_section("pretrain_policy", SMOKE, sets), load_section("finetune", SMOKE, sets),
            load_section("policy", SMOKE, sets))


@pytest.fixture(scope="module")
def trained(smoke_encoders, tmp_path_factory):
    """Every variant pretrained and tuned on the confounded split (in-process, a few steps)."""
    out = tmp_path_factory.mktemp("policies")
    pre, fin, model = _cfgs(smoke_encoders, out)
    metrics = {}
    for v in VARIANTS:
        metrics[v] = (run_pretrain_policy(pre, model, v), run_finetune(fin, model, v, "confounded"))
    return out, pre, fin, model, metrics


def test_every_variant_trains_its_own_loss_terms(trained):
    out, pre, fin, _, metrics = trained
    for v, (m_pre, m_fin) in metrics.items():
        assert m_pre["terms"] == EXPECTED_TERMS[v], v
        assert m_fin["terms"] == EXPECTED_TERMS[v], v
        assert all(np.isfinite(x) for x in m_fin["final"].values())
        # SA only in pretraining, only for the variants that have it
        assert m_pre["augmented_versions"] == (1 + pre.sa_conditions if VARIANTS[v].source_augmentation else 1)
        assert m_fin["augmented_versions"] == 1 and m_fin["seed"] == fin.seed == m_pre["seed"]
        assert m_fin["peak_rss_mb"] > 100  # the tuning process's max RSS (the cost table's peak memory)
        assert json.loads((out / "reports" / v / "confounded.json").read_text())["variant"] == v
        assert (out / "reports" / v / "pretrain_loss.png").exists()


def test_checkpoint_is_self_contained_and_holds_no_encoder(trained):
    out, pre, fin, _, _ = trained
    model, tok, stats, meta = read_policy(run_dir(fin, "dill", "confounded") / "policy.pt")
    assert meta["variant"] == "dill" and meta["stage"] == "finetune" and meta["split"] == "confounded"
    assert meta["resolution"] == 32 and meta["replan_every"] == fin.replan_every
    assert not any(k.startswith(("encoder", "task.", "domain.")) for k in model.state_dict())
    # the finetuned vocabulary grew with the suite's colours, keeping the pretraining ids
    _, tok_pre, _, _ = read_policy(run_dir(pre, "dill", None) / "policy.pt")
    assert tok.words[:len(tok_pre.words)] == tok_pre.words and "red" in tok.words
    assert model.backbone.word.num_embeddings == tok.vocab_size


def test_checkpoint_round_trip_gives_identical_actions(trained, smoke_encoders, tmp_path):
    from dill_cli.data.store import EpisodeStore
    from dill_cli.interface import Frame, Observation

    out, _, fin, _, _ = trained
    path = run_dir(fin, "dill", "confounded") / "policy.pt"
    model, tok, stats, _ = read_policy(path)
    with EpisodeStore(smoke_encoders / "confounded.h5") as store:
        info = store.infos[0]
        rgb, seg = store.frames(0, info.cameras[0], 3, 4)
        proprio = store.arrays(0)[1][3]
    obs = Observation({info.cameras[0]: Frame(rgb[0], seg[0])}, proprio)
    policy = load_policy(path)
    a1 = policy.predict_chunk(obs, info.instruction)
    with torch.no_grad():
        ids, mask = tok.encode([info.instruction])
        direct = stats.denormalize(model(torch.from_numpy(rgb.transpose(0, 3, 1, 2).copy()), ids, mask,
                                         torch.from_numpy(proprio[None, :8].astype(np.float32)))["actions"])
    assert a1.shape == (4, 7) and a1.dtype == np.float32
    np.testing.assert_array_equal(a1, direct[0].numpy())
    from dill_cli.inference import save_policy

    save_policy(tmp_path / "copy.pt", model, tok, stats, variant="dill", stage="finetune", split="confounded",
                resolution=32, replan_every=2)
    np.testing.assert_array_equal(load_policy(tmp_path / "copy.pt").predict_chunk(obs, info.instruction), a1)
    # receding horizon: one chunk per replan_every actions
    ctrl = load_controller(path)
    calls = []
    ctrl.policy.predict_chunk = lambda o, i, f=ctrl.policy.predict_chunk: calls.append(1) or f(o, i)
    ctrl.reset()
    acts = [ctrl.act(obs, info.instruction) for _ in range(5)]
    assert len(calls) == 3 and all(a.shape == (7,) for a in acts)
    np.testing.assert_array_equal(acts[1], a1[1])
    assert policy.latent(obs, info.instruction).shape == (2 * 16,)


def test_targets_are_cached_and_training_is_deterministic(trained, smoke_encoders, tmp_path):
    import shutil

    out, pre, _, model, metrics = trained
    # one cache file per target: dill_wo_ch computes E_task(o+), dill_wo_la E_dom(o+), dill reuses both,
    # dill_current needs E_task of the current chunk, which no variant before it computed
    for v, hit in (("dill_wo_ch", False), ("dill_wo_la", False), ("dill", True), ("dill_current", False)):
        assert metrics[v][0]["targets_from_cache"] is hit and metrics[v][1]["targets_from_cache"] is hit, v
    # a second run (fresh output dir, same cache) gives the same weights
    again = dataclasses.replace(pre, out_dir=str(tmp_path / "again"), reports_dir=str(tmp_path / "rep"))
    shutil.copytree(out / "policy" / "cache", tmp_path / "again" / "cache")
    m = run_pretrain_policy(again, model, "dill")
    assert m["targets_from_cache"]
    a = torch.load(tmp_path / "again" / "dill" / "pretrain" / "policy.pt", weights_only=False)["model"]
    b = torch.load(out / "policy" / "dill" / "pretrain" / "policy.pt", weights_only=False)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_resume_continues_exactly(smoke_encoders, tmp_path):
    pre, _, model = _cfgs(smoke_encoders, tmp_path, "pretrain_policy.steps=6")
    full = run_pretrain_policy(dataclasses.replace(pre, out_dir=str(tmp_path / "full")), model, "dill")

    class Killed(Exception):
        pass

    def die(step, row):
        if step == 4:  # after the step-4 checkpoint, before step 5 is saved
            raise Killed

    cut = dataclasses.replace(pre, out_dir=str(tmp_path / "cut"))
    with pytest.raises(Killed):
        run_pretrain_policy(cut, model, "dill", on_step=die)
    resumed = run_pretrain_policy(cut, model, "dill", resume=True)
    assert resumed["resumed_from"] == 4
    a = torch.load(tmp_path / "full" / "dill" / "pretrain" / "policy.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "cut" / "dill" / "pretrain" / "policy.pt", weights_only=False)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert resumed["final"]["loss"] == pytest.approx(full["final"]["loss"], rel=1e-6)


def test_cli_end_to_end_and_errors(smoke_encoders, tmp_path):
    sets = [a for s in _sets(smoke_encoders, tmp_path) for a in ("--set", s)]
    r = run_dill("pretrain-policy", "--variant", "dill", "--params", str(SMOKE), *sets, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "L_policy" in r.stdout and "L_look" in r.stdout
    # finetune.per_split: keys that one split sets otherwise (here the steps and seed of the original split)
    r = run_dill("finetune", "--variant", "dill", "--split", "original", "--params", str(SMOKE), *sets,
                 "--set", "finetune.per_split={original: {steps: 3, seed: 7}, confounded: {steps: 1}}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (tmp_path / "policy" / "dill" / "original" / "policy.pt").exists()
    m = json.loads((tmp_path / "reports" / "dill" / "original.json").read_text())
    assert (m["steps"], m["seed"]) == (3, 7)
    assert re.search(r"dill original\b.*: \d+/3 \(", r.stdout + r.stderr), r.stderr[-2000:]  # the bar: the split's steps
    # a seed run tunes under its own out_dir from the one run's pretraining (finetune.start_dir)
    seeded = ("--set", f"finetune.out_dir={tmp_path / 'seed1'}", "--set", f"finetune.reports_dir={tmp_path / 'rs1'}",
              "--set", "finetune.per_split={original: {steps: 1}}")
    r = run_dill("finetune", "--variant", "dill", "--split", "original", "--params", str(SMOKE), *sets, *seeded,
                 "--set", f"finetune.start_dir={tmp_path / 'policy'}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    m = json.loads((tmp_path / "rs1" / "dill" / "original.json").read_text())
    assert m["init"] == str(tmp_path / "policy" / "dill" / "pretrain" / "policy.pt")
    r = run_dill("finetune", "--variant", "dill", "--split", "original", "--params", str(SMOKE), *sets, *seeded,
                 cwd=tmp_path)  # no start_dir: the start is looked for under its own out_dir, where there is none
    assert r.returncode == 1 and "pretrain-policy --variant dill" in r.stderr, r.stderr[-2000:]
    # --run: a second tuning of one variant in its own folder (the paper's pipeline row, dill_pretrained)
    r = run_dill("finetune", "--variant", "dill", "--split", "original", "--run", "dill_pretrained", "--params",
                 str(SMOKE), *sets, "--set", "finetune.per_split={original: {steps: 1}}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    m = json.loads((tmp_path / "reports" / "dill_pretrained" / "original.json").read_text())
    assert (m["variant"], m["run"], m["steps"]) == ("dill", "dill_pretrained", 1)
    assert m["init"] == str(tmp_path / "policy" / "dill" / "pretrain" / "policy.pt")
    assert (tmp_path / "policy" / "dill_pretrained" / "original" / "policy.pt").exists()
    before = (tmp_path / "policy" / "dill" / "original" / "policy.pt").read_bytes()
    for args, code, words in (
        (("finetune", "--variant", "dill", "--run", "../x"), 2, "bad run name"),
        (("pretrain-policy", "--variant", "nope"), 2, "unknown variant"),
        (("finetune", "--variant", "dill", "--split", "nope"), 2, "unknown split"),
        (("finetune", "--variant", "base"), 1, "pretrain-policy --variant base"),
        (("pretrain-policy", "--variant", "dill", "--set", "pretrain_policy.encoder=/nonexistent.pt"), 1,
         "pretrain-encoder"),
        (("pretrain-policy", "--variant", "dill", "--set", "pretrain_policy.batch=1"), 2, "batch"),
        (("finetune", "--variant", "dill", "--set", "finetune.per_split={original: {stepz: 1}}"), 2,
         "finetune.per_split.original.stepz"),
        (("finetune", "--variant", "dill", "--set", "finetune.per_split={source: {steps: 1}}"), 2, "not a split"),
        (("finetune", "--variant", "dill", "--split", "original", "--set", "finetune.lr=0.5", "--resume"), 1,
         "other parameters"),
        (("finetune", "--variant", "dill", "--split", "original", "--set", "finetune.init=scratch",
          "--set", "policy.image_stride=12"), 2, "does not divide the dataset's 32 px images"),
    ):
        r = run_dill(args[0], "--params", str(SMOKE), *sets, *args[1:], cwd=tmp_path)
        assert r.returncode == code, (args, r.stderr[-2000:])
        assert r.stderr.strip().count("\n") == 0 and words in r.stderr, (args, r.stderr)
    assert (tmp_path / "policy" / "dill" / "original" / "policy.pt").read_bytes() == before
