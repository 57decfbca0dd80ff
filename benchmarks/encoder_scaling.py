"""The suite probe of the encoder against the size of its source (issue: "an encoder that transfers").

For each size ``n`` in ``--sizes``: the source collection of the default params plus the paper's
MimicGen part — ``n`` episodes of each of the suite's tasks other than the protocol's
(``collect.source.suite_tasks``), every episode seen by ``--azimuths`` cameras around the whole
circle — then ``dill augment``, ``dill pretrain-encoder`` and ``dill probe --repr task --on
suite`` on the study's own probe collection. Every step is the real CLI stage; the collection is
made once at the largest size and each smaller source is its prefix (the same episodes, by seed,
that a collection of that size holds: ``episode_seed`` depends on the episode index only). Writes
``<out>/scaling.json`` (per size: source episodes and frames, encoder steps and seconds, and the
probe's numbers of the three latents) and ``<out>/scaling.png``.

    python benchmarks/encoder_scaling.py --sizes 3 6 12 --steps 600 --work data/encoder_scaling

``--combine A/scaling.json B/scaling.json ... --png F`` draws the lookahead target's numbers of several
such runs (task pairs, steps, L_dis) in one figure, training nothing: docs/img/encoder_scaling.png.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SUITE_TASKS = "[1,2,3,5,6,7,8,9]"  # the spatial suite's tasks other than the protocol's (0 and 4)


def dill(*args: str) -> float:
    """Run one real ``dill`` stage; its wall time in seconds (exits on failure)."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "dill_cli.cli", *args], cwd=REPO)
    if r.returncode:
        sys.exit(f"failed ({r.returncode}): dill {' '.join(args)}")
    return time.perf_counter() - t0


def colour_source_tasks() -> list[str]:
    """The colour suite's tasks outside the colour-view protocol (its red and blue targets): the suite
    simulator's other tabletop tasks, which an encoder's source may hold."""
    from dill_cli.names import COLOUR_VIEW_TASKS
    from dill_cli.sim.suites import get_suite

    colour = get_suite("colour")
    protocol = {colour.tasks[k].target for ks in COLOUR_VIEW_TASKS.values() for k in ks}  # red, blue
    return [colour.source_name(t.index) for t in colour.tasks if t.target not in protocol]


