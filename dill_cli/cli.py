"""The ``dill`` command line: one thin command per stage.

Each command parses its options, loads its ``params.yaml`` section (with ``--set``
overrides) and calls one ``run_<stage>`` function. Errors the user can fix end with one
red line and a non-zero exit code (2 for configuration errors), never a traceback.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from dill_cli.atomic import check_writable, output_lock
from dill_cli.errors import ConfigError, DillError, disk_cause

os.environ.setdefault("MUJOCO_GL", "egl")

app = typer.Typer(
    name="dill",
    help="Train and audit robot VLA policies with Domain-Invariant Latent Lookahead (DILL).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(stderr=True)


@app.callback()
def _root() -> None:
    """Train and audit robot VLA policies with Domain-Invariant Latent Lookahead (DILL)."""

ParamsOpt = typer.Option(Path("params.yaml"), "--params", help="Parameters file (YAML).")
SetOpt = typer.Option(None, "--set", help="Override a parameter: --set collect.resolution=32 (repeatable).")


class LineProgress:
    """The subset of rich's Progress API that stages use, printed as occasional lines.

    Used when stderr is not a terminal (DVC logs, CI): rich draws nothing live there.
    """

    def __init__(self, every: float = 0.1):
        self.every, self._tasks, self._t0 = every, {}, time.perf_counter()

    def __enter__(self) -> "LineProgress":
        return self

    def __exit__(self, *exc) -> None:
        pass

    def add_task(self, description: str, total: int) -> int:
        self._tasks[len(self._tasks)] = {"description": description, "total": max(1, total), "done": 0, "shown": -1}
        return len(self._tasks) - 1

    def update(self, task_id: int, advance: int = 0, description: str | None = None) -> None:
        t = self._tasks[task_id]
        t["done"] += advance
        if description:
            t["description"] = description
        step = int(t["done"] / t["total"] / self.every)
        if step > t["shown"] or t["done"] == t["total"]:
            t["shown"] = step
            console.print(f"{t['description']}: {t['done']}/{t['total']} ({time.perf_counter() - self._t0:.0f} s)",
                          highlight=False)


class _SilentProgress(LineProgress):
    """No output: the progress of a non-zero torchrun rank (rank 0 reports for the run)."""

    def update(self, task_id: int, advance: int = 0, description: str | None = None) -> None:
        pass


def _main_rank() -> bool:
    """False in the non-zero ranks of a torchrun launch (read from its RANK variable, so the
    CLI needs no torch import): they train silently and print no summary."""
    return int(os.environ.get("RANK", "0") or 0) == 0


DeviceOpt = typer.Option("auto", "--device", help="auto (cuda if available, else cpu), cpu or cuda (bf16 autocast). "
                                                  "Under torchrun each process takes the GPU of its LOCAL_RANK.")


def _run_lock(out_dir: Path):
    """One training run per output directory (its ``last.pt`` and checkpoints), held by rank 0 only:
    the other torchrun ranks of the same run write nothing there."""
    return output_lock(out_dir) if _main_rank() else contextlib.nullcontext()


def progress_bar() -> Progress | LineProgress:
    """A live bar on a terminal, progress lines elsewhere (nothing on non-zero torchrun ranks)."""
    if not _main_rank():
        return _SilentProgress()
    if not console.is_terminal:
        return LineProgress()
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(), console=console)


def _human_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GB"


@app.command()
def collect(
    split: List[str] = typer.Option(None, "--split", help="source, confounded, original, colour_view or suite_probe (repeatable; default all)."),
    params: Path = ParamsOpt,
    overrides: Optional[List[str]] = SetOpt,
) -> None:
    """Record expert demonstrations: the multi-view source collection and the suite's splits."""
    from dill_cli.config import load_section
    from dill_cli.data.collect import SPLITS, run_collect

    cfg = load_section("collect", params, overrides)
    splits = list(split) if split else list(SPLITS)
    for s in splits:
        if s not in SPLITS:
            raise ConfigError(f"unknown split '{s}' (known: {', '.join(SPLITS)})")
    t0 = time.perf_counter()
    # every store this run will write is locked for the whole run: a second `dill collect` into
    # the same out_dir stops at once, instead of taking the splits this one has not reached yet
    with output_lock(*(Path(cfg.out_dir) / f"{s}.h5" for s in splits)), progress_bar() as progress:
        summaries = run_collect(cfg, splits, progress)
    table = Table(title=f"dill collect — {time.perf_counter() - t0:.0f} s, files in {cfg.out_dir}/")
    for col in ("split", "episodes", "expert success", "frames", "size", "seconds"):
        table.add_column(col, justify="left" if col == "split" else "right", no_wrap=True)
    for s in summaries:
        table.add_row(s.split, str(s.episodes), f"{s.expert_success_rate:.0%}", str(s.frames), _human_bytes(s.bytes),
                      f"{s.seconds:.0f}")
    Console().print(table)


