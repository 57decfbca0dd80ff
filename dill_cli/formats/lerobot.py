"""LeRobotDataset v3.0: import into the episode store, and export a store as one.

A v3.0 dataset is a directory (the layout of ``lerobot/datasets/utils.py``)::

    meta/info.json                              codebase_version "v3.0", fps, features, path templates
    meta/tasks.parquet                          task strings (the pandas index) -> task_index
    meta/episodes/chunk-000/file-000.parquet    one row per episode: length, tasks, where its rows
                                                and video segments are
    data/chunk-000/file-000.parquet             one row per frame, many episodes per file
    videos/<key>/chunk-000/file-000.mp4         "video" features, many episodes per file

**Export writes images as PNG image columns** (feature dtype ``image``: a struct of PNG
``bytes`` and ``path`` in the data parquet, which is how LeRobot stores ``image``
features), not mp4. LeRobot reads both; PNG is lossless, so a store exported and imported
again has byte-identical frames, and it needs no video encoder (LeRobot's default codec,
AV1, is not in OpenCV's wheel). The price is size: use LeRobot's own tools to re-encode
to video for large datasets. The importer reads both ``image`` columns and ``video``
features (decoded with imageio-ffmpeg's bundled ffmpeg, which has an AV1 decoder).

Export mapping: ``action`` = the common 7-D action, ``observation.state`` = proprio,
``observation.images.<camera>`` per camera, ``next.success`` = True on the last frame of a
successful episode, the instruction as the episode's task. dill's own episode attributes
(task_id, simulator, seed, success) ride along as extra ``dill/...`` columns of the
episodes table, which LeRobot keeps but does not use.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from dill_cli.formats.common import (ImportOptions, Reader, expect_json, imported_record, instruction_from_name,
                                     pick_cameras)
from dill_cli.atomic import check_writable, disk_error, output_lock, temp_path_for
from dill_cli.errors import ConfigError, DataError, disk_cause
from dill_cli.interface import ACTION_DIM
from dill_cli.sim.recording import EpisodeRecord

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
TASKS_PATH = "meta/tasks.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
CHUNKS_SIZE = 1000  # files per chunk directory (LeRobot's default)
DATA_FILE_MB = 100  # a new data file is started past this size (LeRobot's default)
IMAGE_PREFIX = "observation.images."
ACTION_NAMES = ["dx", "dy", "dz", "rx", "ry", "rz", "gripper"]


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.parquet as pq
    except ImportError:  # a broken install; pyproject lists pyarrow
        raise DataError("LeRobot datasets need pyarrow (pip install pyarrow)") from None
    return pa, pc, pq


def camera_name(key: str) -> str:
    """``observation.images.top`` -> ``top``; other image keys (``observation.image``) keep their last part."""
    return key[len(IMAGE_PREFIX):] if key.startswith(IMAGE_PREFIX) else key.split(".")[-1]


def column_matrix(table, name: str, dtype=np.float32) -> np.ndarray:
    """A list / fixed-size-list / scalar column as a (rows, D) array."""
    pa, _, _ = _pa()
    col = table.column(name).combine_chunks()
    rows = len(col)
    if pa.types.is_list(col.type) or pa.types.is_large_list(col.type) or pa.types.is_fixed_size_list(col.type):
        flat = col.flatten().to_numpy(zero_copy_only=False)
        if rows and flat.size % rows:
            raise DataError(f"column {name}: rows of different lengths")
        return flat.astype(dtype).reshape(rows, -1)
    return col.to_numpy(zero_copy_only=False).astype(dtype).reshape(rows, 1)


# ----------------------------------------------------------------------------- import

class _VideoStream:
    """Sequential frames of one mp4; reopened only when asked for a frame before the current one."""

    def __init__(self, path: Path):
        self.path, self._gen, self._pos, self._size = path, None, 0, (0, 0)

    def _open(self) -> None:
        import imageio_ffmpeg

        self.close()
        self._gen = imageio_ffmpeg.read_frames(str(self.path), pix_fmt="rgb24")
        meta = next(self._gen)
        self._size, self._pos = tuple(meta["size"]), 0  # (W, H)

    def read(self, start: int, count: int) -> np.ndarray:
        if self._gen is None or start < self._pos:
            self._open()
        w, h = self._size
        out = []
        try:
            while self._pos < start + count:
                buf = next(self._gen)
                if self._pos >= start:
                    out.append(np.frombuffer(buf, np.uint8).reshape(h, w, 3))
                self._pos += 1
        except StopIteration:
            raise DataError(f"{self.path}: video ends at frame {self._pos}, episode needs frames "
                            f"{start}..{start + count - 1}") from None
        return np.stack(out)

    def close(self) -> None:
        if self._gen is not None:
            self._gen.close()
            self._gen = None


class LeRobotReader(Reader):
    """A LeRobotDataset v3.0 directory: ``action``, ``observation.state``, image or video features, tasks.

    Instruction: ``--instruction``, else the task of the episode's first frame. Success:
    the ``dill/success`` episode column (datasets that dill exported), else any
    ``next.success`` of the episode, else assumed (LeRobot datasets hold demonstrations).
    States: ``observation.environment_state`` where present, otherwise empty.
    """

    fmt = "lerobot"

    def __init__(self, root: Path, opts: ImportOptions):
        pa, pc, pq = _pa()
        self.path, self.opts = root, opts
        if not root.exists():
            raise DataError(f"{root}: no such directory")
        if not root.is_dir():
            raise DataError(f"{root}: not a directory (a LeRobotDataset is a directory with meta/info.json)")
        info_path = root / INFO_PATH
        if not info_path.exists():
            raise DataError(f"{root}: no {INFO_PATH} (not a LeRobotDataset directory)")
        try:
            self.info = json.loads(info_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise DataError(f"{info_path}: not valid JSON ({e})") from None
        expect_json(self.info, dict, str(info_path), "the top level")
        version = str(self.info.get("codebase_version", "?"))
        if not version.startswith("v3."):
            raise DataError(f"{info_path}: codebase_version {version}, this importer reads v3.x "
                            f"(convert v2.1 datasets with lerobot's convert_dataset_v21_to_v30)")
        for key in ("features", "fps"):
            if key not in self.info:
                raise DataError(f"{info_path}: missing '{key}'")
        self.features: dict = expect_json(self.info["features"], dict, str(info_path), "'features'")
        for key, feature in self.features.items():
            expect_json(feature, dict, str(info_path), f"feature '{key}'")
            expect_json(feature.get("dtype"), str, str(info_path), f"feature '{key}': 'dtype'")
        if "action" not in self.features:
            raise DataError(f"{info_path}: no 'action' feature")
        self.fps = float(expect_json(self.info["fps"], (int, float), str(info_path), "'fps'"))
        if not self.fps > 0:
            raise DataError(f"{info_path}: 'fps' must be positive, found {self.info['fps']}")
        if "data_path" in self.info:
            expect_json(self.info["data_path"], str, str(info_path), "'data_path'")
        has_video = any(f["dtype"] == "video" for f in self.features.values())
        if "video_path" in self.info and (has_video or self.info["video_path"] is not None):
            # null is how image-only datasets say they have no videos
            expect_json(self.info["video_path"], str, str(info_path), "'video_path'")
        keys = [k for k, f in self.features.items() if f.get("dtype") in ("image", "video")]
        names = {camera_name(k): k for k in keys}
        cams = pick_cameras(list(names), opts.cameras, str(root))
        self._cams = {c: names[c] for c in cams}
        self.tasks = self._read_tasks(pq)
        self._episodes = self._read_episodes(pq)
        self.meta = {"info": {k: v for k, v in self.info.items() if k != "features"},
                     "features": sorted(self.features)}
        self._table_key, self._table = None, None
        self._videos: dict[Path, _VideoStream] = {}

    def _read_tasks(self, pq) -> dict[int, str]:
        path = self.path / TASKS_PATH
        if not path.exists():
            raise DataError(f"{self.path}: no {TASKS_PATH}")
        try:
            t = pq.read_table(path)
        except Exception as e:  # pyarrow raises its own ArrowInvalid / OSError family
            raise DataError(f"{path}: cannot read parquet ({e})") from None
        if "task_index" not in t.column_names:
            raise DataError(f"{path}: no 'task_index' column")
        text_col = next((c for c in ("task", "__index_level_0__") if c in t.column_names), None)
        if text_col is None:
            index_cols = json.loads((t.schema.metadata or {}).get(b"pandas", b"{}")).get("index_columns", [])
            text_col = next((c for c in index_cols if isinstance(c, str) and c in t.column_names), None)
        if text_col is None:
            raise DataError(f"{path}: no task text column (expected the pandas index 'task')")
        return {int(i): str(s) for i, s in zip(t.column("task_index").to_pylist(), t.column(text_col).to_pylist())}

    def _read_episodes(self, pq) -> list[dict]:
        files = sorted((self.path / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
        if not files:
            raise DataError(f"{self.path}: no meta/episodes/chunk-*/file-*.parquet (episode metadata)")
        rows: list[dict] = []
        for f in files:
            try:
                schema = pq.read_schema(f)
                cols = [c for c in schema.names if not c.startswith("stats/")]
                rows.extend(pq.read_table(f, columns=cols).to_pylist())
            except Exception as e:
                raise DataError(f"{f}: cannot read parquet ({e})") from None
        for r in rows:
            for key in ("episode_index", "length"):
                if key not in r:
                    raise DataError(f"{files[0]}: episode metadata lacks '{key}'")
        return sorted(rows, key=lambda r: int(r["episode_index"]))

    def __len__(self) -> int:
        return len(self._episodes)

    def close(self) -> None:
        for v in self._videos.values():
            v.close()
        self._videos.clear()
        self._table = None

    def _data_table(self, chunk: int, file: int):
        pa, pc, pq = _pa()
        if self._table_key != (chunk, file):
            path = self.path / self.info.get("data_path", DATA_PATH).format(chunk_index=chunk, file_index=file)
            if not path.exists():
                raise DataError(f"{path}: data file missing")
            try:
                self._table = pq.read_table(path)
            except Exception as e:
                raise DataError(f"{path}: cannot read parquet ({e})") from None
            for col in ("episode_index", "frame_index", "action"):
                if col not in self._table.column_names:
                    raise DataError(f"{path}: no '{col}' column")
            self._table_key = (chunk, file)
        return self._table

    def _frames(self, ep: dict, rows, key: str, where: str) -> np.ndarray:
        import cv2

        n = rows.num_rows
        if self.features[key]["dtype"] == "video":
            vkey = f"videos/{key}"
            if f"{vkey}/from_timestamp" not in ep:
                raise DataError(f"{where}: episode metadata lacks {vkey}/from_timestamp")
            path = self.path / self.info.get("video_path", VIDEO_PATH).format(
                video_key=key, chunk_index=int(ep.get(f"{vkey}/chunk_index", 0)),
                file_index=int(ep.get(f"{vkey}/file_index", 0)))
            if not path.exists():
                raise DataError(f"{path}: video file missing")
            stream = self._videos.get(path) or self._videos.setdefault(path, _VideoStream(path))
            return stream.read(int(round(float(ep[f"{vkey}/from_timestamp"]) * self.fps)), n)
        if key not in rows.column_names:
            raise DataError(f"{where}: no '{key}' column in the data file")
        out = []
        for i, cell in enumerate(rows.column(key).to_pylist()):
            data = None
            if isinstance(cell, dict):
                data = cell.get("bytes")
                if data is None and cell.get("path"):
                    p = Path(cell["path"])
                    p = p if p.is_absolute() else self.path / p
                    data = p.read_bytes() if p.exists() else None
            if data is None:
                raise DataError(f"{where}: frame {i} of {key} has no image bytes")
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
            if img is None:
                raise DataError(f"{where}: frame {i} of {key} is not a decodable image")
            out.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
        if len({f.shape for f in out}) > 1:
            raise DataError(f"{where}: {key} frames differ in size")
        return np.stack(out)

    def records(self) -> Iterator[EpisodeRecord | None]:
        _, pc, _ = _pa()
        for ep in self._episodes:
            idx, length = int(ep["episode_index"]), int(ep["length"])
            where = f"{self.path}: episode {idx}"
            if length == 0:
                yield None
                continue
            table = self._data_table(int(ep.get("data/chunk_index", 0)), int(ep.get("data/file_index", 0)))
            rows = table.filter(pc.equal(table.column("episode_index"), idx))
            rows = rows.take(pc.sort_indices(rows.column("frame_index")))
            if rows.num_rows != length:
                raise DataError(f"{where}: metadata says {length} frames, the data file has {rows.num_rows}")
            actions = column_matrix(rows, "action")
            self.source_action_dim = actions.shape[1]
            common = self.opts.action_map.apply(actions, where, None)
            proprio = column_matrix(rows, "observation.state") if "observation.state" in rows.column_names \
                else np.zeros((length, 0))
            states = column_matrix(rows, "observation.environment_state", np.float64) \
                if "observation.environment_state" in rows.column_names else np.zeros((length, 0))
            images = {cam: self._frames(ep, rows, key, f"{where}, camera {cam}") for cam, key in self._cams.items()}
            if self.opts.flip_vertical:
                images = {c: np.ascontiguousarray(v[:, ::-1]) for c, v in images.items()}
            instruction = self.opts.instruction
            if not instruction:
                if "task_index" in rows.column_names:
                    ti = int(rows.column("task_index")[0].as_py())
                    if ti not in self.tasks:
                        raise DataError(f"{where}: task_index {ti} is not in {TASKS_PATH}")
                    instruction = self.tasks[ti]
                elif ep.get("tasks"):
                    instruction = str(ep["tasks"][0])
                else:
                    instruction = instruction_from_name(self.path.name)
            if "dill/success" in ep:
                success, how = bool(ep["dill/success"]), "source"
            elif "next.success" in rows.column_names:
                success, how = bool(np.any(column_matrix(rows, "next.success", bool))), "next.success"
            else:
                success, how = True, "assumed"
            name = str(ep.get("dill/task_id") or self.info.get("robot_type") or self.path.name)
            extra = {"source_episode": f"episode_{idx}", "action_map": self.opts.action_map.spec,
                     "success_from": how, "fps": self.fps}
            if ep.get("dill/simulator"):
                extra["simulator"] = str(ep["dill/simulator"])
            yield imported_record(self.fmt, name, instruction, int(ep.get("dill/seed", idx)), success, common,
                              proprio, states, images, None, extra)


# ----------------------------------------------------------------------------- export

@dataclass
class ExportSummary:
    """What ``dill export lerobot`` wrote (the CLI's summary table)."""

    out: str
    episodes: int
    frames: int
    tasks: int
    cameras: dict[str, tuple[int, int]]
    data_files: int
    bytes: int
    seconds: float


class _Stats:
    """Running min / max / mean / std / count of a (N, D) feature, as LeRobot's stats.json wants them."""

    def __init__(self) -> None:
        self.n, self.s, self.ss, self.lo, self.hi = 0, None, None, None, None

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, np.float64)
        s, ss, lo, hi = x.sum(0), (x * x).sum(0), x.min(0), x.max(0)
        if self.s is None:
            self.s, self.ss, self.lo, self.hi = s, ss, lo, hi
        else:
            self.s, self.ss = self.s + s, self.ss + ss
            self.lo, self.hi = np.minimum(self.lo, lo), np.maximum(self.hi, hi)
        self.n += len(x)

    def to_dict(self, image: bool = False) -> dict:
        mean = self.s / self.n
        std = np.sqrt(np.maximum(self.ss / self.n - mean * mean, 0.0))
        shape = (-1, 1, 1) if image else (-1,)  # images: per channel, (C, 1, 1)
        return {"min": self.lo.reshape(shape).tolist(), "max": self.hi.reshape(shape).tolist(),
                "mean": mean.reshape(shape).tolist(), "std": std.reshape(shape).tolist(), "count": [int(self.n)]}


