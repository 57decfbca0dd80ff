"""What every importer shares: options, the action mapping, the reader interface and the
record builder (the format readers build on it without importing each other; the mapping
decisions are in :mod:`dill_cli.formats`' docstring)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Sequence

import h5py
import numpy as np

from dill_cli.errors import ConfigError, DataError
from dill_cli.interface import ACTION_DIM
from dill_cli.sim.base import CameraPose
from dill_cli.sim.recording import CameraTrack, EpisodeRecord

FORMATS = ("maniskill", "robomimic", "lerobot")

#: Segmentation id of every pixel of an imported episode (see the module docstring).
UNLABELLED = 255
UNLABELLED_LABELS: dict[int, str] = {UNLABELLED: "unlabelled"}


# ----------------------------------------------------------------------------- options

@dataclass(frozen=True)
class ActionMap:
    """How source actions become common 7-D actions: ``as-is``, ``ee-delta`` or ``columns``."""

    kind: str = "as-is"
    terms: tuple[tuple[float, int], ...] = ()  # (scale, source column) per output column
    spec: str = "as-is"

    def apply(self, actions: np.ndarray, where: str, ee: "EEPoses | None" = None,
              gripper_sign: float = 1.0) -> np.ndarray:
        """(T, A) source actions -> (T, 7) float32 common actions; ``where`` names the episode in errors."""
        if actions.ndim != 2:
            raise DataError(f"{where}: actions have shape {actions.shape}, expected (T, A)")
        dim = actions.shape[1]
        if self.kind == "as-is":
            if dim != ACTION_DIM:
                raise DataError(f"{where}: actions are {dim}-D, the store holds the common {ACTION_DIM}-D action "
                                f"(dx dy dz rx ry rz gripper); pass --action-map ee-delta or --action-map with "
                                f"{ACTION_DIM} SCALE*COLUMN terms (docs/data-format.md)")
            return actions.astype(np.float32)
        if self.kind == "columns":
            top = max(c for _, c in self.terms)
            if top >= dim:
                raise DataError(f"{where}: --action-map {self.spec!r} reads column {top}, but actions are {dim}-D")
            return np.stack([s * actions[:, c] for s, c in self.terms], axis=1).astype(np.float32)
        if ee is None:
            raise DataError(f"{where}: --action-map ee-delta needs end-effector poses, which this source lacks")
        return ee.actions(actions[:, -1] * gripper_sign, where)


def parse_action_map(spec: str | None) -> ActionMap:
    """``None``/``as-is``, ``ee-delta``, or seven ``[SCALE*]COLUMN`` terms; bad specs are a ConfigError."""
    if spec is None or spec.strip() in ("", "as-is"):
        return ActionMap()
    spec = spec.strip()
    if spec == "ee-delta":
        return ActionMap("ee-delta", spec=spec)
    parts = [p.strip() for p in spec.split(",")]
    if len(parts) != ACTION_DIM:
        raise ConfigError(f"--action-map {spec!r}: expected as-is, ee-delta or {ACTION_DIM} comma-separated "
                          f"[SCALE*]COLUMN terms, got {len(parts)} term(s)")
    terms = []
    for p in parts:
        m = re.fullmatch(r"(?:([-+]?[0-9.]+(?:[eE][-+]?\d+)?)\s*\*\s*)?(\d+)", p)
        if not m:
            raise ConfigError(f"--action-map {spec!r}: bad term {p!r} (write SCALE*COLUMN, e.g. 0.05*0 or -1*6)")
        terms.append((float(m.group(1)) if m.group(1) else 1.0, int(m.group(2))))
    return ActionMap("columns", tuple(terms), spec)


@dataclass(frozen=True)
class ImportOptions:
    instruction: str | None = None  # overrides the instruction the source gives (or lacks)
    cameras: tuple[str, ...] = ()  # keep only these cameras (default: every RGB camera)
    action_map: ActionMap = field(default_factory=ActionMap)
    filter_key: str | None = None  # robomimic: only the demos listed under mask/<filter_key>
    flip_vertical: bool = False  # robosuite's OpenGL image convention stores frames upside down


@dataclass
class ImportSummary:
    out: str
    episodes: int
    skipped: int  # empty source episodes (no actions)
    frames: int
    cameras: dict[str, tuple[int, int]]  # name -> (H, W)
    source_action_dim: int
    seconds: float


# ----------------------------------------------------------------------------- shared helpers

@dataclass
class EEPoses:
    """End-effector poses at ``T + 1`` observations: positions (T+1, 3), quaternions wxyz (T+1, 4)."""

    pos: np.ndarray
    quat_wxyz: np.ndarray

    def actions(self, gripper: np.ndarray, where: str) -> np.ndarray:
        """Common actions between consecutive poses: world-frame delta position, axis-angle delta rotation."""
        from scipy.spatial.transform import Rotation

        t = len(gripper)
        if len(self.pos) != t + 1 or len(self.quat_wxyz) != t + 1:
            raise DataError(f"{where}: --action-map ee-delta needs {t + 1} end-effector poses for {t} actions, "
                            f"found {len(self.pos)}")
        q = np.asarray(self.quat_wxyz, dtype=np.float64)
        rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])  # scipy wants xyzw
        out = np.zeros((t, ACTION_DIM), dtype=np.float64)
        out[:, :3] = self.pos[1:] - self.pos[:-1]
        out[:, 3:6] = (rot[1:] * rot[:-1].inv()).as_rotvec()  # R[t+1] R[t]^T: the world-frame delta
        out[:, 6] = np.clip(gripper, -1.0, 1.0)
        return out.astype(np.float32)


_JSON_TYPES: tuple[tuple[type | tuple[type, ...], str], ...] = (
    (bool, "a boolean"), ((int, float), "a number"), (str, "a string"), (list, "an array"), (dict, "an object"),
    (type(None), "null"))


def json_type(value: object) -> str:
    """The JSON name of a parsed value's type ("an object", "an array", ...), for error lines."""
    for tp, name in _JSON_TYPES:  # bool first: it is an int to isinstance
        if isinstance(value, tp):
            return name
    return type(value).__name__


