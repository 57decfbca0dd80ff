"""``dill report``: ``reports/results.md``, ``reports/results.json`` and ``reports/figures/*.png`` from the
stages' metrics files.

Every number of ours comes from a metrics file (:mod:`dill_cli.report.inputs`); the paper's
reference numbers (:mod:`dill_cli.report.paper`) sit beside them, labelled "paper". A missing
input never stops the report: its cells read "—" (null in the JSON), the notes under the table
name the file and the stage that writes it, and the returned ``warnings`` list every such file.
``results.json`` holds the numbers each table function formatted (the same objects, recorded
while the table was built), keys documented in ``docs/results-json.md``. The outputs are a pure
function of the metrics files and the params (no timestamps), written atomically.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from dill_cli.atomic import write_text_atomic
from dill_cli.config import ReportConfig, StudyConfig
from dill_cli.errors import DillError, DiskError
from dill_cli.report import external, figures, paper, tables, verdict
from dill_cli.report.inputs import Inputs

#: version of results.json's layout (docs/results-json.md): bumped when a key changes meaning or moves
SCHEMA_VERSION = 1
#: where :func:`render` puts the verdict, which it writes only once the target probe's links are read
VERDICT_SLOT = "<verdict>"


def _rel(target: Path, start: Path) -> str:
    """``target`` relative to the directory ``start`` (for links in the markdown), with forward slashes."""
    return Path(os.path.relpath(Path(target).resolve(), Path(start).resolve())).as_posix()


def final_probe_variants(cfg: ReportConfig, study: StudyConfig) -> list[str]:
    """``report.final_probe_variants``, or (null) ``study.probe_variants``."""
    if cfg.final_probe_variants is not None:
        return list(cfg.final_probe_variants)
    return list(getattr(study, "probe_variants", ["base", "dill"]))


def json_path(cfg: ReportConfig) -> Path:
    """``results.json`` beside the markdown (``report.out``)."""
    return Path(cfg.out).with_name("results.json")


def _figures(cfg: ReportConfig, study: StudyConfig, inputs: Inputs,
             entries: dict[str, tables.ShortcutEntry]) -> list[tuple[str, Path]]:
    """Write the figures; (caption, path) of each."""
    out = Path(cfg.figures_dir)
    written: list[tuple[str, Path]] = []
    empty = tables.shortcut_numbers(None)

    fig_rows = []
    for v in tables.ordered_variants(study.variants, paper.SHORTCUT_FIGURE["rows"]):
        o = entries[v].numbers if v in entries else empty
        p = paper.SHORTCUT_FIGURE["rows"].get(v) or paper.ABLATION["rows"].get(v) or {}
        fig_rows.append({"variant": v, "label": tables.label(v), "shortcut_degree": o["shortcut_degree"],
                         "counter_ood": o["counter_ood"], "paper_shortcut_degree": p.get("shortcut_degree"),
                         "paper_counter_ood": p.get("counter_ood")})
    seeded = ", ".join(tables.label(v) for v in entries if entries[v].seeds is not None)
    over = f"; {seeded}: mean over training seeds, t-interval" if seeded else ""
    written.append((f"Shortcut degree and counter-OOD success per variant (diamonds: the paper's{over})",
                    figures.shortcut_figure(fig_rows, out / "shortcut.png")))

    cond_rows = []
    for v in study.variants:
        o = entries[v].numbers
        cond_rows.append({"variant": v, "label": tables.label(v), **{c: o[c] for c, _ in tables.SHORTCUT_CONDITIONS},
                          "paper": paper.ABLATION["rows"].get(v, {})})
    written.append((f"Success per shortcut-diagnostic condition (diamonds: the paper's ablation table{over})",
                    figures.grouped_bars(cond_rows, tables.SHORTCUT_CONDITIONS, out / "shortcut_conditions.png",
                                         "Shortcut diagnostic: success per condition (ours, 95% CI)")))

    rob_rows = []
    groups = [("original", "Original")] + list(tables.CATEGORIES) + [("average", "Average")]
    for v in study.robustness_variants:
        o = tables.robustness_numbers(inputs.evaluation(v, "robustness"))
        rob_rows.append({"variant": v, "label": tables.label(v), **{k: o[k] for k, _ in groups},
                         "paper": paper.ROBUSTNESS["rows"].get(v, {})})
    written.append(("Visual robustness per category (diamonds: the paper's LIBERO-Plus numbers)",
                    figures.grouped_bars(rob_rows, groups, out / "robustness.png",
                                         "Visual robustness: success per category (ours, 95% CI)")))
    return written


def _names(variants: list[str]) -> str:
    """``variants`` as one code span, or "none" (an empty study list runs no stage)."""
    return f"`{', '.join(variants)}`" if variants else "none"


def render(cfg: ReportConfig, study: StudyConfig, inputs: Inputs, figs: list[tuple[str, Path]],
           entries: dict[str, tables.ShortcutEntry], data: dict[str, Any] | None = None) -> str:
    """The markdown of ``results.md``; ``data`` gets every table's numbers (the body of results.json)."""
    here = Path(cfg.out).parent
    split = cfg.final_probe_split
    finals = final_probe_variants(cfg, study)
    colour_view = getattr(study, "colour_view_variants", [])
    seeded = [v for v in study.variants if v in study.seed_variants]
    externals = external.external_models(inputs)  # eval_external/<run>/: models trained outside dill
    parts = [
        "# DILL study results",
        "",
        *([f"> **{cfg.stamp}**", ""] if cfg.stamp else []),
        "Written by `dill report` from the metrics files under "
        f"`{inputs.root}/`. Columns headed **(paper)** hold the paper's reference numbers (LIBERO / "
        f"LIBERO-Plus at paper scale), transcribed from the paper, {paper.SOURCE}, for comparison: they are not results of "
        "this run. Our rates are `rate [95% Wilson interval]` in percent. \"—\": no number (the notes say which "
        "stage to run).",
        "",
        f"Study: shortcut variants {_names(study.variants)}; the paper's pipeline (pretrained, then tuned) for "
        f"{_names(study.pipeline_variants)}; robustness variants "
        f"{_names(study.robustness_variants)}; colour-view variants "
        f"{_names(colour_view)}; final-latent probes of {_names(finals)} tuned on the {split} split. "
        + (f"Training seeds `{', '.join(map(str, training_seeds(entries, study)))}` for `{', '.join(seeded)}` on the shortcut protocol "
           "(their shortcut rows are means over the seeds); every other row is one training run."
           if seeded else "Every row is one training run."),
        "",
        tables.shortcut_figure_table(entries, externals),
        *([t] if (t := external.external_table(externals, data)) else []),
        VERDICT_SLOT,
        tables.ablation_table(entries, data),
        tables.verb_outcome_table(inputs, study.variants, data),
        tables.robustness_tables(inputs, study.robustness_variants, data),
        tables.colour_view_table(inputs, colour_view, data),
    ]
    latent, hists = tables.latent_table(inputs, finals, split, data)
    target_probe = tables.target_probe_table(inputs, finals, data, study.pipeline_variants)
    # the verdict reads the target probe's links, and is what a reader looks for first: right after the figure
    slot, text = parts.index(VERDICT_SLOT), verdict.verdict_table(entries, data)
    parts[slot:slot + 1] = [text] if text else []
    parts += [target_probe,
              latent,
              tables.linear_probe_table(inputs, finals, split, data),
              tables.cost_table(inputs, data),
              tables.stage_tables(inputs, study.variants, study.robustness_variants, finals, split, colour_view,
                                  study.seeds, study.seed_variants, data, study.pipeline_variants)[0]]
    parts += ["## Figures", ""]
    for caption, path in figs:
        parts += [f"![{caption}]({_rel(path, here)})", "", f"*{caption}.*", ""]
    for title, rel in hists:
        path = inputs.path(rel)
        if path.is_file():
            parts += [f"![{title}: similarity histograms]({_rel(path, here)})", "",
                      f"*{title}: task-pair vs domain-pair cosine similarities (`{path}`).*", ""]
        else:
            parts += [f"- {title}: histogram `{path}` not found (written by the same `dill probe` run)", ""]
    if cfg.study_log:  # linked, not pasted: this file is the run's tables and figures, the log is its history
        log = Path(cfg.study_log)
        parts += ["## What was tried", ""]
        if log.is_file():
            parts += [f"The study log, [`{log}`]({_rel(log, here)}) (kept by hand beside the params it describes), "
                      "says what was tried before these params, in what order, and what each change moved.", ""]
        else:
            parts += [f"- `{log}` not found (`report.study_log`)", ""]
    parts += ["## Missing inputs", ""]
    warnings = inputs.warnings
    parts += [f"- {w}" for w in warnings] if warnings else ["None: every metrics file the report reads was found."]
    return "\n".join(parts).rstrip() + "\n"


