"""What ``dill evaluate`` shows at its end: the protocol's table of rates (shortcut diagnostic, colour-view
protocol, visual robustness) and the one-line error for episodes that failed; beside the stage, so that editing
them re-runs only the evaluation stages."""

from __future__ import annotations

from rich.table import Table

from dill_cli.errors import DillError
from dill_cli.eval.perturbations import CATEGORIES, CATEGORY_TITLES


def rate_cell(r: dict | None, interval: bool = True) -> str:
    """``62% [48, 74]`` (a rate and its Wilson 95% interval, in percent), or a dash when undefined."""
    if r is None:
        return "—"
    return f"{100 * r['rate']:.0f}% [{100 * r['low']:.0f}, {100 * r['high']:.0f}]" if interval else f"{100 * r['rate']:.0f}%"


def evaluate_table(m: dict, protocol: str, reports_dir: str, severities) -> Table:
    """The table of :func:`dill_cli.eval.evaluate.run_evaluate`'s metrics ``m`` for ``protocol``
    (``severities``: ``evaluate.robustness.severities``, the robustness table's columns)."""
    title = (f"dill evaluate --protocol {protocol} — {m['run']}: {m['episodes']} episodes, {m['seconds']:.0f} s "
             f"({m['seconds_per_episode']:.2f} s/episode in a worker)")
    table = Table(title=title)
    if protocol == "shortcut":
        for col in ("condition", "success", "strict", "graded", "went for cmd", "other group", "nothing", "steps"):
            table.add_column(col, justify="left" if col == "condition" else "right", no_wrap=True)
        for name, c in m["conditions"].items():
            table.add_row(name, rate_cell(c["success"]), rate_cell(c["shortcut_degree"]),
                          rate_cell(c["shortcut_graded"]), rate_cell(c["went_for_commanded"], False),
                          rate_cell(c["went_for_other_group"], False), rate_cell(c["no_commitment"], False),
                          f"{c['mean_steps']:.0f}")
        table.caption = ("strict: went for (completed, lifted or grasped at) a task of the view's group, of the "
                         "episodes whose view is tied to the other group; graded: Xing's 1 / 0.5 / 0 scale over "
                         "them (freezing 0.5); went for cmd / other group: committed to the commanded task / to the "
                         "other group's; nothing: committed to no task")
    elif protocol == "colour_view":
        for col in ("condition", "success", "SD strict", "SD graded", "went for cmd", "nothing", "steps"):
            table.add_column(col, justify="left" if col == "condition" else "right", no_wrap=True)
        for name, c in m["conditions"].items():
            table.add_row(name, rate_cell(c["success"]), rate_cell(c["shortcut_degree"]),
                          rate_cell(c["shortcut_graded"]), rate_cell(c["went_for_commanded"], False),
                          rate_cell(c["no_commitment"], False), f"{c['mean_steps']:.0f}")
        summ = m["summary"]
        pct = (lambda x: "—" if x is None else f"{100 * x:.0f}%")
        table.caption = (f"CTF success (swapped) {pct(summ.get('ctf_success'))}, shortcut degree "
                         f"{pct(summ.get('shortcut_degree'))} (graded {pct(summ.get('shortcut_graded'))}), in-dist "
                         f"{pct(summ.get('in_dist_success'))}\nswapped: red targets at the right view, blue at the "
                         "left; SD strict: went for a cube of the view's training colour; graded: 1 / 0.5 / 0 "
                         "(view colour / anything else / commanded)")
    else:
        levels = [str(i + 1) for i in range(len(severities))]
        table.add_column("category", no_wrap=True)
        table.add_column("success", justify="right", no_wrap=True)
        table.add_column("drop", justify="right")
        for lv, sev in zip(levels, severities):
            table.add_column(f"s={sev:g}", justify="right")
        table.add_row("Original", rate_cell(m.get("original")), "", *["" for _ in levels])
        for cat in CATEGORIES:
            c = m.get("categories", {}).get(cat)  # absent: every episode of the category failed
            if c is None:
                table.add_row(CATEGORY_TITLES[cat], "—", "", *["" for _ in levels])
                continue
            table.add_row(CATEGORY_TITLES[cat], rate_cell(c["success"]), f"{100 * c['drop']:.0f}",
                          *[rate_cell(s["success"], False) for s in c["severities"]])
        drop = m["summary"].get("average_drop")
        table.add_row("Average", rate_cell(m.get("average")), "" if drop is None else f"{100 * drop:.0f}",
                      *["" for _ in levels])
        table.caption = "drop: points below Original; s=...: success at each severity"
    table.caption += f"\nmetrics: {reports_dir}/{m['run']}/{protocol}.json" + (
        f", videos: {reports_dir}/{m['run']}/videos/" if m["videos"] else "")
    return table


def check_failed_episodes(m: dict, protocol: str, reports_dir: str) -> None:
    """Raise the one-line error of a run with failed episodes (printed after the table; the rates leave them out)."""
    if m["episodes_failed"]:
        first = m["failed_episodes"][0]
        raise DillError(f"{m['episodes_failed']} of {m['episodes']} episodes failed and are left out of the rates "
                        f"(first: {first['condition']} episode {first['episode']}: {first['error']}); listed under "
                        f"failed_episodes in {reports_dir}/{m['run']}/{protocol}.json — rerun with --resume")
