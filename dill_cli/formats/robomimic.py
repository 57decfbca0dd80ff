"""robomimic / MimicGen HDF5 (``data/demo_<i>`` groups, ``data.attrs["env_args"]``, optional
``mask/<filter key>``), read into episode records (mapping decisions: :mod:`dill_cli.formats`)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

from dill_cli.formats.common import (EEPoses, ImportOptions, Reader, as_rgb, expect_json, imported_record,
                                     instruction_from_name, need, open_h5, pick_cameras)
from dill_cli.errors import DataError
from dill_cli.sim.recording import EpisodeRecord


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
            expect_json(self.env_args, dict, str(path), "data.attrs['env_args']")
            if self.env_args.get("env_kwargs") is not None:
                expect_json(self.env_args["env_kwargs"], dict, str(path), "data.attrs['env_args'].env_kwargs")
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