def expect_json(value: object, tp: type | tuple[type, ...], where: str, what: str) -> object:
    """``value`` if it has the JSON type ``tp``; else one DataError line saying what was expected and found.

    Metadata is foreign input: a wrong type must fail here, in words, and not as a traceback
    deep in the reader (``'list' object has no attribute 'get'``)."""
    ok = isinstance(value, tp) and not (isinstance(value, bool) and tp in ((int, float), int, float))
    if not ok:
        expected = next(name for t, name in _JSON_TYPES if t == tp)
        raise DataError(f"{where}: {what} must be {expected}, found {json_type(value)}")
    return value


def need(group: h5py.Group, key: str, where: str) -> h5py.Dataset | h5py.Group:
    """``group[key]``, or a DataError that names the missing key and where it was expected."""
    if key not in group:
        have = ", ".join(sorted(group.keys())[:12]) or "nothing"
        raise DataError(f"{where}: missing '{key}' under {group.name} (found: {have})")
    return group[key]


def open_h5(path: Path, what: str) -> h5py.File:
    if not path.exists():
        raise DataError(f"{path}: no such file")
    if path.is_dir():
        raise DataError(f"{path}: is a directory, expected a {what} HDF5 file")
    try:
        return h5py.File(path, "r")
    except OSError:
        raise DataError(f"{path}: not an HDF5 file, or damaged (expected a {what} file)") from None


def as_rgb(frames: np.ndarray, where: str, flip: bool) -> np.ndarray:
    """(T, H, W, 3|4) uint8 frames, alpha dropped, optionally flipped upside down."""
    if frames.ndim != 4 or frames.shape[-1] not in (3, 4) or frames.dtype != np.uint8:
        raise DataError(f"{where}: images have shape {frames.shape} {frames.dtype}, expected (T, H, W, 3) uint8")
    frames = frames[..., :3]
    if flip:
        frames = frames[:, ::-1]
    return np.ascontiguousarray(frames)


