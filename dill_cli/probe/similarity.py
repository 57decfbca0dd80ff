"""The pairwise similarity diagnostic (paper Sec. 4.3, Appendix C.1).

On *unseen* task-domain combinations — episodes held out of pair mining, under domain
conditions drawn from a seed stream that pair mining never used — every clip ``n`` is
seen under every condition ``d``, giving latents ``Z[n, d]``:

* task pairs: same clip, different condition, ``sim(Z[n, d1], Z[n, d2])``;
* domain pairs: same condition, clips of different episodes, ``sim(Z[n1, d], Z[n2, d])``.

``gap = mean(task pairs) - mean(domain pairs)``: positive for a task-centric latent,
negative for a domain-centric one.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from dill_cli.config import ProbeConfig
from dill_cli.errors import DataError


@dataclass
class ProbeClips:
    """Held-out clips under shared domain conditions: frames (N, D, T, 3, H, W) uint8, clip episodes (N,)."""

    frames: torch.Tensor
    episodes: np.ndarray
    conditions: list


def build_probe_clips(cfg: ProbeConfig, progress=None) -> ProbeClips:
    """Clips of the held-out source episodes under ``cfg.conditions`` unseen domain conditions."""
    from dill_cli.data.pairs import FrameBank, Manifest
    from dill_cli.data.store import EpisodeStore
    from dill_cli.transforms import apply, sample_condition
    from dill_cli.transforms.textures import TexturePool

    data = Path(cfg.data_dir)
    m = Manifest.load(data / "pairs.npz")
    episodes = list(m.meta.get("holdout_episodes", []))
    if len(episodes) < 2:
        raise DataError(f"{data / 'pairs.npz'}: fewer than two held-out episodes; raise augment.pairs.holdout_per_task")
    pool = TexturePool.load(data / "textures.npz")
    with EpisodeStore(data / "source.h5") as store:
        bank = FrameBank([store], episodes)
    anchor = m.meta["anchor_cameras"][0]
    views = [c for c in m.meta["anchor_cameras"] if c != anchor]
    T, stride = int(m.meta["chunk_len"]), int(m.meta["frame_stride"])
    rng = np.random.default_rng([cfg.seed, 97])
    conditions = [sample_condition(rng, m.types, int(m.meta.get("max_parts", 2)), views, pool) for _ in range(cfg.conditions)]
    span = (T - 1) * stride + 1
    clips, owners = [], []
    for e in episodes:
        steps = len(bank.rgb[(e, anchor)])
        starts = np.linspace(0, steps - span, cfg.clips_per_episode).round().astype(int)
        for s in starts:
            clips.append(bank.chunk(e, anchor, int(s), T, stride, views))
            owners.append(e)
    task = progress.add_task("transforms", total=len(clips)) if progress else None
    frames = []
    for clip in clips:
        frames.append(np.stack([apply(eta, clip, pool) for eta in conditions]))
        if progress:
            progress.update(task, advance=1)
    x = torch.from_numpy(np.ascontiguousarray(np.stack(frames).transpose(0, 1, 2, 5, 3, 4)))
    return ProbeClips(x, np.asarray(owners), conditions)


def pair_similarities(z: torch.Tensor, episodes: np.ndarray, centre: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Cosine similarities of task pairs and domain pairs from latents ``z`` (N clips, D conditions, dim).

    ``centre`` subtracts the set's mean latent first: a large shared offset makes every pair look
    alike, and centring shows what separates the latents (the final-latent probe reports both).
    """
    z = z.double()
    if centre:
        z = z - z.mean(dim=(0, 1), keepdim=True)
    zn = torch.nn.functional.normalize(z, dim=-1)
    n, d, _ = zn.shape
    iu = torch.triu_indices(d, d, 1)
    task = torch.einsum("ndk,nek->nde", zn, zn)[:, iu[0], iu[1]].flatten()
    cross = torch.einsum("ndk,mdk->dnm", zn, zn)
    different = torch.from_numpy(episodes[:, None] != episodes[None, :])
    upper = torch.triu(torch.ones(n, n, dtype=torch.bool), 1)
    domain = cross[:, different & upper].flatten()
    return task.numpy(), domain.numpy()


def similarity_report(task: np.ndarray, domain: np.ndarray) -> dict:
    return {"task_pair_mean": float(task.mean()), "domain_pair_mean": float(domain.mean()),
            "gap": float(task.mean() - domain.mean()), "task_pairs": int(task.size), "domain_pairs": int(domain.size)}


def plot_histograms(task: np.ndarray, domain: np.ndarray, title: str, path: Path) -> None:
    """Task-pair vs domain-pair similarity histograms (like paper Figure 3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dill_cli.atomic import atomic_output

    fig, ax = plt.subplots(figsize=(4.2, 2.8), dpi=120)
    bins = np.linspace(-1, 1, 41)
    ax.hist(task, bins=bins, alpha=0.6, density=True, label=f"task pairs (mean {task.mean():.2f})", color="#215a87")
    ax.hist(domain, bins=bins, alpha=0.6, density=True, label=f"domain pairs (mean {domain.mean():.2f})", color="#cc7833")
    ax.set_xlabel("cosine similarity", fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    ax.tick_params(labelsize=7)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def run_probe_encoder(cfg: ProbeConfig, branch: str, progress=None) -> dict:
    """``dill probe --repr task|domain``: the diagnostic of one Task-Domain Encoder branch."""
    from dill_cli.atomic import write_text_atomic
    from dill_cli.train.encoder import load_encoder

    t0 = time.perf_counter()
    torch.set_num_threads(cfg.threads)
    model, _ = load_encoder(cfg.encoder)
    clips = build_probe_clips(cfg, progress)
    encode: Callable = model.encode_task if branch == "task" else model.encode_domain
    with torch.no_grad():
        flat = clips.frames.flatten(0, 1)
        z = torch.cat([encode(flat[i:i + 64]) for i in range(0, len(flat), 64)])
    z = z.unflatten(0, clips.frames.shape[:2])
    task, domain = pair_similarities(z, clips.episodes)
    report = similarity_report(task, domain)
    report.update(repr=branch, clips=int(clips.frames.shape[0]), conditions=int(clips.frames.shape[1]),
                  held_out_episodes=sorted(set(map(int, clips.episodes))),
                  similarity_centered=similarity_report(*pair_similarities(z, clips.episodes, centre=True)),
                  seconds=time.perf_counter() - t0)
    out = Path(cfg.reports_dir)
    write_text_atomic(out / f"{branch}.json", json.dumps(report, indent=2) + "\n")
    plot_histograms(task, domain, f"{branch} encoder", out / f"{branch}_hist.png")
    return report
