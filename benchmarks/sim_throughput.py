"""Simulator throughput: raw step+render vs. the same work through ``dill_cli.sim``.

One run prints frames/s for both simulators and the adapter overhead (goal <= 10%).
Usage: python benchmarks/sim_throughput.py [--steps N] [--resolution 64]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--only", choices=["robosuite", "maniskill"], default=None)
    args = ap.parse_args()
    import bench_maniskill
    import bench_robosuite

    benches = {"robosuite": bench_robosuite, "maniskill": bench_maniskill}
    rows = []
    for name, mod in benches.items():
        if args.only and name != args.only:
            continue
        # Alternate raw/adapter twice and keep each one's best, so warm-up and noise
        # from the other core do not decide the ratio.
        raw = max(mod.raw_throughput(args.steps, args.resolution) for _ in range(2))
        ada = max(mod.adapter_throughput(args.steps, args.resolution) for _ in range(2))
        rows.append((name, raw, ada, raw / ada - 1.0))
    print(f"\nstep + render of one {args.resolution}x{args.resolution} rgb+segmentation camera, {args.steps} steps")
    print(f"{'simulator':<10} {'raw frames/s':>13} {'dill frames/s':>14} {'overhead':>9}  goal <= 10%")
    for name, raw, ada, over in rows:
        print(f"{name:<10} {raw:>13.1f} {ada:>14.1f} {over:>8.1%}  {'ok' if over <= 0.10 else 'OVER'}")


if __name__ == "__main__":
    main()