def pose_from_cam2world(c2w: np.ndarray, fovy: float) -> CameraPose:
    """The :class:`CameraPose` whose ``cam_to_world()`` is ``c2w`` (OpenGL axes).

    A pose needs a target on the optical axis; the point of the axis closest to the world
    origin is used (tabletop scenes put the origin on the table), at least 0.1 m ahead.
    """
    c2w = np.asarray(c2w, dtype=np.float64)
    pos, right, forward = c2w[:3, 3], c2w[:3, 0], -c2w[:3, 2]
    forward = forward / np.linalg.norm(forward)
    dist = max(float(np.dot(-pos, forward)), 0.1)
    target = pos + dist * forward
    back = -forward
    elevation = math.degrees(math.asin(float(np.clip(back[2], -1.0, 1.0))))
    azimuth = math.degrees(math.atan2(back[1], back[0]))
    base = CameraPose(azimuth, elevation, dist, 0.0, fovy, tuple(float(x) for x in target)).cam_to_world()
    roll = math.degrees(math.atan2(float(np.dot(right, base[:3, 1])), float(np.dot(right, base[:3, 0]))))
    return CameraPose(round(azimuth, 6), round(elevation, 6), round(dist, 6), round(roll, 6), round(fovy, 6),
                      tuple(round(float(x), 6) for x in target))


def instruction_from_name(name: str) -> str:
    """``PickCube-v1`` -> ``pick cube``; ``NutAssemblySquare`` -> ``nut assembly square``."""
    base = re.sub(r"[-_]v\d+$", "", name.split("/")[-1])
    words = re.sub(r"(?<=[a-z0-9])(?=[A-Z])|[_\-]+", " ", base).split()
    return " ".join(w.lower() for w in words) or name


def pick_cameras(available: Sequence[str], wanted: Sequence[str], where: str) -> list[str]:
    if not available:
        raise DataError(f"{where}: no RGB camera images found")
    if not wanted:
        return list(available)
    unknown = [c for c in wanted if c not in available]
    if unknown:
        raise DataError(f"{where}: no camera {', '.join(unknown)} (cameras: {', '.join(available)})")
    return list(wanted)


def imported_record(fmt: str, name: str, instruction: str, seed: int, success: bool, actions: np.ndarray,
                proprio: np.ndarray, states: np.ndarray, images: dict[str, np.ndarray],
                poses: dict[str, CameraPose] | None, extra: dict) -> EpisodeRecord:
    """An :class:`EpisodeRecord` of an imported episode, with unlabelled masks and placeholder poses."""
    t = len(actions)
    tracks = {}
    for cam, rgb in images.items():
        pose = poses[cam] if poses else CameraPose(azimuth=0.0)
        tracks[cam] = CameraTrack(pose, rgb, np.full(rgb.shape[:3], UNLABELLED, dtype=np.uint8))
    extra = {"source_format": fmt, "camera_poses": "source" if poses else "unknown",
             "segmentation": "unlabelled", **extra}
    first = next(iter(tracks.values())).pose
    return EpisodeRecord(simulator=extra.pop("simulator", fmt), task_id=f"import/{fmt}/{name}",
                         instruction=instruction, seed=int(seed), success=bool(success),
                         actions=actions, proprio=np.asarray(proprio, np.float32).reshape(t, -1),
                         states=np.asarray(states, np.float64).reshape(t, -1), cameras=tracks,
                         segmentation_labels=dict(UNLABELLED_LABELS), view_azimuth=float(first.azimuth), attrs=extra)


class Reader:
    """A source dataset: ``len()`` episodes, ``records()`` yields them (or None for an empty one)."""

    fmt = ""
    path: Path
    meta: dict
    source_action_dim = 0

    def __len__(self) -> int:
        raise NotImplementedError

    def records(self) -> Iterator[EpisodeRecord | None]:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self) -> "Reader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
