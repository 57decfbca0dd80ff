"""``dill collect``'s summary table: one row per split written (beside the stage, so that editing it re-runs
only the collect stages)."""

from __future__ import annotations

from rich.table import Table

from dill_cli.console import human_bytes


def collect_table(summaries: list, out_dir: str, seconds: float) -> Table:
    """The table of :func:`dill_cli.data.collect.run_collect`'s split summaries, ``seconds`` after the start."""
    table = Table(title=f"dill collect — {seconds:.0f} s, files in {out_dir}/")
    for col in ("split", "episodes", "expert success", "frames", "size", "seconds"):
        table.add_column(col, justify="left" if col == "split" else "right", no_wrap=True)
    for s in summaries:
        table.add_row(s.split, str(s.episodes), f"{s.expert_success_rate:.0%}", str(s.frames), human_bytes(s.bytes),
                      f"{s.seconds:.0f}")
    return table
