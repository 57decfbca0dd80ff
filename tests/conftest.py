"""Shared fixtures: synthetic episode records keep store tests independent of simulators."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dill_cli.sim.base import CameraPose, segmentation_labels
from dill_cli.sim.recording import CameraTrack, EpisodeRecord


def make_record(seed: int = 0, steps: int = 6, size: int = 16, cameras=("az000", "az045")) -> EpisodeRecord:
    rng = np.random.default_rng(seed)
    tracks = {
        name: CameraTrack(CameraPose(azimuth=float(i * 45)),
                          rng.integers(0, 256, (steps, size, size, 3), dtype=np.uint8),
                          rng.integers(0, 6, (steps, size, size), dtype=np.uint8))
        for i, name in enumerate(cameras)
    }
    return EpisodeRecord(simulator="robosuite", task_id="suite/pick_red", instruction="pick up the red cube",
                         seed=seed, success=True, actions=rng.normal(size=(steps, 7)).astype(np.float32),
                         proprio=rng.normal(size=(steps, 9)).astype(np.float32),
                         states=rng.normal(size=(steps, 20)), cameras=tracks,
                         segmentation_labels=segmentation_labels(["red", "green"]), view_azimuth=0.0,
                         attrs={"executed_task": 0})


@pytest.fixture
def record_factory():
    return make_record


REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "configs" / "smoke.yaml"


def run_dill(*args, cwd=REPO, timeout=900):
    """Run the real ``dill`` CLI in a subprocess (the way users and DVC run it)."""
    return subprocess.run([sys.executable, "-m", "dill_cli.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="session")
def smoke_collect(tmp_path_factory):
    """`dill collect` with the smoke profile, once per test session: (out_dir, completed process)."""
    out = tmp_path_factory.mktemp("smoke")
    r = run_dill("collect", "--params", str(SMOKE), "--set", f"collect.out_dir={out}", cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    return out, r


@pytest.fixture(scope="session")
def smoke_augmented(smoke_collect):
    """The smoke collection after `dill augment` (textures, re-rendered views, pairs)."""
    out, _ = smoke_collect
    if not (out / "pairs.npz").exists():
        r = run_dill("augment", "--params", str(SMOKE), "--set", f"augment.data_dir={out}", cwd=out)
        assert r.returncode == 0, r.stderr[-3000:]
    return out


@pytest.fixture(scope="session")
def smoke_encoders(smoke_augmented):
    """The smoke data dir with a Task-Domain Encoder (encoder/) and an entangled one (encoder_entangled/)."""
    out = smoke_augmented
    for objective, key in (("tdd", "out_dir"), ("entangled", "entangled_out_dir")):
        sub = "encoder" if objective == "tdd" else "encoder_entangled"
        if not (out / sub / "encoder.pt").exists():
            r = run_dill("pretrain-encoder", "--objective", objective, "--params", str(SMOKE),
                         "--set", f"pretrain_encoder.data_dir={out}", "--set", f"pretrain_encoder.{key}={out / sub}",
                         "--set", f"pretrain_encoder.reports_dir={out / 'reports'}",
                         "--set", f"pretrain_encoder.entangled_reports_dir={out / 'reports_entangled'}", cwd=out)
            assert r.returncode == 0, r.stderr[-3000:]
    return out


SMOKE_FIXTURES = ("smoke_collect", "smoke_augmented", "smoke_encoders")
#: fixtures that start a simulator (or run rollouts in one): a test that uses one is marked ``sim``
SIM_FIXTURES = SMOKE_FIXTURES + (
    "adapter", "source",        # test_maniskill: a ManiSkill3 adapter / episode source
    "env",                      # test_robosuite_adapter, test_suite: a robosuite scene
    "scene", "calibration",     # test_eval: a suite scene; expert and view-follower rollouts
    "probe_scene",              # test_probe_final: a suite scene
)


def pytest_collection_modifyitems(config, items):
    """Markers and groups.

    ``sim``: the test starts a simulator (through a fixture of ``SIM_FIXTURES`` or its own
    ``@pytest.mark.sim``); ``pytest -m "not sim"`` is the fast inner loop of unit tests.

    Groups for `pytest -n` (pytest-xdist, ``--dist loadgroup``): every test that needs the
    session-scoped smoke collection runs in one worker, so that it is built once; every other
    test runs with the rest of its module, so that module-scoped fixtures are built once too."""
    for item in items:
        fixtures = getattr(item, "fixturenames", ())
        if any(name in SIM_FIXTURES for name in fixtures):
            item.add_marker(pytest.mark.sim)
        uses_smoke = any(name in SMOKE_FIXTURES for name in fixtures)
        item.add_marker(pytest.mark.xdist_group("smoke" if uses_smoke else item.nodeid.split("::")[0]))


@pytest.fixture(scope="module")
def one_torch_thread():
    """Small tensors on a shared 2-core machine: one thread avoids OpenMP contention."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def save_tiny_policy(path: Path, action_scale: float = 1.0, replan_every: int = 4) -> Path:
    """A random-weight dill checkpoint at the smoke profile's size (32 px), saved the way training saves it."""
    import torch

    from dill_cli.config import load_section
    from dill_cli.data.action_stats import ActionStats
    from dill_cli.inference import save_policy
    from dill_cli.models.policy import build_policy
    from dill_cli.models.tokenizer import Tokenizer
    from dill_cli.sim.suites.colour import SUITE_TASKS

    torch.manual_seed(0)
    model_cfg = load_section("policy", SMOKE)
    tok = Tokenizer.build([t.instruction for t in SUITE_TASKS], max_len=model_cfg.max_text_len)
    model = build_policy(model_cfg, tok.vocab_size)
    stats = ActionStats.from_actions(np.random.default_rng(0).normal(size=(32, 7)) * action_scale)
    save_policy(path, model, tok, stats, variant="dill", stage="finetune", split="confounded", resolution=32,
                replan_every=replan_every)
    return path
