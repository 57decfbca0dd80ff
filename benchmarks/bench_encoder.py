"""Encoder training throughput beside the transforms' throughput, from one run.

Runs real `dill pretrain-encoder` steps on the augment outputs in ``--data`` (default
``data/``; run ``dvc repro augment`` first) and reports: training clips/s, seconds per
step, the share of each step spent preparing data (reading + transforming clips), and
the transforms' own clips/s. Goal (issue: augmentation): data preparation < 30 % of a step.

    python benchmarks/bench_encoder.py [--steps 20] [--data data]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--data", default="data")
    ap.add_argument("--params", default="params.yaml")
    args = ap.parse_args()
    from bench_transforms import transform_throughput

    from dill_cli.config import load_section
    from dill_cli.train.encoder import run_pretrain_encoder

    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_section("pretrain_encoder", args.params, [
            f"pretrain_encoder.steps={args.steps}", f"pretrain_encoder.data_dir={args.data}",
            f"pretrain_encoder.out_dir={tmp}/enc", f"pretrain_encoder.reports_dir={tmp}/rep",
            f"pretrain_encoder.checkpoint_every={args.steps}"])
        t0 = time.perf_counter()
        m = run_pretrain_encoder(cfg)
        wall = time.perf_counter() - t0
    tr = transform_throughput(n_clips=200)
    print(f"\nencoder training, {args.steps} steps of {m['clips_per_step']} clips "
          f"(batch {cfg.task_batch} task + {cfg.domain_batch} domain items), {cfg.threads} threads, {wall:.0f} s")
    print(f"  training          {m['clips_per_s']:8.0f} clips/s   {m['seconds_per_step']:.3f} s/step")
    print(f"  data preparation  {m['data_share']:8.1%} of a step   goal < 30%: {'ok' if m['data_share'] < 0.3 else 'OVER'}")
    print(f"  transforms alone  {tr['overall']:8.0f} clips/s (4-frame 64x64, one process)")


if __name__ == "__main__":
    main()
