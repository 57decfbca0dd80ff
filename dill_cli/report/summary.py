"""What ``dill report`` shows at its end: the files written and the inputs it did not find; beside the
stage, so that editing it re-runs only the report stage."""

from __future__ import annotations

from rich.table import Table

from dill_cli.console import console, show


def show_report(r: dict, seconds: float) -> None:
    """Print :func:`dill_cli.report.run.run_report`'s result ``r``: what was written, then any missing input."""
    table = Table(title=f"dill report — {seconds:.1f} s, {len(r['inputs'])} metrics files read")
    table.add_column("written", overflow="fold")
    table.add_column("what")
    table.add_row(r["out"], "tables: shortcut diagnostic, verdict, ablation, visual robustness, latent similarity, "
                            "linear probes, costs, wall time per stage")
    table.add_row(r["json"], f"every number of those tables, machine-readable (schema_version "
                             f"{r['results']['schema_version']}: docs/results-json.md)")
    for f in r["figures"]:
        table.add_row(f, "figure")
    show(table)
    if r["warnings"]:
        console.print(f"[bold yellow]{len(r['warnings'])} input(s) missing[/] — their cells read \"—\":",
                      highlight=False)
        for w in r["warnings"]:
            console.print(f"  [yellow]•[/] {w}", highlight=False, soft_wrap=True)
    else:
        console.print("[green]every input found[/]")
