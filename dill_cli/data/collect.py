"""``dill collect``: expert demonstrations into episode stores.

Three datasets, each one HDF5 store under ``out_dir``:

* ``source.h5`` — the multi-view source collection (ManiSkill3 motion planners and
  robosuite scripted experts), every episode rendered from every source camera;
* ``confounded.h5`` — the benchmark suite's (``collect.suite``: spatial or colour) shortcut-confounded split (Task-L only at
  left azimuths, Task-R only at right azimuths);
* ``original.h5`` — the suite's original split (its tasks, or ``collect.original.tasks``, at the nominal view);
* ``colour_view.h5`` — the paper's real-world colour-view split (Sec. 4.4, App. D), always on
  the colour suite: pick_red and point_red only at ``collect.colour_view.left_range`` azimuths,
  pick_blue and point_blue only at ``right_range`` ones;
* ``suite_probe.h5`` — the suite probe's collection (``dill probe --on suite``), never trained
  on: the confounded split's tasks, every episode rendered by a ``left`` camera (in
  ``collect.confounded.left_range``) and a ``right`` one (in ``right_range``), from initial
  states that no training split uses, so every task is seen at every training view.

Every episode is a job with a seed derived from (collect seed, split, task, episode,
attempt); jobs run in worker processes and are written in job order, so the files do not
depend on scheduling. A failed expert episode is retried with the next attempt's seed and
never stored.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from dill_cli.names import COLOUR_VIEW_TASKS
from dill_cli.config import CollectConfig, recorded_dict
from dill_cli.errors import ConfigError, DillError
from dill_cli.parallel import ordered_map
from dill_cli.sim.recording import EpisodeRecord
from dill_cli.sim.registry import cached_source, close_cached_sources

SPLITS = ("source", "confounded", "original", "colour_view", "suite_probe")
_SPLIT_IDS = {name: i for i, name in enumerate(SPLITS)}


@dataclass(frozen=True)
class Job:
    split: str
    source: str  # registry name, e.g. "suite/pick_red"
    task_pos: int
    episode: int
    azimuths: tuple[float, ...]
    camera_names: tuple[str, ...]
    elevation: float | None
    resolution: int
    base_seed: int
    max_retries: int
    render_backend: str = "cpu"  # ManiSkill rendering: "cpu" or "gpu" (resolve_sim_backend)
    #: the spatial suite's fixed training initial states, one per attempt (None: hashed seeds)
    fixed_seeds: tuple[int, ...] | None = None
    #: a suite source episode's random layout (the spatial suite's ``RandomLayout``; None: the task's own)
    layout: object = None


@dataclass
class JobResult:
    job: Job
    record: EpisodeRecord | None
    attempts: int
    seconds: float
    failed_seeds: list[int] = field(default_factory=list)


def episode_seed(base: int, split: str, task_pos: int, episode: int, attempt: int) -> int:
    """A 31-bit seed that depends on every coordinate of the episode and nothing else."""
    ss = np.random.SeedSequence([base, _SPLIT_IDS[split], task_pos, episode, attempt])
    return int(ss.generate_state(1)[0] & 0x7FFFFFFF)


def _view_rng(base: int, split: str, task_pos: int, episode: int) -> np.random.Generator:
    return np.random.default_rng([base, _SPLIT_IDS[split], task_pos, episode, 1_000_003])


def resolve_sim_backend(name: str) -> str:
    """``collect.sim_backend`` -> "cpu" or "gpu": auto is gpu when CUDA is available; gpu
    without CUDA is a ConfigError. What "gpu" moves to the GPU: docs/scaling.md (ManiSkill
    rendering only; physics and the motion planners stay on the CPU, one env per worker)."""
    if name not in ("auto", "cpu", "gpu"):
        raise ConfigError(f"bad value for 'collect.sim_backend': {name!r} (known: auto, cpu, gpu)")
    if name == "cpu":
        return "cpu"
    import torch

    if torch.cuda.is_available():
        return "gpu"
    if name == "gpu":
        raise ConfigError("collect.sim_backend=gpu: the gpu backend needs CUDA, and torch sees no CUDA device "
                          "here; use collect.sim_backend=cpu (or auto)")
    return "cpu"


def plan_jobs(cfg: CollectConfig, split: str) -> list[Job]:
    """Every episode job of ``split``, task-major (so a worker keeps one simulator scene)."""
    common = dict(resolution=cfg.resolution, base_seed=cfg.seed, max_retries=cfg.max_retries)
    backend = resolve_sim_backend(cfg.sim_backend)
    if backend != "cpu":
        common["render_backend"] = backend
    # the split's suite, resolved once and handed down (the task list and groups are the protocol's, kept
    # in one place): the colour-view split is always on the colour suite; jobs name their sources
    from dill_cli.sim.suites import get_suite

    suite = get_suite("colour" if split == "colour_view" else cfg.suite)
    jobs: list[Job] = []
    if split == "source":
        az = tuple(float(a) for a in cfg.source.azimuths)
        names = tuple(f"az{int(round(a)):03d}" for a in az)
        if len(set(names)) != len(names):
            raise DillError("collect.source.azimuths must be distinct whole degrees")
        for t, src in enumerate(cfg.source.tasks):
            for e in range(cfg.source.task_episodes.get(src, cfg.source.episodes_per_task)):
                jobs.append(Job(split, src, t, e, az, names, cfg.source.elevation, **common))
        jobs += _plan_suite_source(cfg, suite, az, names, common)
        from dill_cli.sim.robosuite.adapter import NUM_CAMERA_SLOTS  # MuJoCo scenes' offscreen camera slots

        mujoco = sorted({j.source for j in jobs if not j.source.startswith("maniskill/")})
        if mujoco and len(az) > NUM_CAMERA_SLOTS:
            raise ConfigError(f"collect.source.azimuths: {len(az)} cameras, but a robosuite scene ({mujoco[0]}) "
                              f"renders at most {NUM_CAMERA_SLOTS}; re-render more views with augment.views")
        return jobs
    if split == "colour_view":
        return _plan_colour_view(cfg, suite, common)
    if split == "suite_probe":
        return _plan_suite_probe(cfg, suite, common)
    chosen = cfg.confounded.tasks if split == "confounded" else cfg.original.tasks
    for task in suite.tasks:
        k = int(task.index)
        if chosen is not None and k not in chosen:
            continue
        if split == "confounded":
            lo, hi = cfg.confounded.left_range if suite.group_of(k) == "L" else cfg.confounded.right_range
            n = cfg.confounded.episodes_per_task
        else:
            n = cfg.original.episodes_per_task
        for e in range(n):
            if split == "confounded":
                azimuth = float(np.round(_view_rng(cfg.seed, split, k, e).uniform(lo, hi), 2))
            else:
                azimuth = float(cfg.original.azimuth)
            fixed = None
            if suite.fixed_initial_states:  # demos start from the task's fixed training initial states
                fixed = tuple(suite.train_seed(e, a) for a in range(cfg.max_retries + 1))
            jobs.append(Job(split, suite.source_name(k), k, e, (azimuth,), ("main",), None, **common, fixed_seeds=fixed))
    return jobs


def _plan_suite_source(cfg: CollectConfig, suite, az: tuple[float, ...], names: tuple[str, ...],
                       common: dict) -> list[Job]:
    """The source's suite part (the paper's MimicGen part): ``collect.source.suite_tasks`` of ``suite``
    (``collect.suite``'s), seen by the source cameras, from hashed initial states; refuses a task of the
    protocol (or of the colour-view one) named in ``source.tasks``; then ``source.suite_random_layouts`` episodes of each task from a
    random layout that keeps clear of the protocol tasks' places."""
    from dill_cli.sim.suites import get_suite

    src = cfg.source
    colour = get_suite("colour")  # the colour-view protocol runs in every study, whatever collect.suite is
    for protocol, where in (({suite.source_name(k) for k in cfg.protocol_tasks()},
                             "the protocol (collect.confounded.tasks / original.tasks)"),
                            ({colour.source_name(k) for ks in COLOUR_VIEW_TASKS.values() for k in ks},
                             "the colour-view protocol (collect.colour_view)")):
        named = sorted(protocol & set(src.tasks))
        if named:
            raise ConfigError(f"collect.source.tasks holds {', '.join(named)}, a task of {where}: the encoder's "
                              "source never sees them")
    n = src.suite_episodes_per_task if src.suite_episodes_per_task is not None else src.episodes_per_task
    jobs = [Job("source", suite.source_name(k), len(src.tasks) + i, e, az, names, src.elevation, **common)
            for i, k in enumerate(src.suite_tasks) for e in range(n)]
    if src.suite_random_layouts:  # after the fixed ones, with task positions (so seeds) of their own
        layout = suite.module.RandomLayout(float(src.suite_layout_spread), tuple(sorted(cfg.protocol_tasks())))
        first = len(src.tasks) + len(src.suite_tasks)
        jobs += [Job("source", suite.source_name(k), first + i, e, az, names, src.elevation, **common, layout=layout)
                 for i, k in enumerate(src.suite_tasks) for e in range(src.suite_random_layouts)]
    return jobs


def _plan_colour_view(cfg: CollectConfig, suite, common: dict) -> list[Job]:
    """The colour-view split's jobs: red tasks at left azimuths, blue tasks at right ones, task-major."""
    cv, jobs = cfg.colour_view, []
    side = {k: s for s, ks in COLOUR_VIEW_TASKS.items() for k in ks}
    for k in sorted(side):
        lo, hi = cv.left_range if side[k] == "left" else cv.right_range
        for e in range(cv.episodes_per_task):
            azimuth = float(np.round(_view_rng(cfg.seed, "colour_view", k, e).uniform(lo, hi), 2))
            jobs.append(Job("colour_view", suite.source_name(k), k, e, (azimuth,), ("main",), None, **common))
    return jobs


def _plan_suite_probe(cfg: CollectConfig, suite, common: dict) -> list[Job]:
    """The suite probe's jobs: each of the confounded split's tasks, every episode seen by a left and
    a right camera (azimuths drawn in the confounded split's two ranges). Initial states are hashed
    seeds (``fixed_seeds`` None), never the spatial suite's training or evaluation states."""
    c, jobs = cfg.confounded, []
    for task in suite.tasks:
        k = int(task.index)
        if c.tasks is not None and k not in c.tasks:
            continue
        for e in range(cfg.suite_probe.episodes_per_task):
            rng = _view_rng(cfg.seed, "suite_probe", k, e)
            views = tuple(float(np.round(rng.uniform(*r), 2)) for r in (c.left_range, c.right_range))
            jobs.append(Job("suite_probe", suite.source_name(k), k, e, views, ("left", "right"), None, **common))
    return jobs


# --- workers ---------------------------------------------------------------------------------

def run_job(job: Job) -> JobResult:
    """Generate one stored-quality episode, retrying failed expert runs with new seeds."""
    t0 = time.perf_counter()
    source = cached_source(job.source, job.render_backend)
    if hasattr(source, "layout"):  # a suite's source: this job's layout (a cached source keeps the last one's)
        source.layout = job.layout
    cameras = {n: source.camera_pose(a, elevation=job.elevation) for n, a in zip(job.camera_names, job.azimuths)}
    failed: list[int] = []
    for attempt in range(job.max_retries + 1):
        seed = (job.fixed_seeds[attempt] if job.fixed_seeds is not None
                else episode_seed(job.base_seed, job.split, job.task_pos, job.episode, attempt))
        rec = source.generate(seed, cameras, job.resolution)
        if rec.success:
            rec.task_id = job.source  # one naming scheme across simulators: <family>/<task>
            rec.attrs.update(split=job.split, source=job.source, attempt=attempt, episode=job.episode)
            return JobResult(job, rec, attempt + 1, time.perf_counter() - t0, failed)
        failed.append(seed)
    return JobResult(job, None, job.max_retries + 1, time.perf_counter() - t0, failed)


# --- the stage ---------------------------------------------------------------------------------

@dataclass
class SplitSummary:
    split: str
    path: str
    episodes: int
    attempts: int
    frames: int
    bytes: int
    seconds: float
    per_task: dict[str, dict] = field(default_factory=dict)

    @property
    def expert_success_rate(self) -> float:
        return self.episodes / self.attempts if self.attempts else 0.0

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("split", "path", "episodes", "attempts", "frames", "bytes", "seconds")}
        d["expert_success_rate"] = self.expert_success_rate
        return d


