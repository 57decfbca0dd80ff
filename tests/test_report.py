"""``dill report``: tables beside the paper's numbers, missing inputs, figures, the CLI.

The fake reports tree is written in the exact structures of the real writers: evaluation
metrics by :mod:`dill_cli.eval.metrics` on synthetic episode results of the real protocol
plans, probe reports by :mod:`dill_cli.probe.similarity` / :mod:`dill_cli.probe.linear`,
collection summaries by ``SplitSummary.to_dict``; the policy / encoder / augment files with the
keys their writers use.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import SMOKE, run_dill
from dill_cli.config import ReportConfig, StudyConfig, load_section, to_dict
from dill_cli.errors import ConfigError
from dill_cli.eval.metrics import colour_view_metrics, robustness_metrics, shortcut_metrics
from dill_cli.eval.protocols import COLOUR_VIEW_PAIRING, GROUPS, plan_colour_view, plan_robustness, plan_shortcut
from dill_cli.eval.rollout import EpisodeResult
from dill_cli.eval.stats import rate
from dill_cli.report import paper
from dill_cli.report.inputs import Inputs
from dill_cli.report.run import run_report

EPISODES = 10  # per shortcut condition
ROB_EPISODES = 10  # per robustness condition (one severity in the smoke profile)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

# per variant: (in-dist, center, counter) successes and counter-OOD shortcut executions, of EPISODES
SHORTCUT = {"base": ((7, 2, 0), 7), "base_sa": ((8, 1, 0), 6), "entangled_la": ((8, 2, 1), 6),
            "dill_wo_ch": ((6, 4, 4), 1), "dill_wo_la": ((5, 6, 6), 0), "dill": ((7, 6, 6), 1)}
# per variant: successes of ROB_EPISODES in original, camera, light, bg, noise
ROBUST = {"base_sa": (8, 4, 6, 5, 1), "dill": (8, 7, 7, 7, 5)}
# per variant: (in-dist, swapped) successes and swapped episodes that went for the view colour's cube, of EPISODES
COLOUR_VIEW = {"base": ((9, 3), 5), "dill": ((9, 8), 0), "dill_current": ((8, 8), 1)}
# per variant: train_seconds of the confounded tuning (target_seconds 5 each)
TUNE = {"base": 40.0, "dill": 52.0}
# per seeded variant, one entry per training seed 0, 1, 2, as SHORTCUT: seed 0 is the one run (its recorded
# finetune.seed), so it repeats SHORTCUT's numbers; 1 and 2 are study.seeds
SEEDED = {"base": [((7, 2, 0), 7), ((5, 1, 0), 9), ((9, 3, 0), 5)],
          "dill": [((7, 6, 6), 1), ((6, 4, 4), 2), ((8, 8, 5), 0)]}

# the pipeline rows (study.pipeline_variants -> <variant>_pretrained), per training seed 0, 1, 2, as SEEDED
PIPELINE = {"base_sa": [((8, 2, 0), 8), ((7, 1, 0), 7), ((9, 2, 1), 6)],
            "dill": [((8, 6, 5), 1), ((7, 5, 6), 0), ((8, 7, 4), 2)]}


def _eval_cfg(tmp_path):
    return load_section("evaluate", SMOKE, [f"evaluate.reports_dir={tmp_path}",
                                            f"evaluate.shortcut.episodes_per_condition={EPISODES}",
                                            f"evaluate.robustness.episodes_per_condition={ROB_EPISODES}",
                                            f"evaluate.colour_view.episodes_per_condition={EPISODES}"])


def _write(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, default=str) + "\n")


def _eval_file(cfg, protocol: str, run: str, metrics: dict, n: int) -> dict:
    """The wrapper ``run_evaluate`` puts around the metrics."""
    return {"protocol": protocol, "run": run, "policy": {"kind": "checkpoint"}, **metrics, "episodes": n,
            "seconds": 40.0 + n, "seconds_per_episode": 0.5, "videos": [], "evaluate": to_dict(cfg)}


def shortcut_results(cfg, successes: tuple[int, int, int], shortcuts: int) -> list[EpisodeResult]:
    """Episode results of the real shortcut plan: the first k episodes of each condition succeed, then
    (counter OOD) ``shortcuts`` episodes execute a task of the view's group, the rest nothing."""
    ks = dict(zip(("in_dist", "center_ood", "counter_ood"), successes))
    out = []
    for p in plan_shortcut(cfg):
        k = ks[p.condition]
        if p.episode < k:
            executed = p.task
        elif p.condition == "counter_ood" and p.episode < k + shortcuts:
            executed = GROUPS[p.view_group][0]
        else:
            executed = None
        out.append(EpisodeResult(p, executed, steps=10, seconds=0.5))
    return out


def colour_view_results(cfg, successes: tuple[int, int], shortcuts: int) -> list[EpisodeResult]:
    """Episode results of the real colour-view plan: the first k episodes of each condition succeed, then
    (swapped) ``shortcuts`` episodes do the view colour's task of the same verb, the rest nothing."""
    ks, pairs = dict(zip(("in_dist", "swapped"), successes)), dict(COLOUR_VIEW_PAIRING)
    out = []
    for p in plan_colour_view(cfg):
        k = ks[p.condition]
        executed = (p.task if p.episode < k else pairs[p.task]
                    if p.condition == "swapped" and p.episode < k + shortcuts else None)
        out.append(EpisodeResult(p, executed, steps=10, seconds=0.5))
    return out


def robustness_results(cfg, successes: tuple[int, ...]) -> list[EpisodeResult]:
    ks = dict(zip((None, "camera", "light", "bg", "noise"), successes))
    return [EpisodeResult(p, p.task if p.episode < ks[p.category] else None, steps=10, seconds=0.5)
            for p in plan_robustness(cfg)]


def _final_probe(run: str, variant: str, task_mean: float, domain_mean: float, separable: bool) -> dict:
    """A final-probe report built like ``run_probe_final``'s, from the real similarity and probe helpers."""
    from dill_cli.probe.linear import cross_task_probe, mean_probe
    from dill_cli.probe.similarity import similarity_report

    rng = np.random.default_rng(0)
    task = np.full(60, task_mean) + rng.normal(0, 0.01, 60)
    task += task_mean - task.mean()
    domain = np.full(80, domain_mean) + rng.normal(0, 0.01, 80)
    domain += domain_mean - domain.mean()
    report = similarity_report(task, domain)
    groups = np.array(["L"] * 40 + ["R"] * 40)
    probes = {}
    for name, classes in (("viewpoint", 4), ("lighting", 2), ("noise", 2)):
        y = np.arange(80) % classes
        x = rng.normal(size=(80, 6)) + (3.0 * y[:, None] if separable else 0.0)
        probes[name] = cross_task_probe(x, y, groups, cs=[1.0])
        probes[name]["classes"] = [str(c) for c in range(classes)]
    report.update(repr="final", run=run, policy={"path": f"data/policy/{variant}/confounded/policy.pt",
                                                 "variant": variant, "stage": "finetune", "split": "confounded"},
                  latent_dim=12, scenes=4, items=8, conditions=2,
                  similarity_centered=similarity_report(task - 0.1, domain - 0.3),
                  linear_probes=probes, linear_probe_mean=mean_probe(probes.values()),
                  seconds={"total": 61.5})
    return report


def _policy_file(variant: str, name: str, train: float, target: float, seed: int = 0) -> dict:
    """The keys ``dill_cli.train.policy._train`` writes."""
    return {"variant": variant, "stage": "pretrain" if name == "pretrain" else "finetune",
            "split": None if name == "pretrain" else name, "seed": seed, "steps": 20, "resumed_from": 0, "samples": 100,
            "episodes": 10, "augmented_versions": 1, "terms": ["act"], "first": {"act": 1.0, "loss": 1.0},
            "final": {"act": 0.5, "loss": 0.5}, "seconds_per_step": train / 20, "data_share": 0.1,
            "train_seconds": train, "target_seconds": target, "targets_from_cache": False,
            "world_size": 1, "device": "cpu"}


