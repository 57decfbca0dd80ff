"""``dill import``: the format's reader over the source, converted into an episode store."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Iterator

from dill_cli.data.store import EpisodeWriter
from dill_cli.errors import ConfigError, DataError
from dill_cli.formats.common import FORMATS, ImportOptions, ImportSummary, Reader
from dill_cli.formats.lerobot import LeRobotReader
from dill_cli.formats.maniskill import ManiSkillReader
from dill_cli.formats.robomimic import RobomimicReader
from dill_cli.sim.recording import EpisodeRecord

__all__ = ["open_reader", "run_import"]


def open_reader(fmt: str, path: str | os.PathLike, opts: ImportOptions) -> Reader:
    """The reader of ``fmt`` over ``path``; unknown formats are a ConfigError (exit code 2)."""
    path = Path(path)
    if fmt not in FORMATS:
        raise ConfigError(f"unknown import format '{fmt}' (known: {', '.join(FORMATS)})")
    if opts.filter_key and fmt != "robomimic":
        raise ConfigError("--filter-key applies to robomimic files only")
    if fmt == "maniskill":
        return ManiSkillReader(path, opts)
    if fmt == "robomimic":
        return RobomimicReader(path, opts)
    return LeRobotReader(path, opts)


def _guarded(records: Iterator[EpisodeRecord | None], path, fmt: str) -> Iterator[EpisodeRecord | None]:
    """``records``, with low-level read errors (a damaged HDF5 chunk, a bad parquet page) as one DataError."""
    try:
        yield from records
    except (KeyError, OSError, ValueError, TypeError, IndexError) as e:
        raise DataError(f"{path}: cannot read the {fmt} data ({type(e).__name__}: {e})") from None


def run_import(fmt: str, path: str | os.PathLike, out: str | os.PathLike, opts: ImportOptions,
               progress=None) -> ImportSummary:
    """Convert ``path`` (format ``fmt``) into the episode store ``out``.

    The store is written to a temporary file and renamed onto ``out`` only when every
    episode converted: a failed import leaves an existing ``out`` exactly as it was.
    """
    t0 = time.perf_counter()
    out = Path(out)
    with open_reader(fmt, path, opts) as reader:
        meta = {"import": {"format": fmt, "path": str(path), "instruction": opts.instruction,
                           "cameras": list(opts.cameras), "action_map": opts.action_map.spec,
                           "filter_key": opts.filter_key, "flip_vertical": opts.flip_vertical},
                "source": reader.meta}
        task = progress.add_task(f"import {fmt}", total=len(reader)) if progress else None
        episodes = skipped = frames = 0
        sizes: dict[str, tuple[int, int]] = {}
        with EpisodeWriter(out, meta) as writer:
            for rec in _guarded(reader.records(), path, fmt):
                if rec is None:
                    skipped += 1
                else:
                    where = f"{path}: episode {episodes + skipped} ({rec.attrs.get('source_episode', '')})"
                    for cam, track in rec.cameras.items():
                        hw = tuple(track.rgb.shape[1:3])
                        if sizes.setdefault(cam, hw) != hw:
                            raise DataError(f"{where}: camera {cam} images are {hw[0]}x{hw[1]}, earlier episodes "
                                            f"{sizes[cam][0]}x{sizes[cam][1]} (one size per camera)")
                    try:
                        writer.append(rec)
                    except ValueError as e:
                        raise DataError(f"{where}: {e}") from None
                    episodes += 1
                    frames += rec.num_steps
                if progress:
                    progress.update(task, advance=1)
            if episodes == 0:
                raise DataError(f"{path}: no episodes with steps to import")
    return ImportSummary(str(out), episodes, skipped, frames, sizes, reader.source_action_dim,
                         time.perf_counter() - t0)