@app.command()
def augment(params: Path = ParamsOpt, overrides: Optional[List[str]] = SetOpt) -> None:
    """Build the texture pool, re-render extra source views, mine positive pairs, write a preview."""
    from dill_cli.config import load_section
    from dill_cli.data.augment import run_augment

    cfg = load_section("augment", params, overrides)
    check_writable(cfg.data_dir)  # a full or read-only disk fails now, not after the textures and views
    t0 = time.perf_counter()
    with progress_bar() as progress:
        s = run_augment(cfg, progress)
    table = Table(title=f"dill augment — {time.perf_counter() - t0:.0f} s, files in {cfg.data_dir}/ and reports/augment/")
    table.add_column("output", no_wrap=True)
    table.add_column("what")
    table.add_row("textures.npz", f"{s['textures']} textures (table/floor/wall), {s['textures_seconds']:.1f} s")
    if s.get("views_reused"):
        table.add_row("source_views.h5", "kept: already rendered from this source.h5 with these views")
    elif "view_frames" in s:
        table.add_row("source_views.h5", f"{s['view_frames']} re-rendered frames, {s['views_seconds']:.0f} s")
    table.add_row("pairs.npz", f"{s['task_items']} task + {s['domain_items']} domain items over "
                               f"{s['train_episodes']} episodes ({s['holdout_episodes']} held out), "
                               f"{s['transform_types']} transform types")
    table.add_row("preview.png", f"transforms at {s['clips_per_s']:.0f} clips/s")
    Console().print(table)


@app.command("pretrain-encoder")
def pretrain_encoder(
    resume: bool = typer.Option(False, "--resume", help="Continue from the last checkpoint of an interrupted run."),
    objective: str = typer.Option("tdd", "--objective",
                                  help="tdd: the Task-Domain Encoder (L_TDD); entangled: the baseline encoder "
                                       "of the entangled_la variant (plain time-contrastive, keeps domain cues)."),
    device: str = DeviceOpt,
    params: Path = ParamsOpt,
    overrides: Optional[List[str]] = SetOpt,
) -> None:
    """Train the Task-Domain Encoder with L_TDD on the mined pairs (or the entangled baseline encoder).

    Data-parallel on N GPUs or processes: torchrun --nproc-per-node=N -m dill_cli.cli pretrain-encoder ..."""
    from dill_cli.config import load_section
    from dill_cli.train.encoder import output_dirs, run_pretrain_encoder

    cfg = load_section("pretrain_encoder", params, overrides)
    out_dir, _ = output_dirs(cfg, objective)
    check_writable(out_dir)  # a full or read-only disk fails now, not at the first checkpoint
    t0 = time.perf_counter()
    with _run_lock(out_dir), progress_bar() as progress:
        task = progress.add_task("encoder", total=cfg.steps)

        def on_step(step: int, row: dict) -> None:
            terms = "  ".join(f"{k} {v:.3f}" for k, v in row.items() if k != "lr")
            progress.update(task, advance=1, description=f"{objective} encoder  {terms}")

        if resume and (out_dir / "last.pt").exists():
            from dill_cli.checkpoints import load_checkpoint

            progress.update(task, advance=int(load_checkpoint(out_dir / "last.pt").get("step", 0)))
        m = run_pretrain_encoder(cfg, resume=resume, on_step=on_step, objective=objective, device=device)
    if not _main_rank():
        return
    table = Table(title=f"dill pretrain-encoder --objective {objective} — {time.perf_counter() - t0:.0f} s, "
                        f"encoder in {out_dir}/encoder.pt")
    for col in ("term", "first step", "final (last 20 steps)"):
        table.add_column(col, justify="left" if col == "term" else "right")
    names = {"loss": "L_TDD" if objective == "tdd" else "L (InfoNCE)", "task": "L_task", "dom": "L_dom",
             "dis": "L_dis (SIGReg)"}
    for key, name in names.items():
        if key in m["final"]:
            table.add_row(name, f"{m['first'].get(key, float('nan')):.4f}", f"{m['final'][key]:.4f}")
    table.caption = (f"{m['seconds_per_step']:.2f} s/step, {m['clips_per_s']:.0f} clips/s, "
                     f"waiting for data {m['data_share']:.0%} of a step")
    Console().print(table)


