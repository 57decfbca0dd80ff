"""Importers (ManiSkill3, robomimic, LeRobot v3) and the LeRobot v3 exporter.

Every fixture file is written here in the source project's own layout (ManiSkill's
RecordEpisode .h5 + .json, robomimic's data/demo_i HDF5, LeRobot's v3.0 directory), so
the importers are tested against the external formats, not against our own writer.
"""

from __future__ import annotations

import json
import math

import cv2
import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from scipy.spatial.transform import Rotation

from conftest import make_record, run_dill
from dill_cli.data.store import EpisodeStore, EpisodeWriter
from dill_cli.errors import ConfigError, DataError
from dill_cli.formats.common import UNLABELLED, ImportOptions, parse_action_map, pose_from_cam2world
from dill_cli.formats.lerobot import export_lerobot
from dill_cli.formats.run import run_import
from dill_cli.sim.base import CameraPose


# ----------------------------------------------------------------------------- fixture writers

def _pose_c2w(az, el=40.0, dist=1.0, roll=0.0, fovy=50.0):
    return CameraPose(az, el, dist, roll, fovy, (0.0, 0.0, 0.0)).cam_to_world()


def write_maniskill(path, episodes=2, steps=5, size=(12, 16), action_dim=7, control_mode="pd_ee_delta_pose"):
    """A RecordEpisode-style trajectory pair: NAME.h5 (traj_<id>) + NAME.json (env_info, episodes)."""
    rng = np.random.default_rng(0)
    h, w = size
    meta_eps = []
    with h5py.File(path, "w") as f:
        for e in range(episodes):
            g = f.create_group(f"traj_{e}")
            n = steps + e  # T actions, T+1 observations / env states
            g["actions"] = rng.uniform(-1, 1, (n, action_dim)).astype(np.float32)
            g["terminated"] = np.zeros(n, bool)
            g["truncated"] = np.zeros(n, bool)
            g["success"] = np.arange(n) >= n - 2
            g["fail"] = np.zeros(n, bool)
            g["rewards"] = np.zeros(n, np.float32)
            st = g.create_group("env_states")
            st["actors/cube"] = rng.normal(size=(n + 1, 13)).astype(np.float32)
            st["articulations/panda"] = rng.normal(size=(n + 1, 31)).astype(np.float32)
            obs = g.create_group("obs")
            obs["agent/qpos"] = rng.normal(size=(n + 1, 9)).astype(np.float32)
            obs["agent/qvel"] = rng.normal(size=(n + 1, 9)).astype(np.float32)
            pos = np.cumsum(np.full((n + 1, 3), 0.01), axis=0)
            quat_xyzw = Rotation.from_euler("z", 0.05 * np.arange(n + 1)[:, None]).as_quat()
            obs["extra/tcp_pose"] = np.concatenate([pos, quat_xyzw[:, [3, 0, 1, 2]]], 1).astype(np.float32)
            obs["extra/goal_pos"] = np.zeros((n + 1, 3), np.float32)
            for cam, az in (("base_camera", 30.0), ("hand_camera", 120.0)):
                fy = (h / 2) / math.tan(math.radians(50.0) / 2)
                p = obs.create_group(f"sensor_param/{cam}")
                p["cam2world_gl"] = np.repeat(_pose_c2w(az)[None], n + 1, 0).astype(np.float32)
                p["extrinsic_cv"] = np.zeros((n + 1, 3, 4), np.float32)
                p["intrinsic_cv"] = np.repeat(np.array([[fy, 0, w / 2], [0, fy, h / 2], [0, 0, 1]])[None], n + 1, 0)
                d = obs.create_group(f"sensor_data/{cam}")
                d.create_dataset("rgb", data=rng.integers(0, 256, (n + 1, h, w, 3), dtype=np.uint8),
                                 compression="gzip", compression_opts=5)
                d.create_dataset("segmentation", data=rng.integers(0, 20, (n + 1, h, w, 1), dtype=np.int16))
            meta_eps.append({"episode_id": e, "episode_seed": 100 + e, "control_mode": control_mode,
                             "elapsed_steps": n, "reset_kwargs": {"options": {}, "seed": 100 + e},
                             "success": e == 0, "fail": False})
    info = {"env_info": {"env_id": "PickCube-v1", "max_episode_steps": 50,
                         "env_kwargs": {"obs_mode": "rgb+segmentation", "control_mode": control_mode,
                                        "sim_backend": "cpu"}},
            "commit_info": {"is_git": False}, "source_type": "motionplanning", "episodes": meta_eps}
    path.with_suffix(".json").write_text(json.dumps(info, indent=2))
    return path


