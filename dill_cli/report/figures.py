"""PNG figures of the report (matplotlib, Agg), each bar with its Wilson 95% interval.

The paper's reference values are drawn as hollow black diamonds ("paper") beside our bars; a
variant whose metrics file is missing gets no bar and the word "missing". Every figure is
written, with whatever data there is, so the report's outputs always exist.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from dill_cli.atomic import atomic_output
from dill_cli.report.inputs import number

#: bar colours by variant (the paper's palette for the variants it draws)
COLOURS = {"base": "#858c96", "base_sa": "#b0b5bc", "entangled_la": "#cc7833", "dill_wo_ch": "#70a3c9",
           "dill_wo_la": "#4f86ad", "dill": "#215a87", "dill_current": "#6b4f9e"}
_PAPER = {"marker": "D", "s": 26, "facecolors": "none", "edgecolors": "black", "linewidths": 0.9, "zorder": 5}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> Path:
    plt = _plt()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", metadata={"Software": None})
    plt.close(fig)
    return Path(path)


def _bar(r: Any) -> tuple[float, float, float] | None:
    """(rate, rate - low, high - rate) of a rate dict (no error bar for a bare number), or None."""
    if isinstance(r, dict):
        v, lo, hi = number(r.get("rate")), number(r.get("low")), number(r.get("high"))
        if v is None:
            return None
        if lo is None or hi is None:
            return (v, 0.0, 0.0)
        # max(0, .): a Wilson bound of 0 of n comes out as ~1e-17 above the rate, and matplotlib
        # refuses negative error bars.
        return (v, max(0.0, v - lo), max(0.0, hi - v))
    v = number(r)
    return None if v is None else (v, 0.0, 0.0)


def shortcut_figure(rows: Sequence[dict], path: str | Path) -> Path:
    """Shortcut degree and counter-OOD success per variant (horizontal bars, like the paper's figure).

    ``rows``: dicts with ``variant``, ``label``, ``shortcut_degree`` and ``counter_ood`` (rate dicts or
    None) and ``paper_shortcut_degree`` / ``paper_counter_ood`` (fractions or None)."""
    plt = _plt()
    n = max(1, len(rows))
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 0.45 * n + 1.4), dpi=120, sharey=True)
    panels = (("shortcut_degree", "Shortcut degree ↓"), ("counter_ood", "Counter-OOD success ↑"))
    ys = list(range(len(rows)))[::-1]
    for ax, (key, title) in zip(axes, panels):
        shown_paper = False
        for y, row in zip(ys, rows):
            b = _bar(row.get(key))
            colour = COLOURS.get(row["variant"], "#555555")
            if b is None:
                ax.text(0.01, y, "missing", va="center", fontsize=7, color="#aa3333")
            else:
                ax.barh(y, b[0], xerr=[[b[1]], [b[2]]], color=colour, height=0.6, capsize=2,
                        error_kw={"lw": 0.8})
                ax.text(min(b[0] + b[2], 1.0) + 0.015, y, f"{b[0]:.2f}", va="center", fontsize=7)
            p = number(row.get(f"paper_{key}"))
            if p is not None:
                ax.scatter([p], [y], label="paper" if not shown_paper else None, **_PAPER)
                shown_paper = True
        ax.set_xlim(0, 1.12)
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(axis="x", lw=0.3, alpha=0.5)
        if shown_paper:
            ax.legend(fontsize=7, loc="lower right")
    axes[0].set_yticks(ys, [r["label"] for r in rows])
    fig.suptitle("Shortcut diagnostic (counter-OOD task-view compositions; bars: ours, 95% CI)", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def grouped_bars(rows: Sequence[dict], groups: Sequence[tuple[str, str]], path: str | Path, title: str,
                 ylabel: str = "success") -> Path:
    """Bars per group (x) and variant (colour): ``rows`` dicts with ``variant``, ``label``, a rate dict
    per group key and ``paper`` (a dict group key -> fraction)."""
    plt = _plt()
    k = max(1, len(rows))
    width = 0.8 / k
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(groups) + 0.3 * k * len(groups)), 3.2), dpi=120)
    shown_paper = False
    for i, row in enumerate(rows):
        colour = COLOURS.get(row["variant"], "#555555")
        xs, vs, lo, hi, missing = [], [], [], [], []
        for g, (key, _) in enumerate(groups):
            x = g - 0.4 + width * (i + 0.5)
            b = _bar(row.get(key))
            if b is None:
                missing.append(x)
            else:
                xs.append(x), vs.append(b[0]), lo.append(b[1]), hi.append(b[2])
            p = number((row.get("paper") or {}).get(key))
            if p is not None:
                ax.scatter([x], [p], label="paper" if not shown_paper else None, **_PAPER)
                shown_paper = True
        ax.bar(xs, vs, width=width * 0.92, yerr=[lo, hi], color=colour, label=row["label"], capsize=2,
               error_kw={"lw": 0.7})
        for x in missing:
            ax.text(x, 0.02, "missing", rotation=90, ha="center", va="bottom", fontsize=6, color="#aa3333")
    ax.set_xticks(range(len(groups)), [t for _, t in groups])
    ax.set_ylim(0, 1.3)  # headroom for the legend above the bars
    ax.set_yticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)
    ax.grid(axis="y", lw=0.3, alpha=0.5)
    if rows or shown_paper:
        ax.legend(fontsize=6, ncol=min(4, k + 1), loc="upper right")
    fig.tight_layout()
    return _save(fig, path)
