"""``dill augment``: the texture pool, re-rendered views, pair manifests and a preview.

Outputs (under ``data_dir`` and ``reports/augment``):

* ``textures.npz`` — the procedural texture pool (built once, then loaded from cache);
* ``source_views.h5`` — every source episode re-rendered from ``views.per_episode`` extra
  cameras (cameras ``view0``, ``view1``, ...) by restoring its stored simulator states; kept
  as it is when it was rendered from the same ``source.h5`` bytes, seed and view parameters;
* ``pairs.npz`` — the task/domain pair manifest over the training episodes (the held-out
  episodes are listed in it for the probes);
* ``preview.png`` — an anchor chunk beside each transform family, and a texture sheet.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dill_cli.config import AugmentConfig, to_dict
from dill_cli.data.store import EpisodeStore, EpisodeWriter
from dill_cli.digest import file_sha256
from dill_cli.errors import DataError
from dill_cli.parallel import ordered_map
from dill_cli.sim.recording import EpisodeRecord
from dill_cli.sim.registry import cached_source, close_cached_sources


@dataclass(frozen=True)
class ViewJob:
    store_path: str
    episode: int
    poses: tuple  # ((name, CameraPose dict), ...)
    resolution: int


def view_poses(cfg: AugmentConfig, source, episode: int) -> dict:
    """The extra cameras of one episode: random azimuth, elevation, distance and roll around
    the scene's default camera, a pure function of (augment seed, episode)."""
    v = cfg.views
    rng = np.random.default_rng([cfg.seed, episode, 31])
    poses = {}
    for k in range(v.per_episode):
        base = source.camera_pose(float(rng.uniform(*v.azimuth_range)))
        poses[f"view{k}"] = dataclasses.replace(
            base, elevation=float(base.elevation + rng.uniform(-v.elevation_jitter, v.elevation_jitter)),
            distance=float(base.distance * rng.uniform(*v.distance_scale)), roll=float(rng.uniform(*v.roll_range)))
    return poses


_STORES: dict[str, EpisodeStore] = {}


def render_view_job(job: ViewJob) -> EpisodeRecord:
    """Re-render one stored episode from new cameras (runs in a worker process)."""
    from dill_cli.sim.base import CameraPose

    store = _STORES.get(job.store_path) or _STORES.setdefault(job.store_path, EpisodeStore(job.store_path))
    rec = store.episode(job.episode)
    source = cached_source(rec.task_id)
    cameras = {name: CameraPose.from_dict(d) for name, d in job.poses}
    rec.cameras = source.render_states(rec.states, cameras, job.resolution)
    rec.view_azimuth = float(next(iter(cameras.values())).azimuth)
    return rec


def views_key(cfg: AugmentConfig, source_path: Path) -> dict:
    """Everything the re-rendered views are a function of: the source file's bytes, the seed
    and the view parameters (not the workers, the pair mining or the data directory)."""

    return {"source_sha256": file_sha256(source_path), "seed": int(cfg.seed), "views": to_dict(cfg.views)}


def _views_up_to_date(out_path: Path, key: dict, episodes: int) -> bool:
    """True when ``out_path`` is a valid view store rendered with ``key`` for every episode."""
    if not out_path.exists():
        return False
    try:
        with EpisodeStore(out_path) as views:
            return views.meta.get("views_key") == key and len(views) == episodes
    except DataError:  # a damaged store is derived data: render it again
        return False


def render_views(cfg: AugmentConfig, source_path: Path, out_path: Path, progress=None) -> int | None:
    """Write ``out_path``: the source episodes seen from the extra cameras. Returns the frames
    rendered, or None when ``out_path`` was already rendered from this source with these views
    (rendering is the expensive part of the stage: minutes at the study's scale)."""
    from dill_cli.sim.registry import make_source

    key = views_key(cfg, source_path)
    with EpisodeStore(source_path) as store:
        infos = store.infos
        resolution = store.frames(0, infos[0].cameras[0], 0, 1)[0].shape[1]
    if _views_up_to_date(out_path, key, len(infos)):
        return None
    jobs, scene = [], {}
    for info in infos:
        if info.task_id not in scene:  # camera defaults of each scene, without starting its simulator
            scene[info.task_id] = make_source(info.task_id)
        poses = view_poses(cfg, scene[info.task_id], info.index)
        jobs.append(ViewJob(str(source_path), info.index, tuple((n, p.to_dict()) for n, p in poses.items()), resolution))
    task = progress.add_task("views", total=len(jobs)) if progress else None
    frames = 0
    with EpisodeWriter(out_path, {"views_of": str(source_path), "augment": to_dict(cfg), "views_key": key}) as writer:
        for rec in ordered_map(render_view_job, jobs, cfg.workers, on_exit=close_cached_sources):
            writer.append(rec)
            frames += rec.num_steps * len(rec.cameras)
            if progress:
                progress.update(task, advance=1)
    return frames


