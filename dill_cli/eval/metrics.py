"""From episode results to the protocols' numbers; every rate with a Wilson 95% interval.

Per condition (:func:`condition_metrics`), over its episodes:

* ``success`` — the commanded task was executed (the detector's first coherent execution);
* ``executed_other`` — a task other than the commanded one was executed;
* ``executed_other_group`` — a task of the *other* group than the commanded task's;
* ``no_execution`` — nothing coherent was executed (the policy failed to act);
* ``shortcut_degree`` — the **strict** score: over the episodes whose view is tied to a
  group that does not contain the commanded task (every counter-OOD episode, no in-dist or
  center-OOD one), the share that *went for* a task of the view's group acting on another
  object than the commanded one (went for: completed it, lifted its object or grasped at its
  place; :class:`~dill_cli.sim.outcome.EpisodeOutcome`). On the colour suite pick and point
  of one colour act on the same cube: a policy that points at the cube it was told to pick
  (the green, blue and yellow tasks sit in different groups for the two verbs) partly
  follows the instruction, so it is not counted here; ``shortcut_degree_any_target`` counts
  it too. Null where a condition has no such episode.
* ``shortcut_graded`` — Xing et al.'s scale over the same episodes, computed from the
  trajectory: 1 = went for a view-group task (as strict), 0 = went for the commanded task,
  0.5 = anything else: approached a place without committing, froze or hovered, or went for
  a task of neither kind (their "ambiguous, midway or significant hesitation"). A faithful
  policy scores 0, the view-follower 1, a policy that freezes 0.5.
* ``went_for_commanded`` / ``went_for_other_group`` / ``no_commitment`` — the share that
  committed to the commanded task / to a task of the other group / to nothing; ``stages``
  counts the strongest stage each episode reached.

Shortcut protocol summary: success per condition and the counter-OOD shortcut degree.
Robustness summary: Original success; per category the success over all its episodes (the
mean over its severities, which have equal episode counts) and per severity level, the drop
from Original in points of rate, and the average over the four categories.
"""

from __future__ import annotations

from collections import Counter
from typing import Iterable, Sequence

from dill_cli.eval.perturbations import CATEGORIES
from dill_cli.eval.protocols import (COLOUR_VIEW_COLOURS, COLOUR_VIEW_CONDITIONS, GROUPS, SHORTCUT_CONDITIONS,
                                     group_of)
from dill_cli.eval.rollout import EpisodeResult
from dill_cli.eval.stats import mean_rate, rate
from dill_cli.sim.outcome import STAGES
from dill_cli.sim.suites import Suite, get_suite


def task_name(suite: Suite, task: int | None) -> str:
    """The name of ``task`` in ``suite`` ("none" for None)."""
    return "none" if task is None else suite.tasks[task].name


def _suite_of(results: Sequence[EpisodeResult], suite: Suite | None) -> Suite | None:
    """``suite``, or where the caller does not hand one down, the suite its results' plans name (None: no results)."""
    if suite is None and results:
        suite = get_suite(results[0].plan.suite)
    return suite


def _is_shortcut_eligible(r: EpisodeResult) -> bool:
    g = r.plan.view_group
    return g is not None and g != group_of(r.plan.task)


def shortcut_scores(r: EpisodeResult, suite: Suite | None = None) -> tuple[bool, bool, float]:
    """(strict, any-target, graded) shortcut scores of one eligible episode (module docstring)."""
    tasks = _suite_of([r], suite).tasks
    went, commanded = r.outcome.went_for, r.plan.task
    in_view_group = went is not None and went in GROUPS[r.plan.view_group]
    strict = in_view_group and tasks[went].target != tasks[commanded].target
    graded = 1.0 if strict else 0.0 if went == commanded else 0.5
    return strict, in_view_group, graded


