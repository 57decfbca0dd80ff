"""``dill report``: ``reports/results.md`` and ``reports/figures/*.png`` from the stages' metrics files.

Every number of ours comes from a metrics file (:mod:`dill_cli.report.inputs`); the paper's
reference numbers (:mod:`dill_cli.report.paper`) sit beside them, labelled "paper". A missing
input never stops the report: its cells read "—", the notes under the table name the file and
the stage that writes it, and the returned ``warnings`` list every such file. The output is a
pure function of the metrics files and the params (no timestamps), written atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

from dill_cli.atomic import write_text_atomic
from dill_cli.config import ReportConfig, StudyConfig
from dill_cli.errors import DillError
from dill_cli.report import figures, paper, tables
from dill_cli.report.inputs import Inputs


def _rel(target: Path, start: Path) -> str:
    """``target`` relative to the directory ``start`` (for links in the markdown), with forward slashes."""
    return Path(os.path.relpath(Path(target).resolve(), Path(start).resolve())).as_posix()


def final_probe_variants(cfg: ReportConfig, study: StudyConfig) -> list[str]:
    """``report.final_probe_variants``, or (null) ``study.probe_variants``."""
    if cfg.final_probe_variants is not None:
        return list(cfg.final_probe_variants)
    return list(getattr(study, "probe_variants", ["base", "dill"]))


def _figures(cfg: ReportConfig, study: StudyConfig, inputs: Inputs) -> list[tuple[str, Path]]:
    """Write the figures; (caption, path) of each."""
    out = Path(cfg.figures_dir)
    written: list[tuple[str, Path]] = []

    fig_rows = []
    for v in tables.ordered_variants(study.variants, paper.SHORTCUT_FIGURE["rows"]):
        m = inputs.evaluation(v, "shortcut") if v in study.variants else None
        o = tables.shortcut_numbers(m)
        p = paper.SHORTCUT_FIGURE["rows"].get(v) or paper.ABLATION["rows"].get(v) or {}
        fig_rows.append({"variant": v, "label": tables.label(v), "shortcut_degree": o["shortcut_degree"],
                         "counter_ood": o["counter_ood"], "paper_shortcut_degree": p.get("shortcut_degree"),
                         "paper_counter_ood": p.get("counter_ood")})
    written.append(("Shortcut degree and counter-OOD success per variant (diamonds: the paper's)",
                    figures.shortcut_figure(fig_rows, out / "shortcut.png")))

    cond_rows = []
    for v in study.variants:
        o = tables.shortcut_numbers(inputs.evaluation(v, "shortcut"))
        cond_rows.append({"variant": v, "label": tables.label(v), **{c: o[c] for c, _ in tables.SHORTCUT_CONDITIONS},
                          "paper": paper.ABLATION["rows"].get(v, {})})
    written.append(("Success per shortcut-diagnostic condition (diamonds: the paper's ablation table)",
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


def render(cfg: ReportConfig, study: StudyConfig, inputs: Inputs, figs: list[tuple[str, Path]]) -> str:
    """The markdown of ``results.md``."""
    here = Path(cfg.out).parent
    split = cfg.final_probe_split
    finals = final_probe_variants(cfg, study)
    parts = [
        "# DILL study results",
        "",
        "Written by `dill report` from the metrics files under "
        f"`{inputs.root}/`. Columns headed **(paper)** hold the paper's reference numbers (LIBERO / "
        f"LIBERO-Plus at paper scale), transcribed from `{paper.SOURCE}` for comparison: they are not results of "
        "this run. Our rates are `rate [95% Wilson interval]` in percent. \"—\": no number (the notes say which "
        "stage to run).",
        "",
        f"Study: shortcut variants `{', '.join(study.variants)}`; robustness variants "
        f"`{', '.join(study.robustness_variants)}`; colour-view variants "
        f"`{', '.join(getattr(study, 'colour_view_variants', []))}`; final-latent probes of `{', '.join(finals)}` "
        f"tuned on the {split} split.",
        "",
        tables.shortcut_figure_table(inputs, study.variants),
        tables.ablation_table(inputs, study.variants),
        tables.verb_outcome_table(inputs, study.variants),
        tables.robustness_tables(inputs, study.robustness_variants),
        tables.colour_view_table(inputs, getattr(study, "colour_view_variants", [])),
    ]
    latent, hists = tables.latent_table(inputs, finals, split)
    parts += [latent,
              tables.linear_probe_table(inputs, finals, split),
              tables.cost_table(inputs),
              tables.stage_tables(inputs, study.variants, study.robustness_variants, finals, split,
                                  getattr(study, "colour_view_variants", []))[0]]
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
    if cfg.study_log:
        log = Path(cfg.study_log)
        parts += ["## What was tried", ""]
        if log.is_file():  # its headings one level down, so they nest under this section
            parts += [f"From `{log}` (kept by hand beside the params it describes).", "",
                      "\n".join("#" + line if line.startswith("#") else line
                                for line in log.read_text().splitlines()), ""]
        else:
            parts += [f"- `{log}` not found (`report.study_log`)", ""]
    parts += ["## Missing inputs", ""]
    warnings = inputs.warnings
    parts += [f"- {w}" for w in warnings] if warnings else ["None: every metrics file the report reads was found."]
    return "\n".join(parts).rstrip() + "\n"


def run_report(cfg: ReportConfig, study: StudyConfig | None = None) -> dict:
    """Write ``cfg.out`` (markdown) and the figures under ``cfg.figures_dir``.

    ``study`` (the ``study`` params section) says which variants the tables list. Returns
    ``{"out", "figures", "inputs" (files read), "warnings" (missing or unreadable inputs), "markdown"}``."""
    study = study or StudyConfig()
    inputs = Inputs(cfg.reports_dir)
    try:
        figs = _figures(cfg, study, inputs)
        text = render(cfg, study, inputs, figs)
        write_text_atomic(cfg.out, text)
    except OSError as e:  # an unwritable output folder: one line, not a traceback
        raise DillError(f"cannot write the report: {e.strerror or e} ({e.filename or cfg.out})") from None
    return {"out": str(cfg.out), "figures": [str(p) for _, p in figs], "inputs": [str(p) for p in inputs.used],
            "warnings": inputs.warnings, "markdown": text}
