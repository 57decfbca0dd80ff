"""A policy written outside dill: ridge regression from a tiny image, the state and the instruction
to an action chunk. It imports numpy (and pyarrow/Pillow to read a LeRobot dataset), never dill.

    python ridge_policy.py train LEROBOT_DIR ridge.npz       # fit on `dill export lerobot` output
    RIDGE_WEIGHTS=ridge.npz dill evaluate --protocol shortcut --policy py:ridge_policy.py:make_policy
    RIDGE_WEIGHTS=ridge.npz dill serve --policy py:ridge_policy.py:make_policy --port 8000
    dill evaluate --protocol shortcut --policy ws://127.0.0.1:8000

`make_policy` is the factory of dill's public plug-in interface (dill_cli/interface.py, version 1):
it takes no arguments and returns an object with reset() and predict_chunk(observation,
instruction) -> (K, 7) [dx, dy, dz, rx, ry, rz, gripper].
"""

from __future__ import annotations

import io
import json
import os
import sys
from pathlib import Path

import numpy as np

HORIZON = 4  # actions per chunk
POOL = 8  # images are averaged down to POOL x POOL x 3 features
RIDGE = 1e-2


def _pool(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 -> POOL*POOL*3 features in [0, 1] (block means; H and W multiples of POOL)."""
    h, w, _ = rgb.shape
    x = rgb[: h - h % POOL, : w - w % POOL].astype(np.float32) / 255.0
    return x.reshape(POOL, x.shape[0] // POOL, POOL, x.shape[1] // POOL, 3).mean(axis=(1, 3)).reshape(-1)


def _features(rgb: np.ndarray, state: np.ndarray, task: int, num_tasks: int, state_dim: int) -> np.ndarray:
    s = np.zeros(state_dim, np.float32)
    s[: min(state_dim, len(state))] = np.asarray(state, np.float32).reshape(-1)[:state_dim]
    onehot = np.zeros(num_tasks, np.float32)
    if 0 <= task < num_tasks:
        onehot[task] = 1.0
    return np.concatenate([_pool(rgb), s, onehot, [1.0]])


def read_lerobot(root: str | Path):
    """(frames, states, actions, episode ids, task ids, task strings, image size) of a LeRobot v3 dataset
    with one image feature, read with pyarrow only."""
    import pyarrow.parquet as pq
    from PIL import Image

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    image_keys = [k for k, f in info["features"].items() if f["dtype"] in ("image", "video")]
    if len(image_keys) != 1 or info["features"][image_keys[0]]["dtype"] != "image":
        raise SystemExit(f"{root}: this example reads exactly one PNG image feature, found {image_keys}")
    tasks = pq.read_table(root / "meta" / "tasks.parquet").to_pydict()
    task_names = [t for _, t in sorted(zip(tasks["task_index"], tasks["task"]))]
    frames, states, actions, episodes, task_ids = [], [], [], [], []
    for f in sorted((root / "data").rglob("*.parquet")):
        t = pq.read_table(f).to_pydict()
        frames += [np.asarray(Image.open(io.BytesIO(img["bytes"])).convert("RGB")) for img in t[image_keys[0]]]
        states += t.get("observation.state", [[]] * len(t["action"]))
        actions += t["action"]
        episodes += t["episode_index"]
        task_ids += t["task_index"]
    size = info["features"][image_keys[0]]["shape"][0]
    return (frames, np.asarray(states, np.float32), np.asarray(actions, np.float32), np.asarray(episodes),
            np.asarray(task_ids), task_names, size)


def train(root: str | Path, out: str | Path) -> Path:
    """Fit the ridge regression on every frame: target = the next HORIZON actions of its episode."""
    frames, states, actions, episodes, task_ids, task_names, size = read_lerobot(root)
    state_dim = states.shape[1] if states.ndim == 2 else 0
    x = np.stack([_features(f, s, t, len(task_names), state_dim) for f, s, t in zip(frames, states, task_ids)])
    y = np.zeros((len(actions), HORIZON * 7), np.float32)
    for i in range(len(actions)):
        same = np.flatnonzero(episodes == episodes[i])
        idx = np.clip(np.arange(i, i + HORIZON), same[0], same[-1])  # repeat the last action at the episode end
        y[i] = actions[idx].reshape(-1)
    w = np.linalg.solve(x.T @ x + RIDGE * np.eye(x.shape[1]), x.T @ y)
    out = Path(out)
    np.savez(out, w=w.astype(np.float32), tasks=np.array(task_names), state_dim=state_dim, resolution=size)
    fit = float(np.abs(x @ w - y).mean())
    print(f"trained on {len(frames)} frames of {len(set(episodes.tolist()))} episodes, {x.shape[1]} features, "
          f"train L1 {fit:.4f}; wrote {out}")
    return out


class RidgePolicy:
    """The ChunkPolicy: stateless, so reset() has nothing to forget."""

    interface_version = 1
    replan_every = 2

    def __init__(self, weights: str | Path):
        with np.load(weights, allow_pickle=False) as z:
            self.w, self.tasks = z["w"], [str(t) for t in z["tasks"]]
            self.state_dim, self.resolution = int(z["state_dim"]), int(z["resolution"])

    def reset(self) -> None:
        pass

    def predict_chunk(self, observation, instruction: str) -> np.ndarray:
        rgb = next(iter(observation.frames.values())).rgb
        task = self.tasks.index(instruction) if instruction in self.tasks else -1
        x = _features(rgb, observation.proprio, task, len(self.tasks), self.state_dim)
        return (x @ self.w).reshape(HORIZON, 7).astype(np.float32)


def make_policy() -> RidgePolicy:
    """The plug-in factory: the weights file named by $RIDGE_WEIGHTS (default ridge.npz here)."""
    return RidgePolicy(os.environ.get("RIDGE_WEIGHTS", "ridge.npz"))


if __name__ == "__main__":
    if len(sys.argv) != 4 or sys.argv[1] != "train":
        raise SystemExit("usage: python ridge_policy.py train LEROBOT_DIR OUT.npz")
    train(sys.argv[2], sys.argv[3])
