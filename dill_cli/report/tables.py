"""Markdown tables: our numbers (from the metrics files) beside the paper's reference numbers.

Our rates are shown as ``62% [48, 74]``: the rate and its Wilson 95% interval in percent (the
evaluator's ``{rate, low, high, k, n}``); a variant run over training seeds (``study.seed_variants``)
shows the mean of its per-seed rates with a 95% t-interval over them (:func:`seed_mean`), and each
seed beneath. Every table function can record the numbers it formats into a ``data`` dict, the
body of ``results.json`` (one source for both). The paper's numbers come from
:mod:`dill_cli.report.paper` and sit in columns headed "paper". "—" marks a number we do not
have: the notes under each table name the missing file and the command that writes it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

from dill_cli.eval.stats import mean_t_interval
from dill_cli.eval.stats import rate as wilson_rate
from dill_cli.report import paper
from dill_cli.report.inputs import Inputs, dig, number
from dill_cli.names import PIPELINE_SUFFIX, pipeline_base
from dill_cli.train.variants import VARIANTS

DASH = "—"
#: robustness categories as the evaluator writes them, and their titles (paper Table 1 order)
CATEGORIES: tuple[tuple[str, str], ...] = (("camera", "Camera"), ("light", "Light"), ("bg", "BG"), ("noise", "Noise"))
SHORTCUT_CONDITIONS: tuple[tuple[str, str], ...] = (("in_dist", "In-dist"), ("center_ood", "Center OOD"),
                                                    ("counter_ood", "Counter OOD"))


# --- cells ----------------------------------------------------------------------------------------
def label(variant: str) -> str:
    """A variant's label; a pipeline row (``<variant>_pretrained``) says it was pretrained, then tuned."""
    base = pipeline_base(variant)
    if variant not in VARIANTS and base in VARIANTS:
        return f"{VARIANTS[base].label}, pretrained → tuned"
    v = VARIANTS.get(variant)
    return v.label if v else variant


def fmt_rate(r: Any, interval: bool = True) -> str:
    """A rate dict as ``62% [48, 74]`` (a bare number as ``62%``), else "—"."""
    if isinstance(r, dict):
        value = number(r.get("rate"))
        if value is None:
            return DASH
        low, high = number(r.get("low")), number(r.get("high"))
        if interval and low is not None and high is not None:
            return f"{100 * value:.0f}% [{100 * low:.0f}, {100 * high:.0f}]"
        return f"{100 * value:.0f}%"
    value = number(r)
    return DASH if value is None else f"{100 * value:.0f}%"


def fmt_paper(x: Any, decimals: int = 0) -> str:
    """A paper rate (a fraction) in percent, or "—"."""
    value = number(x)
    return DASH if value is None else f"{100 * value:.{decimals}f}%"


def fmt_points(x: Any, decimals: int = 0) -> str:
    """A drop (a fraction of rate) in percentage points, or "—"."""
    value = number(x)
    return DASH if value is None else f"{100 * value:.{decimals}f} pt"


def fmt_float(x: Any, decimals: int = 2, signed: bool = False) -> str:
    value = number(x)
    if value is None:
        return DASH
    return f"{value:+.{decimals}f}" if signed else f"{value:.{decimals}f}"


def fmt_seconds(x: Any) -> str:
    s = number(x)
    if s is None:
        return DASH
    if s < 120:
        return f"{s:.1f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.2f} h"


