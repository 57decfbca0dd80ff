"""Atomic, verified torch checkpoints: the file layer under training's resume and the
self-contained policy checkpoint (a bottom module: imports nothing above ``atomic`` and ``errors``).

Integrity: ``torch.save`` writes a zip archive whose every member carries a CRC-32, but
``torch.load`` never checks them (a flipped byte in a weight loads as a silently wrong value).
:func:`load_checkpoint` checks every member's CRC before unpickling anything, so a damaged
checkpoint is one DataError naming the file and the member, never a model.

Kinds: every loader says what it expects (:data:`ENCODER_KIND`, :data:`POLICY_KIND`,
:data:`TRAINING_STATE_KIND`); a file of another kind, or a foreign torch file, is one line
naming what was expected and what was found.
"""

from __future__ import annotations

import os
import zipfile
import zlib
from pathlib import Path
from typing import Any

import torch

from dill_cli.atomic import atomic_output
from dill_cli.errors import DataError

__all__ = ["ENCODER_KIND", "POLICY_KIND", "TRAINING_STATE_KIND", "checkpoint_kind", "save_checkpoint",
           "load_checkpoint", "verify_checkpoint"]

ENCODER_KIND = "task_domain_encoder"
POLICY_KIND = "dill_policy"
#: the resume state of a training run (``last.pt``): it records no kind, its keys say what it is
TRAINING_STATE_KIND = "training_state"
_TRAINING_STATE_KEYS = frozenset({"model", "opt", "sched", "step"})

_DESCRIPTIONS = {
    ENCODER_KIND: "a dill encoder checkpoint (encoder.pt, written by `dill pretrain-encoder`)",
    POLICY_KIND: "a dill policy checkpoint (policy.pt, written by `dill pretrain-policy` or `dill finetune`)",
    TRAINING_STATE_KIND: "a dill training state (last.pt, the resume point of a training run)",
}

# (resolved path, size, mtime_ns) of the files whose CRCs were checked in this process
_VERIFIED: set[tuple[str, int, int]] = set()


def checkpoint_kind(ck: Any) -> str | None:
    """The kind of a loaded checkpoint (one of the ``*_KIND`` names), or None for a foreign object."""
    if not isinstance(ck, dict):
        return None
    if ck.get("kind") in _DESCRIPTIONS:
        return ck["kind"]
    if _TRAINING_STATE_KEYS <= ck.keys():
        return TRAINING_STATE_KIND
    return None


def _found(ck: Any) -> str:
    """What a loaded object is, in words, for the expected-versus-found line."""
    kind = checkpoint_kind(ck)
    if kind is not None:
        return _DESCRIPTIONS[kind]
    if isinstance(ck, dict):
        keys = ", ".join(sorted(map(str, ck))[:6]) + (", ..." if len(ck) > 6 else "")
        return f"a torch file of another program (a dict of {keys or 'nothing'})"
    return f"a torch file of another program (it holds a {type(ck).__name__})"


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` with torch.save to a temporary file, fsync it, then rename it onto ``path``.

    torch.save writes through a Python file object, so that a full disk is an OSError with its
    errno (one DiskError line from :func:`~dill_cli.atomic.atomic_output`), not a C++ assertion."""
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as fh:
            try:
                torch.save(payload, fh)
            except RuntimeError as e:
                # the failed write's OSError, masked by torch's zip writer failing to finish after it
                if isinstance(e.__context__, OSError):
                    raise e.__context__ from None
                raise
            fh.flush()
            os.fsync(fh.fileno())


def verify_checkpoint(path: str | Path) -> None:
    """Check the CRC-32 of every member of the checkpoint zip at ``path``; a mismatch is a DataError.

    Files that are not zip archives (torch's legacy format) carry no checksum and pass unchecked."""
    path = Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key in _VERIFIED or not zipfile.is_zipfile(path):
        return
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                try:
                    with z.open(info) as fh:  # zipfile checks the member's CRC-32 when it reaches its end
                        while fh.read(1 << 24):  # in blocks: a checkpoint may be larger than memory allows twice
                            pass
                except zipfile.BadZipFile as e:
                    if "CRC" not in str(e):
                        raise
                    raise DataError(f"{path}: damaged checkpoint: {info.filename} does not match its checksum "
                                    f"(the bytes changed after they were written)") from None
    except (zipfile.BadZipFile, OSError, EOFError, zlib.error) as e:
        raise DataError(f"{path}: damaged checkpoint ({type(e).__name__}: {str(e)[:120]})") from None
    _VERIFIED.add(key)


def load_checkpoint(path: str | Path, expect: str | None = None) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint`, its checksums verified first.

    It must be one of dill's kinds; ``expect`` (a ``*_KIND`` name) names the one wanted. A
    missing, damaged, foreign or other-kind file is a one-line DataError that says what was
    expected and what was found."""
    path = Path(path)
    wanted = f" (expected {_DESCRIPTIONS[expect]})" if expect else ""
    if not path.exists():
        raise DataError(f"{path}: no such checkpoint{wanted}")
    if path.is_dir():
        raise DataError(f"{path}: a directory, not a checkpoint file{wanted}")
    verify_checkpoint(path)
    try:
        ck = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unreadable checkpoint is the same user error
        raise DataError(f"{path}: not a readable checkpoint ({type(e).__name__}){wanted}") from None
    if expect is not None and checkpoint_kind(ck) != expect:
        raise DataError(f"{path}: not {_DESCRIPTIONS[expect]}: it is {_found(ck)}")
    if checkpoint_kind(ck) is None:  # every caller reads dill's own kinds: a foreign file stops here, in words
        raise DataError(f"{path}: not a dill checkpoint: it is {_found(ck)}")
    return ck
