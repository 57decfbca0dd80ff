"""The episode store: one HDF5 file per dataset, layout in docs/data-format.md.

Writing goes to a hidden temporary file that is renamed onto the target only when the
writer closes cleanly, and the root carries ``complete = True`` only then: a killed run
leaves either the old file or nothing. Reading validates on open and names the file in
every error.
"""

from __future__ import annotations

import json
import os
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

from dill_cli.atomic import temp_path_for
from dill_cli.errors import DataError
from dill_cli.interface import ACTION_DIM
from dill_cli.sim.base import CameraPose
from dill_cli.sim.recording import CameraTrack, EpisodeRecord

FORMAT_NAME = "dill-episodes"
FORMAT_VERSION = 1
_EPISODE_ATTRS = ("simulator", "task_id", "instruction", "seed", "success", "view_azimuth", "num_steps")
# track_times off: the same episodes give the same bytes (reproducible DVC outputs)
_COMPRESSION = dict(compression="gzip", compression_opts=4, shuffle=True, track_times=False)


def _episode_key(index: int) -> str:
    return f"ep_{index:06d}"


class EpisodeWriter:
    """Append :class:`EpisodeRecord` s to a new store at ``path``; use as a context manager.

    ``meta`` (JSON-serialisable) is kept as the dataset's metadata (the params that made it).
    """

    def __init__(self, path: str | os.PathLike, meta: dict | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = temp_path_for(self.path)
        self._f = h5py.File(self._tmp, "w", track_order=True)
        self._f.attrs["format"] = FORMAT_NAME
        self._f.attrs["format_version"] = FORMAT_VERSION
        self._f.attrs["complete"] = False
        self._f.attrs["meta"] = json.dumps(meta or {}, sort_keys=True)
        self._episodes = self._f.create_group("episodes")
        self.count = 0
        self.bytes_raw = 0

    def append(self, rec: EpisodeRecord) -> None:
        rec.validate()
        g = self._episodes.create_group(_episode_key(self.count))
        for key in _EPISODE_ATTRS:
            g.attrs[key] = getattr(rec, key) if key != "num_steps" else rec.num_steps
        g.attrs["segmentation_labels"] = json.dumps({str(k): v for k, v in sorted(rec.segmentation_labels.items())})
        g.attrs["extra"] = json.dumps(rec.attrs, sort_keys=True)
        g.create_dataset("actions", data=rec.actions.astype(np.float32), track_times=False)
        g.create_dataset("proprio", data=rec.proprio.astype(np.float32), track_times=False)
        g.create_dataset("states", data=rec.states.astype(np.float64), track_times=False)
        cams = g.create_group("cameras")
        for name, track in rec.cameras.items():
            c = cams.create_group(name)
            t, h, w, _ = track.rgb.shape
            c.create_dataset("rgb", data=track.rgb, chunks=(1, h, w, 3), **_COMPRESSION)
            c.create_dataset("seg", data=track.seg.astype(np.uint8), chunks=(1, h, w), **_COMPRESSION)
            c.create_dataset("cam_to_world", data=track.pose.cam_to_world(), track_times=False)
            c.attrs["pose"] = json.dumps(track.pose.to_dict())
            c.attrs["fovy"] = track.pose.fovy
            c.attrs["width"], c.attrs["height"] = w, h
            self.bytes_raw += track.rgb.nbytes + track.seg.nbytes
        self.count += 1

    def close(self) -> None:
        """Finish the file and move it into place."""
        self._f.attrs["num_episodes"] = self.count
        self._f.attrs["complete"] = True
        self._f.close()
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        """Drop the temporary file; the target path is left as it was."""
        try:
            self._f.close()
        finally:
            if self._tmp.exists():
                self._tmp.unlink()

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
        """Turn h5py's OSError on a read (a damaged compressed chunk: its filter fails) into one
        DataError naming the file and the episode. Opening validates only the layout: chunks are
        read, and found damaged, when an episode's arrays are."""
        try:
            yield
        except OSError as e:
            reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise DataError(f"{self.path}: episode {index} ({_episode_key(index)}) is damaged: cannot read its "
                            f"{what} ({reason})") from None

    def frames(self, index: int, camera: str, start: int = 0, stop: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """RGB (n, H, W, 3) and semantic segmentation (n, H, W) of one camera for steps [start, stop)."""
        c = self._group(index)["cameras"][camera]
        with self._reading(index, f"camera {camera} images"):
            return c["rgb"][start:stop], c["seg"][start:stop]

    def arrays(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Actions (T, 7), proprioception (T, P) and states (T, S) of one episode, without its images."""
        g = self._group(index)
        with self._reading(index, "actions, proprioception and states"):
            return g["actions"][()], g["proprio"][()], g["states"][()]

    def segmentation_labels(self, index: int) -> dict[int, str]:
        """Segmentation id -> name of one episode (``background``, ``table``, ``red_cube``, ...)."""
        return {int(k): v for k, v in json.loads(self._group(index).attrs["segmentation_labels"]).items()}

    def episode(self, index: int) -> EpisodeRecord:
        """The whole episode as a record."""
        g = self._group(index)
        info = self.infos[index]
        cams = {}
        for name, c in g["cameras"].items():
            with self._reading(index, f"camera {name} images"):
                cams[name] = CameraTrack(CameraPose.from_dict(json.loads(c.attrs["pose"])), c["rgb"][()], c["seg"][()])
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
