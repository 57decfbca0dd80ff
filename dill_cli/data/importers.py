"""Import external demonstration datasets into a dill episode store.

Formats (the readers follow each project's own file layout; docs/data-format.md has the
mapping table):

* ``maniskill``: ManiSkill3 ``RecordEpisode`` output, ``NAME.h5`` (``traj_<id>`` groups)
  plus ``NAME.json`` (``env_info``, ``episodes``).
* ``robomimic``: robomimic / MimicGen HDF5 (``data/demo_<i>`` groups, ``data.attrs["env_args"]``,
  optional ``mask/<filter key>``).
* ``lerobot``: a LeRobotDataset v3.0 directory (reader in :mod:`dill_cli.data.lerobot`).

Mapping decisions, and why:

* **Actions.** The store holds the common 7-D action (see :data:`dill_cli.interface.ACTION_DIM`).
  A 7-D source action is stored as given (``--action-map as-is``, the default): the importer
  cannot know whether it is normalised or in another frame, so it records the source's
  control mode in the episode's ``extra`` instead of guessing. Any other dimension is an
  error naming it: padding or truncating would silently change what an action means. Two
  explicit conversions exist: ``--action-map ee-delta`` recomputes common actions from the
  recorded end-effector poses (world-frame position delta and axis-angle rotation delta
  between consecutive observations, gripper from the source's last action column in the
  common sign), which works for any control mode; and ``--action-map`` with seven
  comma-separated ``[SCALE*]COLUMN`` terms (e.g. robomimic's normalised OSC_POSE:
  ``0.05*0,0.05*1,0.05*2,0.5*3,0.5*4,0.5*5,6``).
* **Segmentation.** Source masks (ManiSkill per-actor ids, robosuite instance/class ids) do
  not use dill's semantic ids, so they are not imported: every pixel gets
  :data:`UNLABELLED` (255) and ``segmentation_labels`` is ``{255: "unlabelled"}``. Not 0:
  id 0 is the wall/background region that mask-based background replacement repaints, so
  an all-zero mask would paint over the robot and the objects. With 255 that transform
  finds no region and leaves the image unchanged; every other transform ignores masks.
* **Cameras.** Images keep their native size. ManiSkill stores camera extrinsics and
  intrinsics, from which the episode's :class:`CameraPose` is fitted (first frame); other
  formats store none, so poses are a placeholder (``extra["camera_poses"] == "unknown"``).
* **task_id** is ``import/<format>/<name>`` so that no stage mistakes imported states
  (the source simulator's layout) for one of dill's own scenes and tries to re-render them.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

# the pieces every importer shares (re-exported here: the CLI and callers import them from this module)
from dill_cli.data.import_common import (FORMATS, UNLABELLED, UNLABELLED_LABELS, ActionMap, EEPoses,  # noqa: F401
                                         ImportOptions, ImportSummary, Reader, as_rgb, imported_record,
                                         instruction_from_name, need, open_h5, parse_action_map,
                                         pick_cameras, pose_from_cam2world)
from dill_cli.data.store import EpisodeWriter
from dill_cli.errors import ConfigError, DataError
from dill_cli.interface import ACTION_DIM
from dill_cli.sim.base import CameraPose
from dill_cli.sim.recording import EpisodeRecord

# ----------------------------------------------------------------------------- ManiSkill3

def _flatten_leaves(node: h5py.Group | h5py.Dataset, rows: int, where: str) -> list[np.ndarray]:
    """Every dataset under ``node`` (file order) as (rows, -1): ManiSkill's nested env_states."""
    if isinstance(node, h5py.Dataset):
        arr = node[()]
        if arr.shape[0] < rows:
            raise DataError(f"{where}: {node.name} has {arr.shape[0]} steps, expected at least {rows}")
        return [arr[:rows].reshape(rows, -1).astype(np.float64)]
    out: list[np.ndarray] = []
    for key in node:
        out.extend(_flatten_leaves(node[key], rows, where))
    return out


