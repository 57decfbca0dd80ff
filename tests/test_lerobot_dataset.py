"""LeRobot's own ``LeRobotDataset`` opens ``dill export lerobot`` output, and what it reads is the store.

The reader runs in the LeRobot environment (``.venv-lerobot``, made by ``make lerobot-env``:
lerobot 0.4.4's pins cannot share dill's venv, docs/lerobot.md), as a subprocess that dumps what
LeRobot decoded into an ``.npz``; this side compares it with the episode store, frame by frame.
Where the environment is absent the tests skip, saying so; CI builds it (``.ci/run``).
"""

from __future__ import annotations

import json
import os
import subprocess
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, make_record, run_dill
from dill_cli.data.store import EpisodeStore, EpisodeWriter

LEROBOT_PYTHON = Path(os.environ.get("DILL_LEROBOT_PYTHON", REPO / ".venv-lerobot" / "bin" / "python"))
CHUNK = 5  # actions per sample asked of LeRobot (delta_timestamps), as a policy's chunk would be

pytestmark = pytest.mark.skipif(
    not LEROBOT_PYTHON.exists(),
    reason=f"no LeRobot environment at {LEROBOT_PYTHON}: run `make lerobot-env` (CI builds it)")

#: runs inside the LeRobot venv: argv = dataset root, output .npz, fps. Only LeRobot's public API.
READER = textwrap.dedent("""
    import json, sys
    import numpy as np
    import lerobot
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    root, out, fps = sys.argv[1], sys.argv[2], int(sys.argv[3])
    meta = LeRobotDatasetMetadata("local/dill_export", root=root)
    ds = LeRobotDataset("local/dill_export", root=root)
    image_keys = ds.meta.camera_keys
    arrays = {k: [] for k in image_keys}
    rows = []
    for i in range(len(ds)):
        item = ds[i]
        for k in image_keys:  # LeRobot gives (C, H, W) float in [0, 1]; back to the stored uint8
            arrays[k].append(np.round(item[k].numpy().transpose(1, 2, 0) * 255).astype(np.uint8))
        rows.append({"state": item["observation.state"].tolist(), "action": item["action"].tolist(),
                     "episode_index": int(item["episode_index"]), "frame_index": int(item["frame_index"]),
                     "index": int(item["index"]), "task": item["task"], "timestamp": float(item["timestamp"]),
                     "success": bool(item["next.success"])})
    # a policy's view of the boundaries: a chunk of future actions, padded past the episode's end
    chunked = LeRobotDataset("local/dill_export", root=root,
                             delta_timestamps={"action": [t / fps for t in range(%(chunk)d)]})
    chunks = [chunked[i] for i in range(len(chunked))]
    episodes = [{"episode_index": int(e["episode_index"]), "length": int(e["length"]), "tasks": list(e["tasks"]),
                 "from": int(e["dataset_from_index"]), "to": int(e["dataset_to_index"])} for e in ds.meta.episodes]
    stats = {k: {s: np.asarray(v).tolist() for s, v in st.items()} for k, st in ds.meta.stats.items()}
    np.savez(out, **{k: np.stack(v) for k, v in arrays.items()},
             chunk_action=np.stack([c["action"].numpy() for c in chunks]),
             chunk_pad=np.stack([c["action_is_pad"].numpy() for c in chunks]))
    json.dump({"lerobot": lerobot.__version__, "num_episodes": ds.num_episodes, "num_frames": ds.num_frames,
               "fps": ds.fps, "image_keys": image_keys, "features": list(ds.features),
               "tasks": list(meta.tasks.index), "rows": rows, "episodes": episodes, "stats": stats},
              open(out + ".json", "w"))
""") % {"chunk": CHUNK}


