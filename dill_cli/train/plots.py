"""Loss curves of a training run, one panel per loss term, written as a PNG."""

from __future__ import annotations

from pathlib import Path


def plot_history(history: list[dict], path: str | Path, names: dict[str, str], title: str | None = None) -> None:
    """One panel per key of ``names`` present in ``history`` (a list of per-step dicts)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dill_cli.atomic import atomic_output

    keys = [k for k in names if history and k in history[-1]]
    fig, ax = plt.subplots(1, max(1, len(keys)), figsize=(3 * max(1, len(keys)), 2.6), dpi=110, squeeze=False)
    for a, key in zip(ax[0], keys):
        a.plot([r[key] for r in history], lw=0.8)
        a.set_title(names[key], fontsize=8)
        a.set_xlabel("step", fontsize=7)
        a.tick_params(labelsize=6)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