def _hf_features(features: dict) -> dict:
    """The ``datasets.Features`` JSON of the data parquet (its ``huggingface`` schema metadata)."""
    out = {}
    for key, ft in features.items():
        if ft["dtype"] == "image":
            out[key] = {"_type": "Image"}
        elif list(ft["shape"]) == [1]:
            out[key] = {"dtype": ft["dtype"], "_type": "Value"}
        else:
            out[key] = {"feature": {"dtype": ft["dtype"], "_type": "Value"}, "length": int(ft["shape"][0]),
                        "_type": "Sequence"}
    return out


def _tasks_table(tasks: list[str]):
    """meta/tasks.parquet as pandas' ``DataFrame({"task_index": ...}, index=Index(tasks, name="task"))``
    writes it: pandas metadata marks ``task`` as the index, which LeRobot looks tasks up by."""
    pa, _, _ = _pa()
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                     "numpy_type": "int64", "metadata": None},
                    {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object",
                     "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.3",
    }
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


def _check_out_dir(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a directory")
    if out.exists() and any(out.iterdir()) and not force:
        raise ConfigError(f"{out}: exists and is not empty; pass --force to replace it")


def _swap_into_place(tmp: Path, out: Path) -> None:
    """Rename the finished ``tmp`` onto ``out``; an old ``out`` is moved aside first and deleted after."""
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    if out.exists():
        os.replace(out, old)
    os.replace(tmp, out)
    if old.exists():
        shutil.rmtree(old)


@dataclass(frozen=True)
class _Layout:
    """What every exported episode must share: one camera set, one image size per camera, one proprio size."""

    cams: tuple[str, ...]
    sizes: dict[str, tuple[int, int]]
    proprio_dim: int
    tasks: list[str]  # the instructions in first-seen order
    task_index: dict[str, int]  # instruction -> its position in ``tasks``


def _layout(store, store_path) -> _Layout:
    """The store's export layout, from episode 0; a store with several camera sets is a DataError."""
    infos = store.infos
    cams = infos[0].cameras
    sizes = {c: tuple(store.frames(0, c, 0, 1)[0].shape[1:3]) for c in cams}
    proprio_dim = store.arrays(0)[1].shape[1]
    for info in infos:
        if info.cameras != cams:
            raise DataError(f"{store_path}: episode {info.index} has cameras {list(info.cameras)}, episode 0 "
                            f"{list(cams)}; a LeRobotDataset has one camera set")
    tasks = list(dict.fromkeys(i.instruction for i in infos))
    return _Layout(tuple(cams), sizes, proprio_dim, tasks, {t: k for k, t in enumerate(tasks)})


def _features(layout: _Layout) -> dict:
    """meta/info.json's ``features``, in LeRobot's order (images, state, action, then the index columns)."""
    features: dict = {}
    for c in layout.cams:
        h, w = layout.sizes[c]
        features[IMAGE_PREFIX + c] = {"dtype": "image", "shape": [h, w, 3], "names": ["height", "width", "channels"]}
    if layout.proprio_dim:
        features["observation.state"] = {"dtype": "float32", "shape": [layout.proprio_dim], "names": None}
    features["action"] = {"dtype": "float32", "shape": [ACTION_DIM], "names": ACTION_NAMES}
    features["next.success"] = {"dtype": "bool", "shape": [1], "names": None}
    for k in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        features[k] = {"dtype": "float32" if k == "timestamp" else "int64", "shape": [1], "names": None}
    return features


def _image_type(pa):
    """The struct LeRobot stores an ``image`` feature as: PNG bytes and an (unused) path."""
    return pa.struct([("bytes", pa.binary()), ("path", pa.string())])


def _schema(pa, features: dict, proprio_dim: int):
    """The data parquet's arrow schema, with the ``datasets.Features`` metadata LeRobot reads."""
    fields = [pa.field(k, _image_type(pa)) for k in features if k.startswith(IMAGE_PREFIX)]
    if proprio_dim:
        fields.append(pa.field("observation.state", pa.list_(pa.float32(), proprio_dim)))
    fields += [pa.field("action", pa.list_(pa.float32(), ACTION_DIM)), pa.field("next.success", pa.bool_()),
               pa.field("timestamp", pa.float32())]
    fields += [pa.field(k, pa.int64()) for k in ("frame_index", "episode_index", "index", "task_index")]
    return pa.schema(fields, metadata={b"huggingface": json.dumps({"info": {"features": _hf_features(features)}})})


def _episode_columns(store, info, layout: _Layout, fps: int, first: int, stats: dict[str, _Stats],
                     store_path) -> tuple[dict, int]:
    """(the data columns of one episode, its PNG bytes); ``first`` is its first frame's global index.
    Adds the episode to ``stats``; an episode off the layout is a DataError."""
    import cv2

    pa, _, _ = _pa()
    i, t = info.index, info.num_steps
    actions, proprio, _ = store.arrays(i)
    if proprio.shape[1] != layout.proprio_dim:
        raise DataError(f"{store_path}: episode {i} has {proprio.shape[1]}-D proprio, episode 0 "
                        f"{layout.proprio_dim}-D")
    cols: dict = {}
    png_bytes = 0
    for c in layout.cams:
        rgb, _ = store.frames(i, c)
        if tuple(rgb.shape[1:3]) != layout.sizes[c]:
            raise DataError(f"{store_path}: episode {i}, camera {c}: {rgb.shape[1]}x{rgb.shape[2]} "
                            f"images, episode 0 has {layout.sizes[c][0]}x{layout.sizes[c][1]}")
        pngs = [{"bytes": cv2.imencode(".png", cv2.cvtColor(f, cv2.COLOR_RGB2BGR))[1].tobytes(), "path": None}
                for f in rgb]
        cols[IMAGE_PREFIX + c] = pa.array(pngs, _image_type(pa))
        stats[IMAGE_PREFIX + c].add(rgb.reshape(-1, 3) / 255.0)  # per channel, in [0, 1]
        png_bytes += sum(len(p["bytes"]) for p in pngs)
    if layout.proprio_dim:
        cols["observation.state"] = pa.FixedSizeListArray.from_arrays(
            pa.array(proprio.astype(np.float32).reshape(-1)), layout.proprio_dim)
        stats["observation.state"].add(proprio)
    cols["action"] = pa.FixedSizeListArray.from_arrays(pa.array(actions.astype(np.float32).reshape(-1)), ACTION_DIM)
    stats["action"].add(actions)
    done = np.zeros(t, bool)
    done[-1] = info.success
    cols["next.success"] = pa.array(done)
    frame = np.arange(t, dtype=np.int64)
    cols["timestamp"] = pa.array((frame / fps).astype(np.float32))
    cols["frame_index"] = pa.array(frame)
    cols["episode_index"] = pa.array(np.full(t, i, np.int64))
    cols["index"] = pa.array(frame + first)
    cols["task_index"] = pa.array(np.full(t, layout.task_index[info.instruction], np.int64))
    return cols, png_bytes


class _DataFiles:
    """The data parquet files under ``root``, one row group per episode; like LeRobot, a new file is
    started once the current one's images pass ``DATA_FILE_MB``, a new chunk directory every
    ``CHUNKS_SIZE`` files."""

    def __init__(self, root: Path, schema) -> None:
        self.root, self.schema = root, schema
        self.chunk = self.file = self.bytes = self.written = 0
        self.writer = None

    def write(self, table, png_bytes: int) -> tuple[int, int]:
        """Append one episode's table; returns the (chunk, file) it went into."""
        _, _, pq = _pa()
        self.bytes += png_bytes
        if self.writer is not None and self.bytes > DATA_FILE_MB * 1024 * 1024:
            self.writer.close()
            self.writer, self.bytes = None, 0
            self.chunk, self.file = (self.chunk + 1, 0) if self.file == CHUNKS_SIZE - 1 else (self.chunk, self.file + 1)
        if self.writer is None:
            path = self.root / DATA_PATH.format(chunk_index=self.chunk, file_index=self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(path, self.schema)
            self.written += 1
        self.writer.write_table(table)
        return self.chunk, self.file

    def close(self) -> None:
        """Finish the open file (idempotent)."""
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def _episode_row(info, chunk: int, file: int, first: int) -> dict:
    """One row of meta/episodes: where the episode's frames are, plus dill's own attributes."""
    return {
        "episode_index": info.index, "tasks": [info.instruction], "length": info.num_steps,
        "data/chunk_index": chunk, "data/file_index": file,
        "dataset_from_index": first, "dataset_to_index": first + info.num_steps,
        "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
        "dill/task_id": info.task_id, "dill/simulator": info.simulator,
        "dill/seed": info.seed, "dill/success": info.success,
    }


def _write_meta(root: Path, infos, layout: _Layout, features: dict, stats: dict[str, _Stats], rows: list[dict],
                frames: int, fps: int) -> None:
    """meta/: the episodes table, the tasks table, info.json and stats.json."""
    pa, _, pq = _pa()
    ep_path = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    ep_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows), ep_path)
    pq.write_table(_tasks_table(layout.tasks), root / TASKS_PATH)
    sims = sorted({i.simulator for i in infos})
    info_json = {
        "codebase_version": CODEBASE_VERSION, "robot_type": sims[0] if len(sims) == 1 else "mixed",
        "total_episodes": len(infos), "total_frames": frames, "total_tasks": len(layout.tasks),
        "chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILE_MB, "video_files_size_in_mb": 500,
        "fps": int(fps), "splits": {"train": f"0:{len(infos)}"}, "data_path": DATA_PATH, "video_path": None,
        "features": features,
    }
    (root / INFO_PATH).write_text(json.dumps(info_json, indent=4))
    stats_json = {k: s.to_dict(image=k.startswith(IMAGE_PREFIX)) for k, s in stats.items()}
    (root / STATS_PATH).write_text(json.dumps(stats_json, indent=4))


