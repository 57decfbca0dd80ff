"""External models on the shortcut protocol: policies trained outside dill, audited by ``dill evaluate``.

Every ``<reports_dir>/eval_external/<run>/shortcut.json`` (written by ``dill evaluate --protocol
shortcut --policy py:...|ws://... --run <run> --set evaluate.reports_dir=<reports_dir>/eval_external``)
is one external model's row, as the paper's figure shows MiniVLA and π0 beside its own variants.
The ``model.json`` beside it (examples/lerobot_policy/record_model.py writes one from LeRobot's
training files) names the model and states its training cost and seed; without it the row says the
cost is unknown. Nothing here is typed in: every number is read from those two files.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from dill_cli.report.inputs import Inputs, dig, number

#: where external models' evaluations live, under the report's reports_dir
EXTERNAL_DIR = "eval_external"


@dataclass
class ExternalModel:
    """One external model's shortcut evaluation and what is known of its training."""

    run: str
    #: :func:`dill_cli.report.tables.shortcut_numbers` of its shortcut.json
    numbers: dict
    #: its model.json (label, trainer, steps, seed, cost), or None when absent
    model: dict | None

    @property
    def label(self) -> str:
        name = dig(self.model, "label") or self.run
        return f"{name} (external)"

    def seeds_cell(self) -> str:
        seed = dig(self.model, "seed")
        return f"seed {seed} (one run)" if seed is not None else "1 (one run)"

    def cost(self) -> str:
        """What training it cost, from model.json: trainer, steps x batch, wall time, seed, final loss."""
        m = self.model
        if m is None:
            return f"training cost unknown (no `{EXTERNAL_DIR}/{self.run}/model.json`)"
        parts = [f"trained by `{m.get('trainer', '?')}`" + (f" ({m['framework']})" if m.get("framework") else "")]
        steps, batch = number(m.get("steps")), number(m.get("batch_size"))
        if steps is not None:
            parts.append(f"{steps:.0f} steps" + (f" x batch {batch:.0f}" if batch is not None else ""))
        seconds = number(m.get("train_seconds"))
        if seconds is not None:
            parts.append(f"{seconds / 60:.1f} min wall" if seconds >= 120 else f"{seconds:.0f} s wall")
        if m.get("seed") is not None:
            parts.append(f"seed {m['seed']}")
        loss = number(m.get("final_loss"))
        if loss is not None:
            parts.append(f"final training loss {loss:.3f}")
        return ", ".join(parts)

    def to_json(self) -> dict:
        return {"label": self.label, "run": self.run, "row": self.numbers,
                "model": {k: v for k, v in (self.model or {}).items() if k != "loss_curve"} or None}


def external_runs(inputs: Inputs) -> list[str]:
    """Run names of every ``eval_external/<run>/shortcut.json`` present, sorted."""
    d = inputs.path(EXTERNAL_DIR)
    return sorted(p.parent.name for p in d.glob("*/shortcut.json")) if d.is_dir() else []


def external_models(inputs: Inputs) -> list[ExternalModel]:
    """Every external model under ``eval_external/``: its shortcut numbers and its model.json."""
    from dill_cli.report.tables import shortcut_numbers

    out = []
    for run in external_runs(inputs):
        metrics = inputs.read(f"{EXTERNAL_DIR}/{run}/shortcut.json", "written by `dill evaluate` (it was found a moment ago)")
        model_path = inputs.path(f"{EXTERNAL_DIR}/{run}/model.json")
        # model.json is optional: read it only where it exists, so a missing one is a note, not a warning
        model = inputs.read(f"{EXTERNAL_DIR}/{run}/model.json", "") if model_path.is_file() else None
        out.append(ExternalModel(run, shortcut_numbers(metrics), model))
    return out


def external_table(models: Sequence[ExternalModel], data: dict | None = None) -> str:
    """The external models' shortcut numbers with their training cost; "" when there are none.
    ``data["external"]`` gets every row (results.json)."""
    from dill_cli.report.tables import fmt_rate, md_table, section

    if data is not None:
        data["external"] = {m.run: m.to_json() for m in models}
    if not models:
        return ""
    rows: list[list[Any]] = []
    for m in models:
        o = m.numbers
        rows.append([m.label, fmt_rate(o.get("in_dist")), fmt_rate(o.get("center_ood")), fmt_rate(o.get("counter_ood")),
                     fmt_rate(o.get("shortcut_degree")), fmt_rate(o.get("shortcut_graded")),
                     fmt_rate(o.get("counter_nothing"), interval=False), m.seeds_cell()])
    notes = [f"{m.label}: {m.cost()} (`{EXTERNAL_DIR}/{m.run}/`)" for m in models]
    notes.append("an external model is trained outside dill on the confounded split's `dill export lerobot` and "
                 "audited by the same `dill evaluate --protocol shortcut` as the variants (docs/lerobot.md); one "
                 "training run, 95% Wilson intervals over the evaluation episodes")
    header = ["Model", "In-dist SR ↑", "Center OOD SR ↑", "Counter OOD SR ↑", "Shortcut degree ↓ strict",
              "graded", "Counter: nothing done", "Seeds"]
    intro = (f"Policies trained elsewhere, on the same data, through the same protocol: every "
             f"`{EXTERNAL_DIR}/<run>/shortcut.json`, with its training cost from the `model.json` beside it.")
    return section("External models on the shortcut diagnostic", intro, md_table(header, rows), notes)
