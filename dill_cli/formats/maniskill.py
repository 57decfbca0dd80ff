"""ManiSkill3 ``RecordEpisode`` output: ``NAME.h5`` (``traj_<id>`` groups) plus ``NAME.json``
(``env_info``, ``episodes``), read into episode records (mapping decisions: :mod:`dill_cli.formats`)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np

from dill_cli.formats.common import (EEPoses, ImportOptions, Reader, as_rgb, expect_json, imported_record,
                                     instruction_from_name, need, open_h5, pick_cameras, pose_from_cam2world)
from dill_cli.errors import DataError
from dill_cli.sim.base import CameraPose
from dill_cli.sim.recording import EpisodeRecord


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
            env_info = expect_json(self._json.get("env_info") or {}, dict, str(json_path), "'env_info'")
            for i, ep in enumerate(self._json["episodes"]):
                expect_json(ep, dict, str(json_path), f"episodes[{i}]")
                if "episode_id" not in ep:
                    raise DataError(f"{json_path}: episodes[{i}] lacks 'episode_id'")
                if ep.get("reset_kwargs") is not None:
                    expect_json(ep["reset_kwargs"], dict, str(json_path), f"episodes[{i}].reset_kwargs")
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