def collect_split(cfg: CollectConfig, split: str, progress=None) -> SplitSummary:
    """Write ``<out_dir>/<split>.h5``; the previous file stays intact until the new one is complete."""
    from dill_cli.atomic import check_writable, output_lock
    from dill_cli.data.store import EpisodeWriter
    from dill_cli.sim.registry import check_source

    path = Path(cfg.out_dir) / f"{split}.h5"
    # before any simulator starts: a second writer of this store, or a full or read-only disk, stops here
    with output_lock(path):
        check_writable(path.parent)
        jobs = plan_jobs(cfg, split)
        for name in sorted({j.source for j in jobs}):
            check_source(name)
        # the CPU path records the collect parameters as it always did; a GPU-rendered store says so
        # (recorded_dict: a section added later is recorded only when it differs from its default, so
        # the stores of the splits collected before it keep their bytes)
        recorded = {k: v for k, v in recorded_dict(cfg).items() if k != "sim_backend"}
        meta = {"split": split, "collect": recorded}
        if any(j.render_backend != "cpu" for j in jobs):
            meta["render_backend"] = "gpu"
        task_id = progress.add_task(f"{split}", total=len(jobs)) if progress else None
        t0 = time.perf_counter()
        summary = SplitSummary(split, str(path), 0, 0, 0, 0, 0.0)
        with EpisodeWriter(path, meta) as writer:
            for res in ordered_map(run_job, jobs, cfg.workers, on_exit=close_cached_sources):
                task_stats = summary.per_task.setdefault(res.job.source, {"episodes": 0, "attempts": 0})
                task_stats["attempts"] += res.attempts
                summary.attempts += res.attempts
                if res.record is None:
                    raise DillError(f"{res.job.source}: the expert failed {res.attempts} attempts in a row "
                                    f"(seeds {res.failed_seeds}); raise collect.max_retries or check the task")
                writer.append(res.record)
                task_stats["episodes"] += 1
                summary.episodes += 1
                summary.frames += res.record.num_steps * len(res.record.cameras)
                if progress:
                    rate = summary.episodes / summary.attempts
                    progress.update(task_id, advance=1, description=f"{split}  expert success {rate:.0%}")
        summary.seconds = time.perf_counter() - t0
        summary.bytes = path.stat().st_size
        for stats in summary.per_task.values():
            stats["expert_success_rate"] = stats["episodes"] / stats["attempts"]
        return summary


def run_collect(cfg: CollectConfig, splits: Iterable[str] = SPLITS, progress=None,
                reports_dir: str | Path = "reports/collect") -> list[SplitSummary]:
    """Collect the named splits; write a metrics JSON per split under ``reports_dir``."""
    from dill_cli.atomic import write_text_atomic

    splits = list(splits)
    for s in splits:
        if s not in SPLITS:
            raise DillError(f"unknown split '{s}' (known: {', '.join(SPLITS)})")
    summaries = []
    for split in splits:
        summary = collect_split(cfg, split, progress)
        # Headline numbers as DVC metrics; the per-task breakdown beside them.
        write_text_atomic(Path(reports_dir) / f"{split}.json", json.dumps(summary.to_dict(), indent=2) + "\n")
        write_text_atomic(Path(reports_dir) / f"{split}_tasks.json", json.dumps(summary.per_task, indent=2) + "\n")
        summaries.append(summary)
    return summaries
