"""``dill probe --on suite``'s summary table: does each latent follow the task or the view? (Its columns are
:mod:`dill_cli.probe.suite_table`'s, shared with the report; this module is the command's rich table, beside
the stage, so that editing it re-runs only the suite-probe stages.)"""

from __future__ import annotations

from rich.table import Table

from dill_cli.probe.suite_table import suite_columns

#: the table's least width: seven numeric columns, wider than 80
SUITE_TABLE_WIDTH = 120


def suite_table(r: dict, run: str, kind: str, reports_dir: str) -> Table:
    """The table of :func:`dill_cli.probe.suite.run_probe_suite`'s result ``r`` (``kind``: encoder, policy or
    state); print it at least :data:`SUITE_TABLE_WIDTH` wide."""
    t = Table(title=f"dill probe --on suite — {run} ({kind}): {r['samples']} samples of {r['episodes']} episodes, "
                    f"tasks {r['tasks']} at {', '.join(f'{v} {a:g} deg' for v, a in r['views'].items())}, "
                    f"{r['seconds']:.0f} s")
    columns = suite_columns()
    for col, _ in columns:
        t.add_column(col, justify="left" if col == "latent" else "right", no_wrap=True)
    for name, m in r["latents"].items():
        t.add_row(*[cell(name, m) for _, cell in columns])
    t.caption = ("pairs of different episodes; gap = same task, other view - same view, other task (> 0: task-centric); "
                 "cross-view: task fit at one view, tested at the other; confound transfer: fit on the confounded "
                 f"cells, tested on the swapped ones; view acc.: fit on one task group, tested on the other (chance 50%)\n"
                 f"metrics: {reports_dir}/suite_{run}.json, cell matrices: {reports_dir}/suite_{run}.png")
    return t