def run_augment(cfg: AugmentConfig, progress=None, reports_dir: str | Path = "reports/augment") -> dict:
    """Build every augment output; returns the summary (also written as JSON)."""
    from dill_cli.atomic import write_text_atomic
    from dill_cli.data.pairs import FrameBank, Manifest, PairDataset, mine_pairs
    from dill_cli.transforms.pairs import split_holdout
    from dill_cli.transforms import TRANSFORM_TYPES
    from dill_cli.transforms.textures import TexturePool

    data = Path(cfg.data_dir)
    source_path, views_path = data / "source.h5", data / "source_views.h5"
    if not source_path.exists():
        raise DataError(f"{source_path}: no source collection (run `dill collect --split source` first)")
    summary: dict = {}
    t0 = time.perf_counter()
    t = cfg.textures
    pool = TexturePool.ensure(data / "textures.npz", cfg.seed, {"table": t.table, "floor": t.floor, "wall": t.wall}, t.size)
    summary["textures"] = len(pool)
    summary["textures_seconds"] = round(time.perf_counter() - t0, 2)

    t0 = time.perf_counter()
    if cfg.views.per_episode > 0:
        frames = render_views(cfg, source_path, views_path, progress)
        summary["view_frames"] = 0 if frames is None else frames
        summary["views_reused"] = frames is None
    summary["views_seconds"] = round(time.perf_counter() - t0, 2)

    t0 = time.perf_counter()
    p = cfg.pairs
    types = list(p.transforms) if p.transforms is not None else list(TRANSFORM_TYPES)
    with EpisodeStore(source_path) as store:
        views = EpisodeStore(views_path) if views_path.exists() and cfg.views.per_episode > 0 else None
        try:
            anchors = list(store.infos[0].cameras)
            cams = [list(i.cameras) + (list(views.infos[i.index].cameras) if views else []) for i in store.infos]
            train, hold = split_holdout([i.task_id for i in store.infos], p.holdout_per_task, cfg.seed)
            manifest = mine_pairs(store, cams, anchors, types, train, p.task_items, p.domain_items,
                                  p.chunk_len, p.frame_stride, p.cross_task_prob, cfg.seed)
            manifest.meta["holdout_episodes"] = hold
            manifest.meta["max_parts"] = p.max_parts
            if p.task_view_prob > 0:  # absent at the paper's 0, so the default manifest is unchanged
                manifest.meta["task_view_prob"] = p.task_view_prob
            manifest.save(data / "pairs.npz")
            summary.update(task_items=len(manifest), domain_items=int(len(manifest.arrays["dom_ep_a"])),
                           train_episodes=len(train), holdout_episodes=len(hold), transform_types=len(types))
            bank = FrameBank([s for s in (store, views) if s is not None], train[:8])
        finally:
            if views is not None:
                views.close()
    summary["pairs_seconds"] = round(time.perf_counter() - t0, 2)

    from dill_cli.transforms.preview import write_preview

    preview_manifest = Manifest.load(data / "pairs.npz")
    write_preview(Path(reports_dir) / "preview.png", bank, preview_manifest, pool, cfg.seed)
    summary["clips_per_s"] = round(_measure_clips_per_s(PairDataset(preview_manifest, bank, pool, p.max_parts),
                                                        bank), 1)
    write_text_atomic(Path(reports_dir) / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def _measure_clips_per_s(ds, bank, items: int = 8) -> float:
    """Transformed clips per second when materialising items from the bank's episodes."""
    episodes = {e for (e, _) in bank.rgb}
    task_idx = [i for i in range(len(ds)) if int(ds.m.arrays["task_ep"][i]) in episodes][:items]
    t0, clips = time.perf_counter(), 0
    for i in task_idx:
        clips += ds.task_item(i).shape[0] * 2
    return clips / max(time.perf_counter() - t0, 1e-9)