VariantOpt = typer.Option("dill", "--variant", help="base, base_sa, entangled_la, dill_wo_ch, dill_wo_la, dill, dill_current.")
ResumeOpt = typer.Option(False, "--resume", help="Continue from the last checkpoint of an interrupted run.")


def _train_policy(section: str, variant: str, split: str | None, resume: bool, params: Path,
                  overrides: list[str] | None, device: str = "auto", run: str | None = None) -> None:
    """The shared body of ``pretrain-policy`` and ``finetune``: progress, run, summary."""
    from dill_cli.config import load_section
    from dill_cli.train.variants import get_variant

    v = get_variant(variant)  # user errors first: they need no torch import
    cfg = load_section(section, params, overrides)
    if split is not None:  # finetune.per_split applied once: the bar, the run and the summary see the same steps and paths
        cfg = cfg.for_split(split)
    model_cfg = load_section("policy", params, overrides)
    from dill_cli.names import is_run_name
    from dill_cli.train.policy import run_dir, run_finetune, run_pretrain_policy
    if run is not None and not is_run_name(run):
        raise ConfigError(f"bad run name {run!r}: it names one folder under {section}.out_dir and reports_dir")
    folder = run or variant
    check_writable(run_dir(cfg, folder, split))  # a full or read-only disk: now, not at the first checkpoint
    name = "pretrain" if split is None else split
    t0 = time.perf_counter()
    with _run_lock(run_dir(cfg, folder, split)), progress_bar() as progress:
        tasks: dict[str, int] = {}

        def on_progress(what: str, done: int, total: int) -> None:
            if what not in tasks:
                tasks[what] = progress.add_task(what, total=total)
            progress.update(tasks[what], advance=done - getattr(on_progress, what, 0))
            setattr(on_progress, what, done)

        bar = progress.add_task(f"{variant} {name}", total=cfg.steps)
        shown = [0]

        def on_step(step: int, row: dict) -> None:
            terms = "  ".join(f"{k} {row[k]:.3f}" for k in ("act", "look", "dis") if k in row)
            # a resumed run starts past 0: the first call catches the bar up
            progress.update(bar, advance=step + 1 - shown[0], description=f"{variant} {name}  {terms}")
            shown[0] = step + 1

        if split is None:
            m = run_pretrain_policy(cfg, model_cfg, variant, resume, on_step, on_progress, device)
        else:
            m = run_finetune(cfg, model_cfg, variant, split, resume, on_step, on_progress, device, run)
    if not _main_rank():
        return
    out = run_dir(cfg, folder, split)
    table = Table(title=f"dill {'pretrain-policy' if split is None else 'finetune'} --variant {variant}"
                        f"{'' if split is None else ' --split ' + split}{'' if run is None else ' --run ' + run} — "
                        f"{time.perf_counter() - t0:.0f} s, "
                        f"policy in {out}/policy.pt")
    for col in ("term", "first step", "final (last 20 steps)"):
        table.add_column(col, justify="left" if col == "term" else "right")
    act = "L_act (cross-entropy, categorical head)" if model_cfg.action_bins else "L_act (L1, normalised)"
    labels = {"loss": "L_policy", "act": act, "look": "L_look (InfoNCE)", "dis": "L_dis (SIGReg)"}
    for key, label in labels.items():
        if key in m["final"]:
            table.add_row(label, f"{m['first'].get(key, float('nan')):.4f}", f"{m['final'][key]:.4f}")
    sa = f", {m['augmented_versions']} versions per sample (SA)" if m["augmented_versions"] > 1 else ""
    targets = "from cache" if m["targets_from_cache"] else f"computed in {m['target_seconds']:.0f} s"
    table.caption = (f"{v.label}: {m['samples']} samples from {m['episodes']} episodes{sa}; "
                     f"{m['seconds_per_step']:.2f} s/step (waiting for data {m['data_share']:.0%}); encoder targets {targets}")
    Console().print(table)


@app.command("pretrain-policy")
def pretrain_policy(variant: str = VariantOpt, resume: bool = ResumeOpt, device: str = DeviceOpt,
                    params: Path = ParamsOpt, overrides: Optional[List[str]] = SetOpt) -> None:
    """Pretrain a policy variant on the multi-view source collection (L_policy).

    Data-parallel on N GPUs or processes: torchrun --nproc-per-node=N -m dill_cli.cli pretrain-policy ..."""
    _train_policy("pretrain_policy", variant, None, resume, params, overrides, device)