def write_robomimic(path, demos=3, steps=5, size=8, action_dim=7, broken_demo=None):
    """A robomimic / MimicGen dataset: data/demo_i/{actions, states, rewards, dones, obs, next_obs}, mask/."""
    rng = np.random.default_rng(1)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps({"env_name": "Lift", "env_type": 1,
                                             "env_kwargs": {"robots": ["Panda"], "controller_configs": {
                                                 "type": "OSC_POSE"}, "camera_names": ["agentview",
                                                                                      "robot0_eye_in_hand"]}})
        total = 0
        for d in range(demos):
            g = data.create_group(f"demo_{d}")
            n = steps + d
            g.attrs["num_samples"] = n
            g.attrs["model_file"] = "<mujoco/>"
            g["actions"] = rng.uniform(-1, 1, (n, action_dim))
            g["states"] = rng.normal(size=(n, 32))
            g["rewards"] = np.r_[np.zeros(n - 1), 1.0]
            g["dones"] = np.r_[np.zeros(n - 1), 1].astype(np.int64)
            for grp in ("obs", "next_obs"):
                o = g.create_group(grp)
                frames = n - 1 if (d == broken_demo and grp == "obs") else n
                o["agentview_image"] = rng.integers(0, 256, (frames, size, size, 3), dtype=np.uint8)
                o["robot0_eye_in_hand_image"] = rng.integers(0, 256, (n, size, size, 3), dtype=np.uint8)
                o["robot0_eef_pos"] = np.cumsum(np.full((n, 3), 0.02), 0) + (0.02 if grp == "next_obs" else 0)
                o["robot0_eef_quat"] = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))  # robosuite: xyzw
                o["robot0_gripper_qpos"] = np.full((n, 2), 0.02)
                o["robot0_joint_pos"] = rng.normal(size=(n, 7))
                o["object"] = rng.normal(size=(n, 10))
            total += n
        data.attrs["total"] = total
        mask = f.create_group("mask")
        mask["train"] = np.array([b"demo_0", b"demo_2"])
        mask["valid"] = np.array([b"demo_1"])
    return path


def _png(rgb):
    return cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))[1].tobytes()


def _pandas_tasks(path, tasks, index_name="task"):
    """meta/tasks.parquet as pandas writes DataFrame({"task_index": ...}, index=Index(tasks, name=...))."""
    col = index_name or "__index_level_0__"
    meta = {"index_columns": [col], "column_indexes": [], "pandas_version": "2.2.3",
            "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                         "numpy_type": "int64", "metadata": None},
                        {"name": index_name, "field_name": col, "pandas_type": "unicode",
                         "numpy_type": "object", "metadata": None}]}
    t = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), col: pa.array(tasks)})
    pq.write_table(t.replace_schema_metadata({b"pandas": json.dumps(meta).encode()}), path)