def _suite_probe(run: str, kind: str, latents: tuple[str, ...], follows_view: bool) -> dict:
    """A ``dill probe --on suite`` report (the keys run_probe_suite writes), its numbers by the real
    metric function on synthetic latents that hold the view (or the task) and noise."""
    from dill_cli.probe.suite import suite_metrics

    rng = np.random.default_rng(0)
    task = np.repeat([0, 4], 40)
    view, episode, step = np.tile(np.repeat([0, 1], 20), 2), np.repeat(np.arange(8), 10), np.tile(np.arange(10), 8)
    code = view if follows_view else (task == 4).astype(int)
    z = rng.normal(size=(2, 8))[code] + 0.3 * rng.normal(size=(80, 8))
    group = np.where(task == 0, "L", "R")
    return {"run": run, "source": {"kind": kind, "path": f"data/{run}/x.pt"}, "samples": 80, "episodes": 4,
            "tasks": [0, 4], "views": {"left": 10.0, "right": 70.0}, "chunk_len": 4, "frame_stride": 2, "every": 3,
            "latents": {name: suite_metrics(z, task, view, episode, step, group) for name in latents}, "seconds": 1.0}


def build_tree(root: Path, study: StudyConfig) -> Path:
    """A complete reports tree for ``study`` under ``root`` (the report's ``reports_dir``)."""
    from dill_cli.data.collect import SplitSummary
    from dill_cli.probe.similarity import plot_histograms, similarity_report

    cfg = _eval_cfg(root / "eval")
    for v in study.variants:
        (successes, shortcuts) = SHORTCUT.get(v, ((5, 5, 5), 0))
        res = shortcut_results(cfg, successes, shortcuts)
        _write(root / "eval" / v / "shortcut.json", _eval_file(cfg, "shortcut", v, shortcut_metrics(res), len(res)))
        _write(root / "policy" / v / "confounded.json", _policy_file(v, "confounded", TUNE.get(v, 30.0), 5.0))
    for v in (v for v in study.variants if v in study.seed_variants):  # the *-seeds stages' files
        for seed in study.seeds:
            successes, shortcuts = SEEDED.get(v, [((5, 5, 5), 0)] * 3)[seed % 3]
            res = shortcut_results(cfg, successes, shortcuts)
            _write(root / "eval_seeds" / f"{v}_s{seed}" / "shortcut.json",
                   _eval_file(cfg, "shortcut", f"{v}_s{seed}", shortcut_metrics(res), len(res)))
            _write(root / "policy_seeds" / f"s{seed}" / v / "confounded.json",
                   _policy_file(v, "confounded", 30.0 + seed, 5.0, seed))
    for v in study.pipeline_variants:  # the *-pipeline* stages' files: <variant>_pretrained, the one run and each seed
        run = f"{v}_pretrained"
        for seed in [0] + list(study.seeds):
            successes, shortcuts = PIPELINE.get(v, [((5, 5, 5), 0)] * 3)[seed % 3]
            res = shortcut_results(cfg, successes, shortcuts)
            name = run if seed == 0 else f"{run}_s{seed}"
            _write(root / ("eval" if seed == 0 else "eval_seeds") / name / "shortcut.json",
                   _eval_file(cfg, "shortcut", name, shortcut_metrics(res), len(res)))
            _write(root / ("policy" if seed == 0 else f"policy_seeds/s{seed}") / run / "confounded.json",
                   _policy_file(v, "confounded", 70.0 + seed, 5.0, seed))
    for v in study.robustness_variants:
        res = robustness_results(cfg, ROBUST.get(v, (5, 5, 5, 5, 5)))
        _write(root / "eval" / v / "robustness.json",
               _eval_file(cfg, "robustness", v, robustness_metrics(res), len(res)))
        _write(root / "policy" / v / "original.json", _policy_file(v, "original", 20.0, 4.0))
    for v in study.colour_view_variants:  # DVC's run name: <variant>_colour_view
        res = colour_view_results(cfg, *COLOUR_VIEW.get(v, ((5, 5), 0)))
        _write(root / "eval" / f"{v}_colour_view" / "colour_view.json",
               _eval_file(cfg, "colour_view", f"{v}_colour_view", colour_view_metrics(res), len(res)))
        _write(root / "policy" / v / "colour_view.json", _policy_file(v, "colour_view", 30.0, 3.0))
    for v in set(study.variants) | set(study.robustness_variants) | set(study.colour_view_variants):
        _write(root / "policy" / v / "pretrain.json", _policy_file(v, "pretrain", 60.0, 10.0))
    for split, secs in (("source", 543.6), ("confounded", 118.2), ("original", 140.0), ("colour_view", 50.0)):
        _write(root / "collect" / f"{split}.json",
               SplitSummary(split, f"data/{split}.h5", 48, 50, 7404, 1000, secs).to_dict())
    _write(root / "augment" / "summary.json", {"textures": 850, "textures_seconds": 0.94, "view_frames": 1851,
                                               "views_seconds": 275.43, "task_items": 2048, "domain_items": 2048,
                                               "train_episodes": 42, "holdout_episodes": 6, "transform_types": 25,
                                               "pairs_seconds": 1.86, "clips_per_s": 458.4})
    for sub, sps in (("encoder", 0.5), ("encoder_entangled", 0.25)):
        _write(root / sub / "metrics.json", {"steps": 600, "resumed_from": 0, "final": {"loss": 1.0},
                                            "first": {"loss": 5.0}, "clips_per_step": 128, "seconds_per_step": sps,
                                            "data_share": 0.2, "clips_per_s": 200.0})
    rng = np.random.default_rng(1)
    for branch, (t, d) in (("task", (0.7153, 0.1241)), ("domain", (0.0312, 0.5234))):
        task, domain = np.full(336, t), np.full(480, d)
        r = similarity_report(task, domain)
        r.update(repr=branch, clips=12, conditions=8, held_out_episodes=[4, 11])
        _write(root / "probe" / f"{branch}.json", r)
        plot_histograms(task + rng.normal(0, 0.05, 336), domain, f"{branch} encoder", root / "probe" / f"{branch}_hist.png")
    # the DVC stage probe-final@<variant> names its run after the variant
    _write(root / "probe" / "final_base.json", _final_probe("base", "base", 0.61, 0.77, True))
    _write(root / "probe" / "final_dill.json", _final_probe("dill", "dill", 0.83, 0.36, False))
    plot_histograms(np.full(60, 0.83), np.full(80, 0.36), "final latent, dill", root / "probe" / "final_dill_hist.png")
    for run, names in (("encoder", ("task_future", "task_current", "domain")),
                       ("encoder_entangled", ("task_future", "task_current", "domain"))):
        _write(root / "probe" / f"suite_{run}.json", _suite_probe(run, "encoder", names, follows_view=True))
    _write(root / "probe" / "suite_oracle_state.json", _suite_probe("oracle_state", "state", ("oracle_state",), False))
    for v in list(study.probe_variants) + [f"{v}_pretrained" for v in study.pipeline_variants]:
        _write(root / "probe" / f"suite_{v}.json", _suite_probe(v, "policy", ("z_look", "z_curr"), follows_view=v == "base"))
    _write(root / "costs.json", {"split": "confounded", "steps": None, "chunk": 8, "reps": 400, "latency_threads": 1,
                                 "runs": {"base": {"wall_s": 50.0, "peak_rss_mb": 800.0},
                                          "dill": {"wall_s": 60.0, "peak_rss_mb": 880.0}},
                                 "latency_ms": {"base": 3.2, "dill": 3.3}, "ratios": {}, "goals": {}})
    return root


def _cfg(tmp_path: Path, reports: Path) -> ReportConfig:
    return ReportConfig(reports_dir=str(reports), out=str(tmp_path / "out" / "results.md"),
                        figures_dir=str(tmp_path / "out" / "figures"), study_log=None)