def prefix_store(full: Path, out: Path, n: int) -> int:
    """Write the source ``out`` holding, of ``full``, every episode outside the spatial suite and the
    first ``n`` of each spatial task, fixed layouts and random ones; returns the episode count."""
    from dill_cli.data.store import EpisodeStore, EpisodeWriter

    out.parent.mkdir(parents=True, exist_ok=True)
    with EpisodeStore(full) as store:
        meta = dict(store.meta)
        meta["collect"] = json.loads(json.dumps(meta.get("collect", {})))
        source = meta["collect"].setdefault("source", {})
        source["suite_episodes_per_task"] = n
        source["suite_random_layouts"] = min(n, int(source.get("suite_random_layouts", 0)))
        keep = [i for i, info in enumerate(store.infos)
                if not info.extra["source"].startswith("spatial/") or int(info.extra["episode"]) < n]
        with EpisodeWriter(out, meta) as w:
            for i in keep:
                w.append(store.episode(i))
    return len(keep)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[3, 6, 12])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--azimuths", default="[0,45,90,135,180,225,270,315]")
    ap.add_argument("--work", type=Path, default=Path("data/encoder_scaling"))
    ap.add_argument("--out", type=Path, default=Path("reports/encoder_scaling"))
    ap.add_argument("--probe-data", type=Path, default=Path("data"), help="the folder of suite_probe.h5")
    ap.add_argument("--threads", type=int, default=2, help="pretrain_encoder.threads")
    ap.add_argument("--extra-views", type=int, default=0,
                    help="augment.views.per_episode: cameras re-rendered per episode anywhere on the circle (a "
                         "robosuite scene records at most 8)")
    ap.add_argument("--task-view-prob", type=float, default=0.0,
                    help="augment.pairs.task_view_prob: share of task pairs whose positive is another camera "
                         "(beyond the paper; 0: the paper's pairs)")
    ap.add_argument("--pair-items", type=int, default=2048,
                    help="augment.pairs.task_items and domain_items: the pair manifest's size, which training cycles "
                         "through (2048: the default, about 47 passes in 6000 steps)")
    ap.add_argument("--encoder-seed", type=int, default=0,
                    help="pretrain_encoder.seed: the encoder's initialisation and batch order (the manifest is augment's)")
    ap.add_argument("--dis-estimator", default="sigreg", choices=["sigreg", "cross_correlation"],
                    help="pretrain_encoder.dis_estimator: L_dis of the encoder (sigreg: the paper's)")
    ap.add_argument("--task-positives", default="clip", choices=["clip", "episode", "task"],
                    help="pretrain_encoder.task_positives: L_task's positives (clip: the paper's; episode, task: "
                         "every clip of the pair's episode / task in the batch, beyond the paper)")
    ap.add_argument("--task-batch", type=int, default=16,
                    help="pretrain_encoder.task_batch: task items per step, 2 pairs each (16: the default)")
    ap.add_argument("--l-view", type=float, default=0.0,
                    help="pretrain_encoder.l_view: weight of the within-task camera term of E_task (beyond the paper; "
                         "needs --task-positives episode or task)")
    ap.add_argument("--l-action", type=float, default=0.0,
                    help="pretrain_encoder.l_action: weight of the read-out of each clip's actions from E_task "
                         "(beyond the paper; 0: off)")
    ap.add_argument("--random-layouts", type=int, default=0,
                    help="collect.source.suite_random_layouts: beyond the fixed layouts, episodes of each suite task "
                         "from a random layout (the target within --layout-spread of its place, clear of the "
                         "protocol tasks' places)")
    ap.add_argument("--layout-spread", type=float, default=0.08, help="collect.source.suite_layout_spread (m)")
    ap.add_argument("--colour-tasks", type=int, default=0,
                    help="episodes of each colour-suite task outside the colour-view protocol (pick / point the "
                         "green, yellow and purple cubes), added to collect.source.tasks: the suite simulator's "
                         "other tabletop tasks, beside the spatial suite's (0: none)")
    ap.add_argument("--combine", type=Path, nargs="+", metavar="SCALING_JSON",
                    help="only draw one figure (--png) of the E_task(o+) target from these scaling.json files, a "
                         "line per setting (task pairs, steps); nothing is trained")
    ap.add_argument("--png", type=Path, default=Path("docs/img/encoder_scaling.png"), help="--combine's figure")
    ap.add_argument("--by", choices=["suite-episodes", "random-layouts"], default="suite-episodes",
                    help="--combine's x axis: the source's suite episodes (a line per setting, no extra views), or "
                         "its random-layout episodes (the runs with 8 extra views, task positives and no l_view, a "
                         "point per encoder seed)")
    args = ap.parse_args()
    if args.combine:
        (plot_settings if args.by == "suite-episodes" else plot_layouts)(args.combine, args.png)
        return
    from dill_cli.config import load_section

    base = load_section("collect", "params.yaml")
    sizes = sorted(args.sizes)
    src = [f"collect.source.suite_tasks={SUITE_TASKS}", f"collect.source.azimuths={args.azimuths}",
           f"collect.source.suite_random_layouts={args.random_layouts}",
           f"collect.source.suite_layout_spread={args.layout_spread}"]
    if args.colour_tasks:
        colour = colour_source_tasks()
        src += [f"collect.source.tasks=[{','.join(base.source.tasks + colour)}]",
                "collect.source.task_episodes={" + ", ".join(f"{t}: {args.colour_tasks}" for t in colour) + "}"]
    full = args.work / f"n{sizes[-1]}"
    results = []
    if not (full / "source.h5").exists():
        dill("collect", "--split", "source", "--set", f"collect.out_dir={full}", *sum(
            (["--set", s] for s in src + [f"collect.source.suite_episodes_per_task={sizes[-1]}"]), []))
    for n in sizes:
        d = args.work / f"n{n}"
        if n != sizes[-1] and not (d / "source.h5").exists():
            prefix_store(full / "source.h5", d / "source.h5", n)
        rep = args.out / f"n{n}"
        enc = d / "encoder" / "encoder.pt"
        row: dict = {"suite_episodes_per_task": n}
        if not enc.exists():
            row["augment_s"] = dill("augment", "--set", f"augment.data_dir={d}",
                                    "--set", f"augment.views.per_episode={args.extra_views}",
                                    "--set", "augment.views.azimuth_range=[-180,180]",
                                    "--set", f"augment.pairs.task_view_prob={args.task_view_prob}",
                                    "--set", f"augment.pairs.task_items={args.pair_items}",
                                    "--set", f"augment.pairs.domain_items={args.pair_items}")
            # an interrupted run (its last.pt) continues; resume refuses one of other settings
            resume = ["--resume"] if (d / "encoder" / "last.pt").exists() else []
            row["encoder_s"] = dill("pretrain-encoder", *resume, "--set", f"pretrain_encoder.data_dir={d}",
                                    "--set", f"pretrain_encoder.out_dir={d / 'encoder'}",
                                    "--set", f"pretrain_encoder.reports_dir={rep / 'encoder'}",
                                    "--set", f"pretrain_encoder.steps={args.steps}",
                                    "--set", f"pretrain_encoder.threads={args.threads}",
                                    "--set", f"pretrain_encoder.dis_estimator={args.dis_estimator}",
                                    "--set", f"pretrain_encoder.seed={args.encoder_seed}",
                                    "--set", f"pretrain_encoder.task_positives={args.task_positives}",
                                    "--set", f"pretrain_encoder.l_view={args.l_view}",
                                    "--set", f"pretrain_encoder.l_action={args.l_action}",
                                    "--set", f"pretrain_encoder.task_batch={args.task_batch}")
        dill("probe", "--repr", "task", "--on", "suite", "--encoder", str(enc), "--run", f"n{n}",
             "--set", f"probe.data_dir={args.probe_data}", "--set", f"probe.reports_dir={rep}")
        from dill_cli.data.store import EpisodeStore

        with EpisodeStore(d / "source.h5") as s:
            row["source_episodes"] = len(s)
            row["source_frames"] = int(sum(i.num_steps * len(i.cameras) for i in s.infos))
        row["steps"], row["extra_views"], row["task_view_prob"] = args.steps, args.extra_views, args.task_view_prob
        row["dis_estimator"], row["pair_items"], row["encoder_seed"] = args.dis_estimator, args.pair_items, args.encoder_seed
        row["task_positives"] = args.task_positives
        row["random_layouts"], row["layout_spread"] = args.random_layouts, args.layout_spread
        row["l_view"], row["task_batch"], row["l_action"] = args.l_view, args.task_batch, args.l_action
        row["colour_tasks"] = args.colour_tasks
        row["probe"] = json.loads((rep / f"suite_n{n}.json").read_text())["latents"]
        results.append(row)
        print(json.dumps({k: v for k, v in row.items() if k != "probe"}), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "scaling.json").write_text(json.dumps({"azimuths": args.azimuths, "suite_tasks": SUITE_TASKS,
                                                       "sizes": results}, indent=2) + "\n")
    plot(results, args.out / "scaling.png")


