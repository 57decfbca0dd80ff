"""Positive-pair mining for the Task-Domain Encoder, exactly as paper Appendix A.1.

A *manifest* fixes every training item by indices and seeds (so it is small, and the
same manifest always gives the same bytes); :class:`PairDataset` materialises items
from the episode stores with the domain transforms.

* Task item: one episode, two non-overlapping windows ``t_a``, ``t_b`` of one camera and
  two domain conditions ``eta_1``, ``eta_2`` -> pairs
  ``(T1(o_ta), T2(o_ta))`` and ``(T1(o_tb), T2(o_tb))``; collated ``[B, 2, ...] -> [2B, ...]``.
* Domain item: a source pair ``(o_a, o_b)`` — two non-overlapping windows of one episode,
  or clips of two episodes of different tasks from the same camera bucket (same
  simulator and camera) — and four distinct transform types with conditions
  ``eta_1..eta_4`` -> pairs ``(Tm(o_a), Tm(o_b))``; collated ``[B, 4, ...] -> [4B, ...]``.

The pieces that need no store (windows, the held-out split, batching) are in
:mod:`dill_cli.transforms.pairs`.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from dill_cli.atomic import atomic_output
from dill_cli.errors import DataError
from dill_cli.data.store import EpisodeStore
from dill_cli.transforms import Chunk, DomainCondition, apply, sample_condition, sample_type_condition
from dill_cli.transforms.pairs import NUM_DOMAIN_TYPES, two_windows, window_span

MANIFEST_VERSION = 1


@dataclass
class Manifest:
    """Every mined item, as index arrays (see module docstring)."""

    meta: dict  # chunk_len, frame_stride, cameras, types, train/holdout episodes, seed
    arrays: dict[str, np.ndarray]

    @property
    def cameras(self) -> list[str]:
        return self.meta["cameras"]

    @property
    def types(self) -> list[str]:
        return self.meta["types"]

    def __len__(self) -> int:
        return int(len(self.arrays["task_ep"]))

    def save(self, path: str | Path) -> None:
        with atomic_output(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, meta=np.array(json.dumps(dict(self.meta, version=MANIFEST_VERSION), sort_keys=True)),
                         **self.arrays)

    @classmethod
    def load(cls, path: str | Path) -> "Manifest":
        path = Path(path)
        if not path.exists():
            raise DataError(f"{path}: no such pair manifest (run `dill augment`)")
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                arrays = {k: z[k] for k in z.files if k != "meta"}
        except Exception as e:  # noqa: BLE001 - any unreadable file is the same user error
            raise DataError(f"{path}: not a readable pair manifest ({type(e).__name__})") from None
        if meta.get("version") != MANIFEST_VERSION:
            raise DataError(f"{path}: pair manifest version {meta.get('version')}, expected {MANIFEST_VERSION}")
        return cls(meta, arrays)


def mine_pairs(store: EpisodeStore, cameras_per_episode: Sequence[Sequence[str]], anchor_cameras: Sequence[str],
               types: Sequence[str], episodes: Sequence[int], task_items: int, domain_items: int,
               chunk_len: int, frame_stride: int, cross_task_prob: float, seed: int) -> Manifest:
    """Draw the manifest of task and domain items over ``episodes`` of ``store``.

    ``cameras_per_episode[i]`` names every camera episode ``i`` can be seen from (recorded
    and re-rendered); clips are anchored on ``anchor_cameras`` (the recorded ones).
    """
    if len(types) < NUM_DOMAIN_TYPES:
        raise DataError(f"domain items need {NUM_DOMAIN_TYPES} distinct transform types, {len(types)} configured")
    rng = np.random.default_rng([seed, 23])
    span = window_span(chunk_len, frame_stride)
    infos = store.infos
    episodes = [e for e in episodes if infos[e].num_steps >= 2 * span]
    if not episodes:
        raise DataError(f"{store.path}: no episode is long enough for two windows of {span} steps")
    cam_names = sorted({c for cams in cameras_per_episode for c in cams})
    cam_index = {c: i for i, c in enumerate(cam_names)}
    # camera buckets for cross-task domain pairs: (simulator, camera) -> episodes
    buckets: dict[tuple[str, str], list[int]] = {}
    for e in episodes:
        for c in anchor_cameras:
            buckets.setdefault((infos[e].simulator, c), []).append(e)

    a = {k: np.zeros(task_items, np.int32) for k in ("task_ep", "task_cam", "task_start_a", "task_start_b")}
    a["task_eta_seed"] = np.zeros((task_items, 2), np.int64)
    for i in range(task_items):
        e = int(rng.choice(episodes))
        a["task_ep"][i], a["task_cam"][i] = e, cam_index[str(rng.choice(anchor_cameras))]
        a["task_start_a"][i], a["task_start_b"][i] = two_windows(rng, infos[e].num_steps, span)
        a["task_eta_seed"][i] = rng.integers(0, 2**31 - 1, size=2)

    for k in ("dom_ep_a", "dom_ep_b", "dom_cam", "dom_start_a", "dom_start_b", "dom_cross"):
        a[k] = np.zeros(domain_items, np.int32)
    a["dom_types"] = np.zeros((domain_items, NUM_DOMAIN_TYPES), np.int32)
    a["dom_eta_seed"] = np.zeros((domain_items, NUM_DOMAIN_TYPES), np.int64)
    for i in range(domain_items):
        ea = int(rng.choice(episodes))
        cam = str(rng.choice(anchor_cameras))
        others = [e for e in buckets[(infos[ea].simulator, cam)] if infos[e].task_id != infos[ea].task_id]
        if others and rng.random() < cross_task_prob:
            eb = int(rng.choice(others))
            sa = int(rng.integers(0, infos[ea].num_steps - span + 1))
            sb = int(rng.integers(0, infos[eb].num_steps - span + 1))
            cross = 1
        else:
            eb, cross = ea, 0
            sa, sb = two_windows(rng, infos[ea].num_steps, span)
        a["dom_ep_a"][i], a["dom_ep_b"][i], a["dom_cam"][i] = ea, eb, cam_index[cam]
        a["dom_start_a"][i], a["dom_start_b"][i], a["dom_cross"][i] = sa, sb, cross
        a["dom_types"][i] = rng.choice(len(types), size=NUM_DOMAIN_TYPES, replace=False)
        a["dom_eta_seed"][i] = rng.integers(0, 2**31 - 1, size=NUM_DOMAIN_TYPES)

    meta = {"chunk_len": chunk_len, "frame_stride": frame_stride, "cameras": cam_names, "types": list(types),
            "anchor_cameras": list(anchor_cameras), "episodes": list(map(int, episodes)), "seed": seed,
            "episode_cameras": [list(c) for c in cameras_per_episode]}
    return Manifest(meta, a)


# --- materialisation ------------------------------------------------------------------------------

class FrameBank:
    """Every (episode, camera) image sequence of the source collection, held in memory.

    Recorded cameras come from the source store, re-rendered ones from the views store
    (same episode indices). At the default profile this is ~200 MB; reading HDF5 per
    clip would cost more than the transforms.
    """

    def __init__(self, stores: Sequence[EpisodeStore], episodes: Sequence[int]):
        self.rgb: dict[tuple[int, str], np.ndarray] = {}
        self.seg: dict[tuple[int, str], np.ndarray] = {}
        #: episode -> (simulator, task id): the labels of pretrain_encoder.task_positives="task"
        self.task: dict[int, tuple[str, str]] = {e: (stores[0].infos[e].simulator, stores[0].infos[e].task_id)
                                                 for e in episodes} if stores else {}
        #: episode -> its (num_steps, 7) common actions: the targets of pretrain_encoder.l_action
        self.actions: dict[int, np.ndarray] = {e: stores[0].arrays(e)[0] for e in episodes} if stores else {}
        for store in stores:
            for e in episodes:
                for cam in store.infos[e].cameras:
                    self.rgb[(e, cam)], self.seg[(e, cam)] = store.frames(e, cam)

    def cameras(self, episode: int) -> list[str]:
        return sorted(c for (e, c) in self.rgb if e == episode)

    def chunk(self, episode: int, camera: str, start: int, chunk_len: int, stride: int, views: Sequence[str] = ()):
        """The clip of ``camera`` at ``start`` with the same timesteps of ``views`` attached."""
        sl = slice(start, start + (chunk_len - 1) * stride + 1, stride)
        return Chunk(rgb=self.rgb[(episode, camera)][sl], seg=self.seg[(episode, camera)][sl], camera=camera,
                     views={v: (self.rgb[(episode, v)][sl], self.seg[(episode, v)][sl]) for v in views})


class PairDataset:
    """Task and domain items of a manifest as uint8 arrays (``torch`` Dataset protocol).

    ``task_item(i)``: (2 windows, 2 conditions, T, H, W, 3); ``domain_item(i)``: (4 types,
    2 clips, T, H, W, 3). Items are pure functions of the manifest (and the texture pool).
    """

    def __init__(self, manifest: Manifest, bank: FrameBank, pool=None, max_parts: int = 2):
        self.m, self.bank, self.pool, self.max_parts = manifest, bank, pool, max_parts
        self.T, self.stride = int(manifest.meta["chunk_len"]), int(manifest.meta["frame_stride"])

    def __len__(self) -> int:
        return len(self.m)

    @property
    def num_domain_items(self) -> int:
        return int(len(self.m.arrays["dom_ep_a"]))

    def _views(self, episode: int, anchor: str) -> list[str]:
        return [c for c in self.bank.cameras(episode) if c != anchor]

    @functools.cached_property
    def _task_index(self) -> dict:
        return {t: k for k, t in enumerate(sorted(set(self.bank.task.values())))}

    def task_group(self, i: int, by: str) -> int:
        """The label of task item ``i`` under pretrain_encoder.task_positives ``by``: its episode
        ("episode") or the index of its (simulator, task) among the bank's ("task")."""
        e = int(self.m.arrays["task_ep"][i])
        if by == "episode":
            return e
        if by == "task":
            return self._task_index[self.bank.task[e]]
        raise ValueError(f"no task group {by!r} (episode | task)")

    @functools.cached_property
    def _action_stats(self):
        from dill_cli.data.action_stats import ActionStats  # torch: only a run with l_action needs it

        return ActionStats.from_actions(np.concatenate([self.bank.actions[e] for e in sorted(self.bank.actions)]))

    @property
    def action_dim(self) -> int:
        """Size of one clip's action target: the 7-d action at every step of the clip's span."""
        return ((self.T - 1) * self.stride + 1) * int(next(iter(self.bank.actions.values())).shape[1])

    def task_actions(self, i: int) -> np.ndarray:
        """(2 windows, :attr:`action_dim`) float32: the actions of every step of task item ``i``'s two
        windows, standardised over the bank's episodes (``ActionStats``, the gripper as is): the
        targets of pretrain_encoder.l_action. Both conditions of a window share its target, since a
        domain condition changes the pixels, not what the robot did."""
        a = self.m.arrays
        acts, span = self.bank.actions[int(a["task_ep"][i])], (self.T - 1) * self.stride + 1
        return np.stack([np.asarray(self._action_stats.normalize(acts[s:s + span]), np.float32).reshape(-1)
                         for s in (int(a["task_start_a"][i]), int(a["task_start_b"][i]))])

    def task_camera(self, i: int) -> int:
        """The index (among the manifest's cameras) of the camera that task item ``i``'s anchor clips
        are seen from, or -1 when the anchor's condition re-renders them from another camera: the
        labels of pretrain_encoder.l_view. (Only the anchor's condition is drawn, a few random
        numbers: no clip is read.)"""
        return -1 if self._first_condition(i).moves_camera else int(self.m.arrays["task_cam"][i])

    def _first_condition(self, i: int) -> DomainCondition:
        a = self.m.arrays
        e, cam = int(a["task_ep"][i]), self.m.cameras[a["task_cam"][i]]
        return sample_condition(np.random.default_rng(int(a["task_eta_seed"][i][0])), self.m.types,
                                self.max_parts, self._views(e, cam), self.pool)

    def task_conditions(self, i: int) -> tuple:
        """The two domain conditions of task item ``i``."""
        a = self.m.arrays
        e, cam = int(a["task_ep"][i]), self.m.cameras[a["task_cam"][i]]
        views = self._views(e, cam)
        s1 = int(a["task_eta_seed"][i][1])
        first = self._first_condition(i)
        # beyond the paper (augment.pairs.task_view_prob): the positive is seen from a camera the
        # anchor is not, so the task latent must match one chunk across real views, not only across
        # the half of the pairs whose conditions happen to draw rendered_view
        p = float(self.m.meta.get("task_view_prob", 0.0))
        if p > 0 and views and np.random.default_rng([s1, 1]).random() < p:
            if first.moves_camera:  # the anchor moved: the positive keeps its camera
                return first, sample_condition(np.random.default_rng(s1), self.m.types, self.max_parts, (), self.pool)
            return first, sample_condition(np.random.default_rng(s1), self.m.types, self.max_parts, views,
                                           self.pool, require="rendered_view")
        return first, sample_condition(np.random.default_rng(s1), self.m.types, self.max_parts, views, self.pool)

    def domain_conditions(self, i: int) -> tuple:
        """The four domain conditions (of four distinct types) of domain item ``i``."""
        a = self.m.arrays
        cam = self.m.cameras[a["dom_cam"][i]]
        # a shared rendered view must exist for both clips: recorded cameras are common to all episodes
        views = [c for c in self.m.meta["anchor_cameras"] if c != cam]
        return tuple(sample_type_condition(np.random.default_rng(int(s)), self.m.types[t], views, self.pool)
                     for t, s in zip(a["dom_types"][i], a["dom_eta_seed"][i]))

    def task_item(self, i: int) -> np.ndarray:
        a = self.m.arrays
        e, cam = int(a["task_ep"][i]), self.m.cameras[a["task_cam"][i]]
        etas = self.task_conditions(i)
        views = self._views(e, cam)
        out = []
        for start in (int(a["task_start_a"][i]), int(a["task_start_b"][i])):
            clip = self.bank.chunk(e, cam, start, self.T, self.stride, views)
            out.append([apply(eta, clip, self.pool) for eta in etas])
        return np.asarray(out)

    def window_pair(self, i: int) -> np.ndarray:
        """The two windows of task item ``i`` *untransformed*: (2, T, H, W, 3). The positive
        pair of the entangled baseline encoder (same episode, same camera, nearby time),
        which nothing pushes to discard the view, lighting or background."""
        a = self.m.arrays
        e, cam = int(a["task_ep"][i]), self.m.cameras[a["task_cam"][i]]
        return np.asarray([self.bank.chunk(e, cam, int(a[k][i]), self.T, self.stride).rgb
                           for k in ("task_start_a", "task_start_b")])

    def domain_item(self, i: int) -> np.ndarray:
        a = self.m.arrays
        cam = self.m.cameras[a["dom_cam"][i]]
        views = [c for c in self.m.meta["anchor_cameras"] if c != cam]
        clips = [self.bank.chunk(int(a[f"dom_ep_{s}"][i]), cam, int(a[f"dom_start_{s}"][i]), self.T, self.stride, views)
                 for s in ("a", "b")]
        return np.asarray([[apply(eta, c, self.pool) for c in clips] for eta in self.domain_conditions(i)])

    def __getitem__(self, i: int) -> dict[str, np.ndarray]:
        return {"task": self.task_item(i % len(self.m)),
                "domain": self.domain_item(i % self.num_domain_items)}
