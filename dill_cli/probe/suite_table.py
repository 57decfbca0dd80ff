"""The suite probe's table (``dill probe --on suite`` and the report's "Do the frozen latents follow
the task or the view?"): one definition of its columns, importing nothing of the toolkit, so the
report reads probe files without importing the probe's code."""

from __future__ import annotations

from typing import Callable


def suite_columns() -> list[tuple[str, Callable[[str, dict], str]]]:
    """One row per latent: (column, cell of (latent name, its metrics from ``probe/suite_<run>.json``))."""
    def pct(x: float) -> str:
        return f"{100 * x:.0f}%"

    def cell(key: str) -> Callable[[str, dict], str]:
        return lambda n, m: f"{m['cells'][key]:.2f}"

    return [
        ("latent", lambda n, m: n),
        ("same task,\nother view", cell("same_task_other_view")),
        ("same view,\nother task", cell("other_task_same_view")),
        ("gap", lambda n, m: f"{m['gap']:+.2f}"),
        ("cross-view task\nacc. L->R / R->L", lambda n, m: " / ".join(pct(a) for a in m["cross_view_accuracy"])),
        ("confound\ntransfer", lambda n, m: pct(m["confound_transfer_accuracy"])),
        ("view acc.\nL->R / R->L", lambda n, m: " / ".join(pct(a) for a in m["cross_task_view_accuracy"])),
    ]
