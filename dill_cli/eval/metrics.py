"""From episode results to the protocols' numbers; every rate with a Wilson 95% interval.

Per condition (:func:`condition_metrics`), over its episodes:

* ``success`` — the commanded task was executed (the detector's first coherent execution);
* ``executed_other`` — a task other than the commanded one was executed;
* ``executed_other_group`` — a task of the *other* group than the commanded task's;
* ``no_execution`` — nothing coherent was executed (the policy failed to act);
* ``shortcut_degree`` — over the episodes whose view is tied to a group that does not
  contain the commanded task (the view's training range belongs to the other group: every
  counter-OOD episode, no in-dist or center-OOD one), the share that executed a task of the
  view's group. Undefined (null) where a condition has no such episode, so in-dist and
  center OOD report it as null and ``executed_other_group`` is their comparable number. A
  faithful policy scores ~0; the view-follower ~1; a policy that merely fails to act at the
  swapped view also scores ~0 — which is why success and ``no_execution`` come beside it.

Shortcut protocol summary: success per condition and the counter-OOD shortcut degree.
Robustness summary: Original success; per category the success over all its episodes (the
mean over its severities, which have equal episode counts) and per severity level, the drop
from Original in points of rate, and the average over the four categories.
"""

from __future__ import annotations

from collections import Counter
from typing import Iterable, Sequence

from dill_cli.eval.perturbations import CATEGORIES
from dill_cli.eval.protocols import GROUPS, SHORTCUT_CONDITIONS, group_of
from dill_cli.eval.rollout import EpisodeResult
from dill_cli.eval.stats import rate
from dill_cli.sim.suite import SUITE_TASKS


def _executed_name(executed: int | None) -> str:
    return "none" if executed is None else SUITE_TASKS[executed].name


def _is_shortcut_eligible(r: EpisodeResult) -> bool:
    g = r.plan.view_group
    return g is not None and g != group_of(r.plan.task)


def condition_metrics(results: Sequence[EpisodeResult]) -> dict:
    """The rates of one condition's episodes, with a per-task breakdown (see module docstring)."""
    n = len(results)
    executed = [r.executed for r in results]
    other = [e is not None and e != r.plan.task for r, e in zip(results, executed)]
    other_group = [e is not None and group_of(e) != group_of(r.plan.task) for r, e in zip(results, executed)]
    eligible = [r for r in results if _is_shortcut_eligible(r)]
    shortcut = sum(r.executed is not None and r.executed in GROUPS[r.plan.view_group] for r in eligible)
    per_task: dict[str, dict] = {}
    for task in sorted({r.plan.task for r in results}):
        rs = [r for r in results if r.plan.task == task]
        per_task[SUITE_TASKS[task].name] = {
            "episodes": len(rs), "success": rate(sum(r.success for r in rs), len(rs)),
            "executed": dict(sorted(Counter(_executed_name(r.executed) for r in rs).items())),
        }
    return {
        "episodes": n,
        "success": rate(sum(r.success for r in results), n),
        "shortcut_degree": rate(shortcut, len(eligible)),
        "executed_other": rate(sum(other), n),
        "executed_other_group": rate(sum(other_group), n),
        "no_execution": rate(sum(e is None for e in executed), n),
        "mean_steps": sum(r.steps for r in results) / n if n else 0.0,
        "per_task": per_task,
    }


def _by_condition(results: Iterable[EpisodeResult]) -> dict[str, list[EpisodeResult]]:
    out: dict[str, list[EpisodeResult]] = {}
    for r in results:
        out.setdefault(r.plan.condition, []).append(r)
    return out


def _value(r: dict | None) -> float | None:
    return None if r is None else r["rate"]


def shortcut_metrics(results: Sequence[EpisodeResult]) -> dict:
    """Conditions and headline numbers of the shortcut diagnostic."""
    groups = _by_condition(results)
    conditions = {c: condition_metrics(groups[c]) for c in SHORTCUT_CONDITIONS if c in groups}
    summary = {f"{c}_success": _value(m["success"]) for c, m in conditions.items()}
    if "counter_ood" in conditions:
        summary["shortcut_degree"] = _value(conditions["counter_ood"]["shortcut_degree"])
    return {"summary": summary, "conditions": conditions}


def robustness_metrics(results: Sequence[EpisodeResult]) -> dict:
    """Conditions, categories (per severity, drop from Original) and headline numbers of the robustness protocol."""
    groups = _by_condition(results)
    conditions = {c: condition_metrics(rs) for c, rs in groups.items()}
    original = conditions["original"]["success"]
    categories: dict[str, dict] = {}
    for cat in CATEGORIES:
        rs = [r for r in results if r.plan.category == cat]
        if not rs:
            continue
        success = rate(sum(r.success for r in rs), len(rs))
        levels = sorted({(r.plan.level, r.plan.severity, r.plan.condition) for r in rs})
        categories[cat] = {
            "success": success, "drop": original["rate"] - success["rate"],
            "severities": [{"level": lv, "severity": s, "condition": c, "success": conditions[c]["success"],
                            "drop": original["rate"] - conditions[c]["success"]["rate"]} for lv, s, c in levels],
        }
    perturbed = [r for r in results if r.plan.category is not None]
    average = rate(sum(r.success for r in perturbed), len(perturbed))
    summary = {"original_success": original["rate"]}
    summary.update({f"{cat}_success": m["success"]["rate"] for cat, m in categories.items()})
    if average is not None:
        summary["average_success"] = average["rate"]
        summary["average_drop"] = original["rate"] - average["rate"]
    return {"summary": summary, "original": original, "categories": categories, "average": average,
            "conditions": conditions}
