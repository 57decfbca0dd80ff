"""One closed-loop evaluation episode, run in a worker process.

Each worker keeps one suite scene (building it costs seconds; switching task, camera,
lights and textures costs milliseconds) and one controller per policy. An episode ends on
the commanded task's success or after ``max_steps`` control steps, never on another
task's predicate (a slow pick passes through a point on its way down); what it did is
decided from the whole episode by the suite's detector (:class:`~dill_cli.sim.outcome.EpisodeOutcome`).
The evaluation runs :func:`run_episode_recorded`, which records a ``ws://`` or ``py:`` policy's
failure as the episode's ``error`` (:mod:`~dill_cli.eval.external`).

**Only the work someone reads.** The camera is rendered at a step only when the controller
re-plans there (:meth:`~dill_cli.interface.RecedingHorizon.needs_observation`; a trained policy
replays its chunk for ``replan_every`` steps) and reads frames at all (the scripted policies
read privileged state only), or when the episode is recorded (videos need every frame); it is
rendered without the segmentation pass, which no policy reads. The noise perturbation of a
frame depends only on its step index, so a skipped frame changes nothing. The physics runs
through the adapter's fast control step (:mod:`dill_cli.sim.robosuite.control`, bit-identical
to robosuite's ``env.step``). ``run_episode(job, reference=True)`` is the evaluator as it was —
every step rendered with segmentation and handed to the controller, robosuite's own
``env.step`` — the same results, for tests and ``benchmarks/bench_eval.py``.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from dill_cli.errors import DillError
from dill_cli.eval.perturbations import Perturbation, apply_noise
from dill_cli.eval.policies import close_policies, controller_for
from dill_cli.eval.protocols import EpisodePlan
from dill_cli.eval.spec import EXTERNAL, PolicySpec
from dill_cli.interface import Frame, Observation
from dill_cli.sim.base import CameraPose
from dill_cli.sim.outcome import EpisodeOutcome
from dill_cli.sim.suites import get_suite

#: the one camera of an evaluation episode (the name the suite's datasets use)
CAMERA = "main"


@dataclass(frozen=True)
class EpisodeJob:
    plan: EpisodePlan
    policy: PolicySpec
    max_steps: int
    record: bool  # keep the frames the policy saw (for videos)


@dataclass
class EpisodeResult:
    plan: EpisodePlan
    executed: int | None  # the task completed (None: none)
    steps: int
    seconds: float
    frames: np.ndarray | None = None  # (steps + 1, H, W, 3) uint8 when recorded: every observation and the end state
    chunk_seconds: tuple[float, ...] = ()  # wall time of each predict_chunk (inference latency, one thread)
    outcome: EpisodeOutcome | None = None  # what the episode did, from the whole episode (None: executed only)
    error: str | None = None  # why the episode failed (ws:// and py: policies, run_episode_recorded); None: it ran

    def __post_init__(self) -> None:
        if self.outcome is None:
            self.outcome = EpisodeOutcome(self.executed, self.executed, "completed" if self.executed is not None else "none")

    @property
    def success(self) -> bool:
        return self.executed == self.plan.task


_SCENES: dict[str, object] = {}  # this process's scene, per suite


def _scene(suite: str, camera: CameraPose, resolution: int):
    if suite not in _SCENES:
        for other in list(_SCENES):  # one live scene per worker
            _SCENES.pop(other).close()
        _SCENES[suite] = get_suite(suite).make_env(0, resolution=resolution, cameras={CAMERA: camera})
    env = _SCENES[suite]
    env.configure_cameras({CAMERA: camera}, resolution)
    return env


@functools.lru_cache(maxsize=64)
def _texture(seed: int, region: str, texture_id: int, size: int) -> np.ndarray:
    from dill_cli.transforms.textures import make_texture

    return make_texture(seed, region, texture_id, size)


def _observe(env, perturbation: Perturbation, step: int, azimuth: np.ndarray, render: bool = True,
             segmentation: bool = True) -> Observation:
    """The policy's observation: the (noisy) camera frame (none: not ``render``), and the view azimuth
    for the view-follower."""
    obs = env.observe(None if render else (), segmentation)
    if render and perturbation.noise is not None:
        frame = obs.frames[CAMERA]
        obs.frames[CAMERA] = Frame(rgb=apply_noise(frame.rgb, perturbation.noise, step), seg=frame.seg)
    obs.privileged["camera_azimuth"] = azimuth
    return obs


def run_episode(job: EpisodeJob, reference: bool = False) -> EpisodeResult:
    """Run one planned episode with the job's policy and report what it executed. ``reference``:
    render and observe every step, step through robosuite's own ``env.step`` (module docstring)."""
    t0 = time.perf_counter()
    plan, pert = job.plan, job.plan.perturbation
    env = _scene(plan.suite, plan.camera, job.policy.resolution)
    env.set_task(plan.task)
    env.set_lighting(pert.lighting)  # None restores the model's own lights and textures
    env.set_region_textures({r: _texture(pert.texture_seed, r, i, pert.texture_size) for r, i in pert.textures})
    controller = controller_for(job.policy)
    controller.reset()
    if not reference:
        return _run(job, env, controller, t0)
    fast = getattr(env, "use_fast_control", None)  # robosuite's own env.step for the reference
    if fast is not None:
        fast(False)
    try:
        return _run(job, env, controller, t0, reference=True)
    finally:
        if fast is not None:
            fast(True)


