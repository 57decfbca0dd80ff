"""The default profile's suite end to end at smoke size: collect -> finetune -> evaluate -> probe on the spatial suite."""

from __future__ import annotations

import json

import pytest

from conftest import SMOKE, run_dill
from dill_cli.data.store import EpisodeStore
from dill_cli.sim.suites import spatial


@pytest.fixture(scope="module")
def spatial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("spatial")
    common = ["--params", str(SMOKE), "--set", "collect.suite=spatial", "--set", f"collect.out_dir={out}"]
    r = run_dill("collect", "--split", "confounded", *common, cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    train = ["--params", str(SMOKE), "--set", f"finetune.data_dir={out}", "--set", "finetune.init=scratch",
             "--set", f"finetune.out_dir={out / 'policy'}", "--set", f"finetune.reports_dir={out / 'reports'}"]
    r = run_dill("finetune", "--variant", "base", "--split", "confounded", *train, cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def test_collect_stores_fixed_training_initial_states(spatial_run):
    with EpisodeStore(spatial_run / "confounded.h5") as store:
        infos = store.infos
        assert len(infos) == 10
        assert {i.task_id for i in infos} == {f"spatial/{t}" for t in spatial.TASKS}
        assert all(i.seed in spatial.TRAIN_SEEDS and i.success for i in infos)
        for i in infos:  # Task-L at the left views, Task-R at the right views
            k = spatial.task_by_name(i.task_id.split("/")[1]).index
            lo, hi = (10, 25) if k in spatial.TASK_L else (55, 70)
            assert lo <= i.view_azimuth <= hi


def test_evaluate_and_probe_a_spatial_policy(spatial_run):
    out = spatial_run
    policy = out / "policy" / "base" / "confounded" / "policy.pt"
    r = run_dill("evaluate", "--protocol", "shortcut", "--policy", str(policy), "--params", str(SMOKE),
                 "--set", "evaluate.suite=spatial", "--set", "evaluate.shortcut.episodes_per_condition=1",
                 "--set", "evaluate.max_steps.place=12", "--set", f"evaluate.reports_dir={out / 'eval'}", cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    m = json.loads((out / "eval" / "base_confounded" / "shortcut.json").read_text())
    assert m["suite"] == "spatial" and m["episodes"] == 3
    counter = m["conditions"]["counter_ood"]
    assert counter["shortcut_graded"]["n"] == 1 and set(counter["stages"]) >= {"completed", "grasped", "none"}
    rows = json.loads((out / "eval" / "base_confounded" / "shortcut_episodes.json").read_text())
    assert all(row["seed"] in spatial.EVAL_SEEDS and "went_for" in row and "stage" in row for row in rows)
    r = run_dill("probe", "--repr", "final", "--policy", str(policy), "--params", str(SMOKE),
                 "--set", "probe.final.suite=spatial", "--set", f"probe.data_dir={out}",
                 "--set", f"probe.reports_dir={out / 'probe'}", cwd=out)
    assert r.returncode == 0, r.stderr[-3000:]
    assert list((out / "probe").glob("final_*.json"))
