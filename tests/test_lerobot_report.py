"""An external model's row in `dill report`: ``eval_external/<run>/shortcut.json`` + ``model.json``.

The metrics come from the evaluator's own ``shortcut_metrics`` over the real shortcut plan (as in
test_report.py); model.json from examples/lerobot_policy/record_model.py over a lerobot-train log.
Needs no LeRobot environment.
"""

from __future__ import annotations

import importlib.util
import json

import pytest

from conftest import REPO
from dill_cli.config import StudyConfig
from dill_cli.eval.metrics import shortcut_metrics
from dill_cli.report.run import run_report
from test_report import EPISODES, _cells, _cfg, _eval_cfg, _eval_file, _row, _write, shortcut_results

STUDY = StudyConfig(variants=["base"], seed_variants=[], pipeline_variants=[], robustness_variants=[])


def _record_model():
    spec = importlib.util.spec_from_file_location("record_model", REPO / "examples/lerobot_policy/record_model.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _lerobot_run(tmp_path):
    """A lerobot-train output as LeRobot writes it: pretrained_model/{train_config,config}.json and its log."""
    pretrained = tmp_path / "train/checkpoints/last/pretrained_model"
    pretrained.mkdir(parents=True)
    (pretrained / "train_config.json").write_text(json.dumps(
        {"seed": 3, "steps": 1500, "batch_size": 32, "dataset": {"repo_id": "local/dill_confounded", "root": "/x"}}))
    (pretrained / "config.json").write_text(json.dumps({"type": "act", "chunk_size": 8, "n_action_steps": 4}))
    log = tmp_path / "train.log"
    log.write_text("INFO num_learnable_params=15550983 (16M)\n"
                   "INFO ot_train.py:435 step:50 smpl:2K ep:33 epch:0.33 loss:2.500 grdn:9.1 lr:1.0e-04\n"
                   "Training: 90%|... INFO ot_train.py:435 step:1K smpl:32K ep:651 epch:6.51 loss:0.412 grdn:3.3\n"
                   "INFO ot_train.py:435 step:1.5K smpl:48K ep:977 epch:9.77 loss:0.305 grdn:2.0 lr:1.0e-04\n")
    return pretrained, log


def test_record_model_reads_lerobots_files(tmp_path):
    pretrained, log = _lerobot_run(tmp_path)
    m = _record_model().record(pretrained, log, 600.0)
    assert m["loss_curve"] == [(50, 2.5), (1000, 0.412), (1500, 0.305)]  # lerobot's "1K", "1.5K" counts
    assert (m["label"], m["steps"], m["batch_size"], m["seed"], m["final_loss"]) == ("LeRobot ACT", 1500, 32, 3, 0.305)
    assert m["seconds_per_step"] == pytest.approx(0.4) and m["learnable_params"] == 15550983


def _tree(tmp_path, with_model: bool):
    reports = tmp_path / "reports"
    cfg = _eval_cfg(reports / "eval")
    res = shortcut_results(cfg, (9, 0, 0), 4)
    _write(reports / "eval" / "base" / "shortcut.json", _eval_file(cfg, "shortcut", "base", shortcut_metrics(res), len(res)))
    res = shortcut_results(cfg, (8, 1, 0), 10)  # every counter-OOD episode goes for the view's task
    _write(reports / "eval_external" / "lerobot_act" / "shortcut.json",
           _eval_file(cfg, "shortcut", "lerobot_act", shortcut_metrics(res), len(res)))
    if with_model:
        pretrained, log = _lerobot_run(tmp_path)
        _write(reports / "eval_external" / "lerobot_act" / "model.json", _record_model().record(pretrained, log, 600.0))
    return reports


def test_external_row_in_the_shortcut_table_with_its_cost_and_seed(tmp_path):
    out = run_report(_cfg(tmp_path, _tree(tmp_path, with_model=True)), STUDY)
    md = out["markdown"]
    row = _cells(_row(md, "LeRobot ACT (external)", "## Shortcut diagnostic"))
    assert row[1] == f"{100:.0f}% [{72:.0f}, 100]" and row[4].startswith("0%") and row[6] == "seed 3 (one run)"
    ext = _cells(_row(md, "LeRobot ACT (external)", "## External models on the shortcut diagnostic"))
    assert ext[1].startswith(f"{100 * 8 // EPISODES}%") and ext[2].startswith("10%") and ext[3].startswith("0%")
    assert "trained by `lerobot-train`" in md and "1500 steps x batch 32, 10.0 min wall, seed 3" in md
    assert "final training loss 0.305" in md
    got = out["results"]["external"]["lerobot_act"]  # results.json: the row and the model's description
    assert got["row"]["shortcut_degree"]["k"] == EPISODES and got["model"]["final_loss"] == 0.305
    assert not any("eval_external" in w for w in out["warnings"])


def test_external_row_without_model_json_says_the_cost_is_unknown(tmp_path):
    md = run_report(_cfg(tmp_path, _tree(tmp_path, with_model=False)), STUDY)["markdown"]
    assert _cells(_row(md, "lerobot_act (external)", "## Shortcut diagnostic"))[6] == "1 (one run)"
    assert "training cost unknown (no `eval_external/lerobot_act/model.json`)" in md


def test_no_external_models_no_section(tmp_path):
    reports = _tree(tmp_path, with_model=False)
    (reports / "eval_external" / "lerobot_act" / "shortcut.json").unlink()
    md = run_report(_cfg(tmp_path, reports), STUDY)["markdown"]
    assert "(external)" not in md and "## External models" not in md