def _row(md: str, first_cell: str, after: str = "") -> str:
    """The markdown table row starting with ``| first_cell |`` (after the line containing ``after``)."""
    text = md[md.index(after):] if after else md
    for line in text.splitlines():
        if line.startswith(f"| {first_cell} |"):
            return line
    raise AssertionError(f"no row {first_cell!r}")


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


STUDY = StudyConfig()  # every variant: base, base_sa, entangled_la, dill_wo_ch, dill_wo_la, dill, dill_current


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    reports = build_tree(tmp / "reports", STUDY)
    cfg = _cfg(tmp, reports)
    return cfg, run_report(cfg, STUDY)


# --- the tables -----------------------------------------------------------------------------------

def test_complete_tree_has_no_warnings_and_writes_everything(full):
    cfg, r = full
    assert r["warnings"] == []
    text = Path(cfg.out).read_text()
    assert text == r["markdown"] and "—" not in _row(text, "DILL", "## Ablation")
    assert "None: every metrics file the report reads was found." in text
    assert len(r["inputs"]) > 30


def test_shortcut_tables_show_our_rates_with_intervals_beside_the_papers(full):
    _, r = full
    md = r["markdown"]
    # DILL's seed 0 (its row under the mean over seeds; the paper's figure: shortcut degree 0.05, OOD 0.58)
    row = _cells(_row(md, "DILL (seed 0)", "## Shortcut diagnostic"))
    # counter OOD: 6 of 10 succeed; of the 10 (all eligible for the shortcut degree) 1 executed the view's group
    sd, ood = rate(1, EPISODES), rate(6, EPISODES)
    # graded: 6 followed (0), 1 went for the view's group (1), 3 committed to nothing (0.5 each) -> 0.25
    assert row[:2] + row[3:] == ["DILL (seed 0)",
                                 f"{100 * sd['rate']:.0f}% [{100 * sd['low']:.0f}, {100 * sd['high']:.0f}]",
                                 "", "60% [31, 83]", "", "seed 0"]
    assert row[2].startswith("25% [")
    assert _cells(_row(md, "DILL", "## Shortcut diagnostic"))[3:] == ["5%", "50% [25, 75]", "58%",
                                                                      "3: mean, t-interval"]
    assert ood["rate"] == 0.6
    base = _cells(_row(md, "Base VLA", "## Shortcut diagnostic"))
    assert base[1].startswith("70% [") and base[3] == "73%" and base[4].startswith("0% [0, ") and base[5] == "0%"
    # the ablation: in-dist / center / counter / avg / shortcut degree, ours then paper's
    abl = _cells(_row(md, "DILL w/o LA", "## Ablation"))
    avg = rate(5 + 6 + 6, 3 * EPISODES)
    assert abl[1:11] == ["50% [24, 76]", "50%", "60% [31, 83]", "62%", "60% [31, 83]", "62%",
                         f"57% [{100 * avg['low']:.0f}, {100 * avg['high']:.0f}]", "58%", "0% [0, 28]", "3%"]
    assert abl[11].startswith("20% [")  # graded: 6 followed (0), 4 committed to nothing (0.5 each)
    assert abl[12] == "40%"  # counter OOD: 4 of 10 episodes executed nothing
    assert abl[13] == "1 (one run)"
    cur = _cells(_row(md, "DILL-Current", "## Ablation"))
    assert cur[1] == "50% [24, 76]" and cur[2] == "—"  # ours, and no paper row
    assert "tab:real_world_main" in md and "83.3%" in md


def test_colour_view_table_beside_the_real_world_numbers(full):
    _, r = full
    md = r["markdown"]
    assert "## Colour-view shortcut protocol (paper Table `tab:real_world_main`)" in md
    base = _cells(_row(md, "Base VLA", "## Colour-view"))
    ctf, sd = rate(3, EPISODES), rate(5, EPISODES)
    assert base[1] == f"30% [{100 * ctf['low']:.0f}, {100 * ctf['high']:.0f}]" and base[2] == "29.7%"
    assert base[3] == f"50% [{100 * sd['low']:.0f}, {100 * sd['high']:.0f}]" and base[5] == "47.2%"
    assert base[4].startswith("60% [")  # graded: 5 view colour (1), 3 followed (0), 2 nothing (0.5) -> 0.6
    assert base[6].startswith("90% [") and base[7] == "20%"
    dill = _cells(_row(md, "DILL", "## Colour-view"))
    assert dill[1].startswith("80% [") and dill[2] == "80.2%" and dill[3].startswith("0% [") and dill[5] == "0.0%"
    cur = _cells(_row(md, "DILL-Current", "## Colour-view"))
    assert cur[2] == "83.3%" and cur[3].startswith("10% [")


def test_colour_view_table_missing_input_names_the_stage(tmp_path):
    study = StudyConfig(variants=["dill"], robustness_variants=["dill"], probe_variants=["dill"],
                        colour_view_variants=["base", "dill"])
    reports = build_tree(tmp_path / "reports", study)
    (reports / "eval" / "dill_colour_view" / "colour_view.json").rename(reports / "eval" / "dill" / "colour_view.json")
    (reports / "eval" / "base_colour_view" / "colour_view.json").unlink()
    r = run_report(_cfg(tmp_path, reports), study)
    md = r["markdown"]
    section = md[md.index("## Colour-view"):md.index("## Latent")]
    assert _cells(_row(section, "Base VLA"))[1:3] == ["—", "29.7%"]
    assert _cells(_row(section, "DILL"))[1].startswith("80% [")  # eval/dill/colour_view.json (--run dill): accepted
    assert _cells(_row(section, "DILL-Current"))[1:3] == ["—", "83.3%"]
    assert "not in `study.colour_view_variants`, so not run: DILL-Current" in section
    assert "evaluate-colour-view@base" in section and "--run base_colour_view" in section
    missing = [w for w in r["warnings"] if "colour_view.json`" in w]
    assert len(missing) == 1 and "eval/base_colour_view/colour_view.json` is missing" in missing[0]


def test_verb_outcomes_tell_a_clumsy_grasp_from_another_cube():
    from dill_cli.report.tables import verb_outcomes

    m = {"conditions": {"in_dist": {"per_task": {
        "pick_red": {"executed": {"pick_red": 2, "point_red": 3, "none": 1}},
        "point_blue": {"executed": {"point_blue": 4, "point_red": 1, "pick_green": 2}}}}}}
    out = verb_outcomes(m)
    assert out["pick"]["in_dist"] == {"success": 2, "other_verb": 3, "other_cube": 0, "nothing": 1, "episodes": 6}
    assert out["point"]["in_dist"] == {"success": 4, "other_verb": 0, "other_cube": 3, "nothing": 0, "episodes": 7}
    assert verb_outcomes(None) == {} and "center_ood" not in out["pick"]


def test_verb_outcome_table_rows_per_variant_and_verb(full):
    _, r = full
    md = r["markdown"]
    section = "## Outcomes by commanded verb"
    rows = [_cells(line) for line in md[md.index(section):].split("\n\n")[2].splitlines()[2:]]
    assert [row[:2] for row in rows[:2]] == [["Base VLA", "pick"], ["Base VLA", "point"]]
    # base (10 episodes a condition, task = episode): in-dist episodes 0-6 and center 0-1 succeed, so picks
    # (tasks 0-4) go 5/5 and 2/5; counter episodes 0-6 execute the view's group's first task (a pick of
    # another colour): 5 picks of 15 act on another cube, 3 (center 2-4) do nothing
    assert rows[0] == ["Base VLA", "pick", "100%", "40%", "0%", "0%", "33%", "20%"]
    assert rows[1][2:5] == ["40%", "0%", "0%"]  # points: in-dist episodes 5-6 of 5-9
    assert len(rows) == 2 * len(STUDY.variants) and all(len(row) == 8 for row in rows)


