"""The evaluator skips work nobody reads (renders between re-plans, the segmentation pass, robosuite's
per-substep plumbing) and gives the same episodes as rendering and observing every step."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from conftest import SMOKE, save_tiny_policy
from dill_cli.config import load_section
from dill_cli.interface import ACTION_DIM, Observation, RecedingHorizon


class _Chunks:
    """A ChunkPolicy that returns chunks of 3 and counts what it saw."""

    def __init__(self):
        self.seen = []

    def reset(self):
        self.seen = []

    def predict_chunk(self, observation, instruction):
        self.seen.append(observation)
        return np.full((3, ACTION_DIM), float(len(self.seen)), np.float32)


def test_receding_horizon_says_when_it_reads_an_observation():
    policy = _Chunks()
    ctl = RecedingHorizon(policy, replan_every=2)
    ctl.reset()
    obs = Observation({}, np.zeros(15, np.float32))
    pattern, actions = [], []
    for _ in range(7):
        pattern.append(ctl.needs_observation())
        actions.append(ctl.act(obs if pattern[-1] else None, "pick up the red cube")[0])
    assert pattern == [True, False, True, False, True, False, True]
    assert actions == [1, 1, 2, 2, 3, 3, 4] and len(policy.seen) == 4 and all(o is obs for o in policy.seen)
    assert ctl.act(None, "pick up the red cube")[0] == 4  # the 8th action replays ...
    with pytest.raises(TypeError, match="needs an observation"):
        ctl.act(None, "pick up the red cube")  # ... the 9th re-plans
    ctl.reset()
    assert ctl.needs_observation() and ctl.reads_frames  # a policy that says nothing reads frames


def test_scripted_policies_read_no_frames():
    from dill_cli.eval.calibration import Hesitator, ViewFollower
    from dill_cli.sim.suites import get_suite

    for policy in (get_suite("colour").make_expert(), get_suite("spatial").make_expert(), Hesitator(),
                   ViewFollower([10, 25], [55, 70], "spatial")):
        assert not RecedingHorizon(policy, 1).reads_frames, type(policy).__name__


# --- closed loop: the evaluator against its reference -------------------------------------------------

@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    return str(save_tiny_policy(tmp_path_factory.mktemp("tiny") / "policy.pt", action_scale=0.05))


@pytest.fixture(scope="module")
def worker():
    from dill_cli.eval import rollout

    yield rollout
    rollout.close_worker()


def _jobs(policy: str, protocol: str, overrides=(), condition=None, max_steps=None, record=False, count=1):
    from dill_cli.eval.evaluate import max_steps_for
    from dill_cli.eval.policies import resolve_policy
    from dill_cli.eval.protocols import plan_episodes
    from dill_cli.eval.rollout import EpisodeJob

    cfg = load_section("evaluate", SMOKE, list(overrides))
    spec, _ = resolve_policy(policy, cfg, protocol)
    plans = [p for p in plan_episodes(protocol, cfg) if condition is None or p.condition == condition][:count]
    return [EpisodeJob(p, spec, max_steps or max_steps_for(cfg, p.task, p.suite), record) for p in plans]


def _run(worker, job, reference: bool):
    """(result, final simulator state, number of render calls)."""
    from dill_cli.eval.rollout import run_episode

    env = worker._scene(job.plan.suite, job.plan.camera, job.policy.resolution)  # the worker's scene
    calls = []
    render = env.render
    env.render = lambda *a, **k: (calls.append(k.get("segmentation", a[1] if len(a) > 1 else True)), render(*a, **k))[1]
    try:
        result = run_episode(job, reference=reference)
    finally:
        del env.render
    return result, env.get_state(), calls


def _same(a, b) -> None:
    (ra, sa, _), (rb, sb, _) = a, b
    assert (ra.executed, ra.outcome, ra.steps) == (rb.executed, rb.outcome, rb.steps)
    assert len(ra.chunk_seconds) == len(rb.chunk_seconds)
    assert sa.tobytes() == sb.tobytes()  # the same physics, bit for bit, to the last step


@pytest.mark.sim
@pytest.mark.parametrize("protocol, condition", [("shortcut", "in_dist"), ("shortcut", "counter_ood"),
                                                 ("robustness", "noise_1")])
def test_checkpoint_episodes_equal_rendering_every_step(worker, tiny_checkpoint, one_torch_thread,
                                                        protocol, condition):
    """A trained policy (replan_every 4) sees a frame every 4th step only, rendered without the
    segmentation pass; actions, physics and outcome are those of rendering every step (the noise
    condition's frames depend on the step index)."""
    (job,) = _jobs(tiny_checkpoint, protocol, condition=condition, max_steps=22)
    old, new = _run(worker, job, reference=True), _run(worker, job, reference=False)
    _same(old, new)
    assert old[0].steps == 22 and len(new[0].chunk_seconds) == 6  # steps 0, 4, ..., 20 re-plan
    assert old[2] == [True] * 22  # the reference renders every step, with segmentation
    assert new[2] == [False] * 6  # the evaluator: one RGB-only frame per chunk


@pytest.mark.sim
@pytest.mark.parametrize("suite", ["colour", "spatial"])
def test_expert_episodes_equal_rendering_every_step_and_render_nothing(worker, suite):
    (job,) = _jobs("expert", "shortcut", [f"evaluate.suite={suite}"])
    old, new = _run(worker, job, reference=True), _run(worker, job, reference=False)
    _same(old, new)
    assert new[0].success and new[0].steps < job.max_steps  # succeeded and stopped there, both ways
    assert len(old[2]) == old[0].steps and new[2] == []  # the expert reads privileged state only


@pytest.mark.sim
@pytest.mark.parametrize("policy", ["checkpoint", "expert"])
def test_recording_keeps_every_frame(worker, tiny_checkpoint, one_torch_thread, policy):
    (job,) = _jobs(tiny_checkpoint if policy == "checkpoint" else "expert", "robustness", condition="noise_1",
                   max_steps=14, record=True)
    old, new = _run(worker, job, reference=True), _run(worker, job, reference=False)
    _same(old, new)
    frames = new[0].frames
    size = job.policy.resolution
    assert frames.shape == (new[0].steps + 1, size, size, 3)
    np.testing.assert_array_equal(frames, old[0].frames)  # every observation and the end state, same pixels
    assert len(new[2]) == new[0].steps + 1
