"""Policy training data (paper Sec. 3.3): sample index, cached encoder targets, batches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from dill_cli.checkpoints import save_checkpoint
from dill_cli.data.action_stats import GRIPPER_DIM, ActionStats
from dill_cli.data.pairs import FrameBank
from dill_cli.train.policy_data import (Augment, PolicySamples, cache_targets,
                                        default_cache_path, key_cache_path, load_or_compute_targets, make_batch,
                                        sample_batch_indices, state_targets, target_fingerprint)
from dill_cli.data.store import EpisodeStore, EpisodeWriter
from dill_cli.models.encoders import EncoderConfig, build_encoder
from dill_cli.models.tokenizer import Tokenizer

CAMS = ("az000", "az045")
STEPS = (7, 9, 5)
K_A, T_V = 4, 4
ENC_CFG = EncoderConfig(d_z=16, channels=8, num_queries=2, num_heads=2)


def _write_store(path, seeds=(0, 1, 2)):
    from conftest import make_record

    with EpisodeWriter(path) as w:
        for s, n in zip(seeds, STEPS):
            rec = make_record(seed=s, steps=n, size=16, cameras=CAMS)
            rec.actions[:, GRIPPER_DIM] = np.where(np.arange(n) < n // 2, -1.0, 1.0)
            w.append(rec)
    return path


def _save_encoder(path, seed):
    torch.manual_seed(seed)
    enc = build_encoder(ENC_CFG).eval()
    save_checkpoint(path, {"kind": "task_domain_encoder", "model": enc.state_dict(),
                           "encoder_config": dataclasses.asdict(ENC_CFG)})
    return enc


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("policy")
    store = EpisodeStore(_write_store(d / "source.h5"))
    enc = _save_encoder(d / "encoder.pt", 0)
    yield d, store, enc
    store.close()


def test_sample_index_covers_every_step_with_a_future_frame(data):
    _, store, _ = data
    one = PolicySamples.build(store, K_A, T_V)
    assert one.cameras == ["az000"] and len(one) == sum(n - 1 for n in STEPS)
    multi = PolicySamples.build(store, K_A, T_V, multi_view=True)
    assert multi.cameras == list(CAMS) and len(multi) == 2 * len(one)
    named = PolicySamples.build(store, K_A, T_V, camera="az045", episodes=[1])
    assert set(named.ep) == {1} and named.cameras == ["az045"] and len(named) == STEPS[1] - 1


def test_action_chunk_padding_and_future_offsets(data):
    _, store, _ = data
    s = PolicySamples.build(store, K_A, T_V, stride=2)
    raw = store.episode(0).actions
    last = STEPS[0] - 1
    for i in np.flatnonzero(s.ep == 0):
        t = int(s.t[i])
        a, m = s.action_chunk(i)
        n_valid = min(K_A, STEPS[0] - t)
        assert m.tolist() == [True] * n_valid + [False] * (K_A - n_valid)
        np.testing.assert_array_equal(a[:n_valid], raw[t:t + n_valid])
        assert np.all(a[n_valid:, :GRIPPER_DIM] == 0) and np.all(a[n_valid:, GRIPPER_DIM] == raw[-1, GRIPPER_DIM])
        fut, cur = s.future_indices(i), s.current_indices(i)
        np.testing.assert_array_equal(fut, np.minimum(t + 1 + 2 * np.arange(T_V), last))
        np.testing.assert_array_equal(cur, np.minimum(t + 2 * np.arange(T_V), last))
        assert fut[0] == t + 1 <= last  # the first future frame is always real


def test_action_stats_round_trip():
    rng = np.random.default_rng(0)
    a = rng.normal(3.0, 2.0, size=(200, 7)).astype(np.float32)
    a[:, 2] = 0.5  # a constant dimension must not divide by zero
    a[:, GRIPPER_DIM] = rng.choice([-1.0, 1.0], size=200)
    for mode in ("meanstd", "minmax"):
        st = ActionStats.from_dict(ActionStats.from_actions(a, mode).to_dict())
        n = st.normalize(a)
        np.testing.assert_array_equal(n[:, GRIPPER_DIM], a[:, GRIPPER_DIM])  # gripper untouched, in [-1, 1]
        if mode == "meanstd":
            np.testing.assert_allclose(n[:, [0, 1, 3]].mean(0), 0, atol=1e-4)
        else:
            assert n.min() >= -1 - 1e-5 and n.max() <= 1 + 1e-5
        np.testing.assert_allclose(st.denormalize(n), a, atol=1e-4)
        nt = st.normalize(torch.from_numpy(a))
        np.testing.assert_allclose(nt.numpy(), n, atol=1e-5)
        np.testing.assert_allclose(st.denormalize(nt).numpy(), a, atol=1e-4)


@pytest.mark.slow
def test_cached_targets_match_fresh_encoder_outputs(data):
    _, store, enc = data
    s = PolicySamples.build(store, K_A, T_V, multi_view=True)
    bank = FrameBank([store], s.episodes)
    tg = cache_targets(enc, bank, s, T_V, 1, batch=7)
    assert {k: v.shape for k, v in tg.items()} == {k: (len(s), 1, 16) for k in ("task", "dom", "task_current")}
    assert all(v.dtype == np.float32 for v in tg.values())
    tg_store = cache_targets(enc, store, s, T_V, 1, batch=64)  # straight from the HDF5 store
    for k in tg:
        np.testing.assert_allclose(tg_store[k], tg[k], atol=1e-5)
    with torch.no_grad():
        for i in (0, 5, len(s) - 1):
            e, c, _ = s.sample(i)
            rgb = store.frames(e, c)[0]
            fut = torch.from_numpy(rgb[s.future_indices(i)]).permute(0, 3, 1, 2)[None]
            cur = torch.from_numpy(rgb[s.current_indices(i)]).permute(0, 3, 1, 2)[None]
            np.testing.assert_allclose(tg["task"][i, 0], enc.encode_task(fut)[0].numpy(), atol=1e-5)
            np.testing.assert_allclose(tg["dom"][i, 0], enc.encode_domain(fut)[0].numpy(), atol=1e-5)
            np.testing.assert_allclose(tg["task_current"][i, 0], enc.encode_task(cur)[0].numpy(), atol=1e-5)
    assert not np.allclose(tg["task"], tg["task_current"])


@pytest.mark.slow
def test_target_cache_is_reused_and_invalidated(data, tmp_path):
    d, _, _ = data
    src = _write_store(tmp_path / "source.h5")
    enc_path = tmp_path / "encoder.pt"
    _save_encoder(enc_path, 0)
    with EpisodeStore(src) as store:
        s = PolicySamples.build(store, K_A, T_V, episodes=[0, 2])
        t1, hit = load_or_compute_targets(enc_path, [src], store, s)
        assert not hit and all(key_cache_path(default_cache_path(src), k).exists() for k in t1)
        t2, hit = load_or_compute_targets(enc_path, [src], store, s)
        assert hit and all(np.array_equal(t1[k], t2[k]) for k in t1)
        # other chunk params -> another fingerprint
        s2 = PolicySamples.build(store, K_A, T_V, stride=2, episodes=[0, 2])
        assert target_fingerprint(enc_path, [src], s2) != target_fingerprint(enc_path, [src], s)
    # a re-trained encoder at the same path
    _save_encoder(enc_path, 1)
    with EpisodeStore(src) as store:
        t3, hit = load_or_compute_targets(enc_path, [src], store, s)
        assert not hit and not np.allclose(t3["task"], t1["task"])
    # a re-collected dataset at the same path (same layout, other pixels)
    _write_store(src, seeds=(5, 6, 7))
    with EpisodeStore(src) as store:
        _, hit = load_or_compute_targets(enc_path, [src], store, s)
        assert not hit
        _, hit = load_or_compute_targets(enc_path, [src], store, s)
        assert hit


def test_make_batch_shapes_and_dtypes(data):
    _, store, enc = data
    s = PolicySamples.build(store, K_A, T_V)
    bank = FrameBank([store], s.episodes)
    stats = ActionStats.from_samples(s)
    tok = Tokenizer.build(s.instructions.values())
    tg = cache_targets(enc, bank, s, T_V, 1)
    idx = sample_batch_indices(s, 5, step=3, seed=0)
    np.testing.assert_array_equal(idx, sample_batch_indices(s, 5, step=3, seed=0))
    b = make_batch(s, idx, bank, tok, stats, tg)
    assert b["images"].shape == (5, 3, 16, 16) and b["images"].dtype == torch.uint8
    assert b["ids"].shape[0] == 5 and b["mask"].dtype == torch.bool
    assert b["proprio"].shape == (5, 9) and b["proprio"].dtype == torch.float32
    assert b["actions"].shape == (5, K_A, 7) and b["actions"].dtype == torch.float32
    assert b["action_valid"].shape == (5, K_A) and b["action_valid"].dtype == torch.bool
    for k in ("task", "dom", "task_current"):
        assert b[k].shape == (5, 16) and b[k].dtype == torch.float32
        np.testing.assert_array_equal(b[k].numpy(), tg[k][idx, 0])
    e, c, t = s.sample(int(idx[0]))
    np.testing.assert_array_equal(b["images"][0].permute(1, 2, 0).numpy(), store.frames(e, c, t, t + 1)[0][0])
    a, _ = s.action_chunk(int(idx[0]))
    np.testing.assert_allclose(stats.denormalize(b["actions"][0].numpy()), a, atol=1e-4)
    assert "task" not in make_batch(s, idx, bank, tok, stats)


def test_augmentation_is_deterministic_and_changes_images(data):
    from dill_cli.transforms import TexturePool

    _, store, _ = data
    s = PolicySamples.build(store, K_A, T_V, multi_view=True)
    bank = FrameBank([store], s.episodes)
    stats, tok = ActionStats.from_samples(s), Tokenizer.build(s.instructions.values())
    pool = TexturePool.build(0, {"table": 2, "floor": 2, "wall": 2}, size=16)
    aug = Augment(pool=pool, seed=7, conditions=3)
    idx = np.arange(16)
    plain = make_batch(s, idx, bank, tok, stats)["images"]
    b1 = make_batch(s, idx, bank, tok, stats, augment=aug, step=2)
    a1, ver = b1["images"], b1["version"]
    a2 = make_batch(s, idx, bank, tok, stats, augment=aug, step=2)["images"]
    a3 = make_batch(s, idx, bank, tok, stats, augment=aug, step=3)["images"]
    assert torch.equal(a1, a2)
    assert a1.shape == plain.shape and a1.dtype == torch.uint8
    assert set(ver.tolist()) <= {0, 1, 2, 3} and len(set(ver.tolist())) >= 2
    for i in range(len(idx)):  # version 0 is the plain frame; others (almost always) differ
        if ver[i] == 0:
            assert torch.equal(a1[i], plain[i])
    assert sum(not torch.equal(a1[i], plain[i]) for i in range(len(idx)) if ver[i] > 0) >= int((ver > 0).sum()) - 1
    assert not torch.equal(a1, a3)  # a new step draws new versions
    # the same sample row in another batch position gets the same version
    a4 = make_batch(s, idx[::-1], bank, tok, stats, augment=aug, step=2)["images"]
    assert torch.equal(a4, a1.flip(0))


@pytest.mark.slow
def test_augmented_targets_share_the_frames_domain_condition(data):
    """Cached targets of version k are the encoder on the k-th condition of the future chunk,
    the same condition make_batch applies to the current frame."""
    from dill_cli.train.policy_data import _chunk
    from dill_cli.transforms import TexturePool, apply

    _, store, enc = data
    s = PolicySamples.build(store, K_A, T_V, multi_view=True)
    bank = FrameBank([store], s.episodes)
    stats, tok = ActionStats.from_samples(s), Tokenizer.build(s.instructions.values())
    pool = TexturePool.build(0, {"table": 2, "floor": 2, "wall": 2}, size=16)
    aug = Augment(pool=pool, seed=3, conditions=2)
    tg = cache_targets(enc, bank, s, T_V, 1, batch=5, augment=aug, keys=("task", "dom"))
    assert set(tg) == {"task", "dom"} and tg["task"].shape == (len(s), 3, 16)
    np.testing.assert_allclose(tg["task"][:, 0], cache_targets(enc, bank, s, T_V, 1, keys=("task",))["task"][:, 0],
                               atol=1e-5)
    with torch.no_grad():
        for i, k in ((0, 1), (4, 2), (len(s) - 1, 1)):
            e, c, t = s.sample(i)
            views = aug.views_of(bank, e, c)
            eta = aug.condition(i, k, views)
            fut = apply(eta, _chunk(bank, e, c, s.future_indices(i), True, views), pool)
            clip = torch.from_numpy(fut).permute(0, 3, 1, 2)[None]
            np.testing.assert_allclose(tg["task"][i, k], enc.encode_task(clip)[0].numpy(), atol=1e-5)
            np.testing.assert_allclose(tg["dom"][i, k], enc.encode_domain(clip)[0].numpy(), atol=1e-5)
            cur = apply(eta, _chunk(bank, e, c, np.array([t]), True, views), pool)
            step = next(st for st in range(200) if aug.version(st, i) == k)
            b = make_batch(s, [i], bank, tok, stats, tg, augment=aug, step=step)
            assert int(b["version"][0]) == k
            np.testing.assert_array_equal(b["images"][0].permute(1, 2, 0).numpy(), cur[0])
            np.testing.assert_array_equal(b["task"][0].numpy(), tg["task"][i, k])


def test_random_shift_is_a_seeded_translation(data):
    from dill_cli.train.policy_data import random_shift

    _, store, _ = data
    s = PolicySamples.build(store, K_A, T_V)
    bank = FrameBank([store], s.episodes)
    stats, tok = ActionStats.from_samples(s), Tokenizer.build(s.instructions.values())
    idx = np.arange(8)
    plain = make_batch(s, idx, bank, tok, stats)["images"]
    b1 = make_batch(s, idx, bank, tok, stats, step=4, shift=2, seed=1)["images"]
    assert torch.equal(b1, make_batch(s, idx, bank, tok, stats, step=4, shift=2, seed=1)["images"])
    assert not torch.equal(b1, make_batch(s, idx, bank, tok, stats, step=5, shift=2, seed=1)["images"])
    assert not torch.equal(b1, plain) and b1.shape == plain.shape
    img = np.arange(5 * 5 * 3, dtype=np.uint8).reshape(5, 5, 3)
    out = random_shift(img, 1, np.random.default_rng(0))
    # a shift keeps the pixel grid: the output's interior is a translated copy of the input
    hits = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1)
            if np.array_equal(out[1:4, 1:4], img[1 + dy:4 + dy, 1 + dx:4 + dx])]
    assert len(hits) == 1
    assert random_shift(img, 0, np.random.default_rng(0)) is img


def test_grounding_target_is_the_instructed_objects_centroid(data):
    from dill_cli.train.policy_data import instructed_object, object_centroid

    labels = {0: "background", 2: "table", 4: "red_cube", 5: "green_cube"}
    assert instructed_object("pick up the red cube", labels) == 4
    assert instructed_object("point at the green cube", labels) == 5
    assert instructed_object("stack the cubes", labels) == -1
    seg = np.zeros((5, 9), np.uint8)
    seg[1:3, 6:8] = 4  # rows 1-2, columns 6-7
    xy, ok = object_centroid(seg, 4)
    assert ok and np.allclose(xy, [6.5 / 8 * 2 - 1, 1.5 / 4 * 2 - 1])
    assert object_centroid(seg, 5)[1] is False and object_centroid(seg, -1)[1] is False

    _, store, _ = data
    s = PolicySamples.build(store, K_A, T_V)
    bank = FrameBank([store], s.episodes)
    stats, tok = ActionStats.from_samples(s), Tokenizer.build(s.instructions.values())
    idx = np.arange(10)
    label = next(i for i, n in store.segmentation_labels(0).items() if n == "red")  # the fixture names objects by colour
    assert set(s.instructed.values()) == {label}
    objects = [i for i, n in sorted(store.segmentation_labels(0).items()) if n in ("red", "green")]
    assert all(v == objects for v in s.objects.values())
    for shift in (0, 2):  # the targets move with the shifted image
        one = make_batch(s, idx, bank, tok, stats, step=3, shift=shift, seed=1, ground="instructed", ground_slots=3)
        every = make_batch(s, idx, bank, tok, stats, step=3, shift=shift, seed=1, ground="objects", ground_slots=3)
        assert one["ground"].shape == every["ground"].shape == (10, 3, 2)
        assert not one["ground_valid"][:, 1:].any() and not every["ground_valid"][:, 2].any()
        for j, i in enumerate(idx):
            e, c, t = s.sample(int(i))
            seg = store.frames(e, c, t, t + 1)[1][0]
            if shift:
                from dill_cli.train.policy_data import random_shift
                seg = random_shift(seg, shift, np.random.default_rng([1, 3, int(i), 1]))
            for b, slot, lab in ((one, 0, label), (every, 0, objects[0]), (every, 1, objects[1])):
                want, ok = object_centroid(seg, lab)
                assert bool(b["ground_valid"][j, slot]) == ok
                np.testing.assert_allclose(b["ground"][j, slot].numpy(), want, atol=1e-6)
    assert "ground" not in make_batch(s, idx, bank, tok, stats)


def test_oracle_state_targets_are_the_same_from_every_view(data):
    """dill_oracle's privileged target: the future chunk's simulator states through a fixed projection."""
    _, store, _ = data
    multi = PolicySamples.build(store, K_A, T_V, stride=2, multi_view=True)
    z = state_targets(store, multi, d_z=16)
    assert z.shape == (len(multi), 1, 16) and z.dtype == np.float32 and np.isfinite(z).all()
    by_moment = {}
    for i in range(len(multi)):
        e, _, t = multi.sample(i)
        by_moment.setdefault((e, t), []).append(z[i, 0])
    assert all(len(v) == 2 and np.array_equal(v[0], v[1]) for v in by_moment.values())  # two cameras, one target
    np.testing.assert_array_equal(z, state_targets(store, multi, d_z=16))  # deterministic
    assert not np.allclose(z[0], z[len(multi) // 2 - 1])  # other moments, other targets
    # the future chunk's states, not the current frame's: the first sample's target uses t+1, t+3, ...
    shifted = dataclasses.replace(multi, t=multi.t + 1)
    assert not np.allclose(state_targets(store, shifted, 16)[0], z[0])