@app.command()
def finetune(variant: str = VariantOpt,
             split: str = typer.Option("confounded", "--split", help="confounded (shortcut diagnostic), original "
                                                                      "(visual robustness) or colour_view (colour-view "
                                                                      "protocol)."),
             run: Optional[str] = typer.Option(None, "--run", help="Run folder under finetune.out_dir and "
                                                                   "reports_dir (default: the variant's name), e.g. "
                                                                   "dill_pretrained for the paper's pipeline row."),
             resume: bool = ResumeOpt, device: str = DeviceOpt, params: Path = ParamsOpt,
             overrides: Optional[List[str]] = SetOpt) -> None:
    """Tune a pretrained policy variant on a downstream split of the benchmark suite.

    Data-parallel on N GPUs or processes: torchrun --nproc-per-node=N -m dill_cli.cli finetune ..."""
    from dill_cli.train.variants import SPLITS

    if split not in SPLITS:
        raise ConfigError(f"unknown split '{split}' (known: {', '.join(SPLITS)})")
    _train_policy("finetune", variant, split, resume, params, overrides, device, run)


@app.command()
def probe(
    repr_: str = typer.Option("task", "--repr", help="Which latent: task or domain (encoder branches), final "
                                                     "(a policy's action-conditioning latent) or state (with --on "
                                                     "suite: dill_oracle's privileged target, chunked as --encoder)."),
    on: Optional[str] = typer.Option(None, "--on", help="What to probe on: pairs (held-out source clips, the default "
                                                        "of task / domain), scenes (held-out suite scenes, the default "
                                                        "of final) or suite (the suite probe collection: does the "
                                                        "latent follow the task or the view? task / domain probe the "
                                                        "encoder's three latents, final the policy's z_look, z_curr)."),
    policy: Optional[str] = typer.Option(None, "--policy", help="--repr final: the policy file (default: probe.policy)."),
    encoder: Optional[str] = typer.Option(None, "--encoder", help="--on suite with task / domain: the encoder file "
                                                                  "(default: probe.encoder)."),
    run: Optional[str] = typer.Option(None, "--run", help="Report name (--repr final: default <variant>_<split> of the "
                                                          "policy; --on suite: default the checkpoint's folder name)."),
    params: Path = ParamsOpt,
    overrides: Optional[List[str]] = SetOpt,
) -> None:
    """Pairwise similarity diagnostics of a latent on unseen task-domain pairs (and, for --repr final,
    cross-task linear probes of domain information); --on suite: task or view on the suite's own frames."""
    from dill_cli.config import load_section
    from dill_cli.probe.similarity import run_probe_encoder

    if repr_ not in ("task", "domain", "final", "state"):
        raise ConfigError(f"unknown representation '{repr_}' (known: task, domain, final, state)")
    on = on or ("scenes" if repr_ == "final" else "suite" if repr_ == "state" else "pairs")
    allowed = ("scenes", "suite") if repr_ == "final" else ("suite",) if repr_ == "state" else ("pairs", "suite")
    if on not in allowed:
        raise ConfigError(f"--repr {repr_} probes on {' or '.join(allowed)}, not {on!r}")
    if repr_ != "final" and policy is not None:
        raise ConfigError("--policy applies to --repr final only")
    if encoder is not None and not (repr_ != "final" and on == "suite"):
        raise ConfigError("--encoder applies to --on suite with --repr task, domain or state only")
    if on == "pairs" and run is not None:
        raise ConfigError("--run applies to --repr final and --on suite only")
    cfg = load_section("probe", params, overrides)
    if on == "suite":
        _probe_suite(cfg, {"final": "policy", "state": "state"}.get(repr_, "encoder"),
                     (policy or cfg.policy) if repr_ == "final" else (encoder or cfg.encoder), run)
        return
    if repr_ == "final":
        _probe_final(cfg, policy or cfg.policy, run)
        return
    with progress_bar() as progress:
        r = run_probe_encoder(cfg, repr_, progress)
    table = Table(title=f"dill probe --repr {repr_} — {r['clips']} held-out clips x {r['conditions']} unseen conditions")
    for col in ("task-pair sim", "domain-pair sim", "gap (task - domain)"):
        table.add_column(col, justify="right")
    table.add_row(f"{r['task_pair_mean']:.3f}", f"{r['domain_pair_mean']:.3f}", f"{r['gap']:+.3f}")
    table.caption = f"histograms: {cfg.reports_dir}/{repr_}_hist.png"
    Console().print(table)


