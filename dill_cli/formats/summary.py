"""The summary tables of ``dill import`` and ``dill export`` (beside the importers and exporters; neither
command is a DVC stage)."""

from __future__ import annotations

from rich.table import Table

from dill_cli.console import human_bytes


def import_table(s, fmt: str, action_map: str) -> Table:
    """The table of :func:`dill_cli.formats.run.run_import`'s summary ``s`` (``action_map``: the map's spec)."""
    table = Table(title=f"dill import {fmt} — {s.seconds:.1f} s, written {s.out}")
    for col in ("episodes", "frames", "cameras", "action dim", "seconds"):
        table.add_column(col, justify="right")
    cams = ", ".join(f"{c} {h}x{w}" for c, (h, w) in s.cameras.items())
    table.add_row(str(s.episodes), str(s.frames), cams, f"{s.source_action_dim} -> 7 ({action_map})",
                  f"{s.seconds:.1f}")
    if s.skipped:
        table.caption = f"{s.skipped} empty source episode(s) skipped"
    return table


def export_table(s, fmt: str) -> Table:
    """The table of :func:`dill_cli.formats.lerobot.export_lerobot`'s summary ``s``."""
    table = Table(title=f"dill export {fmt} — {s.seconds:.1f} s, written {s.out}/")
    for col in ("episodes", "frames", "tasks", "cameras", "data files", "size", "seconds"):
        table.add_column(col, justify="right")
    cams = ", ".join(f"{c} {h}x{w}" for c, (h, w) in s.cameras.items())
    table.add_row(str(s.episodes), str(s.frames), str(s.tasks), cams, str(s.data_files), human_bytes(s.bytes),
                  f"{s.seconds:.1f}")
    return table
