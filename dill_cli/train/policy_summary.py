"""What ``dill pretrain-policy`` and ``dill finetune`` show: their progress (the step's loss terms, the target
and cache bars) and their summary table (first and final loss terms, data, throughput); beside the trainers, so
that editing them re-runs only the policy-training stages."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from rich.table import Table


def policy_progress(progress, variant: str, name: str, steps: int
                    ) -> tuple[Callable[[int, dict], None], Callable[[str, int, int], None]]:
    """Add the run's bar to ``progress``; return the ``on_step`` and ``on_progress`` callbacks of
    :func:`dill_cli.train.policy.run_pretrain_policy` / ``run_finetune``: the step's bar, and one bar per
    preparation (``what``: encoder targets, caches) added when it first reports."""
    tasks: dict[str, int] = {}

    def on_progress(what: str, done: int, total: int) -> None:
        if what not in tasks:
            tasks[what] = progress.add_task(what, total=total)
        progress.update(tasks[what], advance=done - getattr(on_progress, what, 0))
        setattr(on_progress, what, done)

    bar = progress.add_task(f"{variant} {name}", total=steps)
    shown = [0]

    def on_step(step: int, row: dict) -> None:
        terms = "  ".join(f"{k} {row[k]:.3f}" for k in ("act", "look", "dis") if k in row)
        # a resumed run starts past 0: the first call catches the bar up
        progress.update(bar, advance=step + 1 - shown[0], description=f"{variant} {name}  {terms}")
        shown[0] = step + 1

    return on_step, on_progress


def policy_table(m: dict, *, variant: str, label: str, split: str | None, run: str | None, out: Path,
                 action_bins: int, seconds: float) -> Table:
    """The table of a policy run's metrics ``m`` (``split`` None: pretraining), ``seconds`` after the start;
    ``label`` is the variant's, ``action_bins`` the policy section's (0: the L1 action head)."""
    table = Table(title=f"dill {'pretrain-policy' if split is None else 'finetune'} --variant {variant}"
                        f"{'' if split is None else ' --split ' + split}{'' if run is None else ' --run ' + run} — "
                        f"{seconds:.0f} s, "
                        f"policy in {out}/policy.pt")
    for col in ("term", "first step", "final (last 20 steps)"):
        table.add_column(col, justify="left" if col == "term" else "right")
    act = "L_act (cross-entropy, categorical head)" if action_bins else "L_act (L1, normalised)"
    labels = {"loss": "L_policy", "act": act, "look": "L_look (InfoNCE)", "dis": "L_dis (SIGReg)"}
    for key, text in labels.items():
        if key in m["final"]:
            table.add_row(text, f"{m['first'].get(key, float('nan')):.4f}", f"{m['final'][key]:.4f}")
    sa = f", {m['augmented_versions']} versions per sample (SA)" if m["augmented_versions"] > 1 else ""
    targets = "from cache" if m["targets_from_cache"] else f"computed in {m['target_seconds']:.0f} s"
    table.caption = (f"{label}: {m['samples']} samples from {m['episodes']} episodes{sa}; "
                     f"{m['seconds_per_step']:.2f} s/step (waiting for data {m['data_share']:.0%}); encoder targets {targets}")
    return table
