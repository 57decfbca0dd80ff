"""`dill pretrain-encoder` and `dill probe --repr task|domain` on the smoke profile."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
from conftest import SMOKE, run_dill

from dill_cli.probe.similarity import pair_similarities


def _train_args(out, enc_dir, *extra):
    return ("pretrain-encoder", "--params", str(SMOKE), "--set", f"pretrain_encoder.data_dir={out}",
            "--set", f"pretrain_encoder.out_dir={enc_dir}", *extra)


def test_train_probe_and_resume_after_kill(smoke_augmented, tmp_path):
    out = smoke_augmented
    full = tmp_path / "full"
    r = run_dill(*_train_args(out, full, "--set", "pretrain_encoder.steps=8"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "L_TDD" in r.stdout
    metrics = json.loads((tmp_path / "reports" / "encoder" / "metrics.json").read_text())
    assert metrics["steps"] == 8 and np.isfinite(metrics["final"]["loss"])

    # kill -9 a second run once it has checkpointed, then resume it: same weights as the full run
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "dill_cli.cli", *_train_args(out, killed, "--set", "pretrain_encoder.steps=8")]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not (killed / "last.pt").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (killed / "encoder.pt").exists(), "the run finished before it could be killed"
    step = torch.load(killed / "last.pt", weights_only=False)["step"]
    assert 0 < step < 8
    r = run_dill(*_train_args(out, killed, "--set", "pretrain_encoder.steps=8", "--resume"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    a = torch.load(full / "encoder.pt", weights_only=False)["model"]
    b = torch.load(killed / "encoder.pt", weights_only=False)["model"]
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6)

    # resume with other parameters is refused in one line
    r = run_dill(*_train_args(out, killed, "--set", "pretrain_encoder.steps=8", "--set", "pretrain_encoder.lr=0.5",
                              "--resume"), cwd=tmp_path)
    assert r.returncode == 1 and "other parameters" in r.stderr and "Traceback" not in r.stderr

    for branch in ("task", "domain"):
        r = run_dill("probe", "--repr", branch, "--params", str(SMOKE), "--set", f"probe.data_dir={out}",
                     "--set", f"probe.encoder={full / 'encoder.pt'}", cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
        rep = json.loads((tmp_path / "reports" / "probe" / f"{branch}.json").read_text())
        assert -1 <= rep["gap"] <= 2 and rep["task_pairs"] > 0 and rep["domain_pairs"] > 0
        centred = rep["similarity_centered"]
        assert centred["task_pairs"] == rep["task_pairs"] and centred["gap"] != rep["gap"]
        assert rep["seconds"] > 0  # the report's wall time of this stage
        assert (tmp_path / "reports" / "probe" / f"{branch}_hist.png").read_bytes()[:4] == b"\x89PNG"


def test_training_is_deterministic(smoke_augmented, tmp_path):
    out = smoke_augmented
    for name in ("a", "b"):
        r = run_dill(*_train_args(out, tmp_path / name, "--set", "pretrain_encoder.steps=3"), cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-3000:]
    a = torch.load(tmp_path / "a" / "encoder.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "b" / "encoder.pt", weights_only=False)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_probe_bad_repr_and_missing_encoder(tmp_path):
    r = run_dill("probe", "--repr", "colour", "--params", str(SMOKE), cwd=tmp_path)
    assert r.returncode == 2 and "unknown representation 'colour'" in r.stderr
    r = run_dill("probe", "--repr", "task", "--params", str(SMOKE), "--set", f"probe.encoder={tmp_path}/none.pt",
                 cwd=tmp_path)
    assert r.returncode == 1 and "no such checkpoint" in r.stderr and "Traceback" not in r.stderr


def test_pair_similarities_separate_task_and_domain_latents():
    # latents that encode only the clip: task pairs ~1, domain pairs ~0
    rng = np.random.default_rng(0)
    clip = torch.from_numpy(rng.normal(size=(6, 1, 32))).repeat(1, 4, 1)
    task, domain = pair_similarities(clip + 0.01 * torch.randn(6, 4, 32), np.arange(6))
    assert task.mean() > 0.99 and abs(domain.mean()) < 0.3
    # latents that encode only the condition: the opposite
    cond = torch.from_numpy(rng.normal(size=(1, 4, 32))).repeat(6, 1, 1)
    task, domain = pair_similarities(cond + 0.01 * torch.randn(6, 4, 32), np.arange(6))
    assert domain.mean() > 0.99 and abs(task.mean()) < 0.5
    assert task.size == 6 * 6 and domain.size == 4 * 15


def test_entangled_objective_trains_the_task_branch_only(smoke_augmented, tmp_path):
    from dill_cli.train.encoder import load_encoder

    out = smoke_augmented
    ent = tmp_path / "entangled"
    r = run_dill("pretrain-encoder", "--objective", "entangled", "--params", str(SMOKE),
                 "--set", f"pretrain_encoder.data_dir={out}", "--set", f"pretrain_encoder.entangled_out_dir={ent}",
                 "--set", f"pretrain_encoder.entangled_reports_dir={tmp_path / 'rep'}",
                 "--set", "pretrain_encoder.steps=3", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    model, ck = load_encoder(ent / "encoder.pt")
    assert ck["objective"] == "entangled" and set(ck["metrics"]["final"]) == {"loss", "task"}
    assert (tmp_path / "rep" / "loss.png").exists()
    # the domain branch never trained: it is still its seeded initialisation
    torch.manual_seed(0)
    from dill_cli.models.encoders import EncoderConfig, build_encoder

    fresh = build_encoder(EncoderConfig(**ck["encoder_config"]))
    dom = {k: v for k, v in model.state_dict().items() if k.startswith("domain.")}
    assert dom and all(torch.equal(v, fresh.state_dict()[k]) for k, v in dom.items())
    bad = run_dill("pretrain-encoder", "--objective", "nope", "--params", str(SMOKE), cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "objective" in bad.stderr


def test_encoder_dis_estimator_sees_a_code_shared_by_the_branches():
    # L_TDD's L_dis term on latents whose two branches share a low-rank code, against independent ones:
    # the direct estimator rises clearly, as it does for a policy's z_curr (tests/test_losses.py)
    from dill_cli.config import PretrainEncoderConfig
    from dill_cli.errors import ConfigError
    from dill_cli.train.encoder import tdd_terms

    g = torch.Generator().manual_seed(0)
    b, d = 16, 16

    def emb(shared: bool) -> dict:
        zt, zd = torch.randn(2 * b, 2, d, generator=g), torch.randn(4 * b, 2, d, generator=g)
        dot, tod = torch.randn(2 * b, d, generator=g), torch.randn(4 * b, d, generator=g)
        if shared:  # an 8-dim code in the first dimensions of both halves of every u_i
            c1, c2 = 3 * torch.randn(2 * b, 8, generator=g), 3 * torch.randn(4 * b, 8, generator=g)
            zt[:, 0, :8], dot[:, :8], tod[:, :8], zd[:, 0, :8] = c1, c1, c2, c2
        return {"zt": zt, "zd": zd, "dom_of_task": dot, "task_of_dom": tod}

    cfg = PretrainEncoderConfig(dis_estimator="cross_correlation")
    free = tdd_terms(emb(False), cfg, torch.Generator().manual_seed(1))["dis"]
    shared = tdd_terms(emb(True), cfg, torch.Generator().manual_seed(1))["dis"]
    assert shared > 3 * free
    paper = tdd_terms(emb(True), PretrainEncoderConfig(), torch.Generator().manual_seed(1))
    assert torch.isfinite(paper["dis"]) and paper["loss"] > paper["task"] + paper["dom"]
    with pytest.raises(ConfigError, match="dis_estimator"):
        PretrainEncoderConfig(dis_estimator="hsic").validate()


def test_task_positives_label_the_global_batch_by_episode_or_task(smoke_augmented):
    # beyond the paper: pretrain_encoder.task_positives labels each task pair of a step's *global*
    # batch (two per item, in the gathered order) by its episode or task; "clip" (the paper's) adds none
    from dill_cli.config import PretrainEncoderConfig
    from dill_cli.errors import ConfigError
    from dill_cli.train.encoder import _batch, _open_data
    from dill_cli.transforms.pairs import batch_indices

    cfg = PretrainEncoderConfig(data_dir=str(smoke_augmented), task_batch=4, domain_batch=1)
    ds = _open_data(cfg)
    assert "task_groups" not in _batch(ds, 3, cfg)
    every = batch_indices(len(ds), cfg.task_batch, 3, cfg.seed)
    episodes = ds.m.arrays["task_ep"][every]
    cfg.task_positives = "episode"
    groups = _batch(ds, 3, cfg, shard=lambda idx: idx[:2])["task_groups"].numpy()  # rank 0 of two: still global
    assert groups.tolist() == np.repeat(episodes, 2).tolist()
    cfg.task_positives = "task"
    groups = _batch(ds, 3, cfg)["task_groups"].numpy()
    tasks = [ds.bank.task[int(e)] for e in np.repeat(episodes, 2)]
    assert all((groups[i] == groups[j]) == (tasks[i] == tasks[j]) for i in range(len(tasks)) for j in range(len(tasks)))
    with pytest.raises(ConfigError, match="task_positives"):
        PretrainEncoderConfig(task_positives="layout").validate()


def test_l_view_labels_the_anchors_by_their_camera_and_adds_its_term(smoke_augmented):
    # beyond the paper: pretrain_encoder.l_view > 0 labels each task pair's anchor with its recorded
    # camera (-1 where its condition re-renders it from another), and L_TDD gains the weighted term
    from dill_cli.config import PretrainEncoderConfig
    from dill_cli.errors import ConfigError
    from dill_cli.train.encoder import _batch, _open_data, tdd_terms
    from dill_cli.transforms.pairs import batch_indices
    from dill_cli.transforms.registry import VIEW_TYPES

    cfg = PretrainEncoderConfig(data_dir=str(smoke_augmented), task_batch=8, domain_batch=1, task_positives="task")
    ds = _open_data(cfg)
    assert "task_cameras" not in _batch(ds, 2, cfg)
    cfg.l_view = 0.5
    every = batch_indices(len(ds), cfg.task_batch, 2, cfg.seed)
    cams = _batch(ds, 2, cfg)["task_cameras"].numpy()
    moved = [any(sp.type in VIEW_TYPES for sp in ds.task_conditions(int(i))[0].parts) for i in every]
    want = np.where(moved, -1, ds.m.arrays["task_cam"][every])
    assert cams.tolist() == np.repeat(want, 2).tolist() and (cams >= 0).any()
    z = torch.randn(len(cams), 2, 16, generator=torch.Generator().manual_seed(0))
    emb = {"zt": z, "zd": torch.randn(4, 2, 16), "dom_of_task": torch.randn(len(cams), 16),
           "task_of_dom": torch.randn(4, 16)}
    groups = torch.from_numpy(np.repeat([ds.task_group(int(i), "task") for i in every], 2))
    with_view = tdd_terms(emb, cfg, torch.Generator().manual_seed(1), task_groups=groups,
                          task_cameras=torch.from_numpy(cams))
    cfg.l_view = 0.0
    without = tdd_terms(emb, cfg, torch.Generator().manual_seed(1), task_groups=groups)
    assert "view" not in without and with_view["view"] > 0
    assert torch.isclose(with_view["loss"], without["loss"] + 0.5 * with_view["view"])
    with pytest.raises(ConfigError, match="l_view"):
        PretrainEncoderConfig(l_view=0.5).validate()  # clip positives: no groups to centre on


def test_l_action_reads_each_clips_actions_and_its_head_stays_out_of_encoder_pt(smoke_augmented, tmp_path):
    # beyond the paper: pretrain_encoder.l_action > 0 regresses each task-pair clip's standardised actions
    # (every step of its span) from E_task through a linear head that encoder.pt does not hold
    from dill_cli.config import PretrainEncoderConfig
    from dill_cli.data.store import EpisodeStore
    from dill_cli.errors import ConfigError
    from dill_cli.train.encoder import _batch, _open_data, load_encoder, tdd_terms
    from dill_cli.transforms.pairs import batch_indices

    cfg = PretrainEncoderConfig(data_dir=str(smoke_augmented), task_batch=4, domain_batch=1, l_action=0.5)
    ds = _open_data(cfg)
    span = (ds.T - 1) * ds.stride + 1
    assert ds.action_dim == span * 7
    a = ds.m.arrays
    with EpisodeStore(smoke_augmented / "source.h5") as store:
        raw = {e: store.arrays(e)[0] for e in ds.m.meta["episodes"]}
    every = np.concatenate(list(raw.values()))
    mean, std = every.mean(0), every.std(0)
    for i in (0, len(ds) - 1):
        got = ds.task_actions(i).reshape(2, span, 7)
        for w, key in enumerate(("task_start_a", "task_start_b")):
            s = int(a[key][i])
            want = raw[int(a["task_ep"][i])][s:s + span]
            # standardised over the source (the gripper, a command in [-1, 1], left as is)
            np.testing.assert_allclose(got[w, :, :6], (want[:, :6] - mean[:6]) / std[:6], rtol=1e-4, atol=1e-4)
            np.testing.assert_allclose(got[w, :, 6], np.clip(want[:, 6], -1, 1), atol=1e-6)
    items = batch_indices(len(ds), cfg.task_batch, 2, cfg.seed)
    targets = _batch(ds, 2, cfg)["task_actions"].numpy()
    assert targets.shape == (2 * cfg.task_batch, ds.action_dim)
    np.testing.assert_array_equal(targets[2 * 1 + 1], ds.task_actions(int(items[1]))[1])  # item 1, window b
    assert "task_actions" not in _batch(ds, 2, PretrainEncoderConfig(data_dir=str(smoke_augmented)))

    # the term: the weighted mean squared error of the read-out at both conditions of every clip
    g = torch.Generator().manual_seed(0)
    emb = {"zt": torch.randn(8, 2, 16, generator=g), "zd": torch.randn(4, 2, 16, generator=g),
           "dom_of_task": torch.randn(8, 16, generator=g), "task_of_dom": torch.randn(4, 16, generator=g),
           "action": torch.randn(8, 2, ds.action_dim, generator=g)}
    target = torch.from_numpy(targets)
    on = tdd_terms(emb, cfg, torch.Generator().manual_seed(1), task_actions=target)
    off = tdd_terms(emb, PretrainEncoderConfig(), torch.Generator().manual_seed(1))
    want = ((emb["action"] - target[:, None]) ** 2).mean()
    assert "action" not in off and torch.isclose(on["action"], want)
    assert torch.isclose(on["loss"], off["loss"] + 0.5 * want)

    # a run: the term is logged, encoder.pt holds the encoder alone, and last.pt (head and all) resumes
    enc = tmp_path / "enc"
    args = _train_args(smoke_augmented, enc, "--set", "pretrain_encoder.l_action=1.0", "--set",
                       "pretrain_encoder.steps=2", "--set", f"pretrain_encoder.reports_dir={tmp_path / 'rep'}")
    r = run_dill(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    last = torch.load(enc / "last.pt", weights_only=False)["model"]
    assert any(k.startswith("action_head.") for k in last)
    r = run_dill(*args, "--resume", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    model, ck = load_encoder(enc / "encoder.pt")
    assert ck["metrics"]["resumed_from"] == 2 and np.isfinite(ck["metrics"]["final"]["action"])
    assert not any("action_head" in k for k in ck["model"]) and ck["config"]["l_action"] == 1.0
    with pytest.raises(ConfigError, match="l_action"):
        PretrainEncoderConfig(l_action=-1.0).validate()