def _finite(x: Any) -> Any:
    """``x`` with every non-finite float as None: JSON has no NaN or infinity."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def results_document(cfg: ReportConfig, study: StudyConfig, inputs: Inputs, data: dict[str, Any],
                     entries: dict | None = None) -> dict:
    """results.json: the tables' numbers (``data``, filled by :func:`render`) with what they describe."""
    return _finite({
        "schema_version": SCHEMA_VERSION,
        "written_by": "dill report",
        "markdown": Path(cfg.out).name,
        "stamp": cfg.stamp,
        "reports_dir": str(inputs.root),
        "study": {"variants": list(study.variants), "robustness_variants": list(study.robustness_variants),
                  "colour_view_variants": list(getattr(study, "colour_view_variants", [])),
                  "final_probe_variants": final_probe_variants(cfg, study), "final_probe_split": cfg.final_probe_split,
                  "seeds": training_seeds(entries, study), "seed_variants": [v for v in study.variants if v in study.seed_variants],
                  "pipeline_variants": list(study.pipeline_variants),
                  "seed_interval": tables.SEED_INTERVAL},
        **data,
        "missing_inputs": inputs.warnings,
        "inputs_read": [str(p) for p in inputs.used],
    })


def training_seeds(entries: dict | None, study: StudyConfig) -> list[int]:
    """The seeds of the seeded variants' rows: each one run's recorded seed and ``study.seeds``."""
    found = {s for e in (entries or {}).values() if e.seeds is not None for s in e.seeds}
    return sorted(found | set(study.seeds))


