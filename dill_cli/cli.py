"""The ``dill`` command line: one thin command per stage.

Each command parses its options, loads its ``params.yaml`` section (with ``--set``
overrides), calls one ``run_<stage>`` function and prints the summary table that the
stage's own module builds (``<stage module>_summary.py`` beside it: editing one stage's
table re-runs only that stage under DVC). Progress bars, the run lock and the error lines
are :mod:`dill_cli.console`'s: errors the user can fix end with one red line and a
non-zero exit code (2 for configuration errors), never a traceback.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import List, Optional

import typer

from dill_cli.atomic import check_writable, output_lock
from dill_cli.console import console, main_rank, progress_bar, run_app, run_lock, show
from dill_cli.errors import ConfigError

os.environ.setdefault("MUJOCO_GL", "egl")

app = typer.Typer(
    name="dill",
    help="Train and audit robot VLA policies with Domain-Invariant Latent Lookahead (DILL).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Train and audit robot VLA policies with Domain-Invariant Latent Lookahead (DILL)."""

ParamsOpt = typer.Option(Path("params.yaml"), "--params", help="Parameters file (YAML).")
SetOpt = typer.Option(None, "--set", help="Override a parameter: --set collect.resolution=32 (repeatable).")
DeviceOpt = typer.Option("auto", "--device", help="auto (cuda if available, else cpu), cpu or cuda (bf16 autocast). "
                                                  "Under torchrun each process takes the GPU of its LOCAL_RANK.")


@app.command()
def collect(
    split: List[str] = typer.Option(None, "--split", help="source, confounded, original, colour_view or suite_probe (repeatable; default all)."),
    params: Path = ParamsOpt,
    overrides: Optional[List[str]] = SetOpt,
) -> None:
    """Record expert demonstrations: the multi-view source collection and the suite's splits."""
    from dill_cli.config import load_section
    from dill_cli.data.collect import SPLITS, run_collect
    from dill_cli.data.collect_summary import collect_table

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
    show(collect_table(summaries, cfg.out_dir, time.perf_counter() - t0))


@app.command()
def augment(params: Path = ParamsOpt, overrides: Optional[List[str]] = SetOpt) -> None:
    """Build the texture pool, re-render extra source views, mine positive pairs, write a preview."""
    from dill_cli.config import load_section
    from dill_cli.data.augment import run_augment
    from dill_cli.data.augment_summary import augment_table

    cfg = load_section("augment", params, overrides)
    check_writable(cfg.data_dir)  # a full or read-only disk fails now, not after the textures and views
    t0 = time.perf_counter()
    with progress_bar() as progress:
        s = run_augment(cfg, progress)
    show(augment_table(s, cfg.data_dir, time.perf_counter() - t0))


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
    from dill_cli.train.artifact import run_encoder_stage
    from dill_cli.train.encoder import output_dirs
    from dill_cli.train.encoder_summary import encoder_progress, encoder_table

    cfg = load_section("pretrain_encoder", params, overrides)
    out_dir, _ = output_dirs(cfg, objective)
    check_writable(out_dir)  # a full or read-only disk fails now, not at the first checkpoint
    t0 = time.perf_counter()
    with run_lock(out_dir), progress_bar() as progress:
        on_step = encoder_progress(progress, cfg.steps, objective, out_dir, resume)
        m = run_encoder_stage(cfg, resume=resume, on_step=on_step, objective=objective, device=device)
    if main_rank():
        show(encoder_table(m, objective, out_dir, time.perf_counter() - t0))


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
    from dill_cli.train.policy_summary import policy_progress, policy_table
    if run is not None and not is_run_name(run):
        raise ConfigError(f"bad run name {run!r}: it names one folder under {section}.out_dir and reports_dir")
    folder = run or variant
    check_writable(run_dir(cfg, folder, split))  # a full or read-only disk: now, not at the first checkpoint
    name = "pretrain" if split is None else split
    t0 = time.perf_counter()
    with run_lock(run_dir(cfg, folder, split)), progress_bar() as progress:
        on_step, on_progress = policy_progress(progress, variant, name, cfg.steps)
        if split is None:
            m = run_pretrain_policy(cfg, model_cfg, variant, resume, on_step, on_progress, device)
        else:
            m = run_finetune(cfg, model_cfg, variant, split, resume, on_step, on_progress, device, run)
    if main_rank():
        show(policy_table(m, variant=variant, label=v.label, split=split, run=run, out=run_dir(cfg, folder, split),
                          action_bins=model_cfg.action_bins, seconds=time.perf_counter() - t0))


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
    _probe_pairs(cfg, repr_)


