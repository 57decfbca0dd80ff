"""How outputs are written (a bottom module: imports only ``errors``):

* write-then-rename, so that a killed run never leaves a half-written output that looks valid;
* the check that an output can be written before minutes are spent computing it;
* the sweep of the temporary files that dead writers left behind;
* one writer per output: an advisory lock file beside it (git's ``<name>.lock`` idea, held with
  ``flock`` so that the kernel drops it when its process dies, however it dies). A second writer
  of the same output stops at once with one line naming the first one's pid and command; a lock
  file left by a dead process is taken over and said so. Locks are re-entrant within a process.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import shutil
import socket
import sys
import time
from pathlib import Path
from typing import Iterator

from dill_cli.errors import DISK_ERRNOS, DiskError, LockedError, disk_cause, warn

#: below this much free space a stage refuses to start writing (a full disk, not a tight one)
MIN_FREE_BYTES = 1 << 20


def temp_path_for(path: Path, keep_suffix: bool = False) -> Path:
    """A sibling temporary path (same filesystem, so the final rename is atomic).

    ``keep_suffix`` ends it with ``path``'s suffix, for writers that pick the format by the
    file name (cv2.VideoWriter). The writer's pid is in the name: :func:`remove_stale_temps`
    tells a dead writer's leftovers from a live one's by it.
    """
    if keep_suffix:
        return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (a zombie counts as dead)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    try:  # an exited but unreaped child still answers kill(0)
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return True


def remove_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Delete the temporary files of ``path`` (both :func:`temp_path_for` forms) whose writer process
    no longer runs, saying so in one warning line each; returns what was removed. A live writer's
    temporary file is left alone."""
    path = Path(path)
    pattern = re.compile(rf"^\.(?:{re.escape(path.name)}|{re.escape(path.stem)})\.tmp-(\d+)"
                         rf"(?:{re.escape(path.suffix)})?$")
    removed: list[Path] = []
    try:
        siblings = list(path.parent.iterdir()) if path.parent.is_dir() else []
    except OSError:
        return removed
    for p in siblings:
        m = pattern.match(p.name)
        if not m or int(m.group(1)) == os.getpid() or pid_alive(int(m.group(1))):
            continue
        try:
            if p.is_dir() and not p.is_symlink():  # a directory output's temporary (export's dataset)
                shutil.rmtree(p)
            else:
                p.unlink()
        except OSError:
            continue
        removed.append(p)
        warn(f"removed {p}, a temporary file left by dill process {m.group(1)}, which is no longer running")
    return removed


def disk_error(path: str | os.PathLike, exc: BaseException, doing: str = "cannot write") -> DiskError:
    """The one-line error for a file-system fault of writing ``path`` (``exc``: the OSError)."""
    cause = disk_cause(exc) or (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    return DiskError(f"{path}: {doing} ({cause})")


def check_writable(directory: str | os.PathLike, min_free: int = MIN_FREE_BYTES) -> Path:
    """Check that files can be created in ``directory`` (or, while it does not exist, in its nearest
    existing ancestor, so that a stage that fails later leaves no empty directory behind) and that
    its file system has ``min_free`` bytes free: a stage calls this before it computes, so that an
    unwritable or full output location fails at once and not after minutes of work."""
    d = Path(directory)
    probe_dir = d
    while not probe_dir.exists() and probe_dir != probe_dir.parent:
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        raise DiskError(f"{d}: cannot create the output directory ({probe_dir} is not a directory)")
    probe = probe_dir / f".dill-write-check.tmp-{os.getpid()}"
    try:
        with open(probe, "wb") as fh:
            fh.write(b"\0")
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as e:
        raise disk_error(d, e, "cannot write in the output directory" if probe_dir == d
                         else "cannot create the output directory") from None
    finally:
        with contextlib.suppress(OSError):
            probe.unlink()
    free = shutil.disk_usage(probe_dir).free
    if free < min_free:
        raise DiskError(f"{d}: {DISK_ERRNOS[errno.ENOSPC]} ({free} bytes free, at least {min_free} needed to start)")
    return d


def _is_write_fault(exc: BaseException, *paths: Path) -> bool:
    """A file-system fault on one of ``paths`` (or on no named file), not some other file's error."""
    if disk_cause(exc) is None:
        return False
    name = getattr(exc, "filename", None)
    return name is None or Path(name) in paths


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, keep_suffix: bool = False) -> Iterator[Path]:
    """Yield a temporary path; on success rename it onto ``path``, on error delete it.

    The previous content of ``path``, if any, stays intact until the rename. A full or
    unwritable file system becomes one :class:`DiskError` line naming ``path``.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise disk_error(path.parent, e, "cannot create the output directory") from None
    remove_stale_temps(path)
    tmp = temp_path_for(path, keep_suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as e:
        if _is_write_fault(e, tmp, path):
            raise disk_error(path, e) from None
        raise
    finally:
        with contextlib.suppress(OSError):
            if tmp.exists():
                tmp.unlink()


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through :func:`atomic_output`."""
    with atomic_output(path) as tmp:
        tmp.write_text(text)


