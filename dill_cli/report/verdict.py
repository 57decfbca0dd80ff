"""The verdict on the paper's shortcut claim: DILL against its control, claim by claim.

The paper claims (Sec. 4.1) that DILL's shortcut degree is far below its control's (5 % against
Base VLA + SA's 69 %) and that it succeeds more often at the swapped views. This table reads the
claim off the shortcut rows already built (:class:`~dill_cli.report.tables.ShortcutEntry`), for two
pairs: the paper's pipeline (``dill_pretrained`` against ``base_sa_pretrained``, the same
pretraining data and steps) and the from-scratch rows (``dill`` against ``base``). A claim
"holds" on the means over training seeds; "clearly" when the two t-intervals do not overlap.
The links of the chain DILL rests on (docs/architecture.md) are read from the suite probe, so a
claim that fails says where.
"""

from __future__ import annotations

from typing import Any

from dill_cli.names import PIPELINE_SUFFIX
from dill_cli.report.tables import DASH, ShortcutEntry, fmt_rate, label, md_table, number, section

#: (DILL's row, its control's row, what the pair is)
PAIRS: tuple[tuple[str, str, str], ...] = (
    ("dill" + PIPELINE_SUFFIX, "base_sa" + PIPELINE_SUFFIX, "the paper's pipeline: pretrained on the source collection with "
                                              "source augmentation, then tuned on the confounded split"),
    ("dill", "base", "tuned from scratch on the confounded split"),
)
#: the numbers of a row of the verdict table, in its columns' order
ROW_KEYS: tuple[str, ...] = ("in_dist", "center_ood", "counter_ood", "shortcut_degree", "shortcut_graded")
#: rows shown beside the pairs, marked privileged (their targets see the simulator state)
PRIVILEGED: tuple[str, ...] = ("dill_oracle",)
#: the paper's bar for "cuts the shortcut": DILL's degree at most this share of the control's
DEGREE_SHARE = 0.5
#: link 1's bar (the suite-probe issue): the target's gap above 0 and cross-view task accuracy at least this
CROSS_VIEW_BAR = 0.8
#: link 3's bar: the view read from z_curr across task groups at most this (chance is 0.5)
VIEW_FREE_BAR = 0.6


def _rate(e: ShortcutEntry, key: str) -> tuple[float | None, float | None, float | None]:
    r = e.numbers.get(key) or {}
    return number(r.get("rate")), number(r.get("low")), number(r.get("high"))


def claims(dill: ShortcutEntry, control: ShortcutEntry) -> dict[str, Any]:
    """The paper's two claims on one pair: ``shortcut_degree`` (DILL's strict degree at most half the
    control's) and ``counter_ood`` (DILL's counter-OOD success higher), each ``{dill, control, holds,
    clearly}`` (None where a number is missing)."""
    d, d_lo, d_hi = _rate(dill, "shortcut_degree")
    c, c_lo, c_hi = _rate(control, "shortcut_degree")
    degree = {"dill": d, "control": c, "bar": None if c is None else DEGREE_SHARE * c,
              # a control with no shortcut leaves nothing to cut: undecided, not a vacuous "yes"
              "holds": None if d is None or c is None or c == 0 else d <= DEGREE_SHARE * c,
              "clearly": None if d_hi is None or c_lo is None else d_hi < c_lo,
              "reverse_clearly": None if d_lo is None or c_hi is None else d_lo > c_hi}
    s, s_lo, s_hi = _rate(dill, "counter_ood")
    t, t_lo, t_hi = _rate(control, "counter_ood")
    counter = {"dill": s, "control": t, "holds": None if s is None or t is None else s > t,
               "clearly": None if s_lo is None or t_hi is None else s_lo > t_hi,
               "reverse_clearly": None if s_hi is None or t_lo is None else s_hi < t_lo}
    return {"shortcut_degree": degree, "counter_ood": counter}


def links(target_probe: dict | None, dill_run: str) -> dict[str, Any]:
    """Links 1 and 3 of the chain from results.json's ``target_probe``: whether the study encoder's
    lookahead target follows the task, and whether ``dill_run``'s ``z_curr`` carries no view (None: not probed)."""
    target = ((target_probe or {}).get("encoder") or {}).get("task_future")
    z_curr = ((target_probe or {}).get(dill_run) or {}).get("z_curr")
    out: dict[str, Any] = {"target_sees_task": None, "z_curr_view_free": None}
    if target and number(target.get("gap")) is not None and target.get("cross_view_accuracy"):
        out["target_sees_task"] = bool(target["gap"] > 0 and min(target["cross_view_accuracy"]) >= CROSS_VIEW_BAR)
        out["target"] = {"gap": target["gap"], "cross_view_accuracy": target["cross_view_accuracy"]}
    if z_curr and z_curr.get("cross_task_view_accuracy"):
        out["z_curr_view_free"] = bool(max(z_curr["cross_task_view_accuracy"]) <= VIEW_FREE_BAR)
        out["z_curr"] = {"cross_task_view_accuracy": z_curr["cross_task_view_accuracy"]}
    return out


