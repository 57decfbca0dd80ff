"""The episode store: one HDF5 file per dataset, layout in docs/data-format.md.

Writing goes to a hidden temporary file that is renamed onto the target only when the
writer closes cleanly, and the root carries ``complete = True`` only then: a killed run
leaves either the old file or nothing. One writer per store: a second one stops at once
(:func:`dill_cli.atomic.acquire`). A full or unwritable disk is one :class:`~dill_cli.errors.DiskError`
line, with the temporary file removed and the old store untouched.

Integrity: every dataset carries HDF5's ``fletcher32`` checksum (per chunk, checked by HDF5 on
every read), the file's structure carries HDF5's own checksums (file format ``v110``), and the
attributes (which HDF5 keeps in unchecked heap blocks) a SHA-256 per episode and one for the
root (``attrs_sha256``), checked on open. A damaged array is one DataError naming the file,
the episode and the array, raised when it is read, so damaged values never reach a trainer.
Stores written before the checksums (no ``checksums`` attribute) still read, with one
warning. Reading validates on open and names the file in every error.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

from dill_cli.atomic import acquire, check_writable, disk_error, release, temp_path_for
from dill_cli.errors import DataError, warn
from dill_cli.interface import ACTION_DIM
from dill_cli.sim.base import CameraPose
from dill_cli.sim.recording import CameraTrack, EpisodeRecord

FORMAT_NAME = "dill-episodes"
FORMAT_VERSION = 1
_EPISODE_ATTRS = ("simulator", "task_id", "instruction", "seed", "success", "view_azimuth", "num_steps")
#: the root attribute ``checksums``: every dataset has this HDF5 filter (absent: a store from before them)
CHECKSUMS = "fletcher32"
# track_times off: the same episodes give the same bytes (reproducible DVC outputs); fletcher32: a
# checksum per chunk, which HDF5 verifies on every read (it changes the file, not the arrays)
_PLAIN = dict(fletcher32=True, track_times=False)
_COMPRESSION = dict(compression="gzip", compression_opts=4, shuffle=True, **_PLAIN)
# the file format pinned (not "whatever this HDF5 writes"): v110 object headers carry checksums of
# the metadata itself (attributes, layouts), which the default earliest format lacks
_LIBVER = ("v110", "v110")


_DIGEST_ATTR = "attrs_sha256"


def _plain(value):
    """An HDF5 attribute value as plain JSON-able Python (numpy scalars and arrays, bytes)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    return value


def _attrs_digest(*nodes: h5py.HLObject) -> str:
    """SHA-256 of the attributes of ``nodes`` (in order, the digest attribute itself left out)."""
    doc = [{k: _plain(n.attrs[k]) for k in sorted(n.attrs) if k != _DIGEST_ATTR} for n in nodes]
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _episode_nodes(g: h5py.Group) -> list[h5py.HLObject]:
    """An episode group and its camera groups: the nodes whose attributes its digest covers."""
    return [g, *(g["cameras"][name] for name in sorted(g["cameras"]))]


def _episode_key(index: int) -> str:
    return f"ep_{index:06d}"


class _GuardedFile(io.RawIOBase):
    """The store's bytes, written through Python (h5py's ``fileobj`` driver) so that a failed write
    can be survived: h5py/HDF5 crash the interpreter (SIGSEGV) when the disk fills during a write.
    The first OSError is kept in ``error`` and HDF5 is told the write succeeded (no method here
    ever raises into HDF5); the writer checks ``error`` after every episode and gives up the
    (useless) file with one line. Positioned I/O on an unbuffered descriptor: nothing is pending
    in a buffer that could fail later, at a seek or a close."""

    def __init__(self, path: Path):
        super().__init__()
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = self._size = 0
        self.error: OSError | None = None

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        base = {os.SEEK_SET: 0, os.SEEK_CUR: self._pos, os.SEEK_END: self._size}[whence]
        self._pos = base + offset
        return self._pos

    def tell(self) -> int:
        return self._pos

    def readinto(self, buffer) -> int:
        view = memoryview(buffer).cast("B")
        try:
            data = os.pread(self._fd, len(view), self._pos)
        except OSError as e:
            self.error = self.error or e
            data = b""
        view[:len(data)] = data
        self._pos += len(data)
        return len(data)

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        done = 0
        while self.error is None and done < len(view):
            try:
                done += os.pwrite(self._fd, view[done:], self._pos + done)
            except OSError as e:
                self.error = e
        self._pos += len(view)  # what was not written is lost: the file is given up anyway
        self._size = max(self._size, self._pos)
        return len(view)

    def truncate(self, size: int | None = None) -> int:
        size = self._pos if size is None else size
        if self.error is None:
            try:
                os.ftruncate(self._fd, size)
            except OSError as e:
                self.error = e
        self._size = size
        return size

    def flush(self) -> None:
        pass  # unbuffered: every write is already the kernel's

    def sync(self) -> None:
        """fsync: the bytes are on the disk before the rename makes them the store."""
        if self.error is None:
            try:
                os.fsync(self._fd)
            except OSError as e:
                self.error = e

    def close(self) -> None:
        if self._fd >= 0:
            try:
                os.close(self._fd)
            except OSError as e:
                self.error = self.error or e
            self._fd = -1
        super().close()