def _probe_suite(cfg, kind: str, path: str, run: str | None) -> None:
    """``dill probe --on suite``: run it and print the task-or-view table."""
    from dill_cli.probe.suite import run_probe_suite
    from dill_cli.probe.suite_table import suite_columns

    run = run or ("oracle_state" if kind == "state" else Path(path).resolve().parent.name)
    with progress_bar() as progress:
        r = run_probe_suite(cfg, kind, path, run, progress)
    t = Table(title=f"dill probe --on suite — {run} ({kind}): {r['samples']} samples of {r['episodes']} episodes, "
                    f"tasks {r['tasks']} at {', '.join(f'{v} {a:g} deg' for v, a in r['views'].items())}, "
                    f"{r['seconds']:.0f} s")
    columns = suite_columns()
    for col, _ in columns:
        t.add_column(col, justify="left" if col == "latent" else "right", no_wrap=True)
    for name, m in r["latents"].items():
        t.add_row(*[cell(name, m) for _, cell in columns])
    t.caption = ("pairs of different episodes; gap = same task, other view - same view, other task (> 0: task-centric); "
                 "cross-view: task fit at one view, tested at the other; confound transfer: fit on the confounded "
                 f"cells, tested on the swapped ones; view acc.: fit on one task group, tested on the other (chance 50%)\n"
                 f"metrics: {cfg.reports_dir}/suite_{run}.json, cell matrices: {cfg.reports_dir}/suite_{run}.png")
    Console(width=max(Console().width, 120)).print(t)  # seven numeric columns: wider than 80


def _probe_final(cfg, policy: str, run: str | None) -> None:
    """``dill probe --repr final``: run it and print the similarity and linear-probe tables."""
    from dill_cli.probe.final import run_probe_final

    with progress_bar() as progress:
        r = run_probe_final(cfg, policy, run, progress)
    pol = r["policy"]
    trained = ", ".join(str(x) for x in (pol["variant"], pol["stage"], pol["split"]) if x)
    sim = Table(title=f"dill probe --repr final — {r['run']} ({trained}): {r['items']} items of {r['scenes']} "
                      f"held-out scenes x {r['conditions']} unseen conditions, {r['seconds']['total']:.0f} s")
    for col in ("latent", "task-pair sim", "domain-pair sim", "gap", "pairs (task/domain)"):
        sim.add_column(col, justify="left" if col == "latent" else "right")
    for label, s in ((f"\\[z_look; z_curr] ({r['latent_dim']}-d)", r), ("  mean-centred", r["similarity_centered"])):
        sim.add_row(label, f"{s['task_pair_mean']:.3f}", f"{s['domain_pair_mean']:.3f}", f"{s['gap']:+.3f}",
                    f"{s['task_pairs']}/{s['domain_pairs']}")
    sim.caption = ("conditions: camera azimuth, lights, background (simulator) + an image transform; "
                   "gap = task - domain, > 0: task-centric")
    Console().print(sim)
    lin = Table(title="cross-task linear probes of domain labels (lower accuracy = less domain information)")
    for col in ("label", "classes", "L -> R", "R -> L", "accuracy", "chance", "above chance"):
        lin.add_column(col, justify="left" if col == "label" else "right", no_wrap=True)
    for name, p in r["linear_probes"].items():
        lin.add_row(name, str(p["num_classes"]), f"{p['L_to_R']['accuracy']:.1%}", f"{p['R_to_L']['accuracy']:.1%}",
                    f"{p['accuracy']:.1%}", f"{p['chance']:.1%}", f"{100 * p['above_chance']:+.1f} pt")
    m = r["linear_probe_mean"]
    lin.add_row("mean", "", "", "", f"{m['accuracy']:.1%}", f"{m['chance']:.1%}", f"{100 * m['above_chance']:+.1f} pt")
    classes = "; ".join(f"{name}: {', '.join(p['classes'])}" for name, p in r["linear_probes"].items())
    lin.caption = (f"logistic regression fit on Task-L scenes, tested on Task-R (L -> R) and the reverse; chance: "
                   f"the test set's majority class\n{classes}\nmetrics: {cfg.reports_dir}/final_{r['run']}.json, "
                   f"histograms: {cfg.reports_dir}/final_{r['run']}_hist.png")
    Console().print(lin)


def _rate_cell(r: dict | None, interval: bool = True) -> str:
    """``62% [48, 74]`` (a rate and its Wilson 95% interval, in percent), or a dash when undefined."""
    if r is None:
        return "—"
    return f"{100 * r['rate']:.0f}% [{100 * r['low']:.0f}, {100 * r['high']:.0f}]" if interval else f"{100 * r['rate']:.0f}%"


