"""`dill augment` on the smoke collection: outputs, re-rendered views, determinism, errors."""

import numpy as np
from conftest import SMOKE, run_dill

from dill_cli.data.store import EpisodeStore
from dill_cli.data.pairs import Manifest


def _augment(out, *extra):
    return run_dill("augment", "--params", str(SMOKE), "--set", f"augment.data_dir={out}", *extra, cwd=out)


def test_augment_outputs(smoke_collect):
    out, _ = smoke_collect
    r = _augment(out)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "dill augment" in r.stdout and "pairs.npz" in r.stdout
    png = out / "reports" / "augment" / "preview.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = Manifest.load(out / "pairs.npz")
    assert len(m) == 32 and "view0" in m.cameras and len(m.types) >= 15
    with EpisodeStore(out / "source.h5") as src, EpisodeStore(out / "source_views.h5") as views:
        assert len(views) == len(src)
        for i in range(len(src)):
            assert views.infos[i].cameras == ("view0",) and views.infos[i].num_steps == src.infos[i].num_steps
            rec_rgb, _ = src.frames(i, "az000")
            new_rgb, new_seg = views.frames(i, "view0")
            assert new_rgb.shape == rec_rgb.shape and not np.array_equal(new_rgb, rec_rgb)
            assert (new_seg == 3).any()  # the robot is in the re-rendered view
    # a second run rebuilds the same manifest bytes and keeps the texture cache and the views
    before = (out / "pairs.npz").read_bytes()
    tex_mtime = (out / "textures.npz").stat().st_mtime_ns
    views_mtime = (out / "source_views.h5").stat().st_mtime_ns
    r = _augment(out, "--set", "augment.views.per_episode=1")
    assert r.returncode == 0, r.stderr[-3000:]
    assert (out / "pairs.npz").read_bytes() == before
    assert (out / "textures.npz").stat().st_mtime_ns == tex_mtime
    assert (out / "source_views.h5").stat().st_mtime_ns == views_mtime and "kept" in r.stdout


def test_views_are_kept_only_for_the_same_source_and_view_params(tmp_path, record_factory):
    from dill_cli.config import load_section
    from dill_cli.data.augment import _views_up_to_date, views_key
    from dill_cli.data.store import EpisodeWriter

    cfg = load_section("augment", SMOKE, [])
    source, views = tmp_path / "source.h5", tmp_path / "source_views.h5"
    with EpisodeWriter(source, {}) as w:
        w.append(record_factory(0))
    key = views_key(cfg, source)
    assert not _views_up_to_date(views, key, 1)  # nothing rendered yet
    with EpisodeWriter(views, {"views_key": key}) as w:
        w.append(record_factory(0))
    assert _views_up_to_date(views, key, 1)
    assert not _views_up_to_date(views, key, 2)  # an episode short
    assert views_key(load_section("augment", SMOKE, ["augment.seed=1"]), source) != key
    assert views_key(load_section("augment", SMOKE, ["augment.views.roll_range=[0, 1]"]), source) != key
    assert views_key(load_section("augment", SMOKE, ["augment.workers=2"]), source) == key
    with EpisodeWriter(source, {}) as w:  # a re-collected source
        w.append(record_factory(1))
    assert views_key(cfg, source) != key
    views.write_bytes(b"not an hdf5 file")
    assert not _views_up_to_date(views, key, 1)


def test_unknown_transform_is_one_line(smoke_collect):
    out, _ = smoke_collect
    before = (out / "pairs.npz").read_bytes() if (out / "pairs.npz").exists() else None
    r = _augment(out, "--set", "augment.pairs.transforms=[jpeg, sepia_dream]")
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "sepia_dream" in lines[0]
    if before is not None:
        assert (out / "pairs.npz").read_bytes() == before


def test_augment_without_collection_is_one_line(tmp_path):
    r = _augment(tmp_path)
    assert r.returncode == 1 and "run `dill collect --split source` first" in r.stderr and "Traceback" not in r.stderr
