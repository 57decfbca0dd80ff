"""The terminal side that every command shares (a bottom module: imports only ``errors`` and ``atomic``).

* ``console``: rich on stderr, where progress, warnings and errors go (the summary tables go to stdout);
* :func:`progress_bar`: a live bar on a terminal, occasional lines elsewhere, nothing on non-zero torchrun ranks;
* :func:`main_rank` and :func:`run_lock`: rank 0 of a torchrun launch reports for the run and holds its lock;
* :func:`human_bytes`: file sizes in the summary tables;
* :func:`run_app`: runs the typer app and turns the errors a user can fix into one red line and an exit code.

Each stage's own summary table lives beside the stage (``<stage module>_summary.py``), not here.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from dill_cli.atomic import output_lock
from dill_cli.errors import DillError, disk_cause

console = Console(stderr=True)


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


def main_rank() -> bool:
    """False in the non-zero ranks of a torchrun launch (read from its RANK variable, so the
    CLI needs no torch import): they train silently and print no summary."""
    return int(os.environ.get("RANK", "0") or 0) == 0


def run_lock(out_dir: Path):
    """One training run per output directory (its ``last.pt`` and checkpoints), held by rank 0 only:
    the other torchrun ranks of the same run write nothing there."""
    return output_lock(out_dir) if main_rank() else contextlib.nullcontext()


def progress_bar() -> Progress | LineProgress:
    """A live bar on a terminal, progress lines elsewhere (nothing on non-zero torchrun ranks)."""
    if not main_rank():
        return _SilentProgress()
    if not console.is_terminal:
        return LineProgress()
    return Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), TextColumn("eta"), TimeRemainingColumn(), console=console)


def human_bytes(n: float) -> str:
    """``512 B``, ``1.5 KB``, ... ``2.0 GB`` (powers of 1024)."""
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GB"


def show(*renderables, min_width: int = 0) -> None:
    """Print a stage's summary on stdout, at least ``min_width`` columns wide (a wide table on a narrow terminal
    or in a log)."""
    out = Console(width=max(Console().width, min_width)) if min_width else Console()
    for r in renderables:
        out.print(r)


def run_app(app) -> None:
    """Run the typer ``app``; the errors a user can fix end with one red line and an exit code, never a traceback."""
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