def _yes(x: bool | None) -> str:
    return DASH if x is None else ("yes" if x else "no")


def _holds(claim: dict) -> str:
    """The Holds cell: yes / no, and "the reverse, clearly" when DILL's interval lies wholly on the wrong side."""
    return _yes(claim["holds"]) + (" (the reverse, clearly)" if claim.get("reverse_clearly") else "")


def _row(name: str, e: ShortcutEntry) -> list[str]:
    return [name] + [fmt_rate(e.numbers.get(k)) for k in ROW_KEYS] + [e.seeds_cell()]


def verdict_table(entries: dict[str, ShortcutEntry], data: dict | None = None) -> str:
    """"Does DILL cut the shortcut?": each pair's rows, the two claims and the links; ``data["verdict"]``
    gets the same (results.json). Empty when no pair has both rows."""
    pairs = [(d, c, what) for d, c, what in PAIRS if d in entries and c in entries]
    if not pairs:
        return ""
    rows, claim_rows, recorded = [], [], {}
    for d, c, what in pairs:
        rows += [_row(label(v), entries[v]) for v in (c, d)]
        got = claims(entries[d], entries[c])
        got["links"] = links((data or {}).get("target_probe"), d)
        recorded[d] = {"control": c, "pair": what, **got}
        deg, cnt = got["shortcut_degree"], got["counter_ood"]
        claim_rows.append([f"{label(d)} vs {label(c)}", f"strict shortcut degree ≤ {DEGREE_SHARE:.0%} of the control's",
                           fmt_rate(entries[d].numbers.get("shortcut_degree")),
                           fmt_rate(entries[c].numbers.get("shortcut_degree")), _holds(deg), _yes(deg["clearly"])])
        claim_rows.append(["", "higher counter-OOD success", fmt_rate(entries[d].numbers.get("counter_ood")),
                           fmt_rate(entries[c].numbers.get("counter_ood")), _holds(cnt), _yes(cnt["clearly"])])
    for v in (v for v in PRIVILEGED if v in entries):
        rows.append(_row(label(v) if "privileged" in label(v) else f"{label(v)} (privileged)", entries[v]))
    if data is not None:
        data["verdict"] = recorded
    link_notes = []
    for d, rec in recorded.items():
        lk = rec["links"]
        link_notes.append(f"{label(d)}: link 1, the lookahead target follows the task (suite probe of `encoder`'s "
                          f"`task_future`: gap > 0 and cross-view task accuracy ≥ {CROSS_VIEW_BAR:.0%} both ways): "
                          f"{_yes(lk['target_sees_task'])}; link 3, `z_curr` carries no view (its view accuracy "
                          f"across task groups ≤ {VIEW_FREE_BAR:.0%}): {_yes(lk['z_curr_view_free'])}"
                          + ("" if lk["z_curr_view_free"] is not None else
                             f" (`dill probe --repr final --on suite --policy data/policy/{d}/confounded/policy.pt "
                             f"--run {d}` measures it)"))
    notes = [f"pairs: {'; '.join(f'{label(d)} against {label(c)}: {what}' for d, c, what in pairs)}",
             "holds: on the means over training seeds (—: a number is missing, or the control shows no shortcut "
             "to cut); clearly: the two 95% t-intervals over seeds do not overlap (the "
             "reverse, clearly: they do not overlap, DILL's on the wrong side)",
             *link_notes,
             "privileged rows see the simulator state through their lookahead target: a ceiling, not a method"]
    header = ["Model", "In-dist SR ↑", "Center OOD SR ↑", "Counter OOD SR ↑", "Shortcut strict ↓", "graded ↓", "Seeds"]
    claim_table = md_table(["Pair", "Paper's claim", "DILL", "Control", "Holds", "Clearly"], claim_rows)
    return section("Does DILL cut the shortcut? The verdict over training seeds",
                   "The paper's shortcut claim (Sec. 4.1: DILL 5 % against Base VLA + SA's 69 %), checked on our rows.",
                   md_table(header, rows) + "\n\n" + claim_table, notes)
