"""Top-down map of the spatial suite's target starts: fixed layouts and random ones (docs/img/random_layouts.png).

Draws the plate, the landmark boxes and the ten task places; the protocol's places (tasks 0 and 4)
with the clearance a random layout keeps from them; and, per source task, the target's start in its
fixed layouts (``initial_state(task, seed)``) and in random ones (``RandomLayout(spread, avoid)``),
the pure functions the collection calls.

    python benchmarks/layout_map.py --spread 0.08 --png docs/img/random_layouts.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spread", type=float, default=0.08, help="collect.source.suite_layout_spread (m)")
    ap.add_argument("--protocol", type=int, nargs="+", default=[0, 4], help="the protocol's tasks (avoided)")
    ap.add_argument("--draws", type=int, default=200, help="layouts drawn per task")
    ap.add_argument("--png", type=Path, default=Path("docs/img/random_layouts.png"))
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    from dill_cli.sim.suites import spatial

    layout = spatial.RandomLayout(args.spread, tuple(args.protocol))
    fig, ax = plt.subplots(figsize=(7.6, 5.2))
    ax.add_patch(Circle(spatial.PLATE_XY, spatial.PLATE_RADIUS, color=spatial.PLATE_RGBA, alpha=0.6))
    for xy, rgba in spatial.LANDMARKS.values():
        hx, hy = spatial.BOX_HALF[:2]
        ax.add_patch(Rectangle((xy[0] - hx, xy[1] - hy), 2 * hx, 2 * hy, color=rgba))
    for k, task in enumerate(spatial.SUITE_TASKS):
        if k in args.protocol:
            ax.add_patch(Circle(task.place, spatial.AVOID_MARGIN, fill=False, color="crimson", ls="--"))
            ax.plot(*task.place, "x", color="crimson", ms=9, mew=2)
            continue
        fixed = np.stack([spatial.initial_state(k, s)[0, :2] for s in range(args.draws)])
        rand = np.stack([spatial.initial_state(k, s, layout)[0, :2] for s in range(args.draws)])
        ax.scatter(*rand.T, s=3, alpha=0.5, label="random layouts" if k == 1 else None, color="tab:blue")
        ax.scatter(*fixed.T, s=3, label="fixed layouts" if k == 1 else None, color="black")
    ax.plot([], [], "x", color="crimson", label=f"protocol places {args.protocol} (kept clear)")
    # the robot stands at -x: draw it at the bottom, as the front camera sees the table
    ax.set(xlabel="world x (m; the robot at x = -0.56)", ylabel="world y (m)", aspect="equal")
    ax.set_title(f"Where the source's targets start (spread {args.spread} m)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), markerscale=3)
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png, dpi=110)
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
