"""Cost of DILL against plain behaviour cloning (paper Table 7), from one run, side by side.

Tunes ``base`` and ``dill`` on the same downstream split with the default ``finetune``
params, each in its own fresh process with an empty target cache (so DILL pays for
running the frozen encoder over the split, as a user tuning it for the first time
would), then times the inference of both finetuned policies on the same observations.
Prints the three ratios DILL / base against the goals:

    downstream tuning wall time <= 1.15   (paper: 1.42)
    peak memory (max RSS)        <= 1.10   (paper: 22.4 / 20.9 GB = 1.07)
    inference latency per chunk  <= 1.05   (paper: 70.2 / 69.9 ms = 1.004)

    python benchmarks/bench_policy_cost.py [--split confounded] [--steps N] [--data data] [--json reports/costs.json]

``--json PATH`` also writes the measurements (per-variant wall time and peak RSS, latencies,
ratios) to PATH, where ``dill report`` reads them for its costs table.

Needs ``dill collect`` and ``dill pretrain-encoder`` outputs in ``--data``. Policies start
from scratch (``finetune.init=scratch``): the cost of a step does not depend on the init.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GOALS = {"tuning_wall_time": 1.15, "peak_memory": 1.10, "inference_latency": 1.05}


def _child(variant: str, split: str, out: str, params: str, sets: list[str]) -> None:
    """Tune one variant in this process and print its wall time and peak RSS as JSON."""
    t0 = time.perf_counter()
    from dill_cli.config import load_section
    from dill_cli.train.policy import run_finetune

    cfg = load_section("finetune", params, sets)
    model_cfg = load_section("policy", params, sets)
    m = run_finetune(cfg, model_cfg, variant, split)
    wall = time.perf_counter() - t0
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB
    print(json.dumps({"wall_s": wall, "peak_rss_mb": rss_mb, "train_s": m["train_seconds"],
                      "target_s": m["target_seconds"], "s_per_step": m["seconds_per_step"], "terms": m["terms"]}))


def _latency(paths: dict[str, Path], store_path: Path, reps: int, threads: int) -> dict[str, float]:
    """Median ms per ``predict_chunk`` of each policy, interleaved over the same observations."""
    import numpy as np
    import torch

    from dill_cli.data.store import EpisodeStore
    from dill_cli.interface import Frame, Observation
    from dill_cli.inference import load_policy

    torch.set_num_threads(threads)
    policies = {v: load_policy(p) for v, p in paths.items()}
    obs = []
    with EpisodeStore(store_path) as store:
        for e in range(min(8, len(store))):
            info = store.infos[e]
            rgb, seg = store.frames(e, info.cameras[0], 0, 1)
            proprio = store.arrays(e)[1][0]
            obs.append((Observation({info.cameras[0]: Frame(rgb[0], seg[0])}, proprio.astype(np.float32)),
                        info.instruction))
    times: dict[str, list[float]] = {v: [] for v in policies}
    for v, p in policies.items():  # warm-up
        for o, text in obs:
            p.predict_chunk(o, text)
    for r in range(reps):
        order = list(policies) if r % 2 == 0 else list(policies)[::-1]
        for v in order:
            o, text = obs[r % len(obs)]
            t0 = time.perf_counter()
            policies[v].predict_chunk(o, text)
            times[v].append((time.perf_counter() - t0) * 1e3)
    return {v: statistics.median(t) for v, t in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="confounded")
    ap.add_argument("--data", default="data")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--steps", type=int, default=None, help="finetune steps (default: params)")
    ap.add_argument("--reps", type=int, default=400, help="inference repetitions per policy")
    ap.add_argument("--repeats", type=int, default=2, help="tuning runs per variant, in ABBA order (medians)")
    ap.add_argument("--latency-threads", type=int, default=1, help="torch threads for inference (eval workers use 1)")
    ap.add_argument("--json", default=None, metavar="PATH",
                    help="also write the measurements as JSON (dill report reads reports/costs.json)")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="dill-cost-") as tmp:
        out = args.out or tmp
        sets = [f"finetune.{k}={v}" for k, v in (("data_dir", args.data), ("encoder", f"{args.data}/encoder/encoder.pt"),
                                                 ("out_dir", f"{out}/policy"), ("reports_dir", f"{out}/reports"),
                                                 ("init", "scratch"))]
        if args.steps:
            sets.append(f"finetune.steps={args.steps}")
        if args.child:
            _child(args.child, args.split, out, args.params, sets)
            return
        trials: dict[str, list[dict]] = {"base": [], "dill": []}
        # ABBA order over --repeats rounds: slow drifts of a shared machine hit both variants alike
        order = [v for r in range(args.repeats) for v in (("base", "dill") if r % 2 == 0 else ("dill", "base"))]
        for variant in order:  # separate processes: peak memory is per process
            import shutil

            shutil.rmtree(Path(out) / "policy" / "cache", ignore_errors=True)  # every trial pays for its targets
            cmd = [sys.executable, __file__, "--child", variant, "--out", out, "--split", args.split,
                   "--data", args.data, "--params", args.params] + (["--steps", str(args.steps)] if args.steps else [])
            r = subprocess.run(cmd, capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit(f"{variant} tuning failed:\n{r.stderr[-3000:]}")
            t = json.loads(r.stdout.strip().splitlines()[-1])
            trials[variant].append(t)
            print(f"{variant:5s} tuned in {t['wall_s']:.1f} s (targets {t['target_s']:.1f} s, {t['s_per_step']:.3f} s/step, "
                  f"terms {'+'.join(t['terms'])}), peak RSS {t['peak_rss_mb']:.0f} MB")
        runs = {v: {k: statistics.median(x[k] for x in ts) if isinstance(ts[0][k], float) else ts[0][k]
                    for k in ts[0]} for v, ts in trials.items()}
        lat = _latency({v: Path(out) / "policy" / v / args.split / "policy.pt" for v in runs},
                       Path(args.data) / f"{args.split}.h5", args.reps, args.latency_threads)
        for v, ms in lat.items():
            print(f"{v:5s} inference {ms:.2f} ms per chunk (median of {args.reps}, {args.latency_threads} thread)")
    ratios = {"tuning_wall_time": runs["dill"]["wall_s"] / runs["base"]["wall_s"],
              "peak_memory": runs["dill"]["peak_rss_mb"] / runs["base"]["peak_rss_mb"],
              "inference_latency": lat["dill"] / lat["base"]}
    print("\nDILL / base (goal):")
    for k, r in ratios.items():
        print(f"  {k:18s} {r:.3f}  (<= {GOALS[k]:.2f}: {'met' if r <= GOALS[k] else 'NOT met'})")
    if args.json:
        from dill_cli.atomic import write_text_atomic
        from dill_cli.config import load_section

        chunk = load_section("policy", args.params).chunk
        write_text_atomic(args.json, json.dumps({
            "split": args.split, "steps": args.steps, "chunk": chunk, "reps": args.reps,
            "latency_threads": args.latency_threads, "runs": runs, "latency_ms": lat, "ratios": ratios,
            "goals": GOALS}, indent=2) + "\n")
        print(f"written {args.json}")


if __name__ == "__main__":
    main()
