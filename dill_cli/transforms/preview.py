"""The augment preview: an anchor chunk beside each transform family (paper Figure 5) and a
texture sample sheet (paper Figure 6), in one PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dill_cli.atomic import atomic_output


def write_preview(path: str | Path, bank, manifest, pool, seed: int) -> None:
    """Render the preview of the first manifest episode in the bank to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dill_cli.transforms import FAMILIES, apply, sample_type_condition

    rng = np.random.default_rng([seed, 41])
    episode = sorted({e for (e, _) in bank.rgb})[0]
    anchor_cam = manifest.meta["anchor_cameras"][0]
    T = int(manifest.meta["chunk_len"])
    steps = len(bank.rgb[(episode, anchor_cam)])
    start = max(0, steps // 2 - T)
    views = [c for c in bank.cameras(episode) if c != anchor_cam]
    clip = bank.chunk(episode, anchor_cam, start, T, int(manifest.meta["frame_stride"]), views)

    rows = [("anchor", clip.rgb)]
    for family, types in FAMILIES.items():
        for type_name in [t for t in types if t in manifest.types][:2]:
            eta = sample_type_condition(rng, type_name, views, pool)
            rows.append((f"{family}: {type_name}", apply(eta, clip, pool)))
    # Top: one column per example (anchor first, like paper Figure 5), one row per frame.
    n_tex = max(10, len(rows))
    cols = max(n_tex, len(rows))
    fig = plt.figure(figsize=(cols * 0.95, (T + 3) * 1.05 + 0.4), dpi=110)
    grid = fig.add_gridspec(T + 3, cols, hspace=0.3, wspace=0.06)
    for c, (label, frames) in enumerate(rows):
        for t in range(T):
            ax = fig.add_subplot(grid[t, c])
            ax.imshow(frames[t], interpolation="nearest")
            ax.set_axis_off()
            if t == 0:
                ax.set_title(label.replace(": ", "\n").replace("_", " "), fontsize=5.5)
    for k, region in enumerate(pool.REGIONS):
        ids = pool.ids(region)
        pick = [ids[int(i)] for i in np.linspace(0, len(ids) - 1, n_tex)]
        for j, tid in enumerate(pick):
            ax = fig.add_subplot(grid[T + k, j])
            ax.imshow(pool.get(region, tid), interpolation="nearest")
            ax.set_axis_off()
            if j == 0:
                ax.set_title(f"{region} textures ({len(ids)})", fontsize=7, loc="left")
    fig.suptitle(f"dill augment preview — episode {episode}, camera {anchor_cam}", fontsize=9)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
