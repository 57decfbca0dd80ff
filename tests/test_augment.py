"""`dill augment` on the smoke collection: outputs, re-rendered views, determinism, errors."""

import numpy as np
from conftest import SMOKE, run_dill

from dill_cli.data.pairs import Manifest
from dill_cli.data.store import EpisodeStore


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
    # a second run rebuilds the same manifest bytes and reuses the texture cache
    before = (out / "pairs.npz").read_bytes()
    tex_mtime = (out / "textures.npz").stat().st_mtime_ns
    r = _augment(out, "--set", "augment.views.per_episode=1")
    assert r.returncode == 0, r.stderr[-3000:]
    assert (out / "pairs.npz").read_bytes() == before
    assert (out / "textures.npz").stat().st_mtime_ns == tex_mtime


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