def write_lerobot(root, lengths=(4, 5), size=(10, 12), video=False, fps=10, version="v3.0"):
    """A LeRobotDataset v3.0 directory with image columns (PNG) or an mp4 video feature."""
    rng = np.random.default_rng(2)
    h, w = size
    (root / "meta/episodes/chunk-000").mkdir(parents=True)
    (root / "data/chunk-000").mkdir(parents=True)
    tasks = ["put the cup on the plate", "open the drawer"]
    img_ft = {"dtype": "video" if video else "image", "shape": [h, w, 3], "names": ["height", "width", "channels"]}
    if video:
        img_ft["info"] = {"video.height": h, "video.width": w, "video.codec": "mpeg4", "video.pix_fmt": "yuv420p",
                          "video.is_depth_map": False, "video.fps": fps, "video.channels": 3, "has_audio": False}
    features = {"observation.images.top": img_ft,
                "observation.state": {"dtype": "float32", "shape": [6], "names": None},
                "action": {"dtype": "float32", "shape": [7], "names": None},
                "timestamp": {"dtype": "float32", "shape": [1], "names": None},
                "frame_index": {"dtype": "int64", "shape": [1], "names": None},
                "episode_index": {"dtype": "int64", "shape": [1], "names": None},
                "index": {"dtype": "int64", "shape": [1], "names": None},
                "task_index": {"dtype": "int64", "shape": [1], "names": None}}
    info = {"codebase_version": version, "robot_type": "so100", "total_episodes": len(lengths),
            "total_frames": sum(lengths), "total_tasks": 2, "chunks_size": 1000, "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 500, "fps": fps, "splits": {"train": f"0:{len(lengths)}"},
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4" if video else None,
            "features": features}
    (root / "meta/info.json").write_text(json.dumps(info, indent=4))
    _pandas_tasks(root / "meta/tasks.parquet", tasks)
    frames, rows, eps, start = [], [], [], 0
    for e, n in enumerate(lengths):
        # smooth images (not noise), so that a lossy video codec keeps them close
        base = rng.integers(40, 200, 3)
        imgs = np.stack([np.broadcast_to((base + 10 * i).clip(0, 255), (h, w, 3)) for i in range(n)]).astype(np.uint8)
        frames.append(imgs)
        for i in range(n):
            row = {"observation.state": rng.normal(size=6).astype(np.float32).tolist(),
                   "action": rng.normal(size=7).astype(np.float32).tolist(), "timestamp": i / fps,
                   "frame_index": i, "episode_index": e, "index": start + i, "task_index": e % 2}
            if not video:
                row["observation.images.top"] = {"bytes": _png(imgs[i]), "path": None}
            rows.append(row)
        ep = {"episode_index": e, "tasks": [tasks[e % 2]], "length": n, "data/chunk_index": 0, "data/file_index": 0,
              "dataset_from_index": start, "dataset_to_index": start + n, "meta/episodes/chunk_index": 0,
              "meta/episodes/file_index": 0, "stats/action/mean": [0.0] * 7}
        if video:
            ep.update({"videos/observation.images.top/chunk_index": 0, "videos/observation.images.top/file_index": 0,
                       "videos/observation.images.top/from_timestamp": start / fps,
                       "videos/observation.images.top/to_timestamp": (start + n) / fps})
        eps.append(ep)
        start += n
    img_type = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    fields = [pa.field("observation.state", pa.list_(pa.float32())), pa.field("action", pa.list_(pa.float32())),
              pa.field("timestamp", pa.float32()), pa.field("frame_index", pa.int64()),
              pa.field("episode_index", pa.int64()), pa.field("index", pa.int64()), pa.field("task_index", pa.int64())]
    if not video:
        fields.append(pa.field("observation.images.top", img_type))
    pq.write_table(pa.Table.from_pylist(rows, pa.schema(fields)), root / "data/chunk-000/file-000.parquet")
    pq.write_table(pa.Table.from_pylist(eps), root / "meta/episodes/chunk-000/file-000.parquet")
    if video:
        vpath = root / "videos/observation.images.top/chunk-000/file-000.mp4"
        vpath.parent.mkdir(parents=True)
        vw = cv2.VideoWriter(str(vpath), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
        for f in np.concatenate(frames):
            vw.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        vw.release()
    return root, rows, frames, tasks


def _import(fmt, src, out, **kw):
    am = kw.pop("action_map", None)
    return run_import(fmt, src, out, ImportOptions(action_map=parse_action_map(am), **kw))


# ----------------------------------------------------------------------------- ManiSkill3

def test_maniskill_import(tmp_path):
    src = write_maniskill(tmp_path / "traj.h5")
    s = _import("maniskill", src, tmp_path / "out.h5")
    assert (s.episodes, s.frames, s.source_action_dim) == (2, 5 + 6, 7)
    assert s.cameras == {"base_camera": (12, 16), "hand_camera": (12, 16)}
    with EpisodeStore(tmp_path / "out.h5") as store, h5py.File(src, "r") as f:
        assert store.meta["import"]["format"] == "maniskill"
        for e in range(2):
            g, rec = f[f"traj_{e}"], store.episode(e)
            t = g["actions"].shape[0]
            assert rec.num_steps == t and rec.task_id == "import/maniskill/PickCube-v1"
            assert rec.simulator == "maniskill" and rec.instruction == "pick cube"
            assert rec.seed == 100 + e and rec.success == (e == 0)  # the JSON's final success
            np.testing.assert_array_equal(rec.actions, g["actions"][()])  # 7-D: stored as given
            # observations 0..T-1 (the T+1-th follows the last action)
            np.testing.assert_array_equal(rec.cameras["base_camera"].rgb, g["obs/sensor_data/base_camera/rgb"][:t])
            np.testing.assert_array_equal(rec.proprio[:, :7], g["obs/extra/tcp_pose"][:t])
            np.testing.assert_array_equal(rec.proprio[:, 7:], g["obs/agent/qpos"][:t])
            assert rec.states.shape == (t, 13 + 31)
            np.testing.assert_allclose(rec.states[:, :13], g["env_states/actors/cube"][:t])
            # per-actor ids are not dill's semantic ids: unlabelled, never "background" (0)
            assert (rec.cameras["base_camera"].seg == UNLABELLED).all()
            assert rec.segmentation_labels == {UNLABELLED: "unlabelled"}
            assert rec.attrs["control_mode"] == "pd_ee_delta_pose" and rec.attrs["camera_poses"] == "source"
            # the camera pose is fitted from cam2world_gl and intrinsics
            pose = rec.cameras["hand_camera"].pose
            np.testing.assert_allclose(pose.cam_to_world(), _pose_c2w(120.0), atol=1e-5)
            assert pose.fovy == pytest.approx(50.0, abs=1e-4) and rec.view_azimuth == pytest.approx(30.0)


def test_maniskill_ee_delta_and_instruction_and_camera(tmp_path):
    src = write_maniskill(tmp_path / "traj.h5", episodes=1, action_dim=8, control_mode="pd_joint_pos")
    with pytest.raises(DataError, match="8-D"):  # neither padded nor truncated
        _import("maniskill", src, tmp_path / "x.h5")
    assert not (tmp_path / "x.h5").exists()
    _import("maniskill", src, tmp_path / "out.h5", action_map="ee-delta", instruction="pick up the cube",
            cameras=("hand_camera",))
    with EpisodeStore(tmp_path / "out.h5") as store, h5py.File(src, "r") as f:
        rec = store.episode(0)
        assert list(rec.cameras) == ["hand_camera"] and rec.instruction == "pick up the cube"
        np.testing.assert_allclose(rec.actions[:, :3], 0.01, atol=1e-6)  # tcp moved 1 cm per axis per step
        np.testing.assert_allclose(rec.actions[:, 3:6], [[0, 0, 0.05]] * 5, atol=1e-5)  # 0.05 rad about z
        np.testing.assert_allclose(rec.actions[:, 6], -f["traj_0/actions"][:, -1], atol=1e-6)  # 1 = open -> -1


def test_pose_from_cam2world_round_trip():
    for pose in (CameraPose(10, 35, 1.2, 0, 45, (0.0, 0.0, 0.0)), CameraPose(-75, 60, 0.8, 8, 60, (0.0, 0.0, 0.0))):
        got = pose_from_cam2world(pose.cam_to_world(), pose.fovy)
        np.testing.assert_allclose(got.cam_to_world(), pose.cam_to_world(), atol=1e-6)
        assert got.azimuth == pytest.approx(pose.azimuth) and got.roll == pytest.approx(pose.roll)


# ----------------------------------------------------------------------------- robomimic

def test_robomimic_import(tmp_path):
    src = write_robomimic(tmp_path / "image.hdf5")
    s = _import("robomimic", src, tmp_path / "out.h5")
    assert (s.episodes, s.frames) == (3, 5 + 6 + 7)
    with EpisodeStore(tmp_path / "out.h5") as store, h5py.File(src, "r") as f:
        assert [i.instruction for i in store.infos] == ["lift"] * 3
        for d in range(3):
            g, rec = f[f"data/demo_{d}"], store.episode(d)
            assert rec.simulator == "robosuite" and rec.task_id == "import/robomimic/Lift" and rec.success
            assert set(rec.cameras) == {"agentview", "robot0_eye_in_hand"}
            np.testing.assert_array_equal(rec.cameras["agentview"].rgb, g["obs/agentview_image"][()])
            np.testing.assert_allclose(rec.actions, g["actions"][()], rtol=1e-6)
            np.testing.assert_allclose(rec.states, g["states"][()])
            # proprio: eef pos, quat converted xyzw -> wxyz, gripper qpos, joints
            np.testing.assert_allclose(rec.proprio[:, :3], g["obs/robot0_eef_pos"][()], rtol=1e-6)
            np.testing.assert_allclose(rec.proprio[:, 3:7], [[1, 0, 0, 0]] * len(rec.proprio))
            assert rec.proprio.shape[1] == 3 + 4 + 2 + 7 and rec.attrs["camera_poses"] == "unknown"


def test_robomimic_filter_key_flip_and_action_columns(tmp_path):
    src = write_robomimic(tmp_path / "image.hdf5")
    spec = "0.05*0,0.05*1,0.05*2,0.5*3,0.5*4,0.5*5,6"  # normalised OSC_POSE -> metres / radians
    _import("robomimic", src, tmp_path / "out.h5", filter_key="train", flip_vertical=True, action_map=spec,
            instruction="lift the red cube")
    with EpisodeStore(tmp_path / "out.h5") as store, h5py.File(src, "r") as f:
        assert [i.extra["source_episode"] for i in store.infos] == ["demo_0", "demo_2"]
        rec = store.episode(1)
        a = f["data/demo_2/actions"][()]
        np.testing.assert_allclose(rec.actions[:, :3], 0.05 * a[:, :3], rtol=1e-6)
        np.testing.assert_allclose(rec.actions[:, 3:6], 0.5 * a[:, 3:6], rtol=1e-6)
        np.testing.assert_allclose(rec.actions[:, 6], a[:, 6], rtol=1e-6)
        np.testing.assert_array_equal(rec.cameras["agentview"].rgb, f["data/demo_2/obs/agentview_image"][()][:, ::-1])
        assert rec.instruction == "lift the red cube"
    _import("robomimic", src, tmp_path / "ee.h5", action_map="ee-delta")
    with EpisodeStore(tmp_path / "ee.h5") as store:  # last pose from next_obs: T actions from T+1 poses
        np.testing.assert_allclose(store.episode(0).actions[:, :3], 0.02, atol=1e-6)


def test_robomimic_libero_instruction(tmp_path):
    src = write_robomimic(tmp_path / "libero.hdf5", demos=1)
    with h5py.File(src, "a") as f:  # LIBERO keeps the language goal in data.attrs["problem_info"]
        f["data"].attrs["problem_info"] = json.dumps({"language_instruction": "open the top drawer"})
    _import("robomimic", src, tmp_path / "out.h5")
    with EpisodeStore(tmp_path / "out.h5") as store:
        assert store.infos[0].instruction == "open the top drawer"


def test_action_map_parsing():
    assert parse_action_map(None).kind == "as-is" and parse_action_map("ee-delta").kind == "ee-delta"
    assert parse_action_map("1*0,1,2,3,4,5,-1*6").terms[-1] == (-1.0, 6)
    for bad in ("0,1,2", "0,1,2,3,4,5,x", "0,1,2,3,4,5,-6"):
        with pytest.raises(ConfigError):
            parse_action_map(bad)


# ----------------------------------------------------------------------------- LeRobot v3

def test_lerobot_import_image_columns(tmp_path):
    root, rows, frames, tasks = write_lerobot(tmp_path / "ds")
    s = _import("lerobot", root, tmp_path / "out.h5")
    assert (s.episodes, s.frames, s.cameras) == (2, 9, {"top": (10, 12)})
    with EpisodeStore(tmp_path / "out.h5") as store:
        for e in range(2):
            rec = store.episode(e)
            mine = [r for r in rows if r["episode_index"] == e]
            assert rec.instruction == tasks[e % 2] and rec.success and rec.attrs["success_from"] == "assumed"
            np.testing.assert_array_equal(rec.cameras["top"].rgb, frames[e])  # PNG: exact
            np.testing.assert_array_equal(rec.actions, np.array([r["action"] for r in mine], np.float32))
            np.testing.assert_array_equal(rec.proprio, np.array([r["observation.state"] for r in mine], np.float32))
            assert rec.states.shape == (len(mine), 0)


def test_lerobot_import_video(tmp_path):
    root, rows, frames, tasks = write_lerobot(tmp_path / "ds", lengths=(4, 5), size=(16, 16), video=True)
    _import("lerobot", root, tmp_path / "out.h5")
    with EpisodeStore(tmp_path / "out.h5") as store:
        for e in range(2):
            got = store.episode(e).cameras["top"].rgb.astype(int)
            assert got.shape == frames[e].shape  # each episode's own segment of the shared mp4
            assert np.abs(got - frames[e]).mean() < 6  # lossy codec: close, not exact


# ----------------------------------------------------------------------------- export round trip

def test_export_lerobot_round_trip(tmp_path):
    recs = [make_record(seed=s, steps=4 + s) for s in range(3)]
    recs[1].instruction, recs[2].success = "pick up the green cube", False
    with EpisodeWriter(tmp_path / "store.h5", {}) as w:
        for r in recs:
            w.append(r)
    s = export_lerobot(tmp_path / "store.h5", tmp_path / "lr", fps=20)
    assert (s.episodes, s.frames, s.tasks) == (3, 4 + 5 + 6, 2)
    info = json.loads((tmp_path / "lr/meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 20 and info["total_frames"] == 15
    assert info["features"]["observation.images.az000"]["dtype"] == "image"
    assert info["features"]["action"]["shape"] == [7]
    tasks = pq.read_table(tmp_path / "lr/meta/tasks.parquet")
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]  # LeRobot looks tasks up by it
    eps = pq.read_table(tmp_path / "lr/meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(e["dataset_from_index"], e["dataset_to_index"]) for e in eps] == [(0, 4), (4, 9), (9, 15)]
    data = pq.read_table(tmp_path / "lr/data/chunk-000/file-000.parquet")
    assert data.column("index").to_pylist() == list(range(15))
    hf = json.loads(data.schema.metadata[b"huggingface"])["info"]["features"]  # what `datasets` decodes by
    assert hf["observation.images.az000"] == {"_type": "Image"} and hf["action"]["length"] == 7
    stats = json.loads((tmp_path / "lr/meta/stats.json").read_text())
    assert np.array(stats["observation.images.az000"]["mean"]).shape == (3, 1, 1)
    np.testing.assert_allclose(stats["action"]["mean"], np.concatenate([r.actions for r in recs]).mean(0), rtol=1e-5)

    _import("lerobot", tmp_path / "lr", tmp_path / "back.h5")
    with EpisodeStore(tmp_path / "back.h5") as store:
        for i, rec in enumerate(recs):
            got = store.episode(i)
            assert (got.instruction, got.success, got.seed) == (rec.instruction, rec.success, rec.seed)
            assert (got.task_id, got.simulator) == ("import/lerobot/" + rec.task_id, rec.simulator)
            np.testing.assert_array_equal(got.actions, rec.actions)
            np.testing.assert_array_equal(got.proprio, rec.proprio)
            for cam in rec.cameras:
                np.testing.assert_array_equal(got.cameras[cam].rgb, rec.cameras[cam].rgb)  # PNG: exact


def test_export_refuses_existing_dir_and_replaces_with_force(tmp_path):
    with EpisodeWriter(tmp_path / "store.h5", {}) as w:
        w.append(make_record(steps=3))
    (tmp_path / "lr").mkdir()
    (tmp_path / "lr/keep.txt").write_text("mine")
    with pytest.raises(ConfigError, match="--force"):
        export_lerobot(tmp_path / "store.h5", tmp_path / "lr")
    assert (tmp_path / "lr/keep.txt").read_text() == "mine"
    export_lerobot(tmp_path / "store.h5", tmp_path / "lr", force=True)
    assert not (tmp_path / "lr/keep.txt").exists() and (tmp_path / "lr/meta/info.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lr", "store.h5"]  # no temp or old dirs left


# ----------------------------------------------------------------------------- CLI errors and atomic output

def _one_line_error(r, code, *needles):
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and r.stderr.strip().splitlines()[-1] == errors[0], r.stderr
    for n in needles:
        assert n in errors[0], errors[0]


@pytest.mark.slow
def test_cli_import_and_errors(tmp_path):
    ok = write_robomimic(tmp_path / "ok.hdf5", demos=2)
    r = run_dill("import", "robomimic", str(ok), "--out", str(tmp_path / "ok.h5"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for col in ("episodes", "frames", "cameras", "action dim", "seconds"):
        assert col in r.stdout
    assert "agentview 8x8" in r.stdout

    ms = write_maniskill(tmp_path / "traj.h5", episodes=1)
    with h5py.File(tmp_path / "nokey.hdf5", "w") as f:
        f.create_group("data/demo_0/obs")
    cases = [
        (("import", "robomimic", str(tmp_path / "missing.hdf5")), 1, ("missing.hdf5", "no such file")),
        (("import", "robomimic", str(ms)), 1, ("no 'data' group",)),  # wrong group layout
        (("import", "robomimic", str(tmp_path / "nokey.hdf5")), 1, ("missing 'actions'", "demo_0")),
        (("import", "robomimic", str(write_robomimic(tmp_path / "len.hdf5", broken_demo=1))), 1,
         ("demo_1", "5 frames for 6 actions")),
        (("import", "robomimic", str(write_robomimic(tmp_path / "a8.hdf5", action_dim=8))), 1, ("8-D", "--action-map")),
        (("import", "rlds", str(ok)), 2, ("unknown import format 'rlds'",)),
        (("import", "lerobot", str(write_lerobot(tmp_path / "v21", version="v2.1")[0])), 1, ("v2.1",)),
        (("import", "maniskill", str(ms), "--camera", "wrist"), 1, ("no camera wrist", "base_camera")),
        (("import", "robomimic", str(ok), "--action-map", "0,1"), 2, ("--action-map",)),
        (("export", "rlds", str(tmp_path / "ok.h5"), str(tmp_path / "x")), 2, ("unknown export format",)),
    ]
    for args, code, needles in cases:
        _one_line_error(run_dill(*args, "--out", str(tmp_path / "e.h5"), cwd=tmp_path) if args[0] == "import"
                        else run_dill(*args, cwd=tmp_path), code, *needles)
    assert not (tmp_path / "e.h5").exists()


def test_failed_import_leaves_existing_output_untouched(tmp_path):
    out = tmp_path / "data" / "imported.h5"
    good = write_robomimic(tmp_path / "good.hdf5", demos=2)
    assert run_dill("import", "robomimic", str(good), "--out", str(out), cwd=tmp_path).returncode == 0
    before = out.read_bytes()
    bad = write_robomimic(tmp_path / "bad.hdf5", demos=3, broken_demo=2)  # fails after two good episodes
    r = run_dill("import", "robomimic", str(bad), "--out", str(out), cwd=tmp_path)
    _one_line_error(r, 1, "demo_2")
    assert out.read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir()) == ["imported.h5"]  # the temporary file is gone
    with EpisodeStore(out) as store:
        assert len(store) == 2