def test_robustness_table_categories_drops_and_paper_rows(full):
    _, r = full
    md = r["markdown"]
    dill = _cells(_row(md, "DILL", "## Visual robustness"))
    # Original 8/10, Camera 7/10 ... Average (7+7+7+5)/40
    assert dill[1:3] == ["80% [49, 94]", "81.6%"]
    assert dill[3:5] == ["70% [40, 89]", "68.4%"]
    assert dill[9:11] == ["50% [24, 76]", "68.7%"]
    avg = rate(26, 4 * ROB_EPISODES)
    assert dill[11] == f"65% [{100 * avg['low']:.0f}, {100 * avg['high']:.0f}]" and dill[12] == "69.1%"
    sa = _cells(_row(md, "Base VLA + SA", "## Visual robustness"))
    assert sa[1:3] == ["80% [49, 94]", "82.0%"] and sa[9:11] == ["10% [2, 40]", "6.3%"]
    drops = _cells(_row(md, "DILL", "Drop from Original"))
    assert drops[1:3] == ["10 pt", "13.2 pt"]  # 80% - 70%
    assert drops[9:11] == ["15 pt", "12.5 pt"]  # 80% - 65%
    base = _cells(_row(md, "Base VLA", "## Visual robustness"))
    assert base[1].startswith("50% [") and base[2] == "—"  # the paper has no plain Base VLA row
    # the Noise category reuses the source-augmentation transforms: the table must not call itself zero-shot
    section = md.split("## Visual robustness", 1)[1].split("\n## ", 1)[0]
    assert "Noise is not zero-shot" in section and "Zero-shot" not in section


def test_latent_and_linear_probe_tables(full):
    _, r = full
    md = r["markdown"]
    task = _cells(_row(md, "Task encoder", "## Latent"))
    assert task[1:8] == ["0.72", "0.88", "0.12", "0.35", "+0.59", "+0.53 (derived)", "—"]
    base = _cells(_row(md, "Base VLA final latent", "## Latent"))
    assert base[1:7] == ["0.61", "0.52", "0.77", "0.70", "-0.16", "-0.18"]
    assert base[7] == "+0.04"  # mean-centred: (0.61 - 0.1) - (0.77 - 0.3)
    dill = _cells(_row(md, "DILL final latent", "## Latent"))
    assert dill[1:7] == ["0.83", "0.94", "0.36", "0.55", "+0.47", "+0.39"]
    probes = _cells(_row(md, "Base VLA", "## Linear probes"))
    assert probes[1].startswith("100% (chance ") and probes[4] == "100%" and probes[5] == "64.4%"
    assert probes[7] == "21.7%"
    dprobes = _cells(_row(md, "DILL", "## Linear probes"))
    assert dprobes[5] == "25.4%" and dprobes[4] != "—"


def test_cost_and_wall_time_tables(full):
    _, r = full
    md = r["markdown"]
    tuning = _cells(_row(md, "Downstream tuning wall time (paper: cost × Base VLA)"))
    # train + target seconds of policy/{base,dill}/confounded.json: 40 + 5 and 52 + 5
    assert tuning[1:] == ["45.0 s", "57.0 s", "1.27", "1.00", "1.42", "1.42"]
    mem = _cells(_row(md, "Peak training memory"))
    assert mem[1:] == ["800 MB", "880 MB", "1.10", "20.9 GB", "22.4 GB", "1.07"]
    lat = _cells(_row(md, "Inference latency"))
    assert lat[1:4] == ["3.20 ms per 8-action chunk", "3.30 ms per 8-action chunk", "1.03"]
    assert lat[4] == "69.9 ms per 30-action chunk"
    assert _cells(_row(md, "collect@source", "## Wall time"))[1] == "9.1 min"
    assert _cells(_row(md, "pretrain-encoder", "## Wall time"))[1] == "5.0 min"  # 600 x 0.5 s
    per = _cells(_row(md, "DILL", "Per variant (one run each):"))
    # evaluate: 40 s + 1 s per episode (30 shortcut, 5 x 10 robustness episodes)
    assert per[1:7] == ["70.0 s", "57.0 s", "24.0 s", "70.0 s", "90.0 s", "61.5 s"]
    assert per[7:] == ["33.0 s", "60.0 s"]  # colour view: 30 + 3 s tuning, 40 s + 20 episodes
    assert _cells(_row(md, "Base VLA + SA", "Per variant (one run each):"))[7:] == ["", ""]  # not a colour-view variant
    assert _cells(_row(md, "collect@colour_view", "## Wall time"))[1] == "50.0 s"
    assert _cells(_row(md, "Entangled LA", "Per variant (one run each):"))[3] == ""  # not a robustness variant
    # the seeded runs (no pretraining of their own): finetune 30 + seed + 5 s, evaluate 40 s + 30 episodes
    assert _cells(_row(md, "DILL (seed 2)", "Per training seed"))[1:] == ["37.0 s", "70.0 s"]


def test_a_study_on_the_frozen_encoder_artifact_leaves_its_build_out_of_the_sum(tmp_path, full):
    # pretrain_encoder.frozen: the stage installed the committed encoder; its metrics are the artifact's training
    _, trained = full
    reports = build_tree(tmp_path / "reports", STUDY)
    m = json.loads((reports / "encoder" / "metrics.json").read_text())
    _write(reports / "encoder" / "metrics.json", {**m, "frozen": "artifacts/encoder", "build_wall_s": 2529.1})
    r = run_report(_cfg(tmp_path, reports), STUDY)
    row = _cells(_row(r["markdown"], "pretrain-encoder", "## Wall time"))
    assert row[1] == "installed" and "the frozen encoder of `artifacts/encoder`" in row[2] and "not in the sum" in row[2]
    wall, before = r["results"]["wall_time"], trained["results"]["wall_time"]
    assert wall["stages"]["pretrain-encoder"] is None and r["warnings"] == []
    assert wall["total_seconds"] == pytest.approx(before["total_seconds"] - 300.0)  # 600 x 0.5 s left out


@pytest.mark.slow
def test_cost_table_without_the_benchmark_uses_the_pipeline_records(tmp_path):
    """A plain ``dvc repro`` runs no benchmark: peak memory comes from the tuning metrics, latency from evaluation."""
    reports = build_tree(tmp_path / "reports", STUDY)
    (reports / "costs.json").unlink()
    for v, rss, ms in (("base", 700.0, 2.5), ("dill", 770.0, 2.6)):
        pol = json.loads((reports / "policy" / v / "confounded.json").read_text())
        _write(reports / "policy" / v / "confounded.json", {**pol, "peak_rss_mb": rss})
        ev = json.loads((reports / "eval" / v / "shortcut.json").read_text())
        _write(reports / "eval" / v / "shortcut.json", {**ev, "latency_ms": ms})
    r = run_report(_cfg(tmp_path, reports), STUDY)
    md = r["markdown"]
    assert _cells(_row(md, "Peak training memory"))[1:4] == ["700 MB", "770 MB", "1.10"]
    assert _cells(_row(md, "Inference latency"))[1:4] == ["2.50 ms per chunk", "2.60 ms per chunk", "1.04"]
    assert not any("costs.json" in w for w in r["warnings"])


def test_paper_reference_numbers_are_consistent():
    """The transcription: averages, drops and gaps agree with the rows they summarise."""
    for v, row in paper.ABLATION["rows"].items():
        mean = (row["in_dist"] + row["center_ood"] + row["counter_ood"]) / 3
        assert abs(mean - row["average"]) <= 0.005 + 1e-9, v
    for v, row in paper.SHORTCUT_FIGURE["rows"].items():
        assert row["shortcut_degree"] == paper.ABLATION["rows"][v]["shortcut_degree"]
        assert row["counter_ood"] == paper.ABLATION["rows"][v]["counter_ood"]
    for v, row in paper.ROBUSTNESS["rows"].items():
        cats = ("camera", "light", "bg", "noise")
        assert abs(np.mean([row[c] for c in cats]) - row["average"]) < 0.0006, v
        for c in cats + ("average",):
            assert abs(row["original"] - row[c] - row["drops"][c]) < 0.0011, (v, c)
    for v, row in paper.LATENT["rows"].items():
        assert abs(row["task_pair"] - row["domain_pair"] - row["gap"]) < 1e-9, v


