"""What ``dill pretrain-encoder`` shows: its progress line (the loss terms of the step) and its summary table
(first and final loss terms, throughput); beside the trainer, so that editing them re-runs only the encoder
stages."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from rich.table import Table


def encoder_progress(progress, steps: int, objective: str, out_dir: Path, resume: bool) -> Callable[[int, dict], None]:
    """Add the encoder's bar to ``progress`` (caught up to the checkpoint a ``--resume`` continues from) and
    return the ``on_step`` callback of :func:`dill_cli.train.encoder.run_pretrain_encoder` that advances it."""
    task = progress.add_task("encoder", total=steps)

    def on_step(step: int, row: dict) -> None:
        terms = "  ".join(f"{k} {v:.3f}" for k, v in row.items() if k != "lr")
        progress.update(task, advance=1, description=f"{objective} encoder  {terms}")

    if resume and (out_dir / "last.pt").exists():
        from dill_cli.checkpoints import load_checkpoint

        progress.update(task, advance=int(load_checkpoint(out_dir / "last.pt").get("step", 0)))
    return on_step


def encoder_table(m: dict, objective: str, out_dir: Path, seconds: float) -> Table:
    """The table of :func:`dill_cli.train.encoder.run_pretrain_encoder`'s metrics ``m``, ``seconds`` after the start."""
    table = Table(title=f"dill pretrain-encoder --objective {objective} — {seconds:.0f} s, "
                        f"encoder in {out_dir}/encoder.pt")
    if m.get("frozen"):  # pretrain_encoder.frozen: installed, not trained; the rows are the artifact's training
        table.title = (f"dill pretrain-encoder — installed the frozen encoder of {m['frozen']} in "
                       f"{out_dir}/encoder.pt (pretrained once, {m.get('steps')} steps; its training below)")
    for col in ("term", "first step", "final (last 20 steps)"):
        table.add_column(col, justify="left" if col == "term" else "right")
    names = {"loss": "L_TDD" if objective == "tdd" else "L (InfoNCE)", "task": "L_task", "dom": "L_dom",
             "dis": "L_dis (SIGReg)", "view": "L_view", "action": "L_action (MSE)"}
    for key, name in names.items():
        if key in m["final"]:
            table.add_row(name, f"{m['first'].get(key, float('nan')):.4f}", f"{m['final'][key]:.4f}")
    table.caption = (f"{m['seconds_per_step']:.2f} s/step, {m['clips_per_s']:.0f} clips/s, "
                     f"waiting for data {m['data_share']:.0%} of a step")
    return table
