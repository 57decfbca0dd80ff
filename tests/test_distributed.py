"""Data-parallel training (DDP, 2 gloo processes on the CPU) against one process on the same global batch.

What is compared, and how closely:

* the gradients of a toy loss with L_policy's structure (a local L1 term, InfoNCE and
  SIGReg on gathered rows): rtol 1e-5 / atol 1e-6 (float32 rounding only);
* the per-step loss history of the smoke encoder (L_TDD, 4 steps; the entangled objective,
  2 steps through the CLI) and of the smoke policy (pretraining 3 steps, finetuning 2):
  step 0 to rel 1e-5 (same weights, same global batch: only the order of float
  reductions may differ), later steps to rel 1e-4 (the gradient all-reduce sums in another
  order, and Adam's first steps, ~lr * sign(g), can amplify float noise in near-zero
  gradients). Measured on a 2-core CPU, torch 2.13: step 0 equal to the bit, later steps
  <= 3.4e-7. The differences are printed (``pytest -s``).

Files: rank 0 alone writes (every output of dill is renamed into place, and each rank logs
its renames); the encoder targets are computed once, by rank 0, and loaded by rank 1.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import REPO, SMOKE
from ddp_worker import configs, toy_loss, toy_problem

from dill_cli.errors import ConfigError
from dill_cli.train.distributed import Dist, distributed

WORKER = Path(__file__).with_name("ddp_worker.py")
FIRST_RTOL, LATER_RTOL = 1e-5, 1e-4


def _torchrun(*args: str, cwd: Path, timeout: int = 600) -> subprocess.CompletedProcess:
    with socket.socket() as s:  # a free port for the rendezvous
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc-per-node=2",
                           "--master-addr=127.0.0.1", f"--master-port={port}", *args],
                          cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)


def _compare(name: str, ddp: list[dict], single: list[dict]) -> None:
    """Per-step, per-term relative differences, within FIRST_RTOL at step 0 and LATER_RTOL after."""
    assert len(ddp) == len(single), name
    worst = []
    for step, (a, b) in enumerate(zip(ddp, single)):
        assert set(a) == set(b), name
        rel = {k: abs(a[k] - b[k]) / max(abs(b[k]), 1e-8) for k in b if k != "lr"}
        assert a["lr"] == b["lr"]
        worst.append(max(rel.values()))
        tol = FIRST_RTOL if step == 0 else LATER_RTOL
        assert max(rel.values()) <= tol, f"{name} step {step}: {rel} (tolerance {tol})"
    print(f"\n{name}: max relative loss difference per step {['%.1e' % w for w in worst]}")


@pytest.fixture(scope="module")
def ddp(smoke_encoders, tmp_path_factory):
    """The worker under torchrun: (out dir, [rank 0 report, rank 1 report])."""
    out = tmp_path_factory.mktemp("ddp")
    r = _torchrun(str(WORKER), str(smoke_encoders), str(out), cwd=out)
    assert r.returncode == 0, r.stderr[-4000:]
    return out, [json.loads((out / f"rank{i}.json").read_text()) for i in range(2)]


@pytest.fixture(scope="module")
def single(smoke_encoders, tmp_path_factory):
    """The same runs in this process (no torchrun): the references."""
    from dill_cli.train.encoder import run_pretrain_encoder
    from dill_cli.train.policy import run_finetune, run_pretrain_policy

    out = tmp_path_factory.mktemp("single")
    cfgs = configs(smoke_encoders, out)
    ref = {"encoder": run_pretrain_encoder(cfgs["encoder"], device="cpu")}
    ref["encoder_history"] = json.loads((Path(cfgs["encoder"].reports_dir) / "history.json").read_text())
    run_pretrain_policy(cfgs["pretrain"], cfgs["policy"], "dill", device="cpu")
    run_finetune(cfgs["finetune"], cfgs["policy"], "dill", "confounded", device="cpu")
    for stage, sub in (("pretrain", "pretrain"), ("finetune", "confounded")):
        ref[f"{stage}_history"] = torch.load(out / "policy" / "dill" / sub / "last.pt", weights_only=False)["history"]
    return out, ref


def test_gathered_losses_give_the_single_process_gradients(ddp):
    _, ranks = ddp
    model, x, a, zt = toy_problem()
    losses = toy_loss(model, x, a, zt)
    losses["loss"].backward()
    for rep in ranks:  # DDP leaves the same averaged gradients on every rank
        assert rep["world_size"] == 2
        for k, v in losses.items():
            assert rep["toy"]["losses"][k] == pytest.approx(float(v.detach()), rel=1e-5)
        for n, p in model.named_parameters():
            torch.testing.assert_close(torch.tensor(rep["toy"]["grads"][n]), p.grad, rtol=1e-5, atol=1e-6)


def test_encoder_and_policy_losses_match_one_process(ddp, single):
    _, (rank0, rank1) = ddp
    _, ref = single
    for key in ("encoder_history", "pretrain_history", "finetune_history"):
        _compare(key, rank0[key], ref[key])
    assert rank0["pretrain"]["terms"] == ["act", "dis", "ground", "look"] and rank0["pretrain"]["world_size"] == 2
    # every rank reports the same (all-reduced) history
    assert rank1["encoder"]["final"] == rank0["encoder"]["final"]


def test_only_rank_zero_writes_and_targets_are_cached_once(ddp):
    out, (rank0, rank1) = ddp
    assert rank1["writes"] == []
    names = {Path(p).name for p in rank0["writes"]}
    assert {"last.pt", "encoder.pt", "metrics.json", "history.json", "loss.png", "policy.pt", "pretrain.json",
            "confounded.json"} <= names
    caches = [p for p in rank0["writes"] if "/cache/" in p]
    assert caches and len(caches) == len(set(caches))  # each target key computed and saved once
    assert rank0["pretrain"]["targets_from_cache"] is False and rank1["pretrain"]["targets_from_cache"] is True


def test_resume_under_ddp_continues_exactly(ddp):
    out, (rank0, _) = ddp
    assert rank0["encoder_resumed"]["resumed_from"] == 2
    assert rank0["encoder_resumed_history"] == rank0["encoder_history"]
    a = torch.load(out / "encoder_full.pt", weights_only=False)["model"]
    b = torch.load(out / "encoder" / "encoder.pt", weights_only=False)["model"]
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-6, atol=1e-7)


def test_cli_module_runs_under_torchrun(smoke_encoders, tmp_path):
    """``torchrun -m dill_cli.cli`` (the entangled objective): one summary, the single-process losses."""
    from dill_cli.config import load_section
    from dill_cli.train.encoder import run_pretrain_encoder

    sets = [f"pretrain_encoder.data_dir={smoke_encoders}", "pretrain_encoder.steps=2", "pretrain_encoder.threads=1",
            f"pretrain_encoder.entangled_out_dir={tmp_path / 'ddp'}",
            f"pretrain_encoder.entangled_reports_dir={tmp_path / 'ddp_reports'}"]
    r = _torchrun("-m", "dill_cli.cli", "pretrain-encoder", "--objective", "entangled", "--device", "cpu",
                  "--params", str(SMOKE), *[a for s in sets for a in ("--set", s)], cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-4000:]
    assert r.stdout.count("dill pretrain-encoder --objective entangled") == 1  # rank 0's summary only
    ddp_hist = json.loads((tmp_path / "ddp_reports" / "history.json").read_text())
    one = [f"pretrain_encoder.entangled_out_dir={tmp_path / 'one'}",
           f"pretrain_encoder.entangled_reports_dir={tmp_path / 'one_r'}"]
    cfg = load_section("pretrain_encoder", SMOKE, sets + one)
    run_pretrain_encoder(cfg, objective="entangled", device="cpu")
    _compare("entangled (CLI)", ddp_hist, json.loads((tmp_path / "one_r" / "history.json").read_text()))


def test_shards_are_equal_contiguous_slices_and_the_batch_must_divide():
    idx = np.arange(10, 18)
    assert [Dist(r, 2).shard(idx).tolist() for r in range(2)] == [[10, 11, 12, 13], [14, 15, 16, 17]]
    assert Dist().shard(idx) is not None and Dist().shard(idx).tolist() == idx.tolist()
    with pytest.raises(ConfigError, match="'pretrain_policy.batch'.*divisible by the world size 3"):
        Dist(0, 3).check_divisible(8, "pretrain_policy.batch")
    with pytest.raises(ConfigError, match="not divisible"):
        Dist(0, 3).shard(idx)
    x = torch.randn(3, 2, requires_grad=True)
    assert Dist().gather(x) is x  # one process: no collectives, the same tensor


def test_single_process_context_is_a_no_op(monkeypatch):
    for k in ("RANK", "WORLD_SIZE", "LOCAL_RANK"):
        monkeypatch.delenv(k, raising=False)
    with distributed("cpu") as d:
        assert (d.rank, d.world_size, d.enabled, d.is_main, d.device.type) == (0, 1, False, True, "cpu")
        assert not torch.distributed.is_initialized()
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.delenv("MASTER_ADDR", raising=False)
    monkeypatch.delenv("MASTER_PORT", raising=False)
    with pytest.raises(ConfigError, match="launch the stage with torchrun"):
        with distributed("cpu"):
            pass