# --- figures --------------------------------------------------------------------------------------

def test_figures_are_valid_pngs_and_linked(full):
    import matplotlib.image

    cfg, r = full
    names = sorted(Path(p).name for p in r["figures"])
    assert names == ["robustness.png", "shortcut.png", "shortcut_conditions.png"]
    for p in r["figures"]:
        data = Path(p).read_bytes()
        assert data[:8] == PNG_MAGIC
        img = matplotlib.image.imread(p)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    here = Path(cfg.out).parent
    links = [line[line.index("](") + 2:-1] for line in r["markdown"].splitlines() if line.startswith("![")]
    assert len(links) == 3 + 2 + 1  # our figures, the encoder histograms, DILL's final-latent histograms
    assert "Base VLA final latent: histogram" in r["markdown"]  # not in this tree: said so, not linked
    for link in links:
        assert (here / link).is_file(), link
    assert not list(here.glob(".*tmp*"))  # atomic writes leave no temporary files


def test_report_is_deterministic(full):
    cfg, r = full
    before = {p: Path(p).read_bytes() for p in r["figures"]}
    before_json = Path(r["json"]).read_bytes()
    r2 = run_report(cfg, STUDY)
    assert r2["markdown"] == r["markdown"] == Path(cfg.out).read_text()
    assert Path(r2["json"]).read_bytes() == before_json
    assert {p: Path(p).read_bytes() for p in r2["figures"]} == before


# --- missing inputs -------------------------------------------------------------------------------

@pytest.mark.slow
def test_missing_and_corrupt_inputs_become_dashes_and_warnings(tmp_path):
    reports = build_tree(tmp_path / "reports", STUDY)
    (reports / "eval" / "base_sa" / "shortcut.json").unlink()
    (reports / "costs.json").unlink()
    (reports / "probe" / "final_base.json").write_text("{ not json")
    cfg = _cfg(tmp_path, reports)
    r = run_report(cfg, STUDY)
    md = Path(cfg.out).read_text()
    sa = _cells(_row(md, "Base VLA + SA", "## Ablation"))
    assert sa[1] == "—" and sa[2] == "82%"  # ours missing, the paper's still there
    assert _cells(_row(md, "Peak training memory"))[1:3] == ["—", "—"]
    assert _cells(_row(md, "Base VLA final latent", "## Latent"))[1:3] == ["—", "0.52"]
    w = "\n".join(r["warnings"])
    # no costs.json is not a problem: the cost table falls back on the pipeline's own records
    assert len(r["warnings"]) == 2
    assert f"`{reports / 'eval' / 'base_sa' / 'shortcut.json'}` is missing" in w
    assert "dill evaluate --protocol shortcut --policy data/policy/base_sa/confounded/policy.pt --run base_sa" in w
    assert "final_base.json` is unreadable" in w and "probe-final@base" in w
    # the note under the table says which stage to run; the list at the end repeats every warning
    abl = md[md.index("## Ablation"):md.index("## Visual robustness")]
    assert "evaluate-shortcut@base_sa" in abl
    tail = md[md.index("## Missing inputs"):]
    assert all(x in tail for x in r["warnings"])


def test_empty_reports_dir_still_writes_the_report(tmp_path):
    cfg = _cfg(tmp_path, tmp_path / "nothing")
    r = run_report(cfg, StudyConfig(variants=["base", "dill"], robustness_variants=["dill"], probe_variants=["dill"]))
    md = Path(cfg.out).read_text()
    assert _cells(_row(md, "DILL", "## Ablation"))[1:3] == ["—", "66%"]
    assert _cells(_row(md, "DILL w/o LA", "## Ablation"))[1:3] == ["—", "50%"]
    assert "not in `study.variants`, so not run" in md
    assert _cells(_row(md, "Base VLA final latent", "## Latent"))[1:3] == ["—", "0.52"]  # not probed: no warning
    assert not any("final_base" in w for w in r["warnings"])
    assert len(r["warnings"]) > 10 and all("missing" in w for w in r["warnings"])
    for p in r["figures"]:
        assert Path(p).read_bytes()[:8] == PNG_MAGIC
    # results.json: written all the same, every number of ours null, every missing file listed
    doc = json.loads((tmp_path / "out" / "results.json").read_text())
    assert doc["shortcut"]["dill"]["row"] == {k: None for k in doc["shortcut"]["dill"]["row"]}
    assert doc["shortcut"]["dill"]["seeds_found"] == [] and doc["shortcut"]["dill"]["per_seed"]["2"]["in_dist"] is None
    assert doc["shortcut"]["dill"]["paper"]["ablation"]["in_dist"] == 0.66  # the paper's numbers stay
    assert doc["robustness"]["dill"]["row"]["original"] is None and doc["costs"]["peak_memory_mb"]["base"] is None
    assert doc["wall_time"]["stages"]["collect@source"] is None and doc["wall_time"]["total_seconds"] == 0.0
    assert doc["missing_inputs"] == r["warnings"]


@pytest.mark.slow
def test_default_run_names_are_accepted(tmp_path):
    """``dill evaluate`` without --run writes eval/<variant>_<split>/; the probe without --run final_<variant>_<split>."""
    study = StudyConfig(variants=["dill"], robustness_variants=["dill"], probe_variants=["dill"], seed_variants=[])
    reports = build_tree(tmp_path / "reports", study)
    (reports / "eval" / "dill").rename(reports / "eval" / "dill_confounded")
    (reports / "probe" / "final_dill.json").rename(reports / "probe" / "final_dill_confounded.json")
    r = run_report(_cfg(tmp_path, reports), study)
    md = r["markdown"]
    assert _cells(_row(md, "DILL", "## Ablation"))[1] == "70% [40, 89]"
    assert _cells(_row(md, "DILL final latent", "## Latent"))[1] == "0.83"
    assert "final_dill" not in "".join(r["warnings"])
    assert any("eval/dill/robustness.json` is missing" in w for w in r["warnings"])  # not the shortcut one
    assert not any("shortcut.json" in w for w in r["warnings"])


# --- config and CLI -------------------------------------------------------------------------------

def test_report_section_validation(tmp_path):
    assert load_section("report", SMOKE).out == "reports/results.md"
    with pytest.raises(ConfigError, match="report.colour"):
        load_section("report", SMOKE, ["report.colour=1"])
    with pytest.raises(ConfigError, match="unknown variant"):
        load_section("report", SMOKE, ["report.final_probe_variants=[nope]"])
    with pytest.raises(ConfigError, match="final_probe_split"):
        load_section("report", SMOKE, ["report.final_probe_split=source"])
    study = load_section("study", "params.yaml")
    assert study.seeds == [1, 2] and study.seed_variants == ["base"] and study.pipeline_variants == ["base_sa", "dill"]
    # the pipeline rows start from their pretraining: pretrain-policy must train them
    assert {"base_sa", "dill"} <= set(study.pretrained_variants())
    with pytest.raises(ConfigError, match="missing: dill"):
        load_section("study", "params.yaml", ["study.pretrain_variants=[base,base_sa]"])
    with pytest.raises(ConfigError, match="lists a variant twice"):
        load_section("study", "params.yaml", ["study.pipeline_variants=[dill,dill]"])
    with pytest.raises(ConfigError, match="must be among study.variants"):
        load_section("study", SMOKE, ["study.seed_variants=[base_sa]"])
    with pytest.raises(ConfigError, match="study.seeds"):
        load_section("study", SMOKE, ["study.seeds=[]"])
    with pytest.raises(ConfigError, match="lists a seed twice"):
        load_section("study", SMOKE, ["study.seeds=[1,1]"])