class EpisodeWriter:
    """Append :class:`EpisodeRecord` s to a new store at ``path``; use as a context manager.

    ``meta`` (JSON-serialisable) is kept as the dataset's metadata (the params that made it).
    """

    def __init__(self, path: str | os.PathLike, meta: dict | None = None):
        self.path = Path(path)
        check_writable(self.path.parent)  # before any work: a full or read-only disk fails here
        acquire(self.path)  # one writer per store; also sweeps dead writers' temporary files
        self._locked = True
        self._tmp = temp_path_for(self.path)
        self._raw: _GuardedFile | None = None
        self._f: h5py.File | None = None
        with self._discarding():
            self._raw = _GuardedFile(self._tmp)
            self._f = h5py.File(self._raw, "w", track_order=True, libver=_LIBVER)
            self._f.attrs["format"] = FORMAT_NAME
            self._f.attrs["format_version"] = FORMAT_VERSION
            self._f.attrs["checksums"] = CHECKSUMS
            self._f.attrs["complete"] = False
            self._f.attrs["meta"] = json.dumps(meta or {}, sort_keys=True)
            self._episodes = self._f.create_group("episodes")
            self._check_disk()
        self.count = 0
        self.bytes_raw = 0

    def _check_disk(self) -> None:
        """Raise the first write failure of the file as one DiskError (the temporary file is discarded)."""
        if self._raw is not None and self._raw.error is not None:
            err = self._raw.error
            self._discard()
            raise disk_error(self.path, err)

    def append(self, rec: EpisodeRecord) -> None:
        rec.validate()
        g = self._episodes.create_group(_episode_key(self.count))
        for key in _EPISODE_ATTRS:
            g.attrs[key] = getattr(rec, key) if key != "num_steps" else rec.num_steps
        g.attrs["segmentation_labels"] = json.dumps({str(k): v for k, v in sorted(rec.segmentation_labels.items())})
        g.attrs["extra"] = json.dumps(rec.attrs, sort_keys=True)
        g.create_dataset("actions", data=rec.actions.astype(np.float32), **_PLAIN)
        g.create_dataset("proprio", data=rec.proprio.astype(np.float32), **_PLAIN)
        g.create_dataset("states", data=rec.states.astype(np.float64), **_PLAIN)
        cams = g.create_group("cameras")
        for name, track in rec.cameras.items():
            c = cams.create_group(name)
            t, h, w, _ = track.rgb.shape
            c.create_dataset("rgb", data=track.rgb, chunks=(1, h, w, 3), **_COMPRESSION)
            c.create_dataset("seg", data=track.seg.astype(np.uint8), chunks=(1, h, w), **_COMPRESSION)
            c.create_dataset("cam_to_world", data=track.pose.cam_to_world(), **_PLAIN)
            c.attrs["pose"] = json.dumps(track.pose.to_dict())
            c.attrs["fovy"] = track.pose.fovy
            c.attrs["width"], c.attrs["height"] = w, h
            self.bytes_raw += track.rgb.nbytes + track.seg.nbytes
        g.attrs[_DIGEST_ATTR] = _attrs_digest(*_episode_nodes(g))
        self.count += 1
        self._check_disk()

    def close(self) -> None:
        """Finish the file and move it into place (a write failure: DiskError, nothing replaced)."""
        if self._f is None:
            raise DataError(f"{self.path}: the writer was already closed or gave up")
        with self._discarding():
            self._f.attrs["num_episodes"] = self.count
            self._f.attrs["complete"] = True
            self._f.attrs[_DIGEST_ATTR] = _attrs_digest(self._f)
            self._f.close()
            self._f = None
            self._raw.sync()
            self._check_disk()
            self._raw.close()
            self._check_disk()
            os.replace(self._tmp, self.path)
        self._raw = None
        self._unlock()

    def _unlock(self) -> None:
        if getattr(self, "_locked", False):
            self._locked = False
            release(self.path)

    @contextmanager
    def _discarding(self) -> Iterator[None]:
        """On any failure inside: the temporary file is discarded; a disk fault is one DiskError line."""
        try:
            yield
        except OSError as e:
            self._discard()
            raise disk_error(self.path, e) from None
        except BaseException:
            self._discard()
            raise

    def _discard(self) -> None:
        """Close everything, delete the temporary file and release the lock (the target is left as it was)."""
        with contextlib.suppress(Exception):  # closing after a failed write may fail again: nothing to keep
            if self._f is not None:
                self._f.close()
        self._f = None
        if self._raw is not None:
            self._raw.close()
        self._raw = None
        with contextlib.suppress(OSError):
            if self._tmp.exists():
                self._tmp.unlink()
        self._unlock()

    def abort(self) -> None:
        """Drop the temporary file; the target path is left as it was."""
        self._discard()

    def __enter__(self) -> "EpisodeWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


