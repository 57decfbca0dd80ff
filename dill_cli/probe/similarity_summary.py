"""``dill probe --repr task|domain``'s summary table: the pairwise similarities of the encoder's latent on
held-out clips (beside the stage, so that editing it re-runs only the encoder-probe stages)."""

from __future__ import annotations

from rich.table import Table


def similarity_table(r: dict, repr_: str, reports_dir: str) -> Table:
    """The table of :func:`dill_cli.probe.similarity.run_probe_encoder`'s result ``r``."""
    table = Table(title=f"dill probe --repr {repr_} — {r['clips']} held-out clips x {r['conditions']} unseen conditions")
    for col in ("task-pair sim", "domain-pair sim", "gap (task - domain)"):
        table.add_column(col, justify="right")
    table.add_row(f"{r['task_pair_mean']:.3f}", f"{r['domain_pair_mean']:.3f}", f"{r['gap']:+.3f}")
    table.caption = f"histograms: {reports_dir}/{repr_}_hist.png"
    return table
