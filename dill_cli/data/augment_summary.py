"""``dill augment``'s summary table: one row per output file (beside the stage, so that editing it re-runs only
the augment stage)."""

from __future__ import annotations

from rich.table import Table


def augment_table(s: dict, data_dir: str, seconds: float) -> Table:
    """The table of :func:`dill_cli.data.augment.run_augment`'s summary ``s``, ``seconds`` after the start."""
    table = Table(title=f"dill augment — {seconds:.0f} s, files in {data_dir}/ and reports/augment/")
    table.add_column("output", no_wrap=True)
    table.add_column("what")
    table.add_row("textures.npz", f"{s['textures']} textures (table/floor/wall), {s['textures_seconds']:.1f} s")
    if s.get("views_reused"):
        table.add_row("source_views.h5", "kept: already rendered from this source.h5 with these views")
    elif "view_frames" in s:
        table.add_row("source_views.h5", f"{s['view_frames']} re-rendered frames, {s['views_seconds']:.0f} s")
    table.add_row("pairs.npz", f"{s['task_items']} task + {s['domain_items']} domain items over "
                               f"{s['train_episodes']} episodes ({s['holdout_episodes']} held out), "
                               f"{s['transform_types']} transform types")
    table.add_row("preview.png", f"transforms at {s['clips_per_s']:.0f} clips/s")
    return table