def _probe_pairs(cfg, repr_: str) -> None:
    """``dill probe --repr task|domain`` (on pairs): run it and print the similarity table."""
    from dill_cli.probe.similarity import run_probe_encoder
    from dill_cli.probe.similarity_summary import similarity_table

    with progress_bar() as progress:
        r = run_probe_encoder(cfg, repr_, progress)
    show(similarity_table(r, repr_, cfg.reports_dir))


def _probe_suite(cfg, kind: str, path: str, run: str | None) -> None:
    """``dill probe --on suite``: run it and print the task-or-view table."""
    from dill_cli.probe.suite import run_probe_suite
    from dill_cli.probe.suite_summary import SUITE_TABLE_WIDTH, suite_table

    run = run or ("oracle_state" if kind == "state" else Path(path).resolve().parent.name)
    with progress_bar() as progress:
        r = run_probe_suite(cfg, kind, path, run, progress)
    show(suite_table(r, run, kind, cfg.reports_dir), min_width=SUITE_TABLE_WIDTH)


def _probe_final(cfg, policy: str, run: str | None) -> None:
    """``dill probe --repr final``: run it and print the similarity and linear-probe tables."""
    from dill_cli.probe.final import run_probe_final
    from dill_cli.probe.final_summary import final_tables

    with progress_bar() as progress:
        r = run_probe_final(cfg, policy, run, progress)
    show(*final_tables(r, cfg.reports_dir))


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
    from dill_cli.eval.evaluate_summary import check_failed_episodes, evaluate_table
    from dill_cli.eval.protocols import check_protocol

    check_protocol(protocol)
    cfg = load_section("evaluate", params, overrides)
    check_writable(cfg.reports_dir)  # before any rollout: a full or read-only disk fails now
    with progress_bar() as progress:
        m = run_evaluate(cfg, protocol, policy, run, videos, progress, resume)
    show(evaluate_table(m, protocol, cfg.reports_dir, cfg.robustness.severities))
    check_failed_episodes(m, protocol, cfg.reports_dir)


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
    from dill_cli.remote.server import run_serve
    from dill_cli.remote.serve_log import log, on_ready

    run_serve(policy, host, port, device, log=log, on_ready=on_ready(policy, host))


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
    from dill_cli.formats.summary import import_table

    opts = ImportOptions(instruction=instruction, cameras=tuple(camera or ()), action_map=parse_action_map(action_map),
                         filter_key=filter_key, flip_vertical=flip_vertical)
    with progress_bar() as progress:
        s = run_import(fmt, path, out, opts, progress)
    show(import_table(s, fmt, opts.action_map.spec))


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
    from dill_cli.formats.summary import export_table

    if fmt != "lerobot":
        raise ConfigError(f"unknown export format '{fmt}' (known: lerobot)")
    with progress_bar() as progress:
        s = export_lerobot(store, out_dir, fps, force, progress)
    show(export_table(s, fmt))


@app.command()
def report(params: Path = ParamsOpt, overrides: Optional[List[str]] = SetOpt) -> None:
    """Write reports/results.md and reports/figures/*.png: paper-style tables, ours beside the paper's numbers.

    Reads the metrics files of the other stages; a missing one leaves its cells as "—" and is listed
    at the end (the report is written anyway)."""
    from dill_cli.config import load_section
    from dill_cli.report.run import run_report
    from dill_cli.report.summary import show_report

    cfg = load_section("report", params, overrides)
    study = load_section("study", params, overrides)
    t0 = time.perf_counter()
    r = run_report(cfg, study)
    show_report(r, time.perf_counter() - t0)


def main() -> None:
    """Entry point: run the app and turn user errors into one line."""
    run_app(app)


if __name__ == "__main__":
    main()