@pytest.mark.slow
def test_cli_writes_results_md_and_lists_what_is_missing(tmp_path):
    study = StudyConfig(variants=["base", "dill"], robustness_variants=["dill"])
    reports = build_tree(tmp_path / "reports", study)
    (reports / "eval" / "dill" / "robustness.json").unlink()
    r = run_dill("report", "--params", str(SMOKE), "--set", f"report.reports_dir={reports}",
                 "--set", f"report.out={tmp_path / 'site' / 'results.md'}",
                 "--set", f"report.figures_dir={tmp_path / 'site' / 'figures'}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    md = (tmp_path / "site" / "results.md").read_text()
    assert _cells(_row(md, "DILL (seed 0)", "## Ablation"))[1] == "70% [40, 89]"
    doc = json.loads((tmp_path / "site" / "results.json").read_text())
    assert doc["schema_version"] == 1 and doc["shortcut"]["dill"]["per_seed"]["0"]["in_dist"]["k"] == 7
    assert "1 input(s) missing" in r.stderr and "evaluate-robustness@dill" in r.stderr
    assert "dill report" in r.stdout and "figure" in r.stdout
    assert sorted(p.name for p in (tmp_path / "site" / "figures").iterdir()) == \
        ["robustness.png", "shortcut.png", "shortcut_conditions.png"]
    bad = run_dill("report", "--params", str(SMOKE), "--set", "report.nope=1", cwd=tmp_path)
    assert bad.returncode == 2 and "report.nope" in bad.stderr and "Traceback" not in bad.stderr
    (tmp_path / "a_file").write_text("")
    unwritable = run_dill("report", "--params", str(SMOKE), "--set", f"report.reports_dir={reports}",
                          "--set", f"report.out={tmp_path / 'a_file' / 'results.md'}",
                          "--set", f"report.figures_dir={tmp_path / 'a_file' / 'figures'}", cwd=tmp_path)
    assert unwritable.returncode == 1 and "cannot write the report" in unwritable.stderr
    assert "Traceback" not in unwritable.stderr


def test_study_log_is_linked_under_what_was_tried_not_pasted(tmp_path):
    log = tmp_path / "docs" / "log.md"
    log.parent.mkdir()
    log.write_text("# Log\n\n## One change\n\nin-dist 5% -> 7%\n")
    cfg = dataclasses.replace(_cfg(tmp_path, tmp_path / "nothing"), study_log=str(log))
    md = run_report(cfg, StudyConfig(variants=["base"], robustness_variants=["base"], probe_variants=["base"]))["markdown"]
    tried = md.split("## What was tried", 1)[1].split("## Missing inputs", 1)[0]
    assert "One change" not in tried and "5% -> 7%" not in md and "## Log" not in md  # the log's text stays out
    links = re.findall(r"\]\(([^)]+)\)", tried)
    assert links == ["../docs/log.md"]  # relative to the report's folder (tmp_path/out), so it resolves from there
    assert (Path(cfg.out).parent / links[0]).resolve() == log.resolve()
    log.unlink()
    md = run_report(cfg, StudyConfig(variants=["base"], robustness_variants=["base"], probe_variants=["base"]))["markdown"]
    assert f"`{log}` not found" in md


def test_the_default_study_log_link_resolves_from_reports_and_from_docs(tmp_path, monkeypatch):
    """reports/results.md links ../docs/study_log.md, which also resolves from docs/results.md, where
    scripts/readme_results.py --publish copies the report."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "study_log.md").write_text("# Log\n\n## A rung\n")
    cfg = ReportConfig(reports_dir="reports", out="reports/results.md", figures_dir="reports/figures",
                       study_log="docs/study_log.md")
    md = run_report(cfg, StudyConfig(variants=["base"], robustness_variants=["base"], probe_variants=["base"]))["markdown"]
    assert "[`docs/study_log.md`](../docs/study_log.md)" in md and "A rung" not in md
    for where in ("reports", "docs"):
        assert (tmp_path / where / "../docs/study_log.md").resolve() == (tmp_path / "docs" / "study_log.md").resolve()


def test_figures_draw_rates_of_zero_successes(tmp_path):
    """A Wilson bound of 0 of 50 lies ~1e-17 above the rate: the error bars must still draw."""
    from dill_cli.report.figures import grouped_bars, shortcut_figure

    zero = rate(0, 50)
    assert zero["low"] >= zero["rate"]  # the rounding this test is about
    row = {"variant": "base", "label": "Base VLA", "shortcut_degree": zero, "counter_ood": zero,
           "paper_shortcut_degree": 0.5, "paper_counter_ood": 0.3, "in_dist": zero, "paper": {"in_dist": 0.6}}
    assert shortcut_figure([row], tmp_path / "s.png").stat().st_size > 0
    assert grouped_bars([row], [("in_dist", "in-dist")], tmp_path / "g.png", "t").stat().st_size > 0


# --- training seeds -------------------------------------------------------------------------------

def test_seeded_variants_show_each_seed_their_mean_and_a_t_interval(full):
    """3 seeds of DILL (counter-OOD success 6, 4, 5 of 10): mean 50 %, t-interval 50 +- t(2) * 10 / sqrt(3)."""
    from dill_cli.eval.stats import t95

    _, r = full
    md = r["markdown"]
    half = t95(2) * 0.1 / np.sqrt(3)
    assert abs(half - 0.2484) < 1e-4
    abl = _cells(_row(md, "DILL", "## Ablation"))
    # in-dist 7, 6, 8 of 10; center 6, 4, 8; counter 6, 4, 5; strict shortcut 1, 2, 0 of 10
    assert abl[1] == f"70% [{100 * (0.7 - half):.0f}, {100 * (0.7 + half):.0f}]"
    center_sd = np.std([0.6, 0.4, 0.8], ddof=1)
    c_half = t95(2) * center_sd / np.sqrt(3)
    assert abl[3] == f"60% [{100 * max(0.0, 0.6 - c_half):.0f}, {100 * min(1.0, 0.6 + c_half):.0f}]"
    assert abl[5] == "50% [25, 75]"
    assert abl[9] == "10% [0, 35]"  # strict: 0.1 +- 0.248, clipped at 0
    assert abl[13] == "3: mean, t-interval"
    for seed, (successes, shortcuts) in enumerate(SEEDED["dill"]):
        row = _cells(_row(md, f"DILL (seed {seed})", "## Ablation"))
        w = rate(successes[0], EPISODES)
        assert row[1] == f"{100 * w['rate']:.0f}% [{100 * w['low']:.0f}, {100 * w['high']:.0f}]"  # Wilson, per seed
        assert row[2] == "" and row[13] == f"seed {seed}"  # the paper's number only on the variant's row
    # base: counter-OOD success 0 in every seed, so the seed interval is zero-wide
    assert _cells(_row(md, "Base VLA", "## Shortcut diagnostic"))[4] == "0% [0, 0]"
    # the rows over one run say so
    assert _cells(_row(md, "Base VLA + SA", "## Ablation"))[13] == "1 (one run)"
    assert _cells(_row(md, "DILL w/o CH", "## Shortcut diagnostic"))[6] == "1 (one run)"
    assert "95% Student-t interval over those rates" in md.split("## Ablation", 1)[1].split("\n## ", 1)[0]
    # results.json: the same numbers, with the seeds' spread and pooled counts
    dill = r["results"]["shortcut"]["dill"]
    assert dill["seeds"] == [0, 1, 2] and dill["seeds_found"] == [0, 1, 2]
    ood = dill["row"]["counter_ood"]
    assert ood["interval"] == "t" and ood["seeds"] == 3 and (ood["k_total"], ood["n_total"]) == (15, 30)
    assert abs(ood["rate"] - 0.5) < 1e-12 and abs(ood["low"] - (0.5 - half)) < 1e-12 and abs(ood["sd"] - 0.1) < 1e-12
    assert [dill["per_seed"][str(s)]["counter_ood"]["k"] for s in (0, 1, 2)] == [6, 4, 5]
    assert r["results"]["shortcut"]["base_sa"]["seeds"] is None and r["results"]["study"]["seed_interval"] == "t"


def test_the_one_run_counts_as_the_seed_it_records(tmp_path):
    """study.seeds [1, 2] and the one run's recorded seed 0 make three seeds; a one run that records no
    seed (metrics from before it was recorded) leaves the seeds of study.seeds alone."""
    from dill_cli.report.tables import shortcut_entries

    reports = build_tree(tmp_path / "reports", STUDY)
    inputs = Inputs(reports)
    e = shortcut_entries(inputs, ["dill"], [1, 2], ["dill"])["dill"]
    assert e.seeds == e.found == [0, 1, 2]
    assert e.per_seed[0]["counter_ood"]["k"] == SHORTCUT["dill"][0][2]  # from eval/dill/shortcut.json
    # a *-seeds stage of the one run's seed is read instead of the one run
    e = shortcut_entries(inputs, ["dill"], [0, 1, 2], ["dill"])["dill"]
    assert e.seeds == [0, 1, 2] and not (reports / "eval_seeds" / "dill_s0").exists() and e.found == [1, 2]
    path = reports / "policy" / "dill" / "confounded.json"
    path.write_text(json.dumps({k: v for k, v in json.loads(path.read_text()).items() if k != "seed"}))
    assert shortcut_entries(Inputs(reports), ["dill"], [1, 2], ["dill"])["dill"].seeds == [1, 2]


def test_t_quantiles_match_scipy():
    from dill_cli.eval.stats import mean_t_interval, t95

    scipy_stats = pytest.importorskip("scipy.stats")
    for df in (1, 2, 5, 29, 30, 31, 45, 200):
        assert abs(t95(df) - scipy_stats.t.ppf(0.975, df)) < 2e-4, df
    assert mean_t_interval([]) is None
    assert mean_t_interval([0.4]) == {"rate": 0.4, "low": None, "high": None, "sd": None, "count": 1}


# --- results.json ---------------------------------------------------------------------------------

def test_results_json_beside_the_markdown_holds_the_tables_numbers(full):
    from dill_cli.report.tables import fmt_rate

    cfg, r = full
    path = Path(cfg.out).with_name("results.json")
    assert r["json"] == str(path)
    doc = json.loads(path.read_text())
    assert doc == r["results"] and doc["schema_version"] == 1 and doc["markdown"] == "results.md"
    assert doc["missing_inputs"] == [] and doc["study"]["seed_variants"] == ["base", "dill"]
    md = r["markdown"]
    # a one-run rate, with its counts: DILL w/o LA in-dist 5 of 10
    in_dist = doc["shortcut"]["dill_wo_la"]["row"]["in_dist"]
    assert (in_dist["k"], in_dist["n"]) == (5, EPISODES)
    assert fmt_rate(in_dist) == _cells(_row(md, "DILL w/o LA", "## Ablation"))[1]
    graded = doc["shortcut"]["dill_wo_la"]["row"]["shortcut_graded"]
    assert fmt_rate(graded) == _cells(_row(md, "DILL w/o LA", "## Ablation"))[11]
    # the seeded DILL row and its seed 1
    assert fmt_rate(doc["shortcut"]["dill"]["row"]["shortcut_degree"]) == \
        _cells(_row(md, "DILL", "## Shortcut diagnostic"))[1]
    assert fmt_rate(doc["shortcut"]["dill"]["per_seed"]["1"]["counter_ood"]) == \
        _cells(_row(md, "DILL (seed 1)", "## Shortcut diagnostic"))[4]
    assert doc["shortcut"]["dill"]["paper"]["figure"] == {"shortcut_degree": 0.05, "counter_ood": 0.58}
    # robustness, colour view, probes, costs, wall time
    cam = doc["robustness"]["dill"]["row"]["camera"]
    assert (cam["k"], cam["n"]) == (7, ROB_EPISODES) and fmt_rate(cam) == _cells(_row(md, "DILL", "## Visual"))[3]
    assert abs(doc["robustness"]["dill"]["row"]["drops"]["camera"] - 0.1) < 1e-9
    assert doc["colour_view"]["base"]["row"]["ctf"]["k"] == 3 and doc["colour_view"]["base"]["paper"]["ctf"] == 0.297
    latent = {row["representation"]: row for row in doc["latent_similarity"]}
    assert f"{latent['Base VLA final latent']['row']['task_pair_mean']:.2f}" == "0.61"
    assert latent["Task encoder"]["paper"]["task_pair"] == 0.88
    probe = doc["linear_probes"]["dill"]
    assert fmt_rate(probe["row"]["mean"]["accuracy"]) == _cells(_row(md, "DILL", "## Linear probes"))[4]
    assert doc["costs"]["source"] == "benchmark" and doc["costs"]["peak_memory_mb"] == {"base": 800.0, "dill": 880.0}
    assert doc["costs"]["tuning_seconds"] == {"base": 45.0, "dill": 57.0}
    wall = doc["wall_time"]
    assert wall["stages"]["collect@source"] == 543.6 and wall["per_variant"]["dill"]["evaluate shortcut"] == 70.0
    assert "evaluate robustness" not in wall["per_variant"]["entangled_la"]  # not part of its study: no key
    assert wall["per_seed"]["dill"]["2"] == {"finetune (confounded)": 37.0, "evaluate shortcut": 70.0}
    assert "sum of every recorded stage time: " in md and wall["total_seconds"] > 0


@pytest.mark.slow
def test_results_json_missing_inputs_are_nulls(tmp_path):
    reports = build_tree(tmp_path / "reports", STUDY)
    (reports / "eval" / "base_sa" / "shortcut.json").unlink()
    (reports / "eval_seeds" / "dill_s2" / "shortcut.json").unlink()
    (reports / "probe" / "final_base.json").write_text("{ not json")
    r = run_report(_cfg(tmp_path, reports), STUDY)
    doc = json.loads(Path(r["json"]).read_text())
    assert doc["shortcut"]["base_sa"]["row"] == {k: None for k in doc["shortcut"]["base_sa"]["row"]}
    assert doc["shortcut"]["base_sa"]["paper"]["ablation"]["in_dist"] == 0.82
    dill = doc["shortcut"]["dill"]
    assert dill["seeds_found"] == [0, 1] and dill["per_seed"]["2"]["counter_ood"] is None
    assert dill["row"]["counter_ood"]["seeds"] == 2 and abs(dill["row"]["counter_ood"]["rate"] - 0.5) < 1e-12
    md = r["markdown"]
    assert _cells(_row(md, "DILL", "## Ablation"))[13] == "2 of 3: mean, t-interval"
    assert _cells(_row(md, "DILL (seed 2)", "## Ablation"))[1] == "—"
    assert "evaluate-shortcut-seeds@dill-2" in md[md.index("## Ablation"):md.index("## Visual robustness")]
    latent = {row["representation"]: row for row in doc["latent_similarity"]}
    assert latent["Base VLA final latent"]["row"] is None and doc["linear_probes"]["base"]["row"] is None
    assert doc["wall_time"]["per_seed"]["dill"]["2"]["evaluate shortcut"] is None
    assert len(doc["missing_inputs"]) == 3 and doc["missing_inputs"] == r["warnings"]
    assert any("eval_seeds/dill_s2/shortcut.json` is missing" in w for w in doc["missing_inputs"])


def test_stamp_heads_the_markdown_and_is_kept_in_the_json(tmp_path):
    """The quick profile's "not a result" line comes before every table, and results.json keeps it."""
    cfg = dataclasses.replace(_cfg(tmp_path, tmp_path / "nothing"), stamp="Quick profile: not a result.")
    run_report(cfg, StudyConfig(variants=["dill"], robustness_variants=["dill"], probe_variants=["dill"]))
    md = Path(cfg.out).read_text()
    assert md.index("> **Quick profile: not a result.**") < md.index("|")
    assert json.loads((tmp_path / "out" / "results.json").read_text())["stamp"] == "Quick profile: not a result."
    plain = _cfg(tmp_path / "plain", tmp_path / "nothing")
    run_report(plain, StudyConfig(variants=["dill"], robustness_variants=["dill"], probe_variants=["dill"]))
    assert "not a result" not in Path(plain.out).read_text()


def test_stamp_must_be_one_line():
    with pytest.raises(ConfigError, match="report.stamp"):
        ReportConfig(stamp="two\nlines").validate()


def test_verb_outcome_section_left_out_when_every_evaluation_is_of_the_spatial_suite(tmp_path):
    from dill_cli.report.inputs import Inputs
    from dill_cli.report.tables import verb_outcome_table

    per_task = {"blue_front": {"episodes": 2, "executed": {"blue_front": 1, "none": 1}}}
    for v, suite in (("base", "spatial"), ("dill", "spatial")):
        (tmp_path / "eval" / v).mkdir(parents=True)
        (tmp_path / "eval" / v / "shortcut.json").write_text(json.dumps(
            {"suite": suite, "conditions": {"in_dist": {"per_task": per_task}}}))
    data: dict = {}
    assert verb_outcome_table(Inputs(tmp_path), ["base", "dill"], data) == ""
    assert data["verb_outcomes"] == {}
    # one colour-suite evaluation brings the section back, with its row only
    (tmp_path / "eval" / "base" / "shortcut.json").write_text(json.dumps(
        {"suite": "colour", "conditions": {"in_dist": {"per_task": {"pick_red": {"executed": {"pick_red": 2}}}}}}))
    md = verb_outcome_table(Inputs(tmp_path), ["base", "dill"], data)
    assert "## Outcomes by commanded verb" in md and "| Base VLA | pick |" in md and "| DILL |" not in md


def test_target_probe_table_and_its_json(full):
    cfg, result = full
    md = result["markdown"]
    assert "## Do the frozen latents follow the task or the view?" in md
    row = _cells(_row(md, "`encoder`: the study's Task-Domain Encoder", "follow the task or the view"))
    assert row[1] == "task_future" and float(row[4]) < 0  # a latent that holds the view: negative gap
    tp = result["results"]["target_probe"]
    assert set(tp) >= {"encoder", "encoder_entangled", *STUDY.probe_variants}
    assert set(tp["encoder"]) == {"task_future", "task_current", "domain"}
    assert set(tp["dill"]) == {"z_look", "z_curr"} and tp["dill"]["z_curr"]["gap"] > 0
    for entry in tp["encoder"].values():
        assert len(entry["cross_view_accuracy"]) == 2 and 0 <= entry["confound_transfer_accuracy"] <= 1
        assert set(entry["cells"]) >= {"same_task_other_view", "other_task_same_view"}


def test_pipeline_rows_and_the_verdict(tmp_path):
    """study.pipeline_variants adds rows <variant>_pretrained over every seed (one run + study.seeds),
    beside the from-scratch rows, and the verdict checks the paper's two claims on each pair."""
    study = StudyConfig(variants=["base", "dill"], robustness_variants=["dill"], probe_variants=["base", "dill"],
                        colour_view_variants=[], seed_variants=["base", "dill"], pipeline_variants=["base_sa", "dill"])
    reports = build_tree(tmp_path / "reports", study)
    r = run_report(_cfg(tmp_path, reports), study)
    md, doc = r["markdown"], r["results"]
    assert r["warnings"] == []
    # results.json: shortcut.<variant>_pretrained with per_seed, beside the from-scratch rows
    row = doc["shortcut"]["dill_pretrained"]
    assert row["seeds"] == [0, 1, 2] and row["seeds_found"] == [0, 1, 2] and "dill" in doc["shortcut"]
    assert [row["per_seed"][str(s)]["counter_ood"]["k"] for s in (0, 1, 2)] == [5, 6, 4]
    assert abs(doc["shortcut"]["base_sa_pretrained"]["row"]["shortcut_degree"]["rate"] - 0.7) < 1e-12
    assert doc["study"]["pipeline_variants"] == ["base_sa", "dill"]
    # the ablation lists each pipeline row after its variant's own row
    abl = md.split("## Ablation", 1)[1].split("\n## ", 1)[0]
    assert abl.index("| DILL |") < abl.index("| DILL, pretrained → tuned |")
    # the verdict: pipeline dill 0.1 strict vs the control's 0.7 (holds, clearly); counter 50 % vs 3 %
    v = doc["verdict"]["dill_pretrained"]
    assert v["control"] == "base_sa_pretrained"
    assert v["shortcut_degree"]["holds"] is True and abs(v["shortcut_degree"]["bar"] - 0.35) < 1e-12
    assert v["counter_ood"]["holds"] is True and v["counter_ood"]["clearly"] is True
    assert v["shortcut_degree"]["reverse_clearly"] is False
    # from scratch: dill 0.1 against base 0.7, the same way
    assert doc["verdict"]["dill"]["control"] == "base" and doc["verdict"]["dill"]["shortcut_degree"]["holds"] is True
    # links: the synthetic encoder's target follows the view; dill_pretrained's synthetic z_curr holds no view
    assert v["links"]["target_sees_task"] is False and v["links"]["z_curr_view_free"] is True
    assert "z_curr" in doc["target_probe"]["dill_pretrained"]
    section = md.split("## Does DILL cut the shortcut?", 1)[1].split("\n## ", 1)[0]
    assert md.index("## Shortcut diagnostic") < md.index("## Does DILL cut the shortcut?") < md.index("## Ablation")
    claim = _cells(_row(section, "DILL, pretrained → tuned vs Base VLA + SA, pretrained → tuned"))
    assert claim[4:] == ["yes", "yes"]
    (reports / "probe" / "suite_dill_pretrained.json").unlink()  # not probed: the verdict says how to
    r = run_report(_cfg(tmp_path, reports), study)
    assert r["results"]["verdict"]["dill_pretrained"]["links"]["z_curr_view_free"] is None
    assert any("probe-suite-pipeline@dill" in w for w in r["warnings"])
    section = r["markdown"].split("## Does DILL cut the shortcut?", 1)[1].split("\n## ", 1)[0]
    assert "dill probe --repr final --on suite --policy data/policy/dill_pretrained" in section
    # the wall-time table lists the pipeline rows' tuning, one run and per seed
    assert doc["wall_time"]["per_variant"]["dill_pretrained"]["finetune (confounded)"] == 75.0
    assert doc["wall_time"]["per_seed"]["dill_pretrained"]["2"]["finetune (confounded)"] == 77.0


def test_no_pipeline_no_verdict(full):
    """Without pipeline rows the verdict still checks the from-scratch pair; with neither pair, no section."""
    _, r = full
    assert "## Does DILL cut the shortcut?" in r["markdown"] and list(r["results"]["verdict"]) == ["dill"]
    from dill_cli.report.verdict import verdict_table

    assert verdict_table({}) == ""
    # the claim fails the other way, clearly: said so in the Holds cell
    from dill_cli.report.tables import ShortcutEntry

    def entry(name, degree):
        return ShortcutEntry(name, {"shortcut_degree": {"rate": degree, "low": degree - 0.05, "high": degree + 0.05},
                                    "counter_ood": {"rate": 0.0, "low": 0.0, "high": 0.0}}, [0, 1, 2])
    data: dict = {}
    md = verdict_table({"dill_pretrained": entry("dill_pretrained", 0.67),
                        "base_sa_pretrained": entry("base_sa_pretrained", 0.07)}, data)
    assert "no (the reverse, clearly)" in md and data["verdict"]["dill_pretrained"]["shortcut_degree"]["reverse_clearly"]
    # a control with no shortcut at all: nothing to cut, so the claim is undecided rather than a vacuous yes
    verdict_table({"dill_pretrained": entry("dill_pretrained", 0.0), "base_sa_pretrained": entry("base_sa_pretrained", 0.0)},
                  data)
    assert data["verdict"]["dill_pretrained"]["shortcut_degree"]["holds"] is None
