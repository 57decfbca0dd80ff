import h5py
import numpy as np
import pytest

from dill_cli.data.store import FORMAT_VERSION, EpisodeStore, EpisodeWriter
from dill_cli.errors import DataError


def _write(path, records, meta=None):
    with EpisodeWriter(path, meta or {"k": 1}) as w:
        for r in records:
            w.append(r)


def test_round_trip(tmp_path, record_factory):
    recs = [record_factory(seed=s, steps=5 + s) for s in range(3)]
    path = tmp_path / "d.h5"
    _write(path, recs, {"split": "x"})
    with EpisodeStore(path) as store:
        assert len(store) == 3 and store.meta == {"split": "x"}
        for i, rec in enumerate(recs):
            got = store.episode(i)
            assert got.instruction == rec.instruction and got.seed == rec.seed and got.success
            assert got.num_steps == rec.num_steps and got.attrs == rec.attrs
            np.testing.assert_array_equal(got.actions, rec.actions)
            np.testing.assert_array_equal(got.states, rec.states)
            assert got.segmentation_labels == rec.segmentation_labels
            for cam, track in rec.cameras.items():
                np.testing.assert_array_equal(got.cameras[cam].rgb, track.rgb)
                np.testing.assert_array_equal(got.cameras[cam].seg, track.seg)
                assert got.cameras[cam].pose == track.pose
            rgb, seg = store.frames(i, "az045", 1, 3)
            np.testing.assert_array_equal(rgb, rec.cameras["az045"].rgb[1:3])
        assert store.infos[2].num_steps == 7 and store.infos[0].cameras == ("az000", "az045")


def test_same_records_same_bytes(tmp_path, record_factory):
    recs = [record_factory(seed=s) for s in range(2)]
    _write(tmp_path / "a.h5", recs)
    _write(tmp_path / "b.h5", recs)
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()


def test_missing_file(tmp_path):
    with pytest.raises(DataError, match="no such episode file"):
        EpisodeStore(tmp_path / "nope.h5")


def test_truncated_file(tmp_path, record_factory):
    path = tmp_path / "d.h5"
    _write(path, [record_factory(seed=s) for s in range(3)])
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match=str(path)):
        EpisodeStore(path)


def test_foreign_files(tmp_path):
    text = tmp_path / "notes.h5"
    text.write_text("hello")
    with pytest.raises(DataError, match="cannot open"):
        EpisodeStore(text)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.create_dataset("x", data=[1, 2, 3])
    with pytest.raises(DataError, match="not a dill episode file"):
        EpisodeStore(other)


def test_wrong_version(tmp_path, record_factory):
    path = tmp_path / "d.h5"
    _write(path, [record_factory()])
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = FORMAT_VERSION + 1
    with pytest.raises(DataError, match="format version"):
        EpisodeStore(path)


def test_killed_writer_leaves_old_file_intact(tmp_path, record_factory):
    path = tmp_path / "d.h5"
    _write(path, [record_factory(seed=1)])
    before = path.read_bytes()
    with pytest.raises(RuntimeError):
        with EpisodeWriter(path) as w:
            w.append(record_factory(seed=2))
            raise RuntimeError("killed")
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["d.h5"]


def test_unfinished_file_is_rejected(tmp_path, record_factory):
    # What a SIGKILL leaves behind: the temporary file, never renamed and never marked complete.
    w = EpisodeWriter(tmp_path / "d.h5")
    w.append(record_factory())
    w._f.flush()
    tmp = w._tmp
    with pytest.raises(DataError, match="incomplete"):
        EpisodeStore(tmp)
    w.abort()
    assert not (tmp_path / "d.h5").exists() and not tmp.exists()


def test_inconsistent_record_is_refused(tmp_path, record_factory):
    rec = record_factory()
    rec.actions = rec.actions[:-1]
    with pytest.raises(ValueError, match="expected \(5, N\)"):
        with EpisodeWriter(tmp_path / "d.h5") as w:
            w.append(rec)
    assert not (tmp_path / "d.h5").exists()


def _damage_chunk(path, dataset: str, chunk: int = 0) -> None:
    """Overwrite one compressed chunk of ``dataset`` with bytes that no gzip stream starts with."""
    with h5py.File(path, "r") as f:
        info = f[dataset].id.get_chunk_info(chunk)
    with open(path, "r+b") as fh:
        fh.seek(info.byte_offset)
        fh.write(b"\xff" * info.size)


@pytest.fixture
def damaged_store(tmp_path, record_factory):
    """A valid two-episode store whose episode 1 has one damaged RGB chunk (frame 2 of camera az045)."""
    path = tmp_path / "d.h5"
    _write(path, [record_factory(seed=s) for s in range(2)])
    _damage_chunk(path, "episodes/ep_000001/cameras/az045/rgb", chunk=2)
    return path


def test_damaged_chunk_is_a_data_error_naming_file_and_episode(damaged_store):
    with EpisodeStore(damaged_store) as store:  # opening reads the layout only: it still succeeds
        store.episode(0)
        store.frames(1, "az045", 0, 2)  # the chunks before the damaged one still read
        for read in (lambda: store.episode(1), lambda: store.frames(1, "az045"), lambda: list(store)):
            with pytest.raises(DataError) as e:
                read()
            msg = str(e.value)
            assert str(damaged_store) in msg and "episode 1 (ep_000001)" in msg and "camera az045" in msg
            assert "\n" not in msg


def test_cli_export_of_a_damaged_chunk_is_one_line(damaged_store, tmp_path):
    from conftest import run_dill

    r = run_dill("export", "lerobot", str(damaged_store), str(tmp_path / "out"), timeout=300)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 1, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    errors = [ln for ln in lines if ln.startswith("error:")]
    assert len(errors) == 1 and str(damaged_store) in errors[0] and "episode 1 (ep_000001)" in errors[0], r.stderr
    assert not (tmp_path / "out").exists()  # nothing half-written left behind


def test_every_array_carries_a_checksum_and_the_values_are_unchanged(tmp_path, record_factory):
    """The integrity layer adds HDF5 checksums to the file, not to the data: the arrays read back equal."""
    recs = [record_factory(seed=s) for s in range(2)]
    path = tmp_path / "d.h5"
    _write(path, recs)
    with h5py.File(path, "r") as f:
        assert f.attrs["checksums"] == "fletcher32" and len(f.attrs["attrs_sha256"]) == 64
        datasets = []
        f.visititems(lambda name, obj: datasets.append(obj) if isinstance(obj, h5py.Dataset) else None)
        assert len(datasets) == 2 * (3 + 2 * 3) and all(d.fletcher32 for d in datasets)
    with EpisodeStore(path) as store:
        assert store.checksums
        for i, rec in enumerate(recs):
            got = store.episode(i)
            for name in ("actions", "proprio", "states"):
                a = getattr(got, name)
                assert a.dtype == (np.float64 if name == "states" else np.float32)
                np.testing.assert_array_equal(a, getattr(rec, name))