def run_report(cfg: ReportConfig, study: StudyConfig | None = None) -> dict:
    """Write ``cfg.out`` (markdown), ``results.json`` beside it and the figures under ``cfg.figures_dir``.

    ``study`` (the ``study`` params section) says which variants the tables list and which run over
    training seeds. Returns ``{"out", "json", "figures", "inputs" (files read), "warnings" (missing or
    unreadable inputs), "markdown", "results" (the JSON document)}``."""
    study = study or StudyConfig()
    inputs = Inputs(cfg.reports_dir)
    out_json = json_path(cfg)
    try:
        entries = tables.shortcut_entries(inputs, study.variants, study.seeds, study.seed_variants,
                                          study.pipeline_variants)
        figs = _figures(cfg, study, inputs, entries)
        data: dict[str, Any] = {}
        text = render(cfg, study, inputs, figs, entries, data)
        doc = results_document(cfg, study, inputs, data, entries)
        # the JSON first: a report whose markdown exists always has its JSON beside it
        write_text_atomic(out_json, json.dumps(doc, indent=2, ensure_ascii=False, allow_nan=False) + "\n")
        write_text_atomic(cfg.out, text)
    except OSError as e:  # an unwritable output folder: one line, not a traceback
        raise DillError(f"cannot write the report: {e.strerror or e} ({e.filename or cfg.out})") from None
    except DiskError as e:  # dill_cli.atomic's own one line (full disk, unwritable folder): say what failed
        raise DiskError(f"cannot write the report: {e}") from None
    return {"out": str(cfg.out), "json": str(out_json), "figures": [str(p) for _, p in figs],
            "inputs": [str(p) for p in inputs.used], "warnings": inputs.warnings, "markdown": text, "results": doc}