class ManiSkillReader(Reader):
    """ManiSkill3 ``RecordEpisode`` trajectories (``obs_mode`` with ``rgb``).

    Alignment: a trajectory has ``T`` actions and ``T + 1`` observations/env states (the
    last one after the last action); the store keeps observations ``0..T-1`` so that
    ``actions[t]`` follows observation ``t``. Proprio = ``obs/extra/tcp_pose`` (position,
    quaternion wxyz) then ``obs/agent/qpos``; states = the flattened ``env_states``.
    """

    fmt = "maniskill"

    def __init__(self, path: Path, opts: ImportOptions):
        self.path, self.opts = path, opts
        if path.suffix == ".json":
            path = path.with_suffix(".h5")
            self.path = path
        json_path = path.with_suffix(".json")
        self._f = open_h5(path, "ManiSkill trajectory")
        try:
            if not json_path.exists():
                raise DataError(f"{path}: ManiSkill metadata {json_path.name} is missing (RecordEpisode writes it "
                                f"beside the .h5)")
            try:
                self._json = json.loads(json_path.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError) as e:
                raise DataError(f"{json_path}: not valid JSON ({e})") from None
            if not isinstance(self._json, dict) or not isinstance(self._json.get("episodes"), list):
                raise DataError(f"{json_path}: no 'episodes' list (not a ManiSkill trajectory JSON)")
            env_info = self._json.get("env_info") or {}
            self.env_id = str(env_info.get("env_id") or path.stem)
            self.meta = {"env_info": env_info, "source_type": self._json.get("source_type")}
            self._episodes = self._json["episodes"]
            for ep in self._episodes:
                key = f"traj_{ep.get('episode_id')}"
                if key not in self._f:
                    raise DataError(f"{path}: episode {ep.get('episode_id')} of {json_path.name} has no group "
                                    f"'{key}' (wrong file pair, or not a ManiSkill trajectory file)")
        except Exception:
            self._f.close()
            raise

    def __len__(self) -> int:
        return len(self._episodes)

    def close(self) -> None:
        self._f.close()

    def records(self) -> Iterator[EpisodeRecord | None]:
        for ep in self._episodes:
            yield self._record(ep)

    def _record(self, ep: dict) -> EpisodeRecord | None:
        eid = ep["episode_id"]
        where = f"{self.path}: traj_{eid}"
        g = self._f[f"traj_{eid}"]
        acts = need(g, "actions", where)
        if isinstance(acts, h5py.Group):
            raise DataError(f"{where}: actions are a dict of arrays (multi-agent / dict control), not supported")
        actions = acts[()]
        t = len(actions)
        if t == 0:
            return None
        self.source_action_dim = int(actions.shape[1]) if actions.ndim == 2 else 0
        obs = need(g, "obs", where)
        if not isinstance(obs, h5py.Group) or "sensor_data" not in obs:
            raise DataError(f"{where}: no camera images (obs/sensor_data missing); record or replay with an "
                            f"obs_mode that includes rgb, e.g. replay_trajectory --obs-mode rgb")
        sensors = obs["sensor_data"]
        available = [c for c in sensors if isinstance(sensors[c], h5py.Group) and "rgb" in sensors[c]]
        cams = pick_cameras(available, self.opts.cameras, where)
        images, poses = {}, {}
        for cam in cams:
            rgb = sensors[cam]["rgb"]
            if rgb.shape[0] not in (t, t + 1):
                raise DataError(f"{where}: camera {cam} has {rgb.shape[0]} frames for {t} actions "
                                f"(expected {t + 1})")
            images[cam] = as_rgb(rgb[:t], f"{where}, camera {cam}", self.opts.flip_vertical)
            poses[cam] = self._pose(obs, cam, images[cam].shape[1], where)
        pose_ok = all(p is not None for p in poses.values())
        proprio, layout, ee = self._proprio(obs, t, where)
        states = np.concatenate(_flatten_leaves(g["env_states"], t, where), axis=1) if "env_states" in g \
            else np.zeros((t, 0))
        # ManiSkill grippers: 1 = open, -1 = closed; the common action has -1 = open
        common = self.opts.action_map.apply(actions, where, ee, gripper_sign=-1.0)
        if "success" in ep:
            success, how = bool(ep["success"]), "source"
        elif "success" in g:
            success, how = bool(g["success"][-1]), "source"
        else:
            success, how = True, "assumed"
        seed = ep.get("episode_seed", (ep.get("reset_kwargs") or {}).get("seed", eid))
        if isinstance(seed, list):
            seed = seed[0] if seed else eid
        instruction = self.opts.instruction or instruction_from_name(self.env_id)
        extra = {"simulator": "maniskill", "source_episode": f"traj_{eid}", "env_id": self.env_id,
                 "control_mode": str(ep.get("control_mode", "")), "action_map": self.opts.action_map.spec,
                 "success_from": how, "proprio_layout": layout}
        return imported_record(self.fmt, self.env_id, instruction, int(seed), success, common, proprio, states,
                           images, poses if pose_ok else None, extra)

    @staticmethod
    def _pose(obs: h5py.Group, cam: str, height: int, where: str) -> CameraPose | None:
        params = obs.get("sensor_param")
        if params is None or cam not in params or "cam2world_gl" not in params[cam]:
            return None
        c2w = params[cam]["cam2world_gl"][0]
        fovy = 45.0
        if "intrinsic_cv" in params[cam]:
            fy = float(params[cam]["intrinsic_cv"][0][1, 1])
            fovy = math.degrees(2 * math.atan(height / 2 / fy)) if fy > 0 else fovy
        return pose_from_cam2world(c2w, fovy)

    @staticmethod
    def _proprio(obs: h5py.Group, t: int, where: str) -> tuple[np.ndarray, list[str], EEPoses | None]:
        parts, layout, ee = [], [], None
        extra, agent = obs.get("extra"), obs.get("agent")
        if extra is not None and "tcp_pose" in extra:
            tcp = extra["tcp_pose"][()].astype(np.float64)
            if tcp.ndim != 2 or tcp.shape[1] != 7 or len(tcp) < t:
                raise DataError(f"{where}: obs/extra/tcp_pose has shape {tcp.shape}, expected ({t + 1}, 7)")
            ee = EEPoses(tcp[: t + 1, :3], tcp[: t + 1, 3:7])
            parts.append(tcp[:t])
            layout += ["tcp_pos(3)", "tcp_quat_wxyz(4)"]
        if agent is not None and "qpos" in agent:
            qpos = agent["qpos"][()]
            if len(qpos) < t:
                raise DataError(f"{where}: obs/agent/qpos has {len(qpos)} steps for {t} actions")
            parts.append(qpos[:t].reshape(t, -1))
            layout.append(f"qpos({parts[-1].shape[1]})")
        proprio = np.concatenate(parts, axis=1) if parts else np.zeros((t, 0))
        return proprio, layout, ee