def plot(results: list[dict], path: Path) -> None:
    """Gap and cross-view task accuracy of each latent against the source's suite episodes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [r["suite_episodes_per_task"] * 8 for r in results]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    for name in ("task_future", "task_current", "domain"):
        a.plot(x, [r["probe"][name]["gap"] for r in results], "o-", label=name)
        b.plot(x, [min(r["probe"][name]["cross_view_accuracy"]) for r in results], "o-", label=name)
    a.axhline(0, color="k", lw=0.8)
    b.axhline(0.8, color="k", lw=0.8, ls="--")
    a.set(xlabel="suite episodes in the source", ylabel="task-centric gap (> 0: follows the task)")
    b.set(xlabel="suite episodes in the source", ylabel="cross-view task accuracy (worse way)", ylim=(0, 1.05))
    a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_settings(files: list[Path], path: Path) -> None:
    """The lookahead target's gap and worse-way cross-view task accuracy against the source's suite
    episodes, one line per (task pairs, encoder steps, L_dis, manifest size, task positives) setting found in ``files``, with the bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines: dict[tuple[float, int, str, int, str], list[tuple[int, float, float]]] = {}
    for f in files:
        for r in json.loads(Path(f).read_text())["sizes"]:
            if r.get("extra_views", 0):
                continue  # re-rendered extra cameras are another dimension (study log), not this figure's
            t = r["probe"]["task_future"]
            key = (float(r.get("task_view_prob", 0.0)), int(r["steps"]), r.get("dis_estimator", "sigreg"),
                   int(r.get("pair_items", 2048)), r.get("task_positives", "clip"))
            lines.setdefault(key, []).append((r["suite_episodes_per_task"] * 8, t["gap"], min(t["cross_view_accuracy"])))
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for (tvp, steps, est, items, positives), pts in sorted(lines.items()):
        pts = sorted(set(pts))
        label = (f"{'cross-view' if tvp else 'paper'} pairs, {steps} steps" + ("" if est == "sigreg" else f", {est}")
                 + ("" if items == 2048 else f", {items} items")
                 + ("" if positives == "clip" else f", {positives} positives"))
        style = "s-" if tvp else "o--"
        a.plot([p[0] for p in pts], [p[1] for p in pts], style, label=label)
        b.plot([p[0] for p in pts], [p[2] for p in pts], style, label=label)
    a.axhline(0, color="k", lw=0.8)
    b.axhline(0.8, color="k", lw=0.8, ls="--")
    b.axhline(0.5, color="grey", lw=0.6, ls=":")
    a.set(xlabel="suite episodes in the source", ylabel="gap of E_task(o+) (> 0: follows the task)")
    b.set(xlabel="suite episodes in the source", ylabel="cross-view task acc., worse way", ylim=(0, 1.05))
    b.text(b.get_xlim()[0], 0.82, " bar", fontsize=8)
    a.legend(fontsize=7)
    fig.suptitle("Does the frozen lookahead target follow the task on the suite? (no episode of tasks 0 and 4 in the source)",
                 fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def plot_layouts(files: list[Path], path: Path) -> None:
    """The lookahead target's gap and worse-way cross-view task accuracy against the source's random-layout
    episodes, a point per encoder seed and the seeds' mean, for the runs of ``files`` with 8 re-rendered views,
    ``task`` positives and no L_view (the setting the random layouts were added to)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts: dict[int, dict[int, tuple[float, float]]] = {}
    for f in files:
        for r in json.loads(Path(f).read_text())["sizes"]:
            if (r.get("extra_views", 0) != 8 or r.get("task_positives", "clip") != "task" or r.get("l_view", 0.0)
                    or r.get("l_action", 0.0) or r.get("suite_episodes_per_task") != 12
                    or r.get("task_batch", 16) != 16):
                continue
            t = r["probe"]["task_future"]
            x = int(r.get("random_layouts", 0)) * len(json.loads(SUITE_TASKS))
            pts.setdefault(x, {})[int(r.get("encoder_seed", 0))] = (t["gap"], min(t["cross_view_accuracy"]))
    if not pts:
        raise SystemExit("no run with 8 extra views, task positives and no l_view in the given files")
    xs = sorted(pts)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for k, (ax, label) in enumerate(zip(axes, ("gap of E_task(o+) (> 0: follows the task)",
                                               "cross-view task acc., worse way"))):
        for x in xs:
            for seed, v in sorted(pts[x].items()):
                ax.plot(x + 3 * (seed - 1), v[k], "o", color=f"C{seed}", label=f"encoder seed {seed}" if x == xs[0] else None)
        ax.plot(xs, [sum(v[k] for v in pts[x].values()) / len(pts[x]) for x in xs], "k-", lw=1, label="mean over seeds")
        ax.set(xlabel="random-layout suite episodes in the source", ylabel=label, xticks=xs)
    axes[0].axhline(0, color="k", lw=0.8)
    axes[1].axhline(0.8, color="k", lw=0.8, ls="--")
    axes[1].axhline(0.5, color="grey", lw=0.6, ls=":")
    axes[1].set_ylim(0.3, 1.0)
    axes[1].text(axes[1].get_xlim()[0], 0.81, " bar", fontsize=8)
    axes[0].legend(fontsize=7)
    fig.suptitle("E_task(o+) on the suite probe against the source's random layouts "
                 "(96 fixed-layout suite episodes, 8 + 8 views, task positives)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