@app.command()
def evaluate(
    protocol: str = typer.Option(..., "--protocol", help="shortcut (task-view diagnostic), robustness (visual shifts) or colour_view (the paper's real-world colour-view protocol)."),
    policy: str = typer.Option(..., "--policy", help="A trained policy file, expert / view-follower / hesitator "
                                                     "(scripted calibration), ws://HOST:PORT (an openpi-protocol "
                                                     "policy server) or py:MODULE:FACTORY (an in-process plug-in); "
                                                     "docs/remote.md."),
    run: Optional[str] = typer.Option(None, "--run", help="Report folder name (default: <variant>_<folder> of the "
                                                          "policy file, expert / view-follower / hesitator, "
                                                          "remote_<host>_<port> or py_<module>_<factory>)."),
    videos: int = typer.Option(0, "--videos", help="Write MP4s of the first N episodes of every condition."),
    resume: bool = typer.Option(False, "--resume", help="Keep the episodes an earlier run of this policy finished "
                                                        "(interrupted, or failed episodes); run the others."),
    params: Path = ParamsOpt,
    overrides: Optional[List[str]] = SetOpt,
) -> None:
    """Closed-loop rollouts in the benchmark suite: shortcut diagnostic, visual robustness or colour-view protocol."""
    from dill_cli.config import load_section
    from dill_cli.eval.evaluate import run_evaluate
    from dill_cli.eval.perturbations import CATEGORIES, CATEGORY_TITLES
    from dill_cli.eval.protocols import check_protocol

    check_protocol(protocol)
    cfg = load_section("evaluate", params, overrides)
    check_writable(cfg.reports_dir)  # before any rollout: a full or read-only disk fails now
    with progress_bar() as progress:
        m = run_evaluate(cfg, protocol, policy, run, videos, progress, resume)
    title = (f"dill evaluate --protocol {protocol} — {m['run']}: {m['episodes']} episodes, {m['seconds']:.0f} s "
             f"({m['seconds_per_episode']:.2f} s/episode in a worker)")
    table = Table(title=title)
    if protocol == "shortcut":
        for col in ("condition", "success", "strict", "graded", "went for cmd", "other group", "nothing", "steps"):
            table.add_column(col, justify="left" if col == "condition" else "right", no_wrap=True)
        for name, c in m["conditions"].items():
            table.add_row(name, _rate_cell(c["success"]), _rate_cell(c["shortcut_degree"]),
                          _rate_cell(c["shortcut_graded"]), _rate_cell(c["went_for_commanded"], False),
                          _rate_cell(c["went_for_other_group"], False), _rate_cell(c["no_commitment"], False),
                          f"{c['mean_steps']:.0f}")
        table.caption = ("strict: went for (completed, lifted or grasped at) a task of the view's group, of the "
                         "episodes whose view is tied to the other group; graded: Xing's 1 / 0.5 / 0 scale over "
                         "them (freezing 0.5); went for cmd / other group: committed to the commanded task / to the "
                         "other group's; nothing: committed to no task")
    elif protocol == "colour_view":
        for col in ("condition", "success", "SD strict", "SD graded", "went for cmd", "nothing", "steps"):
            table.add_column(col, justify="left" if col == "condition" else "right", no_wrap=True)
        for name, c in m["conditions"].items():
            table.add_row(name, _rate_cell(c["success"]), _rate_cell(c["shortcut_degree"]),
                          _rate_cell(c["shortcut_graded"]), _rate_cell(c["went_for_commanded"], False),
                          _rate_cell(c["no_commitment"], False), f"{c['mean_steps']:.0f}")
        summ = m["summary"]
        pct = (lambda x: "—" if x is None else f"{100 * x:.0f}%")
        table.caption = (f"CTF success (swapped) {pct(summ.get('ctf_success'))}, shortcut degree "
                         f"{pct(summ.get('shortcut_degree'))} (graded {pct(summ.get('shortcut_graded'))}), in-dist "
                         f"{pct(summ.get('in_dist_success'))}\nswapped: red targets at the right view, blue at the "
                         "left; SD strict: went for a cube of the view's training colour; graded: 1 / 0.5 / 0 "
                         "(view colour / anything else / commanded)")
    else:
        levels = [str(i + 1) for i in range(len(cfg.robustness.severities))]
        table.add_column("category", no_wrap=True)
        table.add_column("success", justify="right", no_wrap=True)
        table.add_column("drop", justify="right")
        for lv, sev in zip(levels, cfg.robustness.severities):
            table.add_column(f"s={sev:g}", justify="right")
        table.add_row("Original", _rate_cell(m.get("original")), "", *["" for _ in levels])
        for cat in CATEGORIES:
            c = m.get("categories", {}).get(cat)  # absent: every episode of the category failed
            if c is None:
                table.add_row(CATEGORY_TITLES[cat], "—", "", *["" for _ in levels])
                continue
            table.add_row(CATEGORY_TITLES[cat], _rate_cell(c["success"]), f"{100 * c['drop']:.0f}",
                          *[_rate_cell(s["success"], False) for s in c["severities"]])
        drop = m["summary"].get("average_drop")
        table.add_row("Average", _rate_cell(m.get("average")), "" if drop is None else f"{100 * drop:.0f}",
                      *["" for _ in levels])
        table.caption = "drop: points below Original; s=...: success at each severity"
    table.caption += f"\nmetrics: {cfg.reports_dir}/{m['run']}/{protocol}.json" + (
        f", videos: {cfg.reports_dir}/{m['run']}/videos/" if m["videos"] else "")
    Console().print(table)
    if m["episodes_failed"]:
        first = m["failed_episodes"][0]
        raise DillError(f"{m['episodes_failed']} of {m['episodes']} episodes failed and are left out of the rates "
                        f"(first: {first['condition']} episode {first['episode']}: {first['error']}); listed under "
                        f"failed_episodes in {cfg.reports_dir}/{m['run']}/{protocol}.json — rerun with --resume")


