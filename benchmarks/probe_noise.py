"""How much of the suite probe's spread is the probe's own sampling, and how much the encoder's seed?

The suite probe (``dill probe --repr task --on suite``) holds 8 episodes per task, each seen from the
two training views, so its cross-view task accuracy rests on a read-out fit to 16 episodes. This
script embeds the probe collection with each given encoder exactly as the probe does
(:func:`~dill_cli.probe.suite.encoder_latents`) and recomputes the lookahead target's gap and cross-view
accuracies on ``--draws`` episode bootstraps: each draw resamples the episodes of every task with
replacement (an episode keeps both its views and all its steps) and scores the resample with the
probe's own cells and read-out. It prints, per encoder, the probe's value on the whole
collection and the bootstrap's 5-95 % range of the gap and of both cross-view accuracies, the task
read-out within one view, and the cross-view read-out's ROC AUC: an AUC near 1 beside an accuracy
near 50 % is a task direction shared by both views but shifted along itself by the view. Compare
the width of those ranges with the spread across encoder seeds of one setting. Nothing is trained,
and the probe stage and its numbers are untouched.

    python benchmarks/probe_noise.py data/encoder_scaling_xc12_tp_task/n12/encoder/encoder.pt ... --draws 100

``--out F`` also writes the numbers as JSON; ``--combine A.json B.json ... --png F`` draws such files'
encoders in one figure (one point per encoder seed, grouped by setting, with its 5-95 % range), embedding
nothing.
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
    from dill_cli.probe.suite import task_or_view

    rng = np.random.default_rng(seed)
    by_task = {k: np.unique(ep[task == k]) for k in np.unique(task)}
    rows = {int(e): np.flatnonzero(ep == e) for e in np.unique(ep)}
    out = []
    for _ in range(draws):
        picked = [int(e) for eps in by_task.values() for e in rng.choice(eps, size=len(eps), replace=True)]
        i = np.concatenate([rows[e] for e in picked])
        split = task_or_view(z[i], task[i], view[i], ep[i], cs)
        out.append({"gap": split["gap"], "cross_view_accuracy": split["cross_view_accuracy"]})
    return out


def within_view_accuracy(z: np.ndarray, task: np.ndarray, view: np.ndarray, ep: np.ndarray, cs) -> list[float]:
    """The task read-out fit and tested at one view ([left, right]): fit on half of each task's
    episodes and tested on the other half, both ways, averaged. Beside the cross-view accuracy it
    tells a view at which the two tasks are hard to tell apart at all from one at which their
    direction turns with the camera."""
    from dill_cli.probe.linear import probe_accuracy

    half = np.zeros(len(ep), bool)
    for k in np.unique(task):
        eps = np.unique(ep[task == k])
        half |= np.isin(ep, eps[::2])
    out = []
    for v in (0, 1):
        at = view == v
        accs = [probe_accuracy(z[at & a], task[at & a], z[at & ~a], task[at & ~a], cs)["accuracy"] for a in (half, ~half)]
        out.append(float(np.mean(accs)))
    return out


def setting_of(ck: dict) -> tuple[str, int]:
    """(the encoder's setting as a label, its seed) from its checkpoint and its pair manifest."""
    c = ck["config"]
    label = f"{c.get('task_positives', 'clip')} positives"
    pairs = Path(c["data_dir"]) / "pairs.npz"
    if pairs.exists():
        with np.load(pairs) as m:
            items = len(m["task_ep"])
            meta = json.loads(str(m["meta"]))
        label += "" if items == 2048 else f", {items} items"
        extra = len(meta["cameras"]) - len(meta["anchor_cameras"])  # cameras re-rendered by augment.views
        label += f", +{extra} views" if extra else ""
    source = Path(c["data_dir"]) / "source.h5"
    if source.exists():
        from dill_cli.data.store import EpisodeStore

        with EpisodeStore(source) as store:
            src = store.meta.get("collect", {}).get("source", {})
        random = src.get("suite_random_layouts", 0)
        label += f", +{random} random layouts" if random else ""
        colour = [t for t in src.get("tasks", []) if t.startswith("suite/")]  # the colour suite's tasks
        label += f", +{len(colour)} colour tasks" if colour else ""
    label += f", l_view {c['l_view']}" if c.get("l_view") else ""
    label += f", l_action {c['l_action']}" if c.get("l_action") else ""
    label += f", task batch {c['task_batch']}" if c.get("task_batch", 16) != 16 else ""
    return label, int(c["seed"])


def plot(report: dict, path: Path, title: str) -> None:
    """Gap and worse-way cross-view accuracy of each encoder, seeds side by side within a setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = sorted({r["setting"] for r in report.values()})
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.4))
    for k, name in enumerate(settings):
        rows = sorted((r for r in report.values() if r["setting"] == name), key=lambda r: r["seed"])
        for j, r in enumerate(rows):
            x = k + (j - (len(rows) - 1) / 2) * 0.12
            worse = min(r["cross_view_accuracy"])
            kw = dict(fmt="o", color=f"C{k}", capsize=3, label=name if j == 0 else None)
            a.errorbar(x, r["gap"], [[r["gap"] - r["gap_5_95"][0]], [r["gap_5_95"][1] - r["gap"]]], **kw)
            b.errorbar(x, worse, [[max(worse - r["worse_way_5_95"][0], 0)], [max(r["worse_way_5_95"][1] - worse, 0)]], **kw)
            b.annotate(f"s{r['seed']}", (x, worse), textcoords="offset points", xytext=(4, 4), fontsize=7)
    for ax in (a, b):
        ax.set_xticks(range(len(settings)), settings, fontsize=7, rotation=25, ha="right")
    a.axhline(0, color="k", lw=0.8)
    b.axhline(0.8, color="k", lw=0.8, ls="--")
    b.axhline(0.5, color="grey", lw=0.6, ls=":")
    a.set(ylabel="gap of E_task(o+) (> 0: follows the task)")
    b.set(ylabel="cross-view task acc., worse way", ylim=(0.3, 1.0))
    b.text(0.01, 0.81, "bar", fontsize=8, transform=b.get_yaxis_transform())
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("encoders", type=Path, nargs="*", help="encoder.pt files")
    ap.add_argument("--probe-data", type=Path, default=Path("data"), help="the folder of suite_probe.h5")
    ap.add_argument("--draws", type=int, default=100, help="bootstraps (0: the whole collection's numbers only)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--combine", type=Path, nargs="+", metavar="JSON", help="draw these --out files, embedding nothing")
    ap.add_argument("--png", type=Path, default=None)
    ap.add_argument("--title", default="Suite probe of E_task(o+) per encoder seed, 5-95 % over episode bootstraps")
    args = ap.parse_args()
    if args.combine:
        report = {k: v for f in args.combine for k, v in json.loads(f.read_text()).items()}
        for path, row in report.items():  # files written before rows named their setting
            if "setting" not in row:
                from dill_cli.train.encoder import load_encoder

                row["setting"], row["seed"] = setting_of(load_encoder(path)[1])
        plot(report, args.png or Path("docs/img/encoder_seeds.png"), args.title)
        return
    if not args.encoders:
        ap.error("give encoder.pt files, or --combine JSON files")

    import torch

    from dill_cli.config import load_section
    from dill_cli.data.store import EpisodeStore
    from dill_cli.probe.suite import _training_seeds, encoder_latents, load_suite_samples, task_or_view
    from dill_cli.train.encoder import load_encoder
    from dill_cli.train.policy import _chunk_geometry

    torch.set_num_threads(args.threads)
    cfg = load_section("probe", "params.yaml")
    report = {}
    for path in args.encoders:
        model, ck = load_encoder(path)
        chunk_len, stride = _chunk_geometry(str(path))
        with EpisodeStore(args.probe_data / "suite_probe.h5") as store:
            data = load_suite_samples(store, chunk_len, stride, cfg.suite.every, _training_seeds(args.probe_data))
            z = encoder_latents(model, store, data, cfg.suite.batch)[LATENT]
        s = data.samples
        # the probe's own gap and cross-view read-outs (as suite_metrics computes them), with their AUC
        whole = task_or_view(z, data.task, data.view, s.ep, cfg.suite.probe_cs, auc=True)
        draws = bootstrap(z, data.task, data.view, s.ep, args.draws, args.seed, cfg.suite.probe_cs)
        lo_hi = lambda v: [float(np.percentile(v, 5)), float(np.percentile(v, 95))] if len(v) else [float("nan")] * 2  # noqa: E731
        cv = np.asarray([d["cross_view_accuracy"] for d in draws]).reshape(-1, 2)
        row = {"gap": whole["gap"], "cross_view_accuracy": whole["cross_view_accuracy"],
               "cross_view_auc": whole["cross_view_auc"],
               "gap_5_95": lo_hi([d["gap"] for d in draws]),
               "cross_view_5_95": [lo_hi(cv[:, 0]), lo_hi(cv[:, 1])],
               "worse_way_5_95": lo_hi(cv.min(1)), "draws": args.draws}
        row["setting"], row["seed"] = setting_of(ck)
        row["within_view_accuracy"] = within_view_accuracy(z, data.task, data.view, s.ep, cfg.suite.probe_cs)
        report[str(path)] = row
        (a, b), (a_lo, a_hi), (b_lo, b_hi) = row["cross_view_accuracy"], *row["cross_view_5_95"]
        ranges = args.draws > 0
        print(f"{path}: gap {row['gap']:+.2f}" + (f" (5-95 % {row['gap_5_95'][0]:+.2f} to {row['gap_5_95'][1]:+.2f})" if ranges else "")
              + f"; cross-view {a:.0%}" + (f" ({a_lo:.0%}-{a_hi:.0%})" if ranges else "") + f" / {b:.0%}"
              + (f" ({b_lo:.0%}-{b_hi:.0%}); worse way 5-95 % {row['worse_way_5_95'][0]:.0%}-{row['worse_way_5_95'][1]:.0%}"
                 if ranges else "")
              + f"; within one view {row['within_view_accuracy'][0]:.0%} / {row['within_view_accuracy'][1]:.0%}"
              + f"; cross-view AUC {row['cross_view_auc'][0]:.2f} / {row['cross_view_auc'][1]:.2f}", flush=True)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2) + "\n")
    if args.png:
        plot(report, args.png, args.title)


if __name__ == "__main__":
    main()