def _run(job: EpisodeJob, env, controller, t0: float, reference: bool = False) -> EpisodeResult:
    plan, pert = job.plan, job.plan.perturbation
    env.reset(plan.seed)
    azimuth = np.array([plan.camera.azimuth])
    render = reference or job.record or controller.reads_frames
    frames, steps = [], 0
    for step in range(job.max_steps):
        obs = None
        if reference or job.record or controller.needs_observation():
            obs = _observe(env, pert, step, azimuth, render, segmentation=reference)
        if job.record:
            frames.append(obs.frames[CAMERA].rgb)
        try:
            env.step(controller.act(obs, env.instruction))
        except ValueError as e:  # a chunk of the wrong shape, NaN actions: the policy's fault
            raise DillError(f"{plan.protocol} {plan.condition} episode {plan.episode}: {e}") from None
        steps += 1
        if env.success():
            break
    if job.record:
        frames.append(_observe(env, pert, steps, azimuth, segmentation=reference).frames[CAMERA].rgb)
    outcome = env.outcome()
    return EpisodeResult(plan, outcome.executed, steps, time.perf_counter() - t0,
                         np.stack(frames) if job.record else None, tuple(controller.chunk_seconds), outcome)


def _message(e: BaseException) -> str:
    lines = str(e).strip().splitlines()
    text = lines[0] if lines else ""
    return (text if isinstance(e, DillError) else f"{type(e).__name__}: {text}" if text else type(e).__name__)[:300]


def run_episode_recorded(job: EpisodeJob) -> EpisodeResult:
    """:func:`run_episode`; for ``ws://`` and ``py:`` policies a failure of the
    episode (no answer in time, a dropped connection, NaN or a wrong shape, an exception in the
    plug-in) becomes a result with ``error`` set instead of stopping the evaluation."""
    if job.policy.kind not in EXTERNAL:
        return run_episode(job)
    t0 = time.perf_counter()
    try:
        return run_episode(job)
    except Exception as e:
        try:
            chunks = len(controller_for(job.policy).chunk_seconds)
        except Exception:  # the policy cannot even be built in this worker
            chunks = 0
        return EpisodeResult(job.plan, None, 0, time.perf_counter() - t0, None, (),
                             error=f"after {chunks} chunk{'s' if chunks != 1 else ''}: {_message(e)}")


def close_worker() -> None:
    """Free this process's scene and policies."""
    for name in list(_SCENES):
        _SCENES.pop(name).close()
    close_policies()
