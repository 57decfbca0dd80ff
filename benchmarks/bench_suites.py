"""The benchmark suites side by side: expert success per task, and step / render cost.

    python benchmarks/bench_suites.py [--seeds 20] [--resolution 64] [--episodes 2]

Prints the scripted experts' success per task without rendering: the spatial suite over
``--seeds`` training and as many evaluation initial states (issue bar: >= 95 % per task),
the colour suite and robosuite's Lift and Stack over ``--seeds`` seeds from 1000. Then,
for each suite, the cost of one control step's physics and of one rendered frame of the
evaluation camera, measured on the same expert episodes in this one run, and the
spatial / colour ratios.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from dill_cli.interface import Observation, RecedingHorizon
from dill_cli.sim.experts import SuiteExpert
from dill_cli.sim.robosuite import tasks as robosuite_tasks
from dill_cli.sim.suites import get_suite, spatial


def run_expert_episode(env, expert, seed: int, max_steps: int) -> tuple[bool, int]:
    """Roll ``expert`` out in an adapter without rendering, until success; (success, steps taken)."""
    ctl = RecedingHorizon(expert, replan_every=1)
    ctl.reset()
    env.reset(seed)
    for t in range(max_steps):
        env.step(ctl.act(Observation(frames={}, proprio=env.proprio(), privileged=env.privileged()), env.instruction))
        if env.success():
            return True, t + 1
    return False, max_steps


def _row(name: str, runs: list[tuple[bool, int]], seconds: float) -> dict:
    return dict(task=name, success=float(np.mean([ok for ok, _ in runs])), n=len(runs),
                mean_steps=float(np.mean([n for _, n in runs])), sec_per_episode=seconds / len(runs))


def suite_expert_rows(name: str, seeds) -> list[dict]:
    """Expert success per task of suite ``name`` over ``seeds``."""
    suite = get_suite(name)
    env, rows = suite.make_env(0, cameras={}), []
    try:
        for task in suite.tasks:
            env.set_task(task.index)
            t0 = time.time()
            runs = [run_expert_episode(env, suite.make_expert(), s, suite.module.MAX_STEPS[task.verb]) for s in seeds]
            rows.append(_row(task.name, runs, time.time() - t0))
    finally:
        env.close()
    return rows


def robosuite_rows(seeds) -> list[dict]:
    rows = []
    for name in robosuite_tasks.TASKS:
        env = robosuite_tasks.make_adapter(name, cameras={})
        try:
            t0 = time.time()
            runs = [run_expert_episode(env, SuiteExpert(), s, robosuite_tasks.MAX_STEPS[name]) for s in seeds]
            rows.append(_row(name, runs, time.time() - t0))
        finally:
            env.close()
    return rows


def expert_tables(seeds: int) -> None:
    print(f"expert success per task, no rendering ({seeds} seeds each)")
    print(f"{'task':16s} {'train':>6s} {'eval':>6s} {'steps':>6s} {'s/ep':>6s}   spatial suite: training / evaluation states")
    train = suite_expert_rows("spatial", spatial.TRAIN_SEEDS[:seeds])
    evals = suite_expert_rows("spatial", spatial.EVAL_SEEDS[:seeds])
    for a, b in zip(train, evals):
        print(f"{a['task']:16s} {a['success']:6.2f} {b['success']:6.2f} {a['mean_steps']:6.1f} {a['sec_per_episode']:6.2f}")
    print(f"lowest spatial per-task success: {min(r['success'] for r in train + evals):.2f}")
    print(f"{'task':16s} {'succ.':>6s} {'':>6s} {'steps':>6s} {'s/ep':>6s}   colour suite, Lift, Stack (seeds from 1000)")
    for r in suite_expert_rows("colour", range(1000, 1000 + seeds)) + robosuite_rows(range(1000, 1000 + seeds)):
        print(f"{r['task']:16s} {r['success']:6.2f} {'':>6s} {r['mean_steps']:6.1f} {r['sec_per_episode']:6.2f}")


def step_and_render_cost(name: str, resolution: int, episodes: int) -> dict:
    """Mean seconds per physics step and per rendered frame over ``episodes`` expert episodes per task."""
    suite = get_suite(name)
    env = suite.make_env(0, resolution=resolution, cameras={"main": suite.camera(40.0)})
    physics, render, steps = 0.0, 0.0, 0
    try:
        for task in suite.tasks:
            env.set_task(task.index)
            for e in range(episodes):
                seed = spatial.EVAL_SEEDS[e] if name == "spatial" else 1000 + e
                ctl = RecedingHorizon(suite.make_expert(), 1)
                ctl.reset()
                env.reset(seed)
                for _ in range(80):
                    t0 = time.perf_counter()
                    env.render()
                    t1 = time.perf_counter()
                    action = ctl.act(Observation({}, env.proprio(), env.privileged()), env.instruction)
                    t2 = time.perf_counter()
                    env.step(action)
                    t3 = time.perf_counter()
                    render += t1 - t0
                    physics += t3 - t2
                    steps += 1
                    if env.success():
                        break
    finally:
        env.close()
    return {"suite": name, "steps": steps, "physics_ms": 1000 * physics / steps, "render_ms": 1000 * render / steps,
            "steps_per_episode": steps / (episodes * len(suite.tasks))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--episodes", type=int, default=2, help="expert episodes per task for the cost measurement")
    ap.add_argument("--skip-experts", action="store_true")
    args = ap.parse_args()
    if not args.skip_experts:
        expert_tables(args.seeds)
    rows = [step_and_render_cost(n, args.resolution, args.episodes) for n in ("colour", "spatial")]
    print(f"\nper control step at {args.resolution}x{args.resolution}, one camera (expert episodes, this run):")
    print(f"{'suite':8s} {'physics ms':>11s} {'render ms':>10s} {'steps/episode':>14s}")
    for r in rows:
        print(f"{r['suite']:8s} {r['physics_ms']:11.1f} {r['render_ms']:10.1f} {r['steps_per_episode']:14.1f}")
    c, s = rows
    print(f"spatial / colour: physics x{s['physics_ms'] / c['physics_ms']:.2f}, render x{s['render_ms'] / c['render_ms']:.2f}, "
          f"episode length x{s['steps_per_episode'] / c['steps_per_episode']:.2f}")


if __name__ == "__main__":
    main()