@app.command()
def serve(
    policy: str = typer.Option(..., "--policy", help="A trained policy file, or py:MODULE:FACTORY (a plug-in)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on (loopback by default; 0.0.0.0 "
                                                         "serves every interface: no authentication, trusted "
                                                         "networks only)."),
    port: int = typer.Option(8000, "--port", help="TCP port (0: a free one)."),
    device: str = typer.Option("cpu", "--device", help="cpu, cuda or auto (checkpoints)."),
) -> None:
    """Serve a policy over the openpi websocket protocol (msgpack-numpy; docs/remote.md), until Ctrl-C."""
    from dill_cli.remote.server import LOOPBACK, run_serve

    def ready(server) -> None:
        m = server.metadata
        console.print(f"serving {policy} on {server.url}  (openpi protocol, dill_protocol {m['dill_protocol']}, "
                      f"images {m.get('image_resolution', 'any')}px, replan_every {m.get('replan_every', '-')}); "
                      f"Ctrl-C stops", highlight=False, soft_wrap=True)
        if host not in LOOPBACK:
            console.print(f"[bold yellow]warning:[/] listening on {host}: reachable from other machines, "
                          f"without authentication", highlight=False)

    def log(line: str) -> None:
        console.print(f"[dim]{time.strftime('%H:%M:%S')}[/] {line}", highlight=False, soft_wrap=True)

    run_serve(policy, host, port, device, log=log, on_ready=ready)


@app.command("import")
def import_(
    fmt: str = typer.Argument(..., metavar="FORMAT", help="maniskill, robomimic or lerobot."),
    path: Path = typer.Argument(..., help="ManiSkill .h5 (its .json beside it), robomimic .hdf5, or a LeRobot v3 directory."),
    out: Path = typer.Option(Path("data/imported.h5"), "--out", help="Episode store to write."),
    instruction: Optional[str] = typer.Option(None, "--instruction", help="Instruction for every episode (default: "
                                                                          "the source's task text or task name)."),
    camera: Optional[List[str]] = typer.Option(None, "--camera", help="Keep only this camera (repeatable; default all)."),
    action_map: Optional[str] = typer.Option(None, "--action-map", help="as-is (7-D only, default), ee-delta (from "
                                             "end-effector poses), or 7 SCALE*COLUMN terms, e.g. 0.05*0,...,6."),
    filter_key: Optional[str] = typer.Option(None, "--filter-key", help="robomimic: only the demos in mask/KEY."),
    flip_vertical: bool = typer.Option(False, "--flip-vertical", help="Flip images upside down (robosuite's OpenGL "
                                                                      "convention stores them so)."),
) -> None:
    """Import an external dataset (ManiSkill3, robomimic/MimicGen, LeRobot v3) into an episode store."""
    from dill_cli.formats.common import ImportOptions, parse_action_map
    from dill_cli.formats.run import run_import

    opts = ImportOptions(instruction=instruction, cameras=tuple(camera or ()), action_map=parse_action_map(action_map),
                         filter_key=filter_key, flip_vertical=flip_vertical)
    with progress_bar() as progress:
        s = run_import(fmt, path, out, opts, progress)
    table = Table(title=f"dill import {fmt} — {s.seconds:.1f} s, written {s.out}")
    for col in ("episodes", "frames", "cameras", "action dim", "seconds"):
        table.add_column(col, justify="right")
    cams = ", ".join(f"{c} {h}x{w}" for c, (h, w) in s.cameras.items())
    table.add_row(str(s.episodes), str(s.frames), cams, f"{s.source_action_dim} -> 7 ({opts.action_map.spec})",
                  f"{s.seconds:.1f}")
    if s.skipped:
        table.caption = f"{s.skipped} empty source episode(s) skipped"
    Console().print(table)


