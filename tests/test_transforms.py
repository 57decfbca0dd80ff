"""Domain transforms T_eta: purity, per-family behaviour, masks, eta serialisation, texture pool."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from dill_cli.errors import ConfigError, DataError
from dill_cli.transforms import (FAMILIES, SEEDED_TYPES, TRANSFORM_TYPES, Chunk, DomainCondition, TexturePool,
                                 TransformSpec, apply, check_types, sample_condition, sample_type_condition,
                                 transform_def)
from dill_cli.transforms._common import ApplyContext

SMALL_COUNTS = {"table": 6, "floor": 7, "wall": 8}
# types that draw a new random pattern in every frame (all others apply identical operations)
PER_FRAME_RANDOM = {"sensor_noise", "rain", "snow", "impulse_noise"}


def make_chunk(seed: int = 0, T: int = 4, size: int = 32, views: int = 2, static: bool = False) -> Chunk:
    """Random frames over a seg map with wall (0), floor (1), table (2), robot (3), objects (4, 5)."""
    rng = np.random.default_rng(seed)
    seg = np.zeros((T, size, size), np.uint8)
    seg[:, size // 3:, :] = 1
    seg[:, size // 2:, size // 6:size - size // 6] = 2
    for t in range(T):
        x = size // 3 + (0 if static else t)
        seg[t, size // 5:size * 3 // 4, x:x + 4] = 3
    seg[:, size * 5 // 8:size * 3 // 4, size // 2:size // 2 + 4] = 4
    seg[:, size * 5 // 8:size * 3 // 4, size * 3 // 4:size * 3 // 4 + 3] = 5
    rgb = rng.integers(30, 226, (T, size, size, 3), dtype=np.uint8)
    if static:
        rgb[:] = rgb[0]
    vws = {f"cam{i}": (rng.integers(0, 256, (T, size, size, 3), dtype=np.uint8), np.roll(seg, i + 1, axis=2))
           for i in range(views)}
    return Chunk(rgb=rgb, seg=seg, camera="main", views=vws)


@pytest.fixture(scope="module")
def pool() -> TexturePool:
    return TexturePool.build(3, SMALL_COUNTS, size=32)


def eta_for(type_name: str, seed: int = 0, pool: TexturePool | None = None) -> DomainCondition:
    return sample_type_condition(np.random.default_rng(seed), type_name, views=("cam0", "cam1"), pool=pool)


# ----------------------------------------------------------------------------- registry

def test_families_cover_the_paper_table():
    assert set(FAMILIES) == {"viewpoint", "appearance", "camera", "degradation"}
    assert all(len(v) >= 3 for v in FAMILIES.values())
    assert len(TRANSFORM_TYPES) >= 15 and len(set(TRANSFORM_TYPES)) == len(TRANSFORM_TYPES)
    for must in ("rendered_view", "random_crop", "focal_change", "radial_distortion", "background_replacement",
                 "lighting", "colour_shift", "camera_pipeline", "sensor_noise", "colour_response",
                 "gaussian_blur", "fog", "jpeg", "pixelate"):
        assert must in TRANSFORM_TYPES
    assert all(transform_def(t).family == f for f, ts in FAMILIES.items() for t in ts)


def test_unknown_transform_is_a_config_error():
    with pytest.raises(ConfigError, match=r"unknown transform 'wobble' \(known: .*random_crop"):
        check_types(["jpeg", "wobble"])
    with pytest.raises(ConfigError, match="unknown transform 'wobble'"):
        sample_condition(np.random.default_rng(0), types=["wobble"])
    with pytest.raises(ConfigError, match="unknown transform 'wobble'"):
        sample_type_condition(np.random.default_rng(0), "wobble")
    bad = DomainCondition((TransformSpec("degradation", "wobble", (), 0),))
    with pytest.raises(ConfigError, match="unknown transform 'wobble'"):
        apply(bad, make_chunk())
    with pytest.raises(ConfigError, match="unknown transform family"):
        TransformSpec("weather", "fog", (), 0)
    check_types(TRANSFORM_TYPES)  # all known: no error


# ----------------------------------------------------------------------------- every type

@pytest.mark.parametrize("type_name", TRANSFORM_TYPES)
def test_each_type_changes_image_keeps_shape_and_is_pure(type_name, pool):
    chunk = make_chunk()
    before = chunk.rgb.copy(), chunk.seg.copy()
    eta = eta_for(type_name, pool=pool)
    assert eta.types == (type_name,)
    out = apply(eta, chunk, pool)
    assert out.shape == chunk.rgb.shape and out.dtype == np.uint8
    assert np.mean(out != chunk.rgb) > 0.001, f"{type_name} left the image unchanged"
    np.random.seed(123)  # a global RNG state must not matter
    again = apply(DomainCondition.from_json(eta.to_json()), chunk, pool)
    assert again.tobytes() == out.tobytes()
    assert np.array_equal(chunk.rgb, before[0]) and np.array_equal(chunk.seg, before[1])
    assert not np.shares_memory(out, chunk.rgb)


@pytest.mark.parametrize("type_name", SEEDED_TYPES)
def test_seed_changes_output_of_seeded_types(type_name, pool):
    chunk = make_chunk()
    eta = eta_for(type_name, pool=pool)
    other = DomainCondition(tuple(dataclasses.replace(p, seed=p.seed + 1) for p in eta.parts))
    assert apply(eta, chunk, pool).tobytes() != apply(other, chunk, pool).tobytes()


@pytest.mark.parametrize("type_name", [t for t in TRANSFORM_TYPES if t != "rendered_view"])
def test_same_parameters_on_every_frame(type_name, pool):
    chunk = make_chunk(static=True, views=0)  # four identical frames
    out = apply(eta_for(type_name, pool=pool), chunk, pool)
    same = [np.array_equal(out[0], out[t]) for t in range(1, 4)]
    if type_name in PER_FRAME_RANDOM:
        assert not all(same), "per-frame noise should differ between frames"
    else:
        assert all(same)


@pytest.mark.parametrize("type_name", sorted(PER_FRAME_RANDOM) + ["random_crop", "fog", "dead_pixels"])
def test_frame_pattern_depends_on_frame_index_only(type_name, pool):
    chunk = make_chunk(views=0)
    eta = eta_for(type_name, pool=pool)
    short = Chunk(chunk.rgb[:2].copy(), chunk.seg[:2].copy())
    assert np.array_equal(apply(eta, short, pool), apply(eta, chunk, pool)[:2])


# ----------------------------------------------------------------------------- background replacement

@pytest.mark.parametrize("mode", ["replace", "blend", "shade"])
def test_background_replacement_touches_only_masked_regions(mode, pool):
    chunk = make_chunk()
    for regions in [("table",), ("floor", "wall"), ("table", "floor", "wall")]:
        ids = tuple(i % 5 for i in range(len(regions)))
        spec = TransformSpec("appearance", "background_replacement",
                             {"regions": regions, "texture_ids": ids, "mode": mode,
                              "alpha": 1.0 if mode == "replace" else 0.7}, seed=0)
        out = apply(DomainCondition((spec,)), chunk, pool)
        labels = {"wall": 0, "floor": 1, "table": 2}
        replaced = np.isin(chunk.seg, [labels[r] for r in regions])
        keep = ~replaced
        assert np.array_equal(out[keep], chunk.rgb[keep])  # robot (3), objects (>=4), other regions
        robot_obj = (chunk.seg == 3) | (chunk.seg >= 4)
        assert np.array_equal(out[robot_obj], chunk.rgb[robot_obj])
        assert np.mean(np.any(out[replaced] != chunk.rgb[replaced], axis=-1)) > 0.9
        if mode == "replace":  # the texture itself, the same on every frame
            tex = pool.get(regions[0], ids[0])
            m = chunk.seg[0] == labels[regions[0]]
            assert np.array_equal(out[0][m], tex[m])


def test_sampled_background_ids_come_from_the_pool(pool):
    rng = np.random.default_rng(1)
    for _ in range(50):
        spec = sample_type_condition(rng, "background_replacement", pool=pool).parts[0]
        regions, ids = spec.param("regions"), spec.param("texture_ids")
        assert 1 <= len(regions) == len(ids) <= 3 and set(regions) <= {"table", "floor", "wall"}
        assert all(0 <= i < SMALL_COUNTS[r] for r, i in zip(regions, ids))
        assert spec.param("mode") in ("replace", "blend", "shade")


def test_geometric_parts_warp_the_masks_for_background_replacement(pool):
    chunk = make_chunk()
    crop = eta_for("random_crop", seed=4).parts[0]
    bg = TransformSpec("appearance", "background_replacement",
                       {"regions": ("table", "floor", "wall"), "texture_ids": (0, 1, 2), "mode": "replace",
                        "alpha": 1.0}, seed=0)
    warped_rgb, warped_seg = transform_def("random_crop").apply(chunk.rgb, chunk.seg, crop,
                                                                ApplyContext(chunk, pool, need_seg=True))
    out = apply(DomainCondition((bg, crop)), chunk, pool)  # order given does not matter: canonical
    fg = warped_seg >= 3
    assert fg.any()
    assert np.array_equal(out[fg], warped_rgb[fg])
    assert np.array_equal(apply(DomainCondition((crop,)), chunk, pool), warped_rgb)


# ----------------------------------------------------------------------------- views

def test_rendered_view_uses_the_given_view():
    chunk = make_chunk()
    for cam in ("cam0", "cam1"):
        eta = DomainCondition((TransformSpec("viewpoint", "rendered_view", {"camera": cam}, 0),))
        out = apply(eta, chunk)
        assert np.array_equal(out, chunk.views[cam][0]) and not np.shares_memory(out, chunk.views[cam][0])
    missing = DomainCondition((TransformSpec("viewpoint", "rendered_view", {"camera": "top"}, 0),))
    with pytest.raises(ValueError, match="'top'"):
        apply(missing, chunk)


def test_rendered_view_masks_feed_background_replacement(pool):
    chunk = make_chunk()
    view = TransformSpec("viewpoint", "rendered_view", {"camera": "cam1"}, 0)
    bg = TransformSpec("appearance", "background_replacement",
                       {"regions": ("table",), "texture_ids": (1,), "mode": "replace", "alpha": 1.0}, 0)
    out = apply(DomainCondition((bg, view)), chunk, pool)
    vrgb, vseg = chunk.views["cam1"]
    assert np.array_equal(out[vseg != 2], vrgb[vseg != 2])
    assert not np.array_equal(out[vseg == 2], vrgb[vseg == 2])


def test_sampling_without_views_never_gives_rendered_view(pool):
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(400):
        seen.update(sample_condition(rng, max_parts=3, pool=pool).types)
    assert "rendered_view" not in seen and len(seen) == len(TRANSFORM_TYPES) - 1
    with pytest.raises(ValueError):
        sample_type_condition(rng, "rendered_view")
    with_views = {t for _ in range(400) for t in sample_condition(rng, views=("cam0",), pool=pool).types}
    assert "rendered_view" in with_views


def test_moves_camera_marks_exactly_the_conditions_that_re_render(pool):
    rng = np.random.default_rng(3)
    etas = [sample_condition(rng, max_parts=3, views=("cam0",), pool=pool) for _ in range(200)]
    assert [e.moves_camera for e in etas] == ["rendered_view" in e.types for e in etas]
    assert any(e.moves_camera for e in etas) and not all(e.moves_camera for e in etas)


# ----------------------------------------------------------------------------- sampling

def test_sample_condition_is_deterministic_and_mixes_families(pool):
    a = [sample_condition(np.random.default_rng(7), max_parts=3, pool=pool) for _ in range(2)]
    assert a[0] == a[1]
    rng = np.random.default_rng(8)
    etas = [sample_condition(rng, max_parts=3, views=("cam0",), pool=pool) for _ in range(200)]
    assert all(1 <= len(e.parts) <= 3 and len(set(e.types)) == len(e.types) for e in etas)
    assert any(len(e.families) >= 2 for e in etas)
    order = ["viewpoint", "appearance", "camera", "degradation"]
    for e in etas:
        ranks = [order.index(p.family) for p in e.parts]
        assert ranks == sorted(ranks)
    only = {t for _ in range(50) for t in sample_condition(rng, types=["jpeg", "fog"], max_parts=2).types}
    assert only == {"jpeg", "fog"}
    req = [sample_condition(rng, max_parts=2, views=("cam0",), pool=pool, require="rendered_view") for _ in range(50)]
    assert all(e.types[0] == "rendered_view" and len(set(e.types)) == len(e.types) for e in req)
    assert any(len(e.parts) == 2 for e in req)
    with pytest.raises(ValueError, match="needs views"):
        sample_condition(rng, require="rendered_view")


def test_composite_condition_applies_all_parts(pool):
    chunk = make_chunk()
    rng = np.random.default_rng(3)
    parts = tuple(sample_type_condition(rng, t, pool=pool).parts[0] for t in ("lighting", "jpeg", "focal_change"))
    eta = DomainCondition(parts)
    assert eta.types == ("focal_change", "lighting", "jpeg")  # canonical family order
    out = apply(eta, chunk, pool)
    assert out.tobytes() == apply(eta, chunk, pool).tobytes()
    for single in parts:
        assert not np.array_equal(out, apply(DomainCondition((single,)), chunk, pool))


# ----------------------------------------------------------------------------- eta serialisation

def test_eta_json_round_trip_including_composites(pool):
    rng = np.random.default_rng(5)
    for _ in range(100):
        eta = sample_condition(rng, max_parts=3, views=("cam0", "cam1"), pool=pool)
        s = eta.to_json()
        back = DomainCondition.from_json(s)
        assert back == eta and back.to_json() == s and hash(back) == hash(eta)
        assert DomainCondition.from_dict(json.loads(json.dumps(eta.to_dict()))) == eta
    spec = TransformSpec("viewpoint", "perspective_warp", {"corners": [np.float32(0.1)] * 8, "n": np.int64(3)}, 9)
    assert spec.param("corners") == (float(np.float32(0.1)),) * 8 and type(spec.param("n")) is int
    assert DomainCondition.from_json(DomainCondition((spec,)).to_json()).parts[0] == spec
    with pytest.raises(KeyError, match="no parameter 'zoom'"):
        spec.param("zoom")
    with pytest.raises(ValueError):
        DomainCondition.from_json('{"nope": 1}')


# ----------------------------------------------------------------------------- texture pool

def test_texture_pool_is_deterministic_and_region_specific():
    a, b = TexturePool.build(11, SMALL_COUNTS, size=32), TexturePool.build(11, SMALL_COUNTS, size=32)
    c = TexturePool.build(12, SMALL_COUNTS, size=32)
    assert len(a) == sum(SMALL_COUNTS.values())
    for r in TexturePool.REGIONS:
        assert a.ids(r) == list(range(SMALL_COUNTS[r]))
        for i in a.ids(r):
            t = a.get(r, i)
            assert t.shape == (32, 32, 3) and t.dtype == np.uint8 and t.std() > 1
            assert np.array_equal(t, b.get(r, i))
        assert not np.array_equal(np.stack([a.get(r, i) for i in a.ids(r)]), np.stack([c.get(r, i) for i in c.ids(r)]))
    assert not np.array_equal(a.get("table", 0), a.get("floor", 0))
    assert not np.array_equal(a.get("floor", 0), a.get("wall", 0))
    # a larger pool contains the smaller one: etas keep their meaning as the pool grows
    big = TexturePool.build(11, {r: n + 3 for r, n in SMALL_COUNTS.items()}, size=32)
    assert np.array_equal(big.get("wall", 5), a.get("wall", 5))
    with pytest.raises(KeyError):
        a.get("wall", SMALL_COUNTS["wall"])
    with pytest.raises(KeyError):
        a.get("ceiling", 0)
    with pytest.raises(ValueError):
        a.get("table", 0)[0, 0, 0] = 1  # read-only: shared by every apply


def test_default_pool_size():
    pool = TexturePool.build(0)
    assert len(pool) >= 800
    assert all(n >= 150 for n in pool.counts.values())


def test_texture_pool_save_load_ensure(tmp_path):
    path = tmp_path / "cache" / "textures.npz"
    a = TexturePool.ensure(path, 4, SMALL_COUNTS, size=16)
    assert path.exists()
    b = TexturePool.load(path)
    assert b.counts == a.counts and b.seed == 4 and b.size == 16
    assert all(np.array_equal(a.get(r, i), b.get(r, i)) for r in a.REGIONS for i in a.ids(r))
    mtime = path.stat().st_mtime_ns
    TexturePool.ensure(path, 4, SMALL_COUNTS, size=16)
    assert path.stat().st_mtime_ns == mtime  # cache hit: not rewritten
    c = TexturePool.ensure(path, 4, {**SMALL_COUNTS, "wall": 9}, size=16)  # other params: rebuilt
    assert c.counts["wall"] == 9 and TexturePool.load(path).counts["wall"] == 9
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a pool")
    with pytest.raises(DataError, match="bad.npz"):
        TexturePool.load(bad)
    assert len(TexturePool.ensure(bad, 4, SMALL_COUNTS, size=16)) == sum(SMALL_COUNTS.values())
    assert not list(tmp_path.glob("**/.*tmp*"))