def md_table(header: Sequence[str], rows: Iterable[Sequence[str]], align: str = "l") -> str:
    """A GitHub markdown table; ``align`` gives each column's alignment (``l`` / ``r``), the last
    letter repeating for the remaining columns (default: the first column left, the rest right)."""
    def esc(cell: str) -> str:
        return str(cell).replace("|", "\\|").replace("\n", " ")

    align = align + ("r" if align == "l" else "")
    marks = [":---" if (align[i] if i < len(align) else align[-1]) == "l" else "---:" for i in range(len(header))]
    lines = ["| " + " | ".join(esc(h) for h in header) + " |", "| " + " | ".join(marks) + " |"]
    lines += ["| " + " | ".join(esc(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def section(title: str, intro: str, table: str, notes: Sequence[str]) -> str:
    parts = [f"## {title}", ""]
    if intro:
        parts += [intro, ""]
    parts += [table, ""]
    if notes:
        parts += [f"- {n}" for n in notes] + [""]
    return "\n".join(parts)


def ordered_variants(*groups: Iterable[str]) -> list[str]:
    """The union of ``groups``: the variants in :data:`VARIANTS` order (a pipeline row after its
    variant's own row), then any others."""
    seen = {v for g in groups for v in g}
    known = [x for v in VARIANTS for x in (v, v + PIPELINE_SUFFIX) if x in seen]
    return known + sorted(seen - set(known))


# --- the shortcut diagnostic ----------------------------------------------------------------------
#: the numbers of one shortcut evaluation that the tables show (:func:`shortcut_numbers`)
SHORTCUT_KEYS: tuple[str, ...] = ("in_dist", "center_ood", "counter_ood", "average", "shortcut_degree",
                                  "shortcut_graded", "counter_nothing")
#: what the "Seeds" column and the JSON say of a mean over seeds, and the notes under the tables
SEED_INTERVAL = "t"
SEED_NOTE = ("Seeds: the training runs behind a row. A row over several seeds (`study.seed_variants`: the one run, "
             "`eval/<variant>/shortcut.json`, whose seed `policy/<variant>/confounded.json` records, and one run per "
             "seed of `study.seeds`, each tuned on the confounded split (from the one run's pretraining when "
             "`finetune.init` is pretrain) and evaluated: "
             "`eval_seeds/<variant>_s<seed>/shortcut.json`) shows the mean of the per-seed rates with a 95% Student-t "
             "interval over those rates (S - 1 degrees of freedom for S seeds, clipped to [0, 100]): it measures how "
             "much the training seed moves the number, and it is zero-wide when every seed gives the same rate; the "
             "rows under it give each seed with its own Wilson interval. \"1 (one run)\": a single training run "
             "(`eval/<variant>/shortcut.json`), whose interval covers only the evaluation episodes")


def shortcut_numbers(m: dict | None) -> dict:
    """Our rate dicts of one shortcut.json: per condition, their average, the shortcut degree.

    Every value is a rate dict (``rate``, ``low``, ``high`` and, where counted, ``k``, ``n``) or None."""
    out: dict = {c: dig(m, "conditions", c, "success") for c, _ in SHORTCUT_CONDITIONS}
    out["shortcut_degree"] = dig(m, "conditions", "counter_ood", "shortcut_degree")
    out["shortcut_graded"] = dig(m, "conditions", "counter_ood", "shortcut_graded")
    out["counter_nothing"] = dig(m, "conditions", "counter_ood", "no_commitment")
    if out["counter_nothing"] is None:  # metrics written before the went-for detector
        out["counter_nothing"] = dig(m, "conditions", "counter_ood", "no_execution")
    rates = [out[c] for c, _ in SHORTCUT_CONDITIONS]
    out["average"] = None
    if all(isinstance(r, dict) and number(r.get("k")) is not None and number(r.get("n")) for r in rates):
        if len({r["n"] for r in rates}) == 1:
            # equal episode counts (the protocol's): pooled k/n is the unweighted mean, with an interval
            out["average"] = wilson_rate(int(sum(r["k"] for r in rates)), int(sum(r["n"] for r in rates)))
        else:  # unequal counts: the plain mean, as the paper's Avg, without an interval
            out["average"] = {"rate": sum(r["rate"] for r in rates) / len(rates), "low": None, "high": None}
    return {k: out[k] for k in SHORTCUT_KEYS}


def seed_mean(per_seed: Sequence[dict], key: str) -> dict | None:
    """The mean over training seeds of one number of :func:`shortcut_numbers` (one dict per seed found),
    with a 95% t-interval over the per-seed rates and the seeds' pooled counts; None when no seed has it."""
    rates = [r for n in per_seed if isinstance(r := n.get(key), dict) and number(r.get("rate")) is not None]
    m = mean_t_interval([float(r["rate"]) for r in rates])
    if m is None:
        return None
    ks, ns = [number(r.get("k")) for r in rates], [number(r.get("n")) for r in rates]
    return {"rate": m["rate"], "low": m["low"], "high": m["high"], "interval": SEED_INTERVAL, "sd": m["sd"],
            "seeds": m["count"], "k_total": int(sum(ks)) if None not in ks else None,
            "n_total": int(sum(ns)) if None not in ns else None}


@dataclass
class ShortcutEntry:
    """One variant's shortcut-diagnostic numbers: what every shortcut table, figure and results.json shows."""

    variant: str
    #: the variant's row: its one run's numbers, or (seeded) the mean over the seeds found
    numbers: dict
    #: the training seeds: the one run's recorded seed and ``study.seeds``; None: one run
    seeds: list[int] | None = None
    #: seed -> :func:`shortcut_numbers` of that seed's run (every seed asked for; all None when missing)
    per_seed: dict[int, dict] = field(default_factory=dict)
    #: the seeds whose evaluation was read
    found: list[int] = field(default_factory=list)
    #: the missing-input messages met while reading it (for the tables' notes)
    notes: list[str] = field(default_factory=list)

    def seeds_cell(self) -> str:
        if self.seeds is None:
            return "1 (one run)"
        n = len(self.found)
        return f"{n}{'' if n == len(self.seeds) else f' of {len(self.seeds)}'}: mean, {SEED_INTERVAL}-interval"

    def rows(self) -> list[tuple[str, dict, str]]:
        """(first cell, numbers, seeds cell) of the variant's rows: its own, then one per seed."""
        out = [(label(self.variant), self.numbers, self.seeds_cell())]
        out += [(f"{label(self.variant)} (seed {s})", self.per_seed[s], f"seed {s}") for s in self.seeds or []]
        return out

    def to_json(self) -> dict:
        return {"label": label(self.variant), "seeds": self.seeds, "seeds_found": self.found if self.seeds else None,
                "row": self.numbers,
                "per_seed": None if self.seeds is None else {str(s): n for s, n in self.per_seed.items()}}


def shortcut_entry(inputs: Inputs, variant: str, seeds: Sequence[int] | None) -> ShortcutEntry:
    """``variant``'s shortcut numbers: over the training ``seeds`` (its seeded runs), or (None) its one run."""
    with inputs.track() as notes:
        if seeds is None:
            entry = ShortcutEntry(variant, shortcut_numbers(inputs.evaluation(variant, "shortcut")))
        else:
            # the one run is a seed too (its recorded finetune.seed), unless a *-seeds stage ran that seed
            one_seed = number(dig(inputs.policy(variant, "confounded"), "seed"))
            every = sorted(set(seeds) | ({int(one_seed)} if one_seed is not None else set()))
            runs = {s: inputs.seeded_evaluation(variant, s) if s in seeds else inputs.evaluation(variant, "shortcut")
                    for s in every}
            per_seed = {s: shortcut_numbers(m) for s, m in runs.items()}
            found = [s for s, m in runs.items() if m is not None]
            numbers = {k: seed_mean([per_seed[s] for s in found], k) for k in SHORTCUT_KEYS}
            entry = ShortcutEntry(variant, numbers, every, per_seed, found)
    entry.notes = list(notes)
    return entry


def shortcut_entries(inputs: Inputs, study_variants: Sequence[str], seeds: Sequence[int],
                     seed_variants: Sequence[str], pipeline_variants: Sequence[str] = ()) -> dict[str, ShortcutEntry]:
    """:func:`shortcut_entry` of every study variant, over ``seeds`` for those of ``seed_variants``, and of
    every pipeline row (``<variant>_pretrained`` of ``pipeline_variants``), always over ``seeds``."""
    out = {v: shortcut_entry(inputs, v, seeds if v in seed_variants else None) for v in study_variants}
    out.update({v + PIPELINE_SUFFIX: shortcut_entry(inputs, v + PIPELINE_SUFFIX, seeds) for v in pipeline_variants})
    return out


def _merge(notes: list[str], more: Iterable[str]) -> None:
    notes.extend(n for n in more if n not in notes)


def shortcut_figure_table(entries: dict[str, ShortcutEntry], external: Sequence[Any] = ()) -> str:
    """The figure's table: each paper variant's row (ours beside the paper's), then the ``external``
    models' rows (:class:`dill_cli.report.external.ExternalModel`), as the paper's figure adds MiniVLA and π0."""
    ref = paper.SHORTCUT_FIGURE
    rows: list[list[str]] = []
    notes: list[str] = []
    for v, p in ref["rows"].items():
        if v not in entries:
            rows.append([label(v), DASH, DASH, fmt_paper(p["shortcut_degree"]), DASH, fmt_paper(p["counter_ood"]), ""])
            continue
        _merge(notes, entries[v].notes)
        for i, (first, o, seeds) in enumerate(entries[v].rows()):
            rows.append([first, fmt_rate(o["shortcut_degree"]), fmt_rate(o["shortcut_graded"]),
                         fmt_paper(p["shortcut_degree"]) if i == 0 else "", fmt_rate(o["counter_ood"]),
                         fmt_paper(p["counter_ood"]) if i == 0 else "", seeds])
    for m in external:
        o = m.numbers
        rows.append([m.label, fmt_rate(o.get("shortcut_degree")), fmt_rate(o.get("shortcut_graded")), DASH,
                     fmt_rate(o.get("counter_ood")), DASH, m.seeds_cell()])
        notes.append(f"{m.label}: {m.cost()}; in-dist and center-OOD in \"External models on the shortcut diagnostic\"")
    skipped = [label(v) for v in ref["rows"] if v not in entries]
    if skipped:
        notes.append(f"not in `study.variants`, so not run: {', '.join(skipped)}")
    ext = "; ".join(f"{k}: shortcut degree {fmt_paper(x['shortcut_degree'])}, OOD success {fmt_paper(x['counter_ood'])}"
                    for k, x in ref["external"].items())
    notes.append(f"the paper's figure also shows external models ({ext})")
    notes.append("strict: share of counter-OOD episodes that went for (completed, lifted or grasped at) a task of "
                 "the view's group acting on another object; graded: Xing et al.'s 1 / 0.5 / 0 scale computed from "
                 "the trajectory (freezing and hesitation score 0.5), which the paper's human-scored degree follows")
    notes.append(SEED_NOTE)
    table = md_table(["Model", "Shortcut degree ↓ strict (ours)", "graded (ours)", "(paper)", "OOD success ↑ (ours)",
                      "(paper)", "Seeds (ours)"], rows)
    intro = (f"Counter-OOD compositions (Task-R at the left view, Task-L at the right view). Paper: "
             f"`{ref['label']}` (Sec. 4.1; the numbers are printed in its TikZ source). Ours: "
             f"`eval/<variant>/shortcut.json` (one run) or the mean over `eval_seeds/<variant>_s<seed>/shortcut.json` "
             f"(training seeds); one run's rows: 95% Wilson intervals (graded: normal interval); rows over seeds: "
             f"95% t-interval over the seeds.")
    return section("Shortcut diagnostic (paper Figure `fig:libero_shortcut_bar`)", intro, table, notes)


def ablation_table(entries: dict[str, ShortcutEntry], data: dict | None = None) -> str:
    """The ablation table; ``data["shortcut"]`` gets every row's numbers (results.json)."""
    ref = paper.ABLATION["rows"]
    rows: list[list[str]] = []
    notes: list[str] = []
    recorded: dict[str, dict] = {}
    for v in ordered_variants(entries, ref):
        p = ref.get(v, {})
        e = entries.get(v)
        recorded[v] = {**(e.to_json() if e else {"label": label(v), "seeds": None, "seeds_found": None, "row": None,
                                                 "per_seed": None}),
                       "run": e is not None, "paper": {"ablation": ref.get(v), "figure": paper.SHORTCUT_FIGURE["rows"].get(v)}}
        if e is not None:
            _merge(notes, e.notes)
        for i, (first, o, seeds) in enumerate(e.rows() if e else [(label(v), {}, "")]):
            row = [first]
            for key in ("in_dist", "center_ood", "counter_ood", "average", "shortcut_degree"):
                row += [fmt_rate(o.get(key)), fmt_paper(p.get(key)) if i == 0 else ""]
            row.append(fmt_rate(o.get("shortcut_graded")))
            row.append(fmt_rate(o.get("counter_nothing"), interval=False))
            row.append(seeds)
            rows.append(row)
    if data is not None:
        data["shortcut"] = recorded
    skipped = [label(v) for v in ref if v not in entries]
    if skipped:
        notes.append(f"not in `study.variants`, so not run: {', '.join(skipped)}")
    for v in (v for v in entries if v not in ref):
        rw = paper.REAL_WORLD["rows"].get(v)
        extra = (f"; it appears only in the real-world table `{paper.REAL_WORLD['label']}` "
                 f"(CTF {fmt_paper(rw['ctf'], 1)}, SD {fmt_paper(rw['sd'], 1)})") if rw else ""
        notes.append(f"{label(v)} is not in the paper's ablation table{extra}")
    notes.append("Avg: success pooled over the three conditions (equal episode counts, so their unweighted mean); "
                 "graded: Xing et al.'s scale from the trajectory (1 went for the view's group, 0.5 hesitated or "
                 "froze, 0 followed the instruction); counter nothing: counter-OOD episodes that committed to no task "
                 "(a policy that fails to act shows no strict shortcut, only incompetence; graded counts it 0.5)")
    notes.append(SEED_NOTE)
    header = ["Variant"]
    for title in ("In-dist SR ↑", "Center OOD SR ↑", "Counter OOD SR ↑", "Avg SR ↑", "Shortcut degree ↓"):
        header += [f"{title} (ours)", "(paper)"]
    header += ["Shortcut graded ↓ (ours)", "Counter: nothing done (ours)", "Seeds (ours)"]
    intro = (f"Paper: `{paper.ABLATION['label']}` (App. B.2). Ours: the shortcut evaluations of each variant tuned on "
             f"the confounded split (one run, or the mean over training seeds).")
    return section("Ablation on the shortcut diagnostic (paper Table `tab:app_libero_shortcut_ablations`)",
                   intro, md_table(header, rows), notes)


#: what a commanded ``<verb>_<colour>`` task's episodes executed, from the detector's task names
OUTCOMES: tuple[tuple[str, str], ...] = (("success", "commanded"), ("other_verb", "other verb, same cube"),
                                         ("other_cube", "another cube"), ("nothing", "nothing"))


def verb_outcomes(m: dict | None) -> dict[str, dict[str, dict[str, int]]]:
    """Per commanded verb and condition, episode counts of each :data:`OUTCOMES` kind.

    Derived from ``per_task`` of a shortcut.json (the names are ``<verb>_<colour>``; the detector's
    "none" is nothing). A pick that hovers over its cube before grasping is detected as pointing at
    it, so "other verb, same cube" separates a clumsy grasp from acting on a cube the instruction
    did not name — which is what a view shortcut would show.
    """
    out: dict[str, dict[str, dict[str, int]]] = {}
    for cond, _ in SHORTCUT_CONDITIONS:
        per_task = dig(m, "conditions", cond, "per_task")
        if not isinstance(per_task, dict):
            continue
        for task, row in per_task.items():
            verb, _, colour = str(task).partition("_")
            counts = out.setdefault(verb, {}).setdefault(cond, {k: 0 for k, _ in OUTCOMES} | {"episodes": 0})
            for executed, n in (dig(row, "executed") or {}).items():
                n = int(number(n) or 0)
                e_colour = str(executed).partition("_")[2]
                kind = ("nothing" if executed == "none" else "success" if executed == task
                        else "other_verb" if e_colour == colour else "other_cube")
                counts[kind] += n
                counts["episodes"] += n
    return out


def verb_outcome_table(inputs: Inputs, study_variants: Sequence[str], data: dict | None = None) -> str:
    """The outcomes-by-verb table; ``data["verb_outcomes"]`` gets its episode counts (results.json)."""
    rows = []
    recorded: dict[str, dict] = {}
    other_suite = 0
    with inputs.track() as notes:
        for v in ordered_variants(study_variants):
            m = inputs.evaluation(v, "shortcut")
            if isinstance(m, dict) and m.get("suite", "colour") != "colour":
                other_suite += 1  # verbs are the colour suite's; the spatial suite has one goal
                continue
            by_verb = recorded[v] = verb_outcomes(m)
            for verb in sorted(by_verb):
                conds = by_verb[verb]
                row = [label(v), verb]
                row += [fmt_rate(wilson_rate(c["success"], c["episodes"]), interval=False) if (c := conds.get(key))
                        else DASH for key, _ in SHORTCUT_CONDITIONS]
                total = sum(c["episodes"] for c in conds.values())
                row += [fmt_rate(wilson_rate(sum(c[k] for c in conds.values()), total), interval=False)
                        for k, _ in OUTCOMES[1:]]
                rows.append(row)
    if data is not None:
        data["verb_outcomes"] = recorded
    if not rows and other_suite:
        return ""  # every evaluation is of a one-goal suite: a verb table would be a header without rows
    notes = list(notes)
    notes.append("ours only (the paper has no such breakdown); from the per-task counts of "
                 "`eval/<variant>/shortcut.json`, one run per variant (the seeded variants' one-seed run too). "
                 "Last three columns: all three conditions pooled")
    notes.append("a pick that hovers over its cube before closing the gripper is detected as pointing at it: "
                 "*other verb, same cube* is a clumsy grasp; *another cube* is acting on a cube the instruction "
                 "did not name, where a shortcut to the view shows in this suite (its groups differ by cube colour, "
                 "except green)")
    header = ["Variant", "Commanded verb"] + [f"{t} SR" for _, t in SHORTCUT_CONDITIONS]
    header += [f"Executed: {t}" for _, t in OUTCOMES[1:]]
    intro = "What each commanded verb's episodes executed in the shortcut protocol."
    return section("Outcomes by commanded verb (shortcut diagnostic)", intro, md_table(header, rows), notes)


# --- visual robustness ----------------------------------------------------------------------------
def robustness_numbers(m: dict | None) -> dict:
    """Our rate dicts and drops of one robustness.json."""
    out: dict = {"original": dig(m, "original"), "average": dig(m, "average"),
                 "drops": {"average": dig(m, "summary", "average_drop")}}
    for cat, _ in CATEGORIES:
        out[cat] = dig(m, "categories", cat, "success")
        out["drops"][cat] = dig(m, "categories", cat, "drop")
    return out


def robustness_tables(inputs: Inputs, robustness_variants: Sequence[str], data: dict | None = None) -> str:
    """The success and drop tables; ``data["robustness"]`` gets their numbers (results.json)."""
    ref = paper.ROBUSTNESS["rows"]
    cols = [("original", "Original")] + list(CATEGORIES) + [("average", "Average")]
    success_rows, drop_rows = [], []
    recorded: dict[str, dict] = {}
    with inputs.track() as notes:
        for v in ordered_variants(robustness_variants, ref):
            p = ref.get(v, {})
            run = v in robustness_variants
            o = robustness_numbers(inputs.evaluation(v, "robustness")) if run else {"drops": {}}
            recorded[v] = {"label": label(v), "run": run, "row": o if run else None, "paper": ref.get(v)}
            row = [label(v)]
            for key, _ in cols:
                row += [fmt_rate(o.get(key)), fmt_paper(p.get(key), 1)]
            success_rows.append(row)
            drow = [label(v)]
            for key, _ in cols[1:]:
                drow += [fmt_points(o["drops"].get(key)), fmt_points(dig(p, "drops", key), 1)]
            drop_rows.append(drow)
    if data is not None:
        data["robustness"] = recorded
    notes = list(notes)
    skipped = [label(v) for v in ref if v not in robustness_variants]
    if skipped:
        notes.append(f"not in `study.robustness_variants`, so not run: {', '.join(skipped)}")
    for v in robustness_variants:
        if v not in ref:
            notes.append(f"{label(v)}: the paper's table has no such row")
    notes.append("Average: success over all perturbed episodes (equal counts per category, so the unweighted "
                 "mean of the four categories, as in the paper); drops: points of success below Original")
    header = ["Variant"]
    for _, title in cols:
        header += [f"{title} (ours)", "(paper)"]
    dheader = ["Variant"]
    for _, title in cols[1:]:
        dheader += [f"{title} drop (ours)", "(paper)"]
    intro = (f"Policies tuned on the original split. Camera, Light and BG are changed in the simulator; Noise is not "
             f"zero-shot: its effects are the domain transforms that source augmentation (Base VLA + SA, DILL) trains on. "
             f"Paper: `{paper.ROBUSTNESS['label']}` "
             f"(Sec. 4.2, LIBERO-Plus; its baseline row is Base VLA + SA). Ours: `eval/<variant>/robustness.json`.")
    body = md_table(header, success_rows) + "\n\nDrop from Original:\n\n" + md_table(dheader, drop_rows)
    return section("Visual robustness (paper Table `tab:liberoplus_visual_only`)", intro, body, notes)


# --- the colour-view protocol ---------------------------------------------------------------------
def colour_view_numbers(m: dict | None) -> dict:
    """Our rate dicts of one colour_view.json: CTF (swapped) success, strict and graded SD, in-dist success."""
    return {"ctf": dig(m, "conditions", "swapped", "success"), "sd": dig(m, "conditions", "swapped", "shortcut_degree"),
            "sd_graded": dig(m, "conditions", "swapped", "shortcut_graded"),
            "in_dist": dig(m, "conditions", "in_dist", "success"),
            "nothing": dig(m, "conditions", "swapped", "no_commitment")}


def colour_view_table(inputs: Inputs, colour_view_variants: Sequence[str], data: dict | None = None) -> str:
    """The colour-view table; ``data["colour_view"]`` gets its numbers (results.json)."""
    ref = paper.REAL_WORLD
    rows = []
    recorded: dict[str, dict] = {}
    with inputs.track() as notes:
        for v in ordered_variants(colour_view_variants, ref["rows"]):
            p = ref["rows"].get(v, {})
            run = v in colour_view_variants
            o = colour_view_numbers(inputs.evaluation(v, "colour_view")) if run else {}
            recorded[v] = {"label": label(v), "run": run, "row": o if run else None, "paper": ref["rows"].get(v)}
            rows.append([label(v), fmt_rate(o.get("ctf")), fmt_paper(p.get("ctf"), 1), fmt_rate(o.get("sd")),
                         fmt_rate(o.get("sd_graded")), fmt_paper(p.get("sd"), 1), fmt_rate(o.get("in_dist")),
                         fmt_rate(o.get("nothing"), interval=False)])
    if data is not None:
        data["colour_view"] = recorded
    notes = list(notes)
    skipped = [label(v) for v in ref["rows"] if v not in colour_view_variants]
    if skipped:
        notes.append(f"not in `study.colour_view_variants`, so not run: {', '.join(skipped)}")
    for v in colour_view_variants:
        if v not in ref["rows"]:
            notes.append(f"{label(v)}: the paper's table has no such row")
    notes.append("CTF: success of the commanded task with the colour-view pairing swapped (red targets at the right "
                 "view, blue at the left; the instruction unchanged); SD strict: share of those episodes that went for "
                 "(completed, lifted, grasped at or pointed at) a cube of the view's training colour; graded: 1 went "
                 "for that cube, 0 went for the commanded task, 0.5 anything else (froze, hovered, another cube); "
                 "swapped: nothing done = committed to no task")
    notes.append("paper: a UR5e with cups (point) and dice (pick and place), 50 demonstrations per task; ours: the "
                 "colour suite in simulation (pick / point at the red and blue cubes), so only the protocol is shared")
    header = ["Model", "CTF success ↑ (ours)", "(paper)", "SD ↓ strict (ours)", "graded (ours)", "(paper)",
              "In-dist success (ours)", "Swapped: nothing done (ours)"]
    intro = (f"The paper's real-world shortcut protocol (Sec. 4.4, App. D) on the colour suite: training shows "
             f"pick/point red only at left views (azimuth 10-25 deg) and pick/point blue only at right views "
             f"(55-70 deg). Paper: `{ref['label']}` (shortcut-diagnosis columns). Ours: "
             f"`eval/<variant>_colour_view/colour_view.json` of each variant tuned on the colour-view split, 95% "
             f"Wilson intervals (graded: normal interval).")
    return section(f"Colour-view shortcut protocol (paper Table `{ref['label']}`)", intro, md_table(header, rows),
                   notes)


# --- latent diagnostics ---------------------------------------------------------------------------
def latent_numbers(m: dict | None) -> dict | None:
    """The numbers of one similarity report (``probe/*.json``) that the latent table shows, or None."""
    if m is None:
        return None
    return {"task_pair_mean": number(dig(m, "task_pair_mean")), "domain_pair_mean": number(dig(m, "domain_pair_mean")),
            "gap": number(dig(m, "gap")), "gap_centered": number(dig(m, "similarity_centered", "gap")),
            "task_pairs": dig(m, "task_pairs"), "domain_pairs": dig(m, "domain_pairs")}


def latent_table(inputs: Inputs, final_variants: Sequence[str], split: str,
                 data: dict | None = None) -> tuple[str, list[tuple[str, str]]]:
    """The similarity table, and (title, histogram path relative to reports_dir) of every row found;
    ``data["latent_similarity"]`` gets its rows (results.json)."""
    ref = paper.LATENT["rows"]
    rows, hists = [], []
    recorded: list[dict] = []
    with inputs.track() as notes:
        entries: list[tuple[str, dict | None, dict, str]] = [
            ("Task encoder", inputs.probe("task"), ref["task_encoder"], "probe/task_hist.png"),
            ("Domain encoder", inputs.probe("domain"), ref["domain_encoder"], "probe/domain_hist.png")]
        runs_shown = set()
        for v in ordered_variants(final_variants, ("base", "dill")):
            m = inputs.final_probe(v, split) if v in final_variants else None
            run = dig(m, "run") or v
            runs_shown.update({run, v, f"{v}_{split}"})
            entries.append((f"{label(v)} final latent", m, ref.get(v, {}), f"probe/final_{run}_hist.png"))
        for run in inputs.final_probe_runs():
            if run not in runs_shown:
                entries.append((f"final latent, run `{run}`", inputs.read(f"probe/final_{run}.json",
                                                                                "rerun `dill probe --repr final`"), {},
                                f"probe/final_{run}_hist.png"))
        for title, m, p, hist in entries:
            o = latent_numbers(m)
            recorded.append({"representation": title, "row": o, "paper": p or None})
            o = o or {}
            gap_paper = fmt_float(p.get("gap"), signed=True)
            if p.get("gap_derived"):
                gap_paper += " (derived)"
            rows.append([title, fmt_float(o.get("task_pair_mean")), fmt_float(p.get("task_pair")),
                         fmt_float(o.get("domain_pair_mean")), fmt_float(p.get("domain_pair")),
                         fmt_float(o.get("gap"), signed=True), gap_paper, fmt_float(o.get("gap_centered"), signed=True),
                         DASH if m is None else f"{o['task_pairs'] or DASH}/{o['domain_pairs'] or DASH}"])
            if m is not None:
                hists.append((title, hist))
    if data is not None:
        data["latent_similarity"] = recorded
    notes = list(notes)
    skipped = [label(v) for v in ("base", "dill") if v not in final_variants]
    if skipped:
        notes.append(f"not among the final-latent probes run (`study.probe_variants`): {', '.join(skipped)}")
    notes.append("gap = task-pair minus domain-pair mean cosine similarity (> 0: task-centric); mean-centred: the "
                 "same after removing the set's mean latent (final latents only)")
    notes.append("paper: the encoder rows are from the text of Sec. 4.3 (their gaps derived here), the final-latent "
                 "rows from `tab:app_final_latent_similarity_summary` (App. C.2)")
    header = ["Representation", "Task-pair sim ↑ (ours)", "(paper)", "Domain-pair sim (ours)", "(paper)",
              "Gap Δ_task (ours)", "(paper)", "Gap, mean-centred (ours)", "Pairs task/domain (ours)"]
    intro = (f"Unseen task-domain pairs. Ours: `probe/task.json`, `probe/domain.json` (held-out source clips) and "
             f"`probe/final_<variant>.json` (the {split}-split policy's action-conditioning latent [z_look; z_curr] on held-out "
             f"suite scenes).")
    return section("Latent similarity diagnostics (paper Sec. 4.3 and `tab:app_final_latent_similarity_summary`)",
                   intro, md_table(header, rows), notes), hists


#: the suite probe's encoder sources: run name -> what it is
SUITE_PROBE_ENCODERS: dict[str, str] = {"encoder": "the study's Task-Domain Encoder",
                                        "encoder_entangled": "the entangled encoder (entangled_la's target)"}
#: the oracle's target (``dill probe --repr state --on suite``): run name and title
SUITE_PROBE_STATE = ("oracle_state", "`oracle_state`: dill_oracle's lookahead target, the future simulator state "
                                     "(privileged)")
#: the numbers of one latent that results.json's ``target_probe`` keeps
TARGET_PROBE_KEYS = ("gap", "cross_view_accuracy", "confound_transfer_accuracy", "cross_task_view_accuracy", "cells")


def target_probe_table(inputs: Inputs, policy_variants: Sequence[str], data: dict | None = None,
                       pipeline_variants: Sequence[str] = ()) -> str:
    """"Do the frozen latents follow the task or the view?": the suite probe (``probe/suite_<run>.json``) of
    the encoders' latents and of the tuned policies' z_look and z_curr; ``data["target_probe"]`` gets one
    entry per probed source (results.json)."""
    from dill_cli.probe.suite_table import suite_columns

    columns = suite_columns()
    rows, recorded = [], {}
    with inputs.track() as notes:
        sources = [(run, f"`{run}`: {what}", f"run `dill probe --repr task --on suite --encoder data/{run}/encoder.pt "
                                              f"--run {run}` (DVC stage probe-suite@{run})")
                   for run, what in SUITE_PROBE_ENCODERS.items()]
        sources.append((*SUITE_PROBE_STATE, "run `dill probe --repr state --on suite` (DVC stage probe-suite-state)"))
        sources += [(v, f"`{v}`: {label(v)}, tuned on the confounded split",
                     f"run `dill probe --repr final --on suite --policy data/policy/{v}/confounded/policy.pt --run {v}` "
                     f"(DVC stage probe-suite-policy@{v})") for v in policy_variants]
        sources += [(v + PIPELINE_SUFFIX, f"`{v}{PIPELINE_SUFFIX}`: {label(v + PIPELINE_SUFFIX)} on the confounded split",
                     f"run `dill probe --repr final --on suite --policy data/policy/{v}{PIPELINE_SUFFIX}/confounded/"
                     f"policy.pt --run {v}{PIPELINE_SUFFIX}` (DVC stage probe-suite-pipeline@{v})")
                    for v in pipeline_variants]
        known = {run for run, _, _ in sources}
        sources += [(run, f"`{run}`" + (f": {label(run)}" if run in VARIANTS else ""), "")
                    for run in inputs.suite_probe_runs() if run not in known]
        for run, title, how in sources:
            m = inputs.suite_probe(run, how) if how else inputs.read(f"probe/suite_{run}.json", "")
            if m is None:
                rows.append([title] + [DASH] * (len(columns) - 1))
                continue
            recorded[run] = {name: {k: lat.get(k) for k in TARGET_PROBE_KEYS}
                             for name, lat in (m.get("latents") or {}).items()}
            for name, lat in (m.get("latents") or {}).items():
                rows.append([title] + [cell(name, lat) for _, cell in columns])
                title = ""
    if data is not None:
        data["target_probe"] = recorded
    notes = list(notes)
    notes += ["data: `suite_probe.h5` (`dill collect --split suite_probe`): the confounded split's tasks, every "
              "episode rendered at both training views, from initial states no training split uses; never trained on",
              "encoder latents: `task_future` = E_task of the future chunk (the lookahead target, as the policy's "
              "training caches it), `task_current` = E_task of the current chunk, `domain` = E_dom of the future "
              "chunk; policy latents: `z_look`, `z_curr` of the current frame and instruction",
              "similarities: mean cosine over pairs of different episodes; gap = same task, other view minus same "
              "view, other task (> 0: the latent follows the task); cross-view: a logistic regression of the task "
              "fit at one view, tested at the other (left -> right / right -> left); confound transfer: fit on "
              "the confounded cells (each task at its training view), tested on the swapped cells (0: the view's "
              "task); view acc.: the view read from the latent, fit on one task group, tested on the other "
              "(chance 50%)",
              "`dill_oracle` is privileged: its lookahead target is the future simulator state"]
    header = ["Source"] + [c for c, _ in columns]
    return section("Do the frozen latents follow the task or the view?",
                   "The chain DILL rests on, link 1 and 3: on the suite's own frames, is one task seen from two views "
                   "closer than two tasks seen from one view (docs/architecture.md)?", md_table(header, rows), notes)


PROBE_FACTORS: tuple[str, ...] = ("viewpoint", "lighting", "noise")


def linear_probe_numbers(m: dict | None) -> dict | None:
    """The numbers of one final-probe report that the linear-probe table shows, or None."""
    if m is None:
        return None
    out: dict = {}
    for f in PROBE_FACTORS:
        p = dig(m, "linear_probes", f)
        out[f] = None if p is None else {"accuracy": p.get("accuracy"), "chance": p.get("chance")}
    mean = dig(m, "linear_probe_mean")
    out["mean"] = {k: dig(mean, k) for k in ("accuracy", "chance", "above_chance")}
    return out


def linear_probe_table(inputs: Inputs, final_variants: Sequence[str], split: str, data: dict | None = None) -> str:
    """The linear-probe table; ``data["linear_probes"]`` gets its numbers (results.json)."""
    ref = paper.LINEAR_PROBES
    rows = []
    recorded: dict[str, dict] = {}
    with inputs.track() as notes:
        for v in ordered_variants(final_variants, ref["mean_accuracy"]):
            o = linear_probe_numbers(inputs.final_probe(v, split) if v in final_variants else None)
            has_paper = v in ref["mean_accuracy"]
            recorded[v] = {"label": label(v), "run": v in final_variants, "row": o,
                           "paper": {"mean_accuracy": ref["mean_accuracy"][v], "chance": ref["chance"]} if has_paper
                           else None}
            o = o or {}
            row = [label(v)]
            for f in PROBE_FACTORS:
                p = o.get(f)
                row.append(DASH if p is None else f"{fmt_rate(p.get('accuracy'))} (chance {fmt_rate(p.get('chance'))})")
            mean = o.get("mean")
            row += [fmt_rate(dig(mean, "accuracy")), fmt_paper(ref["mean_accuracy"].get(v), 1),
                    fmt_rate(dig(mean, "chance")), fmt_paper(ref["chance"] if has_paper else None, 1),
                    fmt_points(dig(mean, "above_chance"))]
            rows.append(row)
    if data is not None:
        data["linear_probes"] = recorded
    notes = list(notes)
    skipped = [label(v) for v in ref["mean_accuracy"] if v not in final_variants]
    if skipped:
        notes.append(f"not among the final-latent probes run (`study.probe_variants`): {', '.join(skipped)}")
    notes.append("a logistic regression fit on Task-L scenes' latents, tested on Task-R scenes' and the reverse; "
                 "chance: the test set's majority class; lower accuracy = less linearly accessible domain information")
    notes.append(f"paper: `{ref['label']}` (App. C.3, text) gives only the mean over the three probes and one chance "
                 "reference")
    header = ["Final latent of", "Viewpoint (ours)", "Lighting (ours)", "Noise (ours)", "Mean acc (ours)",
              "(paper)", "Chance (ours)", "(paper)", "Above chance (ours)"]
    intro = f"Cross-task linear probes of domain labels. Ours: `probe/final_<variant>.json` ({split}-split policies)."
    return section("Linear probes of domain information (paper App. C.3)", intro, md_table(header, rows), notes)


# --- costs ----------------------------------------------------------------------------------------
def _tuning_seconds(m: dict | None) -> float | None:
    train, target = number(dig(m, "train_seconds")), number(dig(m, "target_seconds"))
    if train is None:
        return None
    return train + (target or 0.0)


def _ratio(a: float | None, b: float | None) -> str:
    return DASH if a is None or b is None or b <= 0 else f"{a / b:.2f}"


def cost_table(inputs: Inputs, data: dict | None = None) -> str:
    """The cost table; ``data["costs"]`` gets its numbers (results.json)."""
    ref = paper.COSTS
    rows = []
    with inputs.track() as notes:
        base, dill = inputs.policy("base", "confounded"), inputs.policy("dill", "confounded")
        tb, td = _tuning_seconds(base), _tuning_seconds(dill)
        rows.append(["Downstream tuning wall time (paper: cost × Base VLA)", fmt_seconds(tb), fmt_seconds(td), _ratio(td, tb),
                     f"{ref['tuning_cost_ratio']['base']:.2f}", f"{ref['tuning_cost_ratio']['dill']:.2f}",
                     _ratio(ref["tuning_cost_ratio"]["dill"], ref["tuning_cost_ratio"]["base"])])
        # The benchmark (fresh processes, ABBA order) wins when it was run; otherwise the
        # pipeline's own records: the tuning process's max RSS and the evaluation's median latency.
        costs = inputs.costs() if inputs.path("costs.json").exists() else None
        runs = dig(costs, "runs") or {}
        wb, wd = number(dig(runs, "base", "wall_s")), number(dig(runs, "dill", "wall_s"))
        if costs is not None:
            rows.append(["  same, benchmark (fresh process, empty target cache)", fmt_seconds(wb), fmt_seconds(wd),
                         _ratio(wd, wb), "", "", ""])
            mb, md_ = number(dig(runs, "base", "peak_rss_mb")), number(dig(runs, "dill", "peak_rss_mb"))
            lb, ld = number(dig(costs, "latency_ms", "base")), number(dig(costs, "latency_ms", "dill"))
            chunk = dig(costs, "chunk")
        else:
            mb, md_ = number(dig(base, "peak_rss_mb")), number(dig(dill, "peak_rss_mb"))
            eb, ed = inputs.evaluation("base", "shortcut"), inputs.evaluation("dill", "shortcut")
            lb, ld = number(dig(eb, "latency_ms")), number(dig(ed, "latency_ms"))
            chunk = None
        mem = (lambda x: DASH if x is None else f"{x / 1024:.2f} GB" if x >= 1024 else f"{x:.0f} MB")
        rows.append(["Peak training memory", mem(mb), mem(md_), _ratio(md_, mb), f"{ref['peak_memory_gb']['base']} GB",
                     f"{ref['peak_memory_gb']['dill']} GB",
                     _ratio(ref["peak_memory_gb"]["dill"], ref["peak_memory_gb"]["base"])])
        per = f" per {chunk}-action chunk" if chunk else " per chunk"
        lat = (lambda x: DASH if x is None else f"{x:.2f} ms{per}")
        rows.append(["Inference latency", lat(lb), lat(ld), _ratio(ld, lb),
                     f"{ref['latency_ms']['base']} ms per {ref['latency_chunk']}-action chunk",
                     f"{ref['latency_ms']['dill']} ms per {ref['latency_chunk']}-action chunk",
                     _ratio(ref["latency_ms"]["dill"], ref["latency_ms"]["base"])])
    if data is not None:
        data["costs"] = {"source": "benchmark" if costs is not None else "pipeline",
                         "tuning_seconds": {"base": tb, "dill": td},
                         "benchmark_wall_seconds": {"base": wb, "dill": wd} if costs is not None else None,
                         "peak_memory_mb": {"base": mb, "dill": md_}, "latency_ms": {"base": lb, "dill": ld},
                         "latency_chunk": chunk,
                         "targets_from_cache": {v: bool(dig(m, "targets_from_cache")) if m is not None else None
                                                for v, m in (("base", base), ("dill", dill))},
                         "paper": ref}
    notes = list(notes)
    cached = [label(v) for v, m in (("base", base), ("dill", dill)) if dig(m, "targets_from_cache")]
    notes.append("tuning cost: `train_seconds + target_seconds` of `policy/{base,dill}/confounded.json` (the "
                 "training loop plus computing the frozen encoder's targets over the split)"
                 + (f"; targets came from the cache for {', '.join(cached)}, so their cost is not included"
                    if cached else ""))
    notes.append("peak memory: max RSS of the tuning process; latency: median `predict_chunk` on one thread"
                 + (" — from `costs.json` (`benchmarks/bench_policy_cost.py --json`)" if costs is not None else
                    " — from `policy/{base,dill}/confounded.json` and the shortcut evaluations (run "
                    "`benchmarks/bench_policy_cost.py --json` for fresh-process, interleaved figures)"))
    notes.append(f"paper: encoder pretraining costs {ref['encoder_pretraining']} (not in the table)")
    header = ["Metric", "Base VLA (ours)", "DILL (ours)", "DILL / Base (ours)", "Base VLA (paper)", "DILL (paper)",
              "DILL / Base (paper)"]
    intro = f"Paper: `{ref['label']}` (App. A.6)."
    return section("Training and inference costs (paper Table `tab:app_computational_cost`)", intro,
                   md_table(header, rows), notes)


# --- wall time per stage --------------------------------------------------------------------------
def _encoder_seconds(m: dict | None) -> float | None:
    sps, steps = number(dig(m, "seconds_per_step")), number(dig(m, "steps"))
    if sps is None or steps is None:
        return None
    return sps * (steps - (number(dig(m, "resumed_from")) or 0))


def stage_tables(inputs: Inputs, study_variants: Sequence[str], robustness_variants: Sequence[str],
                 final_variants: Sequence[str], split: str, colour_view_variants: Sequence[str] = (),
                 seeds: Sequence[int] = (), seed_variants: Sequence[str] = (),
                 data: dict | None = None, pipeline_variants: Sequence[str] = ()) -> tuple[str, float]:
    """The wall-time tables and the sum of every recorded stage time (seconds); ``data["wall_time"]``
    gets every time shown (results.json). A pipeline row (``<variant>_pretrained``) is tuned and
    evaluated like a shortcut variant, over every seed, from its variant's pretraining."""
    total = 0.0
    pipeline = [v + PIPELINE_SUFFIX for v in pipeline_variants]
    shortcut_runs = set(study_variants) | set(pipeline)
    rows = []
    shared_times: dict[str, float | None] = {}
    variant_times: dict[str, dict[str, float | None]] = {}
    seed_times: dict[str, dict[str, dict[str, float | None]]] = {}

    def add(stage: str, seconds: float | None, what: str, source: str) -> None:
        nonlocal total
        if seconds is not None:
            total += seconds
        shared_times[stage] = seconds
        rows.append([stage, fmt_seconds(seconds), what, f"`{source}`"])

    with inputs.track() as notes:
        for s in ("source", "confounded", "original") + (("colour_view",) if colour_view_variants else ()):
            m = inputs.collect(s)
            what = DASH if m is None else (f"{dig(m, 'episodes')} episodes ({dig(m, 'attempts')} attempts), "
                                           f"{dig(m, 'frames')} frames")
            add(f"collect@{s}", number(dig(m, "seconds")), what, f"collect/{s}.json")
        m = inputs.augment()
        parts = [number(dig(m, k)) for k in ("textures_seconds", "views_seconds", "pairs_seconds")]
        secs = sum(p for p in parts if p is not None) if m is not None and any(p is not None for p in parts) else None
        frames = "kept from an earlier run" if dig(m, "views_reused") else f"{dig(m, 'view_frames') or 0} frames"
        what = DASH if m is None else (f"textures {fmt_seconds(parts[0])}, views {fmt_seconds(parts[1])} "
                                       f"({frames}), pairs {fmt_seconds(parts[2])}")
        add("augment", secs, what, "augment/summary.json")
        for stage, objective, source in (("pretrain-encoder", "tdd", "encoder/metrics.json"),
                                         ("pretrain-entangled", "entangled", "encoder_entangled/metrics.json")):
            m = inputs.encoder(objective)
            what = DASH if m is None else (f"training loop: {dig(m, 'steps')} steps x "
                                           f"{fmt_float(dig(m, 'seconds_per_step'), 3)} s")
            if dig(m, "frozen"):  # pretrain_encoder.frozen: the committed artifact, built once, not by this run
                shared_times[stage] = None
                rows.append([stage, "installed", f"the frozen encoder of `{dig(m, 'frozen')}` "
                             f"(pretrained once, not in the sum; its {what})", f"`{source}`"])
                continue
            add(stage, _encoder_seconds(m), what, source)
        for branch in ("task", "domain"):
            m = inputs.probe(branch)
            add(f"probe-encoder@{branch}", number(dig(m, "seconds")),
                DASH if m is None else f"{dig(m, 'clips')} clips x {dig(m, 'conditions')} conditions",
                f"probe/{branch}.json")
    shared = md_table(["Stage", "Wall time", "What", "Metrics file"], rows, align="lrl")

    prow = []
    columns = ["pretrain-policy", "finetune (confounded)", "finetune (original)", "evaluate shortcut",
               "evaluate robustness", "probe --repr final"]
    if colour_view_variants:
        columns += ["finetune (colour_view)", "evaluate colour_view"]
    with inputs.track() as vnotes:
        for v in ordered_variants(study_variants, robustness_variants, final_variants, colour_view_variants, pipeline):
            cells: list[tuple[bool, Any]] = [  # (part of the study for v, a getter of the seconds)
                (v in set(study_variants) | set(robustness_variants) | set(colour_view_variants),
                 lambda: _tuning_seconds(inputs.policy(v, "pretrain"))),
                (v in shortcut_runs, lambda: _tuning_seconds(inputs.policy(v, "confounded"))),
                (v in robustness_variants, lambda: _tuning_seconds(inputs.policy(v, "original"))),
                (v in shortcut_runs, lambda: number(dig(inputs.evaluation(v, "shortcut"), "seconds"))),
                (v in robustness_variants, lambda: number(dig(inputs.evaluation(v, "robustness"), "seconds"))),
                (v in final_variants, lambda: number(dig(inputs.final_probe(v, split), "seconds", "total")))]
            if colour_view_variants:  # the colour-view protocol's tuning and evaluation
                cells += [(v in colour_view_variants, lambda: _tuning_seconds(inputs.policy(v, "colour_view"))),
                          (v in colour_view_variants,
                           lambda: number(dig(inputs.evaluation(v, "colour_view"), "seconds")))]
            row = [label(v)]
            variant_times[v] = {}
            for column, (member, get) in zip(columns, cells):
                secs = get() if member else None
                total += secs or 0.0
                row.append(fmt_seconds(secs) if member else "")
                if member:
                    variant_times[v][column] = secs
            prow.append(row)
    per_variant = md_table(["Variant"] + columns, prow)

    srow = []
    seed_columns = ["finetune (confounded)", "evaluate shortcut"]  # a seed starts from the one run's pretraining
    with inputs.track() as snotes:
        for v in [v for v in study_variants if v in seed_variants] + pipeline:
            seed_times[v] = {}
            for s in seeds:
                times = [_tuning_seconds(inputs.seeded_policy(v, s)),
                         number(dig(inputs.seeded_evaluation(v, s), "seconds"))]
                total += sum(t for t in times if t is not None)
                seed_times[v][str(s)] = dict(zip(seed_columns, times))
                srow.append([f"{label(v)} (seed {s})"] + [fmt_seconds(t) for t in times])
    body = shared + "\n\nPer variant (one run each):\n\n" + per_variant
    if srow:
        body += ("\n\nPer training seed besides the one run (`study.seeds` x `study.seed_variants` and the pipeline "
                 "rows, the `*-seeds` stages):\n\n"
                 + md_table(["Run"] + seed_columns, srow))
    all_notes = []
    missing = set(notes) | set(vnotes) | set(snotes)
    if missing:
        all_notes.append(f"—: the stage's metrics file is missing ({len(missing)} file(s); each is "
                         "listed with the command that writes it under Missing inputs)")
    all_notes.append("policy stages: `train_seconds + target_seconds` (training loop and encoder targets); "
                     "evaluate: wall time of the rollouts; encoders: the training loop; blank: not part of the "
                     "study for that variant")
    all_notes.append(f"sum of every recorded stage time: {fmt_seconds(total)}")
    if data is not None:
        data["wall_time"] = {"stages": shared_times, "per_variant": variant_times, "per_seed": seed_times,
                             "total_seconds": total}
    return section("Wall time per stage", "From the metrics files each stage writes (no stage is timed here).",
                   body, all_notes), total