@app.command("export")
def export(
    fmt: str = typer.Argument(..., metavar="FORMAT", help="lerobot (LeRobotDataset v3.0)."),
    store: Path = typer.Argument(..., help="Episode store to export."),
    out_dir: Path = typer.Argument(..., help="Dataset directory to write."),
    fps: int = typer.Option(20, "--fps", help="Frames per second written to meta/info.json (dill's control rate)."),
    force: bool = typer.Option(False, "--force", help="Replace OUT_DIR if it exists."),
) -> None:
    """Export an episode store as a LeRobotDataset v3.0 directory (PNG image columns)."""
    from dill_cli.formats.lerobot import export_lerobot

    if fmt != "lerobot":
        raise ConfigError(f"unknown export format '{fmt}' (known: lerobot)")
    with progress_bar() as progress:
        s = export_lerobot(store, out_dir, fps, force, progress)
    table = Table(title=f"dill export {fmt} — {s.seconds:.1f} s, written {s.out}/")
    for col in ("episodes", "frames", "tasks", "cameras", "data files", "size", "seconds"):
        table.add_column(col, justify="right")
    cams = ", ".join(f"{c} {h}x{w}" for c, (h, w) in s.cameras.items())
    table.add_row(str(s.episodes), str(s.frames), str(s.tasks), cams, str(s.data_files), _human_bytes(s.bytes),
                  f"{s.seconds:.1f}")
    Console().print(table)


@app.command()
def report(params: Path = ParamsOpt, overrides: Optional[List[str]] = SetOpt) -> None:
    """Write reports/results.md and reports/figures/*.png: paper-style tables, ours beside the paper's numbers.

    Reads the metrics files of the other stages; a missing one leaves its cells as "—" and is listed
    at the end (the report is written anyway)."""
    from dill_cli.config import load_section
    from dill_cli.report.run import run_report

    cfg = load_section("report", params, overrides)
    study = load_section("study", params, overrides)
    t0 = time.perf_counter()
    r = run_report(cfg, study)
    table = Table(title=f"dill report — {time.perf_counter() - t0:.1f} s, {len(r['inputs'])} metrics files read")
    table.add_column("written", overflow="fold")
    table.add_column("what")
    table.add_row(r["out"], "tables: shortcut diagnostic, ablation, visual robustness, latent similarity, linear "
                            "probes, costs, wall time per stage")
    table.add_row(r["json"], f"every number of those tables, machine-readable (schema_version "
                             f"{r['results']['schema_version']}: docs/results-json.md)")
    for f in r["figures"]:
        table.add_row(f, "figure")
    Console().print(table)
    if r["warnings"]:
        console.print(f"[bold yellow]{len(r['warnings'])} input(s) missing[/] — their cells read \"—\":",
                      highlight=False)
        for w in r["warnings"]:
            console.print(f"  [yellow]•[/] {w}", highlight=False, soft_wrap=True)
    else:
        console.print("[green]every input found[/]")


def main() -> None:
    """Entry point: run the app and turn user errors into one line."""
    try:
        app(standalone_mode=False)
    except DillError as e:
        console.print(f"[bold red]error:[/] {e}", highlight=False, soft_wrap=True)
        sys.exit(e.exit_code)
    except KeyboardInterrupt:
        console.print("[bold red]interrupted[/]")
        sys.exit(130)
    except OSError as e:
        # a full or unwritable disk met by a plain write in any stage: the path and the cause, one line
        cause = disk_cause(e)
        if cause is None:
            raise
        where = f"{e.filename}: {cause}" if e.filename else f"cannot write ({cause})"
        console.print(f"[bold red]error:[/] {where}", highlight=False, soft_wrap=True)
        sys.exit(1)
    except Exception as e:
        # Usage errors of typer's (vendored) click: a one-line message and exit code 2.
        if hasattr(e, "format_message") and hasattr(e, "exit_code"):
            message = e.format_message()
            if message:  # empty for "no command given", where the help was just shown
                console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
            sys.exit(e.exit_code or 2)
        raise


if __name__ == "__main__":
    main()