@dataclass(frozen=True)
class EpisodeInfo:
    """An episode's attributes, available without reading its arrays."""

    index: int
    simulator: str
    task_id: str
    instruction: str
    seed: int
    success: bool
    view_azimuth: float
    num_steps: int
    cameras: tuple[str, ...]
    extra: dict


class EpisodeStore:
    """Read-only access to a validated store. Use as a context manager or call ``close()``."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.exists():
            raise DataError(f"{self.path}: no such episode file")
        try:
            self._f = h5py.File(self.path, "r")
        except OSError as e:
            reason = "truncated" if "truncated" in str(e).lower() else "not an HDF5 file, or damaged"
            raise DataError(f"{self.path}: cannot open episode file ({reason})") from None
        try:
            self._validate()
        except Exception:
            self._f.close()
            raise
        self.meta = json.loads(self._f.attrs["meta"])
        self.infos = [self._info(i) for i in range(len(self))]

    # --- validation ------------------------------------------------------------
    def _fail(self, what: str) -> DataError:
        return DataError(f"{self.path}: {what}")

    def _validate(self) -> None:
        a = self._f.attrs
        if a.get("format") != FORMAT_NAME:
            raise self._fail(f"not a dill episode file (format attribute is {a.get('format')!r})")
        version = int(a.get("format_version", -1))
        if version != FORMAT_VERSION:
            raise self._fail(f"episode format version {version}, this dill reads version {FORMAT_VERSION}; re-run `dill collect`")
        if not bool(a.get("complete", False)):
            raise self._fail("incomplete episode file (its writer did not finish)")
        if "episodes" not in self._f or len(self._f["episodes"]) != int(a.get("num_episodes", -1)):
            raise self._fail("episode count does not match the header")
        self.checksums = a.get("checksums") == CHECKSUMS
        if not self.checksums:
            warn(f"{self.path}: written without checksums (by a dill from before them): damage to its arrays "
                 f"cannot be detected; re-run the stage that wrote it to add them", once_key=str(self.path.resolve()))
        elif a.get(_DIGEST_ATTR) != _attrs_digest(self._f):
            raise self._fail("damaged header: its attributes do not match their checksum")
        try:
            for key in self._f["episodes"]:
                self._validate_episode(key)
        except (OSError, KeyError) as e:
            raise self._fail(f"damaged episode data ({e})") from None

    def _validate_episode(self, key: str) -> None:
        g = self._f["episodes"][key]
        missing = [k for k in _EPISODE_ATTRS if k not in g.attrs]
        if missing:
            raise self._fail(f"episode {key} lacks attributes {missing}")
        t = int(g.attrs["num_steps"])
        if g["actions"].shape != (t, ACTION_DIM):
            raise self._fail(f"episode {key}: actions have shape {g['actions'].shape}, expected ({t}, {ACTION_DIM})")
        for name in ("proprio", "states"):
            if g[name].shape[0] != t:
                raise self._fail(f"episode {key}: {name} has {g[name].shape[0]} steps, expected {t}")
        if len(g["cameras"]) == 0:
            raise self._fail(f"episode {key} has no cameras")
        for cam, c in g["cameras"].items():
            if c["rgb"].shape[0] != t or c["seg"].shape != c["rgb"].shape[:3]:
                raise self._fail(f"episode {key}, camera {cam}: image arrays do not match {t} steps")
        if self.checksums and g.attrs.get(_DIGEST_ATTR) != _attrs_digest(*_episode_nodes(g)):
            raise self._fail(f"episode {key} is damaged: its attributes (instruction, task, seed, camera poses, ...) "
                             f"do not match their checksum")
        if self.checksums:  # a checksummed store whose array lacks one was altered after it was written
            arrays = {n: g[n] for n in ("actions", "proprio", "states")}
            arrays.update({f"camera {cam} {n}": c[n] for cam, c in g["cameras"].items() for n in ("rgb", "seg")})
            bare = [n for n, d in arrays.items() if not d.fletcher32]
            if bare:
                raise self._fail(f"episode {key}: {', '.join(bare)} without the checksum its store promises "
                                 f"(altered after it was written)")

    # --- access ------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self._f.attrs["num_episodes"])

    def _group(self, index: int) -> h5py.Group:
        if not 0 <= index < len(self):
            raise IndexError(f"episode {index} out of range (0..{len(self) - 1})")
        return self._f["episodes"][_episode_key(index)]

    def _info(self, index: int) -> EpisodeInfo:
        g = self._group(index)
        a = g.attrs
        return EpisodeInfo(index=index, simulator=str(a["simulator"]), task_id=str(a["task_id"]),
                           instruction=str(a["instruction"]), seed=int(a["seed"]), success=bool(a["success"]),
                           view_azimuth=float(a["view_azimuth"]), num_steps=int(a["num_steps"]),
                           cameras=tuple(g["cameras"].keys()), extra=json.loads(a.get("extra", "{}")))

    @contextmanager
    def _reading(self, index: int, what: str) -> Iterator[None]:
        """Turn h5py's OSError on a read (a chunk whose fletcher32 checksum or decompression fails)
        into one DataError naming the file, the episode and the array. Opening validates only the
        layout: chunks are read, and found damaged, when an episode's arrays are, before any of
        their values is returned."""
        try:
            yield
        except OSError as e:
            text = str(e).strip()
            reason = ("its checksum does not match: the bytes changed after they were written"
                      if "filter" in text.lower() else (text.splitlines()[0] if text else type(e).__name__))
            raise DataError(f"{self.path}: episode {index} ({_episode_key(index)}) is damaged: cannot read its "
                            f"{what} ({reason})") from None

    def frames(self, index: int, camera: str, start: int = 0, stop: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """RGB (n, H, W, 3) and semantic segmentation (n, H, W) of one camera for steps [start, stop)."""
        c = self._group(index)["cameras"][camera]
        with self._reading(index, f"camera {camera} rgb array"):
            rgb = c["rgb"][start:stop]
        with self._reading(index, f"camera {camera} seg array"):
            return rgb, c["seg"][start:stop]

    def arrays(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actions (T, 7), proprioception (T, P) and states (T, S) of one episode, without its images."""
        g = self._group(index)
        out = []
        for name in ("actions", "proprio", "states"):
            with self._reading(index, f"{name} array"):
                out.append(g[name][()])
        return out[0], out[1], out[2]

    def segmentation_labels(self, index: int) -> dict[int, str]:
        """Segmentation id -> name of one episode (``background``, ``table``, ``red_cube``, ...)."""
        return {int(k): v for k, v in json.loads(self._group(index).attrs["segmentation_labels"]).items()}

    def episode(self, index: int) -> EpisodeRecord:
        """The whole episode as a record."""
        g = self._group(index)
        info = self.infos[index]
        cams = {}
        for name in g["cameras"]:
            c = g["cameras"][name]
            rgb, seg = self.frames(index, name)
            cams[name] = CameraTrack(CameraPose.from_dict(json.loads(c.attrs["pose"])), rgb, seg)
        labels = self.segmentation_labels(index)
        actions, proprio, states = self.arrays(index)
        return EpisodeRecord(simulator=info.simulator, task_id=info.task_id, instruction=info.instruction,
                             seed=info.seed, success=info.success, actions=actions, proprio=proprio,
                             states=states, cameras=cams, segmentation_labels=labels,
                             view_azimuth=info.view_azimuth, attrs=info.extra)

    def __iter__(self) -> Iterator[EpisodeRecord]:
        for i in range(len(self)):
            yield self.episode(i)

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> "EpisodeStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
