"""Draw docs/img/suites.png: the spatial suite (two tasks of each group) and the colour suite, at the
three views of the shortcut protocol (10, 40, 70 deg).

    python benchmarks/render_suites.py [OUT]
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as imageio
import numpy as np

from dill_cli.sim.suites import get_suite

AZIMUTHS = (10.0, 40.0, 70.0)


def row(suite_name: str, task: int, seed: int, size: int = 128) -> np.ndarray:
    suite = get_suite(suite_name)
    env = suite.make_env(task, resolution=size, cameras={f"a{a:.0f}": suite.camera(a) for a in AZIMUTHS})
    try:
        env.reset(seed)
        frames = env.render()
        return np.concatenate([frames[f"a{a:.0f}"].rgb for a in AZIMUTHS], axis=1)
    finally:
        env.close()


def main() -> None:
    out = sys.argv[1] if len(sys.argv) > 1 else "docs/img/suites.png"
    rows = [row("spatial", 1, 1000), row("spatial", 6, 1000), row("colour", 0, 3)]
    imageio.imwrite(out, np.concatenate(rows, axis=0))
    print(f"wrote {out}: rows spatial blue_behind, spatial yellow_between, colour; columns azimuth {AZIMUTHS}")


if __name__ == "__main__":
    main()
