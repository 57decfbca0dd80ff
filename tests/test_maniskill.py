"""ManiSkill3 adapter and source tasks (CPU physics, lavapipe rendering).

One adapter and one source per module: the first render compiles shaders (~10 s).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mani_skill")

from dill_cli.sim.base import FIRST_OBJECT_LABEL, CameraPose  # noqa: E402
from dill_cli.sim.maniskill.adapter import ManiSkillAdapter  # noqa: E402
from dill_cli.sim.maniskill.tasks import SPECS, TASKS, make_source, tcp_actions  # noqa: E402
from dill_cli.sim.registry import check_source  # noqa: E402

RES = 64  # adapter tests: a 4 cm cube still covers a few pixels
GEN_RES = 32  # generate test: 4 cameras x ~40 frames, kept cheap


@pytest.fixture(scope="module")
def source():
    src = make_source("PickCube-v1")
    yield src
    src.close()


@pytest.fixture(scope="module")
def adapter():
    src = make_source("PickCube-v1")
    cams = {"front": src.camera_pose(0.0), "side": src.camera_pose(90.0)}
    ad = ManiSkillAdapter("PickCube-v1", src.instruction, RES, cams)
    yield ad
    ad.close()


def test_all_tasks_resolve():
    assert len(TASKS) >= 4
    for task in TASKS:
        check_source(f"maniskill/{task}")
        assert SPECS[task].instruction


def test_reset_is_deterministic(adapter):
    adapter.reset(3)
    a = adapter.get_state()
    adapter.reset(4)
    b = adapter.get_state()
    adapter.reset(3)
    assert np.array_equal(a, adapter.get_state())
    assert not np.array_equal(a, b)


def test_render_shapes_and_segmentation(adapter):
    adapter.reset(0)
    frames = adapter.render()
    assert set(frames) == {"front", "side"}
    assert adapter.object_names[0] == "cube"
    for fr in frames.values():
        assert fr.rgb.shape == (RES, RES, 3) and fr.rgb.dtype == np.uint8
        assert fr.seg.shape == (RES, RES) and fr.seg.dtype == np.uint8
    ids = set(np.unique(frames["front"].seg))
    assert {2, 3, FIRST_OBJECT_LABEL} <= ids  # table, robot, cube
    assert max(ids) < FIRST_OBJECT_LABEL + len(adapter.object_names)


def test_step_moves_tcp_along_world_delta(adapter):
    adapter.reset(0)
    p0, _ = adapter.ee_pose()
    for _ in range(8):
        adapter.step(np.array([0.0, 0.01, 0.0, 0.0, 0.0, 0.0, -1.0]))
    p1, _ = adapter.ee_pose()
    moved = p1 - p0
    assert 0.05 < moved[1] < 0.1 and abs(moved[0]) < 0.01 and abs(moved[2]) < 0.01


def test_set_camera_changes_image(adapter):
    adapter.reset(0)
    before = adapter.render(["front"])["front"].rgb
    adapter.set_camera("front", CameraPose(azimuth=45.0, elevation=50.0, distance=1.0, target=(-0.15, 0.0, 0.15)))
    after = adapter.render(["front"])["front"].rgb
    adapter.set_camera("extra", CameraPose(azimuth=45.0, elevation=50.0, distance=1.0, target=(-0.15, 0.0, 0.15)))
    extra = adapter.render(["extra"])["extra"].rgb
    assert np.abs(before.astype(int) - after).mean() > 5
    assert np.array_equal(after, extra)  # a moved camera and a new one at the same pose agree


def test_state_round_trip_reproduces_image(adapter):
    adapter.reset(1)
    state = adapter.get_state()
    image = adapter.render(["side"])["side"]
    for _ in range(5):
        adapter.step(np.array([0.02, 0.0, 0.02, 0.0, 0.0, 0.1, 1.0]))
    assert not np.array_equal(adapter.render(["side"])["side"].rgb, image.rgb)
    adapter.set_state(state)
    assert np.allclose(adapter.get_state(), state, atol=1e-6)
    again = adapter.render(["side"])["side"]
    assert np.array_equal(again.rgb, image.rgb) and np.array_equal(again.seg, image.seg)


def test_tcp_actions_integrate_to_the_motion():
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_rotvec(rng.normal(scale=0.3, size=(6, 3))).as_matrix()
    pos = rng.normal(size=(6, 3))
    act = tcp_actions(pos, rot, np.ones(6))
    assert np.allclose(act[:, :3].sum(0), pos[-1] - pos[0], atol=1e-5)
    for t in range(5):  # world-frame rotation delta: R[t+1] = exp(w) R[t]
        assert np.allclose(Rotation.from_rotvec(act[t, 3:6]).as_matrix() @ rot[t], rot[t + 1], atol=1e-5)
    assert np.all(act[-1, :6] == 0)


def test_plan_is_deterministic(source):
    a, ok_a, _ = source.plan(5)
    b, ok_b, _ = source.plan(5)
    assert ok_a and ok_b
    assert np.array_equal(np.stack(a.states), np.stack(b.states))


def test_generate_gives_a_valid_successful_episode(source):
    cams = {f"cam{i}": source.camera_pose(az) for i, az in enumerate((0.0, 60.0, 120.0, 300.0))}
    rec = source.generate(0, cams, GEN_RES)
    rec.validate()
    assert rec.success and rec.simulator == "maniskill" and rec.task_id == "PickCube-v1"
    assert set(rec.cameras) == set(cams) and rec.view_azimuth == 0.0
    assert 20 <= rec.num_steps <= 60
    tcp = rec.proprio[:, :3]
    assert np.allclose(rec.actions[:, :3].sum(0), tcp[-1] - tcp[0], atol=1e-4)
    assert np.allclose(rec.actions[:-1, :3], np.diff(tcp, axis=0), atol=1e-4)
    assert rec.actions[0, 6] == -1.0 and rec.actions[-1, 6] == 1.0  # starts open, ends holding the cube
    for track in rec.cameras.values():
        assert track.rgb.shape == (rec.num_steps, GEN_RES, GEN_RES, 3)
        assert 3 in set(np.unique(track.seg))
    assert FIRST_OBJECT_LABEL in set(np.unique(np.stack([t.seg for t in rec.cameras.values()])))
    # the stored states re-render to the stored frames
    source.adapter.set_state(rec.states[10])
    frame = source.adapter.render(["cam1"])["cam1"]
    assert np.array_equal(frame.rgb, rec.cameras["cam1"].rgb[10])