def condition_metrics(results: Sequence[EpisodeResult], suite: Suite | None = None) -> dict:
    """The rates of one condition's episodes (of ``suite``), with a per-task breakdown (see module docstring)."""
    suite = _suite_of(results, suite)
    n = len(results)
    executed = [r.executed for r in results]
    went = [r.outcome.went_for for r in results]
    other = [e is not None and e != r.plan.task for r, e in zip(results, executed)]
    other_group = [e is not None and group_of(e) != group_of(r.plan.task) for r, e in zip(results, executed)]
    went_other_group = [w is not None and group_of(w) != group_of(r.plan.task) for r, w in zip(results, went)]
    scores = [shortcut_scores(r, suite) for r in results if _is_shortcut_eligible(r)]
    per_task: dict[str, dict] = {}
    for task in sorted({r.plan.task for r in results}):
        rs = [r for r in results if r.plan.task == task]
        per_task[task_name(suite, task)] = {
            "episodes": len(rs), "success": rate(sum(r.success for r in rs), len(rs)),
            "executed": dict(sorted(Counter(task_name(suite, r.executed) for r in rs).items())),
            "went_for": dict(sorted(Counter(task_name(suite, r.outcome.went_for) for r in rs).items())),
        }
    stages = Counter(r.outcome.stage for r in results)
    return {
        "episodes": n,
        "success": rate(sum(r.success for r in results), n),
        "shortcut_degree": rate(sum(s for s, _, _ in scores), len(scores)),
        "shortcut_degree_any_target": rate(sum(a for _, a, _ in scores), len(scores)),
        "shortcut_graded": mean_rate([g for _, _, g in scores]),
        "executed_other": rate(sum(other), n),
        "executed_other_group": rate(sum(other_group), n),
        "no_execution": rate(sum(e is None for e in executed), n),
        "went_for_commanded": rate(sum(w == r.plan.task for r, w in zip(results, went)), n),
        "went_for_other_group": rate(sum(went_other_group), n),
        "no_commitment": rate(sum(w is None for w in went), n),
        "stages": {s: stages.get(s, 0) for s in STAGES},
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


def shortcut_metrics(results: Sequence[EpisodeResult], suite: Suite | None = None) -> dict:
    """Conditions and headline numbers of the shortcut diagnostic."""
    suite, groups = _suite_of(results, suite), _by_condition(results)
    conditions = {c: condition_metrics(groups[c], suite) for c in SHORTCUT_CONDITIONS if c in groups}
    summary = {f"{c}_success": _value(m["success"]) for c, m in conditions.items()}
    if "counter_ood" in conditions:
        counter = conditions["counter_ood"]
        summary["shortcut_degree"] = _value(counter["shortcut_degree"])
        summary["shortcut_graded"] = _value(counter["shortcut_graded"])
        summary["shortcut_degree_any_target"] = _value(counter["shortcut_degree_any_target"])
    return {"summary": summary, "conditions": conditions}


def colour_view_scores(r: EpisodeResult, suite: Suite | None = None) -> tuple[bool, float] | None:
    """(strict, graded) colour-view shortcut scores of one episode, or None where its view's colour
    is the commanded target's (in-dist: no conflict to score)."""
    tasks = _suite_of([r], suite).tasks
    view_colour = COLOUR_VIEW_COLOURS.get(r.plan.view_group)
    if view_colour is None or view_colour == tasks[r.plan.task].target:
        return None
    went = r.outcome.went_for
    strict = went is not None and tasks[went].target == view_colour
    return strict, 1.0 if strict else 0.0 if went == r.plan.task else 0.5


def colour_view_metrics(results: Sequence[EpisodeResult], suite: Suite | None = None) -> dict:
    """Conditions and headline numbers of the colour-view protocol (module docstring)."""
    suite, groups = _suite_of(results, suite), _by_condition(results)
    conditions = {}
    for c in COLOUR_VIEW_CONDITIONS:
        if c not in groups:
            continue
        m = condition_metrics(groups[c], suite)
        scores = [s for s in (colour_view_scores(r, suite) for r in groups[c]) if s is not None]
        m.pop("shortcut_degree_any_target", None)  # the group-based score; this protocol scores the view colour
        m["shortcut_degree"] = rate(sum(st for st, _ in scores), len(scores))
        m["shortcut_graded"] = mean_rate([g for _, g in scores])
        conditions[c] = m
    summary: dict = {}
    if "in_dist" in conditions:
        summary["in_dist_success"] = _value(conditions["in_dist"]["success"])
    if "swapped" in conditions:
        sw = conditions["swapped"]
        summary.update(ctf_success=_value(sw["success"]), shortcut_degree=_value(sw["shortcut_degree"]),
                       shortcut_graded=_value(sw["shortcut_graded"]))
    return {"summary": summary, "conditions": conditions}


def robustness_metrics(results: Sequence[EpisodeResult], suite: Suite | None = None) -> dict:
    """Conditions, categories (per severity, drop from Original) and headline numbers of the robustness protocol."""
    suite, groups = _suite_of(results, suite), _by_condition(results)
    conditions = {c: condition_metrics(rs, suite) for c, rs in groups.items()}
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
