"""``dill evaluate``: run a protocol's fixed episode plan with one policy and write its metrics.

Outputs under ``<evaluate.reports_dir>/<run>/``:

* ``<protocol>.json`` — the metrics (see :mod:`dill_cli.eval.metrics`), the policy and params;
* ``<protocol>_episodes.json`` — one row per episode: plan (seed, task, camera,
  perturbation), executed task, success, steps;
* with ``videos=N``: ``videos/<protocol>/<condition>_ep<e>_<task>.mp4`` for the first N
  episodes of every condition and ``videos/<protocol>_contact_sheet.png``.

Episodes run in ``evaluate.workers`` processes (:func:`dill_cli.parallel.ordered_map`); results
come back in plan order, so the files do not depend on scheduling.

Episodes of ``ws://`` and ``py:`` policies that fail (:func:`dill_cli.eval.rollout.run_episode_recorded`)
carry an ``error`` in their row, are left out of the rates and are listed under
``failed_episodes`` in the metrics; ``--resume`` re-runs them and any episode an interrupted
run did not finish (:mod:`dill_cli.eval.resume`).
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from dill_cli.atomic import write_text_atomic
from dill_cli.config import EvaluateConfig, to_dict
from dill_cli.errors import ConfigError
from dill_cli.names import is_run_name
from dill_cli.eval.metrics import (colour_view_metrics, condition_metrics, robustness_metrics, shortcut_metrics,
                                   task_name)
from dill_cli.eval.policies import resolve_policy
from dill_cli.eval.protocols import EpisodePlan, check_protocol, plan_episodes, protocol_suite
from dill_cli.eval.resume import Journal, failures, partial_path, resumable
from dill_cli.eval.rollout import EpisodeJob, EpisodeResult, close_worker, run_episode_recorded
from dill_cli.eval.videos import contact_sheet, write_video
from dill_cli.parallel import ordered_map
from dill_cli.sim.suites import Suite, get_suite


def max_steps_for(cfg: EvaluateConfig, task: int, suite: Suite | str | None = None) -> int:
    """The step budget of an episode commanding ``task`` in ``suite`` (a Suite or its name; default ``cfg.suite``)."""
    return int(getattr(cfg.max_steps, get_suite(suite or cfg.suite).tasks[task].verb))


def _check_run_name(run: str) -> str:
    if not is_run_name(run):
        raise ConfigError(f"bad run name {run!r}: it names one folder under the reports directory")
    return run


def _median_ms(seconds: list[float]) -> float | None:
    """Median inference latency per action chunk (ms) over the whole evaluation, None if no chunk ran."""
    return float(np.median(seconds) * 1000.0) if seconds else None


def _episode_row(r: EpisodeResult, suite: Suite) -> dict:
    row = r.plan.to_dict(suite)
    row.update(executed=None if r.executed is None else task_name(suite, r.executed), success=r.success,
               went_for=None if r.outcome.went_for is None else task_name(suite, r.outcome.went_for),
               stage=r.outcome.stage,
               approached=None if r.outcome.approached is None else task_name(suite, r.outcome.approached),
               steps=r.steps, seconds=round(r.seconds, 3))
    if r.error is not None:
        row["error"] = r.error
    return row


def _video_name(plan: EpisodePlan, suite: Suite) -> str:
    return f"{plan.condition}_ep{plan.episode:03d}_{task_name(suite, plan.task)}.mp4"


def write_episode_videos(results: list[EpisodeResult], videos_dir: Path, protocol: str, fps: int, scale: int,
                         suite: Suite) -> list[Path]:
    """MP4s of the recorded episodes (of ``suite``) and the protocol's contact sheet; the protocol's
    previous videos are replaced only once every new one is written."""
    recorded = [r for r in results if r.frames is not None]
    if not recorded:
        return []
    final = videos_dir / protocol
    staging = videos_dir / f".{protocol}.tmp-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    try:
        for r in recorded:
            write_video(staging / _video_name(r.plan, suite), r.frames, fps, scale)
        if final.exists():
            shutil.rmtree(final)
        staging.rename(final)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    rows: dict[str, list] = {}
    for r in recorded:
        o = r.outcome
        outcome = ("success" if r.success else f"did {task_name(suite, r.executed)}" if r.executed is not None
                   else f"went for {task_name(suite, o.went_for)}" if o.went_for is not None else "nothing done")
        rows.setdefault(r.plan.condition, []).append((task_name(suite, r.plan.task), outcome, r.frames))
    contact_sheet(videos_dir / f"{protocol}_contact_sheet.png", list(rows.items()))
    return [final / _video_name(r.plan, suite) for r in recorded]


def run_evaluate(cfg: EvaluateConfig, protocol: str, policy: str, run: str | None = None, videos: int = 0,
                 progress=None, resume: bool = False) -> dict:
    """Evaluate ``policy`` (a checkpoint path, ``expert``, ``view-follower``, ``ws://HOST:PORT`` or
    ``py:MODULE:FACTORY``) on ``protocol``; returns the metrics written to ``<reports_dir>/<run>/<protocol>.json``.
    ``resume``: keep the episodes a previous run of this policy finished, run the others."""
    check_protocol(protocol)
    if videos < 0:
        raise ConfigError("--videos must be >= 0")
    if resume and videos:
        raise ConfigError("--resume keeps earlier episodes without their frames: run it without --videos")
    spec, policy_info = resolve_policy(policy, cfg, protocol)
    run = _check_run_name(run if run is not None else spec.default_run)
    out_dir = Path(cfg.reports_dir) / run
    suite = protocol_suite(protocol, cfg)  # resolved once: everything below is handed the Suite
    plans = plan_episodes(protocol, cfg, suite)  # plans carry its name (workers resolve it once each)
    kept = resumable(out_dir, protocol, plans, policy_info, suite) if resume else {}
    jobs = [EpisodeJob(p, spec, max_steps_for(cfg, p.task, suite), p.episode < videos) for p in plans]
    row = functools.partial(_episode_row, suite=suite)
    task_id = progress.add_task(protocol, total=len(jobs)) if progress else None
    t0 = time.perf_counter()
    results: list[EpisodeResult] = []
    wins = 0
    journal = Journal(partial_path(out_dir, protocol), row, append=resume)
    fresh = iter(ordered_map(run_episode_recorded, [j for i, j in enumerate(jobs) if i not in kept], cfg.workers,
                             on_exit=close_worker))
    try:
        for i in range(len(jobs)):
            res = kept[i] if i in kept else next(fresh)
            if i not in kept:
                journal.add(res)
            results.append(res)
            wins += res.success
            if progress:
                progress.update(task_id, advance=1,
                                description=f"{protocol} {res.plan.condition}  success {wins / len(results):.0%}")
    finally:
        fresh.close()
        journal.close(remove=False)
    seconds = time.perf_counter() - t0
    ran = [r for r in results if r.error is None]  # failed episodes have no outcome: not in the rates
    metrics = _protocol_metrics(protocol, ran, suite)
    video_files = write_episode_videos(results, out_dir / "videos", protocol, cfg.video_fps, cfg.video_scale, suite)
    metrics = {
        "protocol": protocol, "suite": suite.name, "run": run, "policy": policy_info, **metrics,
        "episodes": len(results), "seconds": seconds,
        "seconds_per_episode": sum(r.seconds for r in results) / len(results),
        "latency_ms": _median_ms([s for r in results for s in r.chunk_seconds]),
        "videos": [str(p) for p in video_files], "evaluate": to_dict(cfg),
        "episodes_failed": len(results) - len(ran), "failed_episodes": failures(results, suite),
        "resumed_episodes": len(kept),
    }
    write_text_atomic(out_dir / f"{protocol}_episodes.json",
                      json.dumps([row(r) for r in results], indent=1) + "\n")
    write_text_atomic(out_dir / f"{protocol}.json", json.dumps(metrics, indent=2, default=str) + "\n")
    partial_path(out_dir, protocol).unlink(missing_ok=True)
    return metrics


def _protocol_metrics(protocol: str, results: list[EpisodeResult], suite: Suite) -> dict:
    """The protocol's metrics of the episodes that ran; where failures left nothing to compute
    them from (no episode, or no Original episode of the robustness protocol), just the summary
    ``{}`` and the conditions that have episodes."""
    if protocol == "shortcut" and results:
        return shortcut_metrics(results, suite)
    if protocol == "robustness" and any(r.plan.condition == "original" for r in results):
        return robustness_metrics(results, suite)
    if protocol == "colour_view" and results:
        return colour_view_metrics(results, suite)
    conditions: dict[str, list[EpisodeResult]] = {}
    for r in results:
        conditions.setdefault(r.plan.condition, []).append(r)
    return {"summary": {}, "conditions": {c: condition_metrics(rs, suite) for c, rs in conditions.items()}}
