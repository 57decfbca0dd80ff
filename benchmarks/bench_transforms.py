"""Throughput of the domain transforms ``T_eta``: 4-frame 64x64 clips per second, one process.

Each clip gets a freshly sampled condition (the worst case for the warp/LUT caches; in pair
mining every condition is applied to at least two clips). Sampling is timed separately.

    python benchmarks/bench_transforms.py [--clips N] [--T 4] [--size 64] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dill_cli.transforms import TRANSFORM_TYPES, Chunk, TexturePool, apply, sample_condition, sample_type_condition


def synthetic_chunk(rng: np.random.Generator, T: int = 4, size: int = 64, n_views: int = 1) -> Chunk:
    """A smooth scene with wall / floor / table / robot / object masks (compresses like a render)."""
    yy, xx = np.mgrid[0:size, 0:size]
    seg = np.zeros((T, size, size), np.uint8)
    seg[:, yy > size * 0.35] = 1
    seg[:, (yy > size * 0.5) & (xx > size * 0.1) & (xx < size * 0.9)] = 2
    rgb = np.empty((T, size, size, 3), np.uint8)
    base = np.stack([xx * 3 % 256, yy * 3 % 256, (xx + yy) * 2 % 256], -1).astype(np.uint8)
    for t in range(T):
        s = seg[t]
        s[size // 4:size * 3 // 4, size // 3 + t:size // 3 + t + 6] = 3  # the arm moves a little
        s[size * 5 // 8:size * 3 // 4, size // 2:size // 2 + 8] = 4
        rgb[t] = base // 2 + np.array([40, 60, 80], np.uint8)[None, None] * (s[..., None] % 3).astype(np.uint8)
    rgb = np.clip(rgb.astype(np.int16) + rng.integers(-6, 7, rgb.shape), 0, 255).astype(np.uint8)
    views = {f"view{i}": (np.roll(rgb, 5 * (i + 1), axis=2), np.roll(seg, 5 * (i + 1), axis=2)) for i in range(n_views)}
    return Chunk(rgb=rgb, seg=seg, camera="main", views=views)


def transform_throughput(n_clips: int = 200, T: int = 4, size: int = 64, seed: int = 0,
                         pool: TexturePool | None = None, repeat: int = 1) -> dict:
    """Clips/s of :func:`apply` per transform type and overall (one process, fresh eta per clip).

    Returns ``{"per_type": {type: clips/s}, "overall": clips/s over an equal mix of all types
    (total clips / total time), "mean_of_types": mean of the per-type rates, "composite":
    clips/s for sample_condition(max_parts=2) conditions, sampling included, "sampling":
    single-type conditions sampled per second, ...}``. With ``repeat`` > 1 each figure is the
    best of that many runs (other jobs share the cores).
    """
    rng = np.random.default_rng(seed)
    pool = pool or TexturePool.build(0)
    chunks = [synthetic_chunk(rng, T, size) for _ in range(8)]
    views = list(chunks[0].views)
    per_type: dict[str, float] = {}
    t_sample = 0.0
    for name in TRANSFORM_TYPES:
        t0 = time.perf_counter()
        etas = [sample_type_condition(rng, name, views=views, pool=pool) for _ in range(n_clips)]
        t_sample += time.perf_counter() - t0
        best = float("inf")
        for _ in range(repeat):
            t0 = time.perf_counter()
            for i, eta in enumerate(etas):
                apply(eta, chunks[i % len(chunks)], pool)
            best = min(best, time.perf_counter() - t0)
        per_type[name] = n_clips / best
    total_time = sum(n_clips / r for r in per_type.values())
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for i in range(n_clips):
            apply(sample_condition(rng, max_parts=2, views=views, pool=pool), chunks[i % len(chunks)], pool)
        best = min(best, time.perf_counter() - t0)
    return {
        "per_type": per_type,
        "overall": len(per_type) * n_clips / total_time,
        "mean_of_types": float(np.mean(list(per_type.values()))),
        "composite": n_clips / best,
        "sampling": len(per_type) * n_clips / t_sample,
        "slowest": sorted(per_type, key=per_type.get)[:5],
        "n_clips": n_clips, "T": T, "size": size,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=200)
    ap.add_argument("--T", type=int, default=4)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    t0 = time.perf_counter()
    pool = TexturePool.build(0)
    build_s = time.perf_counter() - t0
    r = transform_throughput(a.clips, a.T, a.size, pool=pool, repeat=a.repeat)
    print(f"texture pool: {len(pool)} textures {pool.counts}, built in {build_s:.2f} s")
    print(f"{a.T}-frame {a.size}x{a.size} clips/s, one process, best of {a.repeat}:")
    for name, v in sorted(r["per_type"].items(), key=lambda kv: kv[1]):
        print(f"  {name:24s} {v:9.0f}")
    print(f"  overall (equal mix)      {r['overall']:9.0f}")
    print(f"  mean of per-type rates   {r['mean_of_types']:9.0f}")
    print(f"  composite (<=2 parts)    {r['composite']:9.0f}   (sampling included)")
    print(f"  sampling (1 part)        {r['sampling']:9.0f} conditions/s")


if __name__ == "__main__":
    main()