# ----------------------------------------------------------------------------- robomimic / MimicGen

def _demo_order(name: str) -> tuple[int, str]:
    m = re.search(r"(\d+)$", name)
    return (int(m.group(1)) if m else 1 << 62, name)


class RobomimicReader(Reader):
    """robomimic / MimicGen HDF5: ``data/demo_<i>/{actions, states, obs/<key>, ...}``.

    Cameras are the ``obs/<name>_image`` datasets (camera ``<name>``). Proprio =
    ``robot0_eef_pos``, ``robot0_eef_quat`` (converted from robosuite's xyzw to wxyz),
    ``robot0_gripper_qpos``, ``robot0_joint_pos`` where present. The instruction is
    ``--instruction``, else ``env_args["env_kwargs"]["problem_info"]["language_instruction"]``
    (LIBERO-style files) or ``data.attrs["problem_info"]``, else the env name in words.
    Success: the last ``dones`` / ``rewards`` entry where present, otherwise assumed (these
    files hold demonstrations).
    """

    fmt = "robomimic"
    _PROPRIO = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "robot0_joint_pos")

    def __init__(self, path: Path, opts: ImportOptions):
        self.path, self.opts = path, opts
        self._f = open_h5(path, "robomimic")
        try:
            data = self._f.get("data")
            if not isinstance(data, h5py.Group):
                raise DataError(f"{path}: no 'data' group (not a robomimic dataset; top level has "
                                f"{', '.join(sorted(self._f.keys())) or 'nothing'})")
            self._data = data
            try:
                self.env_args = json.loads(data.attrs["env_args"]) if "env_args" in data.attrs else {}
            except (json.JSONDecodeError, TypeError) as e:
                raise DataError(f"{path}: data.attrs['env_args'] is not valid JSON ({e})") from None
            self.env_name = str(self.env_args.get("env_name") or path.stem)
            demos = sorted((k for k in data if isinstance(data[k], h5py.Group)), key=_demo_order)
            if opts.filter_key:
                mask = self._f.get("mask")
                if mask is None or opts.filter_key not in mask:
                    have = ", ".join(sorted(mask.keys())) if mask is not None else "no mask group"
                    raise DataError(f"{path}: no filter key mask/{opts.filter_key} ({have})")
                keep = [k.decode() if isinstance(k, bytes) else str(k) for k in mask[opts.filter_key][()]]
                missing = [k for k in keep if k not in data]
                if missing:
                    raise DataError(f"{path}: mask/{opts.filter_key} lists {missing[0]}, which data/ lacks")
                demos = sorted(keep, key=_demo_order)
            self._demos = demos
            self.meta = {"env_args": self.env_args, "filter_key": opts.filter_key}
        except Exception:
            self._f.close()
            raise

    def __len__(self) -> int:
        return len(self._demos)

    def close(self) -> None:
        self._f.close()

    def _instruction(self) -> str:
        if self.opts.instruction:
            return self.opts.instruction
        for src in ((self.env_args.get("env_kwargs") or {}).get("problem_info"), self._data.attrs.get("problem_info")):
            if isinstance(src, (str, bytes)):
                try:
                    src = json.loads(src)
                except json.JSONDecodeError:
                    src = None
            if isinstance(src, dict) and src.get("language_instruction"):
                text = src["language_instruction"]
                return " ".join(text) if isinstance(text, list) else str(text)
        return instruction_from_name(self.env_name)

    def records(self) -> Iterator[EpisodeRecord | None]:
        instruction = self._instruction()
        env_type = self.env_args.get("env_type")
        simulator = "robosuite" if env_type in (1, None) else "robomimic"  # robomimic EnvType.ROBOSUITE_TYPE == 1
        for i, name in enumerate(self._demos):
            where = f"{self.path}: data/{name}"
            g = self._data[name]
            actions = need(g, "actions", where)[()]
            t = len(actions)
            if t == 0:
                yield None
                continue
            self.source_action_dim = int(actions.shape[1]) if actions.ndim == 2 else 0
            n = int(g.attrs.get("num_samples", t))
            if n != t:
                raise DataError(f"{where}: num_samples is {n} but there are {t} actions")
            obs = need(g, "obs", where)
            available = [k[: -len("_image")] for k in obs if k.endswith("_image") and obs[k].ndim == 4]
            cams = pick_cameras(available, self.opts.cameras, where)
            images = {}
            for cam in cams:
                rgb = obs[f"{cam}_image"]
                if rgb.shape[0] != t:
                    raise DataError(f"{where}: obs/{cam}_image has {rgb.shape[0]} frames for {t} actions")
                images[cam] = as_rgb(rgb[()], f"{where}, camera {cam}", self.opts.flip_vertical)
            proprio, layout, ee = self._proprio(g, obs, t, where)
            states = g["states"][()] if "states" in g else np.zeros((t, 0))
            if len(states) != t:
                raise DataError(f"{where}: states have {len(states)} steps for {t} actions")
            common = self.opts.action_map.apply(actions, where, ee, gripper_sign=1.0)  # robosuite: -1 open
            if "dones" in g and len(g["dones"]):
                success, how = bool(g["dones"][-1]), "dones"
            elif "rewards" in g and len(g["rewards"]):
                success, how = bool(g["rewards"][-1] > 0), "rewards"
            else:
                success, how = True, "assumed"
            extra = {"simulator": simulator, "source_episode": name, "env_name": self.env_name,
                     "action_map": self.opts.action_map.spec, "success_from": how, "proprio_layout": layout}
            yield imported_record(self.fmt, self.env_name, instruction, i, success, common, proprio,
                                  states.reshape(t, -1), images, None, extra)

    def _proprio(self, g: h5py.Group, obs: h5py.Group, t: int, where: str):
        parts, layout = [], []
        for key in self._PROPRIO:
            if key in obs:
                arr = obs[key][()].astype(np.float64).reshape(len(obs[key]), -1)
                if len(arr) != t:
                    raise DataError(f"{where}: obs/{key} has {len(arr)} steps for {t} actions")
                if key == "robot0_eef_quat":
                    arr = arr[:, [3, 0, 1, 2]]
                parts.append(arr)
                layout.append(f"{key}({arr.shape[1]})" + (" wxyz" if key == "robot0_eef_quat" else ""))
        ee = None
        nxt = g.get("next_obs")
        if "robot0_eef_pos" in obs and "robot0_eef_quat" in obs:
            pos, quat = obs["robot0_eef_pos"][()], obs["robot0_eef_quat"][()]
            if nxt is not None and "robot0_eef_pos" in nxt and "robot0_eef_quat" in nxt:
                pos = np.concatenate([pos, nxt["robot0_eef_pos"][-1:]])  # the pose after the last action
                quat = np.concatenate([quat, nxt["robot0_eef_quat"][-1:]])
            ee = EEPoses(pos.astype(np.float64), quat[:, [3, 0, 1, 2]].astype(np.float64))
        proprio = np.concatenate(parts, axis=1) if parts else np.zeros((t, 0))
        return proprio, layout, ee


# ----------------------------------------------------------------------------- entry point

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
    from dill_cli.data.lerobot import LeRobotReader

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
