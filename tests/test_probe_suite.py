"""The suite probe (``dill probe --on suite``): synthetic latents score as what they hold, and the
stage runs on a real two-view collection."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import SMOKE, run_dill, save_tiny_policy
from dill_cli.probe.suite import suite_metrics


def _design(episodes_per_task: int = 6, steps: int = 5):
    """Two tasks (0: Task-L, 4: Task-R), every episode seen at both views for ``steps`` steps."""
    task, view, episode, step = [], [], [], []
    for k, t in enumerate((0, 4)):
        for e in range(episodes_per_task):
            for v in (0, 1):
                for s in range(steps):
                    task.append(t), view.append(v), episode.append(k * 100 + e), step.append(s)
    task, view, episode, step = map(np.asarray, (task, view, episode, step))
    group = np.where(task == 0, "L", "R")
    return task, view, episode, step, group


def _latent(code: np.ndarray, dim: int = 16, noise: float = 0.3, seed: int = 0) -> np.ndarray:
    """A ``dim``-d latent that holds ``code`` (N,) in a fixed direction, plus isotropic noise."""
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(2, dim))
    return direction[code] + noise * rng.normal(size=(len(code), dim))


def _turning_latent(task: np.ndarray, view: np.ndarray, rng: np.random.Generator, dim: int = 16) -> np.ndarray:
    """A latent whose task direction turns with the camera: each (view, task) has its own direction."""
    dirs = rng.normal(size=(2, 2, dim))
    return dirs[view, (task == 4).astype(int)] + 0.3 * rng.normal(size=(len(task), dim))


def test_a_view_only_latent_scores_as_the_view():
    task, view, episode, step, group = _design()
    m = suite_metrics(_latent(view), task, view, episode, step, group)
    assert m["gap"] < -0.3
    assert m["cells"]["other_task_same_view"] > m["cells"]["same_task_other_view"]
    assert m["confound_transfer_accuracy"] < 0.1  # it answers the view's task at the swapped cells
    assert all(a <= 0.75 for a in m["cross_view_accuracy"])  # at one view the tasks look alike
    assert all(a > 0.9 for a in m["cross_task_view_accuracy"])
    assert m["samples"] == len(task)


def test_a_task_only_latent_scores_as_the_task():
    task, view, episode, step, group = _design()
    m = suite_metrics(_latent((task == 4).astype(int)), task, view, episode, step, group)
    assert m["gap"] > 0.3
    assert m["confound_transfer_accuracy"] > 0.95
    assert all(a > 0.95 for a in m["cross_view_accuracy"])
    assert all(a <= 0.75 for a in m["cross_task_view_accuracy"])  # no view left to read


def test_cells_and_the_cell_matrix_are_means_over_pairs_of_other_episodes():
    task, view, episode, step, group = _design(episodes_per_task=3, steps=2)
    # a latent whose cosines are known: task 0 left -> e1, task 0 right -> e2, task 4 left -> e1 (same), ...
    z = np.zeros((len(task), 3))
    z[(task == 0) & (view == 0), 0] = 1
    z[(task == 0) & (view == 1), 1] = 1
    z[(task == 4) & (view == 0), 0] = 1
    z[(task == 4) & (view == 1), 2] = 1
    m = suite_metrics(z, task, view, episode, step, group)
    assert m["cells"]["other_task_same_view"] == pytest.approx(0.5)  # left: equal (1), right: orthogonal (0)
    assert m["cells"]["same_task_other_view"] == pytest.approx(0.0)
    assert m["cells"]["same_task_same_view"] == pytest.approx(1.0)
    assert m["cells"]["same_moment_other_view"] == pytest.approx(0.0)
    assert m["gap"] == pytest.approx(-0.5)
    assert m["cell_matrix"]["labels"] == ["task 0 @ left", "task 0 @ right", "task 4 @ left", "task 4 @ right"]
    assert np.asarray(m["cell_matrix"]["mean_cosine"])[0, 2] == pytest.approx(1.0)


def test_one_task_is_refused():
    task, view, episode, step, group = _design()
    with pytest.raises(Exception, match="two tasks"):
        suite_metrics(_latent(view), np.zeros_like(task), view, episode, step, group)


@pytest.mark.parametrize("args, message", [
    (["--repr", "task", "--on", "scenes"], "probes on pairs or suite"),
    (["--repr", "final", "--on", "pairs"], "probes on scenes or suite"),
    (["--repr", "final", "--encoder", "x.pt", "--on", "suite"], "--encoder applies"),
    (["--repr", "state", "--on", "pairs"], "probes on suite"),
    (["--repr", "task", "--on", "suite", "--encoder", "missing.pt"], "not found"),
])
def test_bad_suite_probe_options_are_one_line(args, message, tmp_path):
    r = run_dill("probe", *args, "--params", str(SMOKE), "--set", f"probe.data_dir={tmp_path}", cwd=tmp_path)
    assert r.returncode != 0
    assert "Traceback" not in r.stderr and message in (r.stderr + r.stdout)


def test_suite_probe_of_an_encoder_and_a_policy(smoke_encoders, tmp_path):
    """On the smoke collection's two-view split: the encoder's three latents and a policy's two."""
    out = smoke_encoders
    reports = tmp_path / "reports"
    common = ["--params", str(SMOKE), "--set", f"probe.data_dir={out}", "--set", f"probe.reports_dir={reports}"]
    r = run_dill("probe", "--repr", "task", "--on", "suite", "--encoder", str(out / "encoder" / "encoder.pt"),
                 *common, cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    enc = json.loads((reports / "suite_encoder.json").read_text())
    assert set(enc["latents"]) == {"task_future", "task_current", "domain"}
    for m in enc["latents"].values():
        assert len(m["cross_view_accuracy"]) == 2 and 0 <= m["confound_transfer_accuracy"] <= 1
        assert np.isfinite(m["gap"])
    assert set(enc["views"]) == {"left", "right"} and (reports / "suite_encoder.png").stat().st_size > 0
    r = run_dill("probe", "--repr", "state", "--on", "suite", "--encoder", str(out / "encoder" / "encoder.pt"),
                 *common, cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    state = json.loads((reports / "suite_oracle_state.json").read_text())["latents"]["oracle_state"]
    assert state["gap"] > 0 and state["cross_view_accuracy"] == [1.0, 1.0]  # view-invariant by construction
    assert state["confound_transfer_accuracy"] == 1.0
    policy = save_tiny_policy(tmp_path / "policy.pt")
    r = run_dill("probe", "--repr", "final", "--on", "suite", "--policy", str(policy), "--run", "tiny",
                 *common, cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    pol = json.loads((reports / "suite_tiny.json").read_text())
    assert set(pol["latents"]) == {"z_look", "z_curr"} and pol["samples"] == enc["samples"]
    assert "other task" in r.stdout and "confound" in r.stdout


def test_probe_noise_tells_a_read_out_that_turns_with_the_view_from_one_that_cannot_tell_the_tasks():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from probe_noise import bootstrap, within_view_accuracy

    task, view, episode, step, group = _design(episodes_per_task=8)
    turning = _turning_latent(task, view, np.random.default_rng(1))
    assert all(a > 0.95 for a in within_view_accuracy(turning, task, view, episode, (1.0,)))
    view_only = _latent(view)
    assert all(a <= 0.75 for a in within_view_accuracy(view_only, task, view, episode, (1.0,)))

    task_only = _latent((task == 4).astype(int))
    draws = bootstrap(task_only, task, view, episode, draws=5, seed=0, cs=(1.0,))
    assert len(draws) == 5 and all(min(d["cross_view_accuracy"]) > 0.95 and d["gap"] > 0.3 for d in draws)


def test_the_cross_view_auc_tells_a_task_direction_shifted_by_the_view_from_one_that_does_not_carry():
    from dill_cli.probe.suite import task_or_view

    task, view, episode, step, group = _design(episodes_per_task=8)
    rng = np.random.default_rng(2)
    along = rng.normal(size=16)
    along /= np.linalg.norm(along)
    # one task direction at both cameras, but the right camera moves every sample far along it
    shifted = np.outer(np.where(task == 4, 1.0, -1.0) + 4.0 * view, along) + 0.3 * rng.normal(size=(len(task), 16))
    m = task_or_view(shifted, task, view, episode, (1.0,), auc=True)
    assert all(a <= 0.6 for a in m["cross_view_accuracy"])  # the threshold is the wrong one at the other view
    assert all(a > 0.95 for a in m["cross_view_auc"])  # but the order of the tasks carries
    turning = _turning_latent(task, view, rng)
    assert min(task_or_view(turning, task, view, episode, (1.0,), auc=True)["cross_view_auc"]) < 0.9
    assert "cross_view_auc" not in task_or_view(shifted, task, view, episode, (1.0,))