def export_lerobot(store_path: str | os.PathLike, out_dir: str | os.PathLike, fps: int = 20, force: bool = False,
                   progress=None) -> ExportSummary:
    """Write the episode store ``store_path`` as a LeRobotDataset v3.0 directory ``out_dir``.

    Everything is written into a hidden sibling directory that replaces ``out_dir`` only
    when complete; a failed export leaves ``out_dir`` as it was.
    """
    from dill_cli.data.store import EpisodeStore

    pa, _, _ = _pa()
    t0 = time.perf_counter()
    out = Path(out_dir)
    if fps <= 0:
        raise ConfigError(f"--fps must be positive, got {fps}")
    _check_out_dir(out, force)
    with EpisodeStore(store_path) as store, output_lock(out):
        if len(store) == 0:
            raise DataError(f"{store_path}: no episodes to export")
        check_writable(out.parent)  # a full or read-only disk fails now, not after the episodes are encoded
        infos = store.infos
        layout = _layout(store, store_path)
        features = _features(layout)
        tmp = temp_path_for(out)
        if tmp.exists():
            shutil.rmtree(tmp)
        stats = {k: _Stats() for k in features if k.startswith(IMAGE_PREFIX) or k in ("action", "observation.state")}
        task = progress.add_task("export lerobot", total=len(store)) if progress else None
        files = _DataFiles(tmp, _schema(pa, features, layout.proprio_dim))
        try:
            (tmp / "meta").mkdir(parents=True)
            total, rows = 0, []
            for info in infos:
                cols, png_bytes = _episode_columns(store, info, layout, fps, total, stats, store_path)
                chunk, file = files.write(pa.table(cols, schema=files.schema), png_bytes)
                rows.append(_episode_row(info, chunk, file, total))
                total += info.num_steps
                if progress:
                    progress.update(task, advance=1)
            files.close()
            _write_meta(tmp, infos, layout, features, stats, rows, total, fps)
            size = sum(p.stat().st_size for p in tmp.rglob("*") if p.is_file())
            _swap_into_place(tmp, out)
        except OSError as e:  # pyarrow's and PNG writes: a full disk is one line, not a traceback
            if disk_cause(e) is None:
                raise
            raise disk_error(out, e) from None
        finally:
            files.close()
            if tmp.exists():
                shutil.rmtree(tmp)
    return ExportSummary(str(out), len(infos), total, len(layout.tasks), layout.sizes, files.written, size,
                         time.perf_counter() - t0)
