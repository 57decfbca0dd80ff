"""Evaluation episodes/s: the evaluator against its reference (today's main), in one run.

    python benchmarks/bench_eval.py [--suites spatial colour] [--episodes 6] [--policy fresh|expert|PATH]

For each suite it plans the shortcut protocol's episodes (``evaluate`` params of ``--params``,
default ``params.yaml``), takes ``--episodes`` of them spread over the conditions, and runs
every one twice in this process, interleaved (old, new, new, old, ...: the machine's load
drifts): the **old** way, ``run_episode(job, reference=True)`` — the loop of main before this
change, which renders the camera (RGB and segmentation) at every control step, hands each
observation to the controller and steps through robosuite's own ``env.step`` — and the **new**
way, ``run_episode(job)``, which renders only where the controller re-plans and reads frames,
without the segmentation pass, and steps through the bit-identical fast control step
(:mod:`dill_cli.sim.robosuite.control`). It checks that both give the same executed task,
outcome, step count, chunk count and final simulator state (bit for bit) for every episode,
then prints episodes/s of both and the new/old ratio (wall time and process CPU time), and
where each one's time goes per control step: physics (the adapter's ``step``: control,
MuJoCo, the task detector), render (``render``), policy inference (``predict_chunk``) and
overhead (the rest: observations, noise, the controller, reset, scene set-up).

``--policy fresh`` (the default) builds a random-weight policy with the ``policy`` architecture
of ``--params`` at its image size and ``finetune.replan_every`` (a policy that fails and runs
to the step limit, as most episodes of an incompetent policy do); ``expert`` is the scripted
expert; a path is a trained ``policy.pt`` (for one suite: the one it was trained on).
Timings on a shared machine are noisy; the ratio of interleaved runs is the number to read.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from dill_cli.config import load_section  # noqa: E402
from dill_cli.eval import rollout  # noqa: E402
from dill_cli.eval.evaluate import max_steps_for  # noqa: E402
from dill_cli.eval.policies import close_policies, controller_for, resolve_policy  # noqa: E402
from dill_cli.eval.protocols import plan_episodes  # noqa: E402
from dill_cli.eval.rollout import EpisodeJob, run_episode  # noqa: E402

PARTS = ("physics", "render", "inference")


def fresh_policy(params: Path, suite: str, out: Path) -> Path:
    """A random-weight policy of ``params``' architecture for ``suite``'s instructions, saved as training saves it."""
    import torch

    from dill_cli.config import to_dict
    from dill_cli.data.action_stats import ActionStats
    from dill_cli.inference import save_policy
    from dill_cli.models.policy import PolicyConfig, build_policy
    from dill_cli.models.tokenizer import Tokenizer
    from dill_cli.sim.suites import get_suite

    torch.manual_seed(0)
    model_cfg = load_section("policy", params)
    resolution = int(load_section("collect", params).resolution)
    replan = int(load_section("finetune", params).replan_every)
    tok = Tokenizer.build([t.instruction for t in get_suite(suite).tasks], max_len=model_cfg.max_text_len)
    # the policy section is the model's own config class on newer branches; build one where it is not
    arch = model_cfg if isinstance(model_cfg, PolicyConfig) else PolicyConfig(**to_dict(model_cfg))
    model = build_policy(arch, tok.vocab_size)
    stats = ActionStats.from_actions(np.random.default_rng(0).normal(size=(64, 7)) * 0.03)
    save_policy(out, model, tok, stats, variant="bench", stage="finetune", split="confounded", resolution=resolution,
                replan_every=replan)
    return out


class Clock:
    """Wall and CPU seconds spent in wrapped methods, per part."""

    def __init__(self):
        self.wall, self.cpu = defaultdict(float), defaultdict(float)

    def wrap(self, obj, name: str, part: str):
        """Time ``obj.name`` as ``part``; returns the function that undoes it."""
        inner, own = getattr(obj, name), name in vars(obj)

        def timed(*args, **kwargs):
            w, c = time.perf_counter(), time.process_time()
            try:
                return inner(*args, **kwargs)
            finally:
                self.wall[part] += time.perf_counter() - w
                self.cpu[part] += time.process_time() - c

        setattr(obj, name, timed)
        return lambda: setattr(obj, name, inner) if own else delattr(obj, name)


def run_one(job: EpisodeJob, reference: bool, clock: Clock, totals: dict):
    w, c = time.perf_counter(), time.process_time()
    result = run_episode(job, reference=reference)
    totals["wall"] += time.perf_counter() - w
    totals["cpu"] += time.process_time() - c
    env = rollout._SCENES[job.plan.suite]
    return result, env.get_state()


def bench_suite(suite: str, policy: str, params: Path, episodes: int, sets: list[str]) -> dict:
    cfg = load_section("evaluate", params, [f"evaluate.suite={suite}", f"collect.suite={suite}", *sets])
    spec, info = resolve_policy(policy, cfg, "shortcut")
    plans = plan_episodes("shortcut", cfg)
    stride = max(1, len(plans) // episodes)
    jobs = [EpisodeJob(p, spec, max_steps_for(cfg, p.task, p.suite), False) for p in plans[::stride][:episodes]]
    run_episode(jobs[0])  # build the scene and the policy, warm every cache
    env, controller = rollout._SCENES[suite], controller_for(spec)
    clocks = {"old": Clock(), "new": Clock()}
    totals = {"old": defaultdict(float), "new": defaultdict(float)}
    steps = {"old": 0, "new": 0}
    mismatches = []
    for i, job in enumerate(jobs):
        results = {}
        for mode in (("old", "new") if i % 2 == 0 else ("new", "old")):
            clock = clocks[mode]
            undo = [clock.wrap(env, "step", "physics"), clock.wrap(env, "render", "render"),
                    clock.wrap(controller.policy, "predict_chunk", "inference")]
            try:
                results[mode] = run_one(job, mode == "old", clock, totals[mode])
            finally:
                for u in undo:
                    u()
            steps[mode] += results[mode][0].steps
        (a, sa), (b, sb) = results["old"], results["new"]
        same = (a.executed == b.executed and a.outcome == b.outcome and a.steps == b.steps
                and len(a.chunk_seconds) == len(b.chunk_seconds) and np.array_equal(sa, sb))
        if not same:
            mismatches.append(job.plan.episode)
        print(f"  {suite} {job.plan.condition:10s} ep {job.plan.episode:3d} task {job.plan.task}: "
              f"{a.steps:3d} steps, executed {a.executed}, stage {a.outcome.stage:10s} "
              f"old {a.seconds:6.2f} s  new {b.seconds:6.2f} s  {'identical' if same else 'DIFFERENT'}", flush=True)
    return dict(suite=suite, policy=info, episodes=len(jobs), steps=steps, totals=totals, clocks=clocks,
                mismatches=mismatches)


def report(r: dict) -> None:
    n, steps = r["episodes"], r["steps"]["old"]
    pol = r["policy"]
    desc = pol.get("path") or pol["kind"]
    if pol["kind"] == "checkpoint":
        desc += f" (replan_every {pol['replan_every']}, {pol['resolution']} px)"
    print(f"\n{r['suite']} suite, policy {desc}: {n} episodes, {steps} control steps "
          f"({steps / n:.1f} per episode), results {'IDENTICAL' if not r['mismatches'] else 'DIFFER: ' + str(r['mismatches'])}")
    for clock_kind in ("wall", "cpu"):
        t_old, t_new = r["totals"]["old"][clock_kind], r["totals"]["new"][clock_kind]
        print(f"  {clock_kind:4s}: old {n / t_old:6.3f} episodes/s ({t_old / n:5.2f} s/episode), "
              f"new {n / t_new:6.3f} episodes/s ({t_new / n:5.2f} s/episode); new/old ratio {t_old / t_new:4.2f}x")
    for clock_kind in ("wall", "cpu"):
        print(f"  split per control step ({clock_kind}, ms):  " + "  ".join(f"{p:>9s}" for p in (*PARTS, "overhead", "total")))
        for mode in ("old", "new"):
            parts = getattr(r["clocks"][mode], clock_kind)
            total = r["totals"][mode][clock_kind]
            vals = [parts[p] for p in PARTS] + [total - sum(parts[p] for p in PARTS), total]
            print(f"    {mode}{'':35s}" + "  ".join(f"{1000 * v / steps:9.2f}" for v in vals))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suites", nargs="+", default=["spatial", "colour"], choices=["spatial", "colour"])
    ap.add_argument("--episodes", type=int, default=6, help="episodes per suite (each run both ways)")
    ap.add_argument("--policy", default="fresh", help="fresh (random weights, default), expert, or a policy.pt")
    ap.add_argument("--params", type=Path, default=REPO / "params.yaml")
    ap.add_argument("--set", action="append", default=[], dest="sets", help="extra key=value overrides")
    args = ap.parse_args(argv)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for suite in args.suites:
            policy = args.policy
            if policy == "fresh":
                policy = str(fresh_policy(args.params, suite, Path(tmp) / f"{suite}_policy.pt"))
            results.append(bench_suite(suite, policy, args.params, args.episodes, args.sets))
            close_policies()
    rollout.close_worker()
    for r in results:
        report(r)
    bad = [r["suite"] for r in results if r["mismatches"]]
    if bad:
        print(f"\nFAILED: old and new results differ on {', '.join(bad)}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
