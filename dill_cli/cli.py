"""The ``dill`` command line: one thin command per stage.

Each command parses its options, loads its ``params.yaml`` section (with ``--set``
overrides) and calls one ``run_<stage>`` function. Errors the user can fix end with one
red line and a non-zero exit code (2 for configuration errors), never a traceback.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from dill_cli.errors import ConfigError, DillError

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


def progress_bar() -> Progress | LineProgress:
    """A live bar on a terminal, progress lines elsewhere."""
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
    split: List[str] = typer.Option(None, "--split", help="source, confounded or original (repeatable; default all)."),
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
    with progress_bar() as progress:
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
    t0 = time.perf_counter()
    with progress_bar() as progress:
        s = run_augment(cfg, progress)
    table = Table(title=f"dill augment — {time.perf_counter() - t0:.0f} s, files in {cfg.data_dir}/ and reports/augment/")
    table.add_column("output", no_wrap=True)
    table.add_column("what")
    table.add_row("textures.npz", f"{s['textures']} textures (table/floor/wall), {s['textures_seconds']:.1f} s")
    if "view_frames" in s:
        table.add_row("source_views.h5", f"{s['view_frames']} re-rendered frames, {s['views_seconds']:.0f} s")
    table.add_row("pairs.npz", f"{s['task_items']} task + {s['domain_items']} domain items over "
                               f"{s['train_episodes']} episodes ({s['holdout_episodes']} held out), "
                               f"{s['transform_types']} transform types")
    table.add_row("preview.png", f"transforms at {s['clips_per_s']:.0f} clips/s")
    Console().print(table)


@app.command("pretrain-encoder")
def pretrain_encoder(
    resume: bool = typer.Option(False, "--resume", help="Continue from the last checkpoint of an interrupted run."),
    params: Path = ParamsOpt,
    overrides: Optional[List[str]] = SetOpt,
) -> None:
    """Train the Task-Domain Encoder with L_TDD on the mined pairs."""
    from dill_cli.config import load_section
    from dill_cli.train.encoder import run_pretrain_encoder

    cfg = load_section("pretrain_encoder", params, overrides)
    t0 = time.perf_counter()
    with progress_bar() as progress:
        task = progress.add_task("encoder", total=cfg.steps)

        def on_step(step: int, row: dict) -> None:
            progress.update(task, advance=1, description=(
                f"encoder  loss {row['loss']:.3f}  task {row['task']:.3f}  dom {row['dom']:.3f}  dis {row['dis']:.4f}"))

        if resume and (Path(cfg.out_dir) / "last.pt").exists():
            from dill_cli.train.checkpoint import load_checkpoint

            progress.update(task, advance=int(load_checkpoint(Path(cfg.out_dir) / "last.pt").get("step", 0)))
        m = run_pretrain_encoder(cfg, resume=resume, on_step=on_step)
    table = Table(title=f"dill pretrain-encoder — {time.perf_counter() - t0:.0f} s, encoder in {cfg.out_dir}/encoder.pt")
    for col in ("term", "first step", "final (last 20 steps)"):
        table.add_column(col, justify="left" if col == "term" else "right")
    for key, name in (("loss", "L_TDD"), ("task", "L_task"), ("dom", "L_dom"), ("dis", "L_dis (SIGReg)")):
        table.add_row(name, f"{m['first'].get(key, float('nan')):.4f}", f"{m['final'][key]:.4f}")
    table.caption = (f"{m['seconds_per_step']:.2f} s/step, {m['clips_per_s']:.0f} clips/s, "
                     f"data preparation {m['data_share']:.0%} of a step")
    Console().print(table)


@app.command()
def probe(
    repr_: str = typer.Option("task", "--repr", help="Which latent: task or domain (encoder branches)."),
    params: Path = ParamsOpt,
    overrides: Optional[List[str]] = SetOpt,
) -> None:
    """Pairwise similarity diagnostics of a latent on unseen task-domain pairs."""
    from dill_cli.config import load_section
    from dill_cli.probe.similarity import run_probe_encoder

    if repr_ not in ("task", "domain"):
        raise ConfigError(f"unknown representation '{repr_}' (known: task, domain)")
    cfg = load_section("probe", params, overrides)
    with progress_bar() as progress:
        r = run_probe_encoder(cfg, repr_, progress)
    table = Table(title=f"dill probe --repr {repr_} — {r['clips']} held-out clips x {r['conditions']} unseen conditions")
    for col in ("task-pair sim", "domain-pair sim", "gap (task - domain)"):
        table.add_column(col, justify="right")
    table.add_row(f"{r['task_pair_mean']:.3f}", f"{r['domain_pair_mean']:.3f}", f"{r['gap']:+.3f}")
    table.caption = f"histograms: {cfg.reports_dir}/{repr_}_hist.png"
    Console().print(table)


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
