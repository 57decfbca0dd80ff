"""How much of the suite probe's spread is the probe's own sampling, and how much the encoder's seed?

The suite probe (``dill probe --repr task --on suite``) holds 8 episodes per task, each seen from the
two training views, so its cross-view task accuracy rests on a read-out fit to 16 episodes. This
script embeds the probe collection with each given encoder exactly as the probe does
(:func:`~dill_cli.probe.suite.encoder_latents`) and recomputes the lookahead target's gap and cross-view
accuracies on ``--draws`` episode bootstraps: each draw resamples the episodes of every task with
replacement (an episode keeps both its views and all its steps) and scores the resample with the
probe's own cells and read-out. It prints, per encoder, the probe's value on the whole
collection and the bootstrap's 5-95 % range of the gap and of both cross-view accuracies. Compare
the width of those ranges with the spread across encoder seeds of one setting. Nothing is trained,
and the probe stage and its numbers are untouched.

    python benchmarks/probe_noise.py data/encoder_scaling_xc12_tp_task/n12/encoder/encoder.pt ... --draws 100

``--out F`` also writes the numbers as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

LATENT = "task_future"  # E_task(o+): the lookahead target


def bootstrap(z: np.ndarray, task: np.ndarray, view: np.ndarray, ep: np.ndarray, draws: int, seed: int,
              cs) -> list[dict]:
    """The probe's gap and cross-view accuracies (as :func:`~dill_cli.probe.suite.suite_metrics`
    computes them) on ``draws`` resamples of the episodes, each task's drawn with replacement. An
    episode drawn twice keeps its id, so the cosine cells (pairs of *other* episodes) never pair a
    sample with its own copy."""
    from dill_cli.probe.linear import probe_accuracy
    from dill_cli.probe.suite import _pair_means

    rng = np.random.default_rng(seed)
    by_task = {k: np.unique(ep[task == k]) for k in np.unique(task)}
    rows = {int(e): np.flatnonzero(ep == e) for e in np.unique(ep)}
    unit = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    out = []
    for _ in range(draws):
        picked = [int(e) for eps in by_task.values() for e in rng.choice(eps, size=len(eps), replace=True)]
        i = np.concatenate([rows[e] for e in picked])
        cells = _pair_means(unit[i] @ unit[i].T, task[i], view[i], ep[i])
        zi, ti, vi = z[i], task[i], view[i]
        cross = [probe_accuracy(zi[vi == a], ti[vi == a], zi[vi == b], ti[vi == b], cs)["accuracy"]
                 for a, b in ((0, 1), (1, 0))]
        out.append({"gap": cells["same_task_other_view"] - cells["other_task_same_view"], "cross_view_accuracy": cross})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("encoders", type=Path, nargs="+", help="encoder.pt files")
    ap.add_argument("--probe-data", type=Path, default=Path("data"), help="the folder of suite_probe.h5")
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    import torch

    from dill_cli.config import load_section
    from dill_cli.data.store import EpisodeStore
    from dill_cli.probe.suite import _training_seeds, encoder_latents, load_suite_samples, suite_metrics
    from dill_cli.train.encoder import load_encoder
    from dill_cli.train.policy import _chunk_geometry

    torch.set_num_threads(args.threads)
    cfg = load_section("probe", "params.yaml")
    report = {}
    for path in args.encoders:
        model, _ = load_encoder(path)
        chunk_len, stride = _chunk_geometry(str(path))
        with EpisodeStore(args.probe_data / "suite_probe.h5") as store:
            data = load_suite_samples(store, chunk_len, stride, cfg.suite.every, _training_seeds(args.probe_data))
            z = encoder_latents(model, store, data, cfg.suite.batch)[LATENT]
        s = data.samples
        whole = suite_metrics(z, data.task, data.view, s.ep, s.t, data.group, cfg.suite.probe_cs)
        draws = bootstrap(z, data.task, data.view, s.ep, args.draws, args.seed, cfg.suite.probe_cs)
        lo_hi = lambda v: [float(np.percentile(v, 5)), float(np.percentile(v, 95))]  # noqa: E731
        cv = np.asarray([d["cross_view_accuracy"] for d in draws])
        row = {"gap": whole["gap"], "cross_view_accuracy": whole["cross_view_accuracy"],
               "gap_5_95": lo_hi([d["gap"] for d in draws]),
               "cross_view_5_95": [lo_hi(cv[:, 0]), lo_hi(cv[:, 1])],
               "worse_way_5_95": lo_hi(cv.min(1)), "draws": args.draws}
        report[str(path)] = row
        (a, b), (a_lo, a_hi), (b_lo, b_hi) = row["cross_view_accuracy"], *row["cross_view_5_95"]
        print(f"{path}: gap {row['gap']:+.2f} (5-95 % {row['gap_5_95'][0]:+.2f} to {row['gap_5_95'][1]:+.2f}); "
              f"cross-view {a:.0%} ({a_lo:.0%}-{a_hi:.0%}) / {b:.0%} ({b_lo:.0%}-{b_hi:.0%}); worse way 5-95 % "
              f"{row['worse_way_5_95'][0]:.0%}-{row['worse_way_5_95'][1]:.0%}", flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
