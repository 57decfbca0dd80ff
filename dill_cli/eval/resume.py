"""Failed episodes and ``dill evaluate --resume``.

While an evaluation runs, every finished episode's row is appended to
``<protocol>_episodes.partial.jsonl`` in the run folder (removed once the final files are
written), so an interrupted evaluation loses nothing. ``--resume`` keeps the rows of a previous
run of the same policy — from the final ``<protocol>_episodes.json`` and from that partial
file — whose plan matches today's plan and that did not fail, and re-runs every other episode.
Kept episodes bring their outcome, steps and seconds, not their frames or chunk latencies: the
metrics' ``latency_ms`` of a resumed run is the median over the episodes it ran itself.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, Iterable

from dill_cli.errors import ConfigError
from dill_cli.eval.protocols import EpisodePlan
from dill_cli.eval.rollout import EpisodeResult
from dill_cli.sim.outcome import STAGES, EpisodeOutcome
from dill_cli.sim.suites import Suite



def _task_index(suite: Suite, name) -> int | None:
    """The index of task ``name`` in ``suite`` (None for None; KeyError for a name the suite lacks)."""
    if name is None:
        return None
    return {t.name: t.index for t in suite.tasks}[name]


def _outcome(suite: Suite, row: dict) -> EpisodeOutcome | None:
    """The outcome recorded in an episode row (None where the row cannot be read back)."""
    try:
        executed = _task_index(suite, row.get("executed"))
        went_for = _task_index(suite, row.get("went_for", row.get("executed")))
        approached = _task_index(suite, row.get("approached"))
    except KeyError:
        return None
    stage = row.get("stage", "completed" if executed is not None else "none")
    return EpisodeOutcome(executed, went_for, stage, approached) if stage in STAGES else None
#: what identifies a policy across runs, per kind of ``--policy``
_IDENTITY = ("kind", "path", "url", "plugin")


def partial_path(out_dir: Path, protocol: str) -> Path:
    return out_dir / f"{protocol}_episodes.partial.jsonl"


class Journal:
    """Appends one JSON line per finished episode (flushed at once)."""

    def __init__(self, path: Path, row: Callable[[EpisodeResult], dict], append: bool = False):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path, self.row = path, row
        self._file = open(path, "a" if append else "w", encoding="utf-8")

    def add(self, result: EpisodeResult) -> None:
        self._file.write(json.dumps(self.row(result)) + "\n")
        self._file.flush()

    def close(self, remove: bool) -> None:
        self._file.close()
        if remove:
            self.path.unlink(missing_ok=True)


def _rows(out_dir: Path, protocol: str) -> list[dict]:
    rows: list[dict] = []
    final = out_dir / f"{protocol}_episodes.json"
    if final.exists():
        try:
            rows += json.loads(final.read_text())
        except ValueError:
            raise ConfigError(f"--resume: {final} is not valid JSON") from None
    partial = partial_path(out_dir, protocol)
    if partial.exists():
        for line in partial.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except ValueError:  # the line being written when the run was killed
                continue
    return rows


def _check_same_policy(out_dir: Path, protocol: str, policy_info: dict) -> None:
    metrics = out_dir / f"{protocol}.json"
    if not metrics.exists():
        return
    try:
        before = json.loads(metrics.read_text()).get("policy") or {}
    except ValueError:
        return
    mine = {k: policy_info.get(k) for k in _IDENTITY}
    theirs = {k: before.get(k) for k in _IDENTITY}
    if mine != theirs:
        raise ConfigError(f"--resume: {metrics} was written for another policy "
                          f"({', '.join(f'{k}={v}' for k, v in theirs.items() if v)}); choose another --run")


def resumable(out_dir: Path, protocol: str, plans: Iterable[EpisodePlan], policy_info: dict,
              suite: Suite) -> dict[int, EpisodeResult]:
    """{index in ``plans``: the kept result} of the episodes a previous run finished without error
    (``suite``: the plans' suite)."""
    _check_same_policy(out_dir, protocol, policy_info)
    done: dict[tuple[str, int], dict] = {}
    for row in _rows(out_dir, protocol):  # later rows (the partial file) win
        if isinstance(row, dict) and "condition" in row and "episode" in row:
            done[(row["condition"], row["episode"])] = row
    kept: dict[int, EpisodeResult] = {}
    for i, plan in enumerate(plans):
        row = done.get((plan.condition, plan.episode))
        if row is None or row.get("error") or "executed" not in row:
            continue
        planned = json.loads(json.dumps(plan.to_dict(suite)))  # tuples as lists, as in the files
        if any(row.get(k) != v for k, v in planned.items()):  # other params since: run it again
            continue
        outcome = _outcome(suite, row)
        if outcome is None:
            continue
        kept[i] = EpisodeResult(plan, outcome.executed, int(row.get("steps", 0)), float(row.get("seconds", 0.0)),
                                outcome=outcome)
    return kept


def failures(results: Iterable[EpisodeResult], suite: Suite) -> list[dict]:
    """The failed episodes of ``results`` (of ``suite``): condition, episode, task, seed and the error line."""
    return [{"condition": r.plan.condition, "episode": r.plan.episode, "task": suite.tasks[r.plan.task].name,
             "seed": r.plan.seed, "error": r.error} for r in results if r.error is not None]