def _lerobot_read(root: Path, tmp: Path, fps: int) -> tuple[dict, dict]:
    """What LeRobot's LeRobotDataset reads of ``root``: (the JSON summary, the arrays)."""
    out = tmp / "lerobot_read.npz"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "HF_HOME": str(tmp / "hf")}
    r = subprocess.run([str(LEROBOT_PYTHON), "-c", READER, str(root), str(out), str(fps)], capture_output=True,
                       text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr[-4000:]
    with np.load(out) as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads(Path(str(out) + ".json").read_text()), arrays


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """A store of four episodes (two instructions, two cameras, lengths 4-7, one failure), written with
    `dill export lerobot`, and what LeRobot read of it."""
    tmp = tmp_path_factory.mktemp("lerobot")
    recs = [make_record(seed=s, steps=4 + s, size=16) for s in range(4)]
    recs[1].instruction = recs[3].instruction = "pick up the green cube"
    recs[2].success = False
    with EpisodeWriter(tmp / "store.h5", {}) as w:
        for r in recs:
            w.append(r)
    fps = 10
    r = run_dill("export", "lerobot", str(tmp / "store.h5"), str(tmp / "lr"), "--fps", str(fps))
    assert r.returncode == 0, r.stderr[-3000:]
    summary, arrays = _lerobot_read(tmp / "lr", tmp, fps)
    return tmp / "store.h5", summary, arrays, fps


def test_lerobot_reads_the_layout(exported):
    store_path, got, _, fps = exported
    with EpisodeStore(store_path) as store:
        infos = store.infos
        assert got["lerobot"].startswith("0.4.")  # LeRobot's reader, not ours
        assert got["num_episodes"] == len(infos)
        assert got["num_frames"] == sum(i.num_steps for i in infos)
        assert got["fps"] == fps
        assert got["image_keys"] == [f"observation.images.{c}" for c in infos[0].cameras]
        assert {"observation.state", "action", "next.success", "task_index"} <= set(got["features"])
        # task strings: LeRobot's tasks table, in the order of first appearance, and each episode's own
        assert got["tasks"] == list(dict.fromkeys(i.instruction for i in infos))
        assert [e["tasks"] for e in got["episodes"]] == [[i.instruction] for i in infos]
        # episode boundaries as LeRobot indexes them
        ends = np.cumsum([i.num_steps for i in infos])
        assert [(e["from"], e["to"]) for e in got["episodes"]] == list(zip([0, *ends[:-1]], ends))
        assert [e["length"] for e in got["episodes"]] == [i.num_steps for i in infos]


def test_lerobot_frames_actions_and_tasks_are_the_store(exported):
    store_path, got, arrays, fps = exported
    rows = got["rows"]
    with EpisodeStore(store_path) as store:
        k = 0
        for info in store.infos:
            actions, proprio, _ = store.arrays(info.index)
            for t in range(info.num_steps):
                row = rows[k]
                assert (row["episode_index"], row["frame_index"], row["index"]) == (info.index, t, k)
                assert row["task"] == info.instruction
                assert row["timestamp"] == pytest.approx(t / fps, abs=1e-6)
                assert row["success"] == (info.success and t == info.num_steps - 1)
                np.testing.assert_array_equal(np.float32(row["action"]), actions[t])
                np.testing.assert_array_equal(np.float32(row["state"]), proprio[t])
                k += 1
            for cam in info.cameras:  # PNG is lossless: LeRobot's decoded pixels are the stored ones
                rgb, _ = store.frames(info.index, cam)
                first = k - info.num_steps
                np.testing.assert_array_equal(arrays[f"observation.images.{cam}"][first:k], rgb)
        assert k == len(rows)


def test_lerobot_action_chunks_stop_at_episode_ends(exported):
    """LeRobot's delta_timestamps sampling (what ACT / Diffusion train on) never crosses into the next
    episode: past an episode's last frame it pads with that frame's action and flags the padding."""
    store_path, got, arrays, _ = exported
    with EpisodeStore(store_path) as store:
        k = 0
        for info in store.infos:
            actions, _, _ = store.arrays(info.index)
            for t in range(info.num_steps):
                idx = np.arange(t, t + CHUNK)
                np.testing.assert_array_equal(arrays["chunk_pad"][k], idx >= info.num_steps)
                np.testing.assert_array_equal(arrays["chunk_action"][k], actions[np.minimum(idx, info.num_steps - 1)])
                k += 1


def test_lerobot_stats_are_the_stores(exported):
    store_path, got, _, _ = exported
    with EpisodeStore(store_path) as store:
        n = len(store)
        actions = np.concatenate([store.arrays(i)[0] for i in range(n)])
        proprio = np.concatenate([store.arrays(i)[1] for i in range(n)])
        cams = store.infos[0].cameras
        images = {c: np.concatenate([store.frames(i, c)[0] for i in range(n)]).reshape(-1, 3) / 255.0 for c in cams}
    stats = got["stats"]
    for key, x in (("action", actions), ("observation.state", proprio)):
        np.testing.assert_allclose(stats[key]["mean"], x.mean(0), rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(stats[key]["std"], x.std(0), rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(stats[key]["min"], x.min(0), rtol=1e-6)
        np.testing.assert_allclose(stats[key]["max"], x.max(0), rtol=1e-6)
    for c, x in images.items():  # per channel, (3, 1, 1), as LeRobot normalises images
        s = stats[f"observation.images.{c}"]
        assert np.asarray(s["mean"]).shape == (3, 1, 1)
        np.testing.assert_allclose(np.asarray(s["mean"]).reshape(3), x.mean(0), rtol=1e-4)
        np.testing.assert_allclose(np.asarray(s["std"]).reshape(3), x.std(0), rtol=1e-4)
