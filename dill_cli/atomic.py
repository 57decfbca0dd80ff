"""Write-then-rename, so that a killed run never leaves a half-written output that looks valid."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator


def temp_path_for(path: Path, keep_suffix: bool = False) -> Path:
    """A sibling temporary path (same filesystem, so the final rename is atomic).

    ``keep_suffix`` ends it with ``path``'s suffix, for writers that pick the format by the
    file name (cv2.VideoWriter).
    """
    if keep_suffix:
        return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, keep_suffix: bool = False) -> Iterator[Path]:
    """Yield a temporary path; on success rename it onto ``path``, on error delete it.

    The previous content of ``path``, if any, stays intact until the rename.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path_for(path, keep_suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    with atomic_output(path) as tmp:
        tmp.write_text(text)
