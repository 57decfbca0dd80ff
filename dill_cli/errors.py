"""Errors that the CLI turns into one clear line and a non-zero exit code, and the one-line
warnings and causes that go with them (a bottom module: imports nothing of dill_cli)."""

from __future__ import annotations

import errno
import os
import re
import sys


class DillError(Exception):
    """A problem the user can fix (bad input, missing file, ...). Exit code 1."""

    exit_code = 1


class ConfigError(DillError):
    """An unknown parameter or a bad value in params.yaml or --set. Exit code 2."""

    exit_code = 2


class DataError(DillError):
    """A missing, truncated, foreign or inconsistent data file."""


class DiskError(DillError):
    """An output that cannot be written: no space left, no permission, a read-only file system. Exit code 1."""


class LockedError(DillError):
    """An output that another running dill process is writing. Exit code 3 (a retry later may succeed)."""

    exit_code = 3


#: errno -> the cause as the error line says it (the file system's faults, not dill's)
DISK_ERRNOS: dict[int, str] = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
    errno.EFBIG: "file too large for the file system or its limit",
    errno.EIO: "input/output error",
}

# HDF5 reports the C errno inside its message ("... errno = 28, error message = 'No space left ...'")
_HDF5_ERRNO = re.compile(r"errno\s*=\s*(\d+)")


def disk_cause(exc: BaseException) -> str | None:
    """The file-system cause of ``exc`` ("no space left on device", "permission denied", ...) or None
    when it is not such a fault. Reads ``OSError.errno``, else the errno in HDF5's text, else the
    C library's wording of one in the text."""
    code = getattr(exc, "errno", None)
    if code in DISK_ERRNOS:
        return DISK_ERRNOS[code]
    text = str(exc)
    m = _HDF5_ERRNO.search(text)
    if m and int(m.group(1)) in DISK_ERRNOS:
        return DISK_ERRNOS[int(m.group(1))]
    for code, cause in DISK_ERRNOS.items():  # pyarrow and others: only the C library's text ("No space left ...")
        if os.strerror(code) in text:
            return cause
    return None


_WARNED: set[str] = set()


def warn(message: str, once_key: str | None = None) -> None:
    """Print one ``warning:`` line on stderr; with ``once_key``, only the first time in this process."""
    if once_key is not None:
        if once_key in _WARNED:
            return
        _WARNED.add(once_key)
    print(f"warning: {message}", file=sys.stderr, flush=True)