# --- one writer per output -------------------------------------------------------------------

# held locks of this process: resolved target -> [fd, depth, directories the lock had to create]
_HELD: dict[str, list] = {}


def lock_path_for(target: str | os.PathLike) -> Path:
    """The lock file of ``target``: a hidden sibling, ``.<name>.lock``."""
    target = Path(target)
    return target.with_name(f".{target.name}.lock")


def _holder(fd: int) -> dict:
    """The holder record in an open lock file ({} when empty or unreadable: a writer died mid-write)."""
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        data = json.loads(os.read(fd, 65536).decode() or "{}")
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _describe(h: dict) -> str:
    host = "" if h.get("host") in (None, socket.gethostname()) else f" on {h['host']}"
    cmd = f", `{h['command']}`" if h.get("command") else ""
    since = f", since {h['since']}" if h.get("since") else ""
    return f"pid {h.get('pid', '?')}{host}{cmd}{since}"


def acquire(target: str | os.PathLike) -> None:
    """Take the lock of ``target`` for this process, or raise :class:`LockedError` at once when another
    live process holds it. Re-entrant: each ``acquire`` needs one :func:`release`."""
    target = Path(target)
    key = str(target.resolve())
    if key in _HELD:
        _HELD[key][1] += 1
        return
    lp = lock_path_for(target)
    # the directories made for the lock file are removed again at release if still empty: a run
    # that fails (or is refused) leaves no empty output folders behind
    missing, d = [], lp.parent
    while not d.exists() and d != d.parent:
        missing.append(d)
        d = d.parent
    created: list[Path] = []
    try:
        for d in reversed(missing):
            d.mkdir(exist_ok=True)
            created.append(d)
    except OSError as e:
        _remove_empty(created)
        raise disk_error(lp.parent, e, "cannot create the output directory") from None
    while True:
        try:
            fd = os.open(lp, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            _remove_empty(created)
            raise disk_error(lp, e, "cannot create the lock file") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise LockedError(f"{target}: another dill process is writing it ({_describe(holder)}); wait for it "
                              f"to finish or stop it (lock file {lp})") from None
        except OSError as e:  # a file system without flock (some network and FUSE mounts): write unguarded
            os.close(fd)
            with contextlib.suppress(OSError):
                os.unlink(lp)
            warn(f"{lp}: cannot lock on this file system ({e.strerror or e}); a second writer of {target} "
                 f"will not be stopped", once_key=str(lp.parent))
            _HELD[key] = [-1, 1, created]
            return
        # the file may have been unlinked by its releasing holder between our open and our flock:
        # then we locked an orphan inode, and must lock the file that is now at lp instead
        try:
            same = os.fstat(fd).st_ino == os.stat(lp).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    previous = _holder(fd)
    if previous.get("pid") not in (None, os.getpid()):  # a released lock is removed: this one's holder died
        gone = "which is no longer running" if not pid_alive(int(previous["pid"])) else "which no longer holds it"
        warn(f"took over the lock of {target} from {_describe(previous)}, {gone} (it did not finish writing)")
    program = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else "python"
    if program in ("cli.py", "__main__.py"):  # python -m dill_cli.cli: the user knows it as dill
        program = "dill"
    record = {"pid": os.getpid(), "host": socket.gethostname(), "command": " ".join([program, *sys.argv[1:]]),
              "since": time.strftime("%Y-%m-%d %H:%M:%S")}
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(record).encode(), 0)
    except OSError:  # a full disk: the lock itself still holds; only the holder's description is lost
        pass
    _HELD[key] = [fd, 1, created]
    remove_stale_temps(target)  # under the lock: no live writer of this target can own them


def release(target: str | os.PathLike) -> None:
    """Undo one :func:`acquire`; the last one removes the lock file and unlocks it."""
    key = str(Path(target).resolve())
    held = _HELD.get(key)
    if held is None:
        return
    held[1] -= 1
    if held[1] > 0:
        return
    del _HELD[key]
    if held[0] >= 0:  # (< 0: taken unguarded, no flock on this file system: no lock file to remove)
        # unlink first, then unlock: a waiting opener of the old inode sees it is gone (acquire's check)
        with contextlib.suppress(OSError):
            os.unlink(lock_path_for(target))
        os.close(held[0])
    _remove_empty(held[2])


def _remove_empty(created: list[Path]) -> None:
    """Remove the directories ``created`` (parents first in the list) that are still empty, deepest first."""
    for d in reversed(created):
        try:
            d.rmdir()
        except OSError:  # not empty: the output (or another writer's) is in it, keep it and its parents
            return


@contextlib.contextmanager
def output_lock(*targets: str | os.PathLike) -> Iterator[None]:
    """Hold the locks of ``targets`` for the ``with`` block (all or none: a refused one releases the others)."""
    taken: list[Path] = []
    try:
        for t in targets:
            acquire(t)
            taken.append(Path(t))
        yield
    finally:
        for t in reversed(taken):
            release(t)
