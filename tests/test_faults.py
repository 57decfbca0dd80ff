"""Fault injection (issue 37): damaged stores and checkpoints, full and read-only disks, two writers
of one output, dead writers' leftovers, checkpoints of the wrong kind, structurally wrong metadata.

Every case is built for real in a temporary directory: bytes flipped in the file, a size-limited
tmpfs mounted where the machine allows it (root), a file-size limit (RLIMIT_FSIZE) everywhere, a
second process holding a lock. Each asserts the one error line, the exit code, and that nothing
already on disk was lost or left behind.

The names this change adds (DiskError, ``acquire``, the ``*_KIND`` constants) are imported inside
the tests, so that each case fails on its own against code without them.
"""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from conftest import REPO, make_record, run_dill  # noqa: E402
from test_import_export import _one_line_error, write_lerobot, write_maniskill, write_robomimic  # noqa: E402

from dill_cli.checkpoints import load_checkpoint, save_checkpoint  # noqa: E402
from dill_cli.data.store import EpisodeStore, EpisodeWriter  # noqa: E402
from dill_cli.errors import DataError, DillError  # noqa: E402


def _store(path: Path, n: int = 3, steps: int = 6, size: int = 16) -> Path:
    with EpisodeWriter(path, {"k": 1}) as w:
        for s in range(n):
            w.append(make_record(seed=s, steps=steps, size=size))
    return path


def _leftovers(directory: Path, keep: set[str]) -> list[str]:
    """Files in ``directory`` other than ``keep``: temporary files, lock files, half-written outputs."""
    return sorted(p.name for p in directory.iterdir() if p.name not in keep)


def _flip(path: Path, offset: int, n: int = 8) -> None:
    b = bytearray(path.read_bytes())
    b[offset:offset + n] = bytes(x ^ 0xFF for x in b[offset:offset + n])
    path.write_bytes(bytes(b))


def _chunk_offset(path: Path, dataset: str) -> int:
    with h5py.File(path, "r") as f:
        d = f[dataset]
        return d.id.get_chunk_info(0).byte_offset if d.chunks else d.id.get_offset()


# ============================================================================ 1. integrity: the episode store

ARRAYS = {"actions": "episodes/ep_000001/actions", "proprio": "episodes/ep_000001/proprio",
          "states": "episodes/ep_000001/states", "camera az045 rgb": "episodes/ep_000001/cameras/az045/rgb",
          "camera az045 seg": "episodes/ep_000001/cameras/az045/seg"}


@pytest.mark.parametrize("array", sorted(ARRAYS))
def test_flipped_bytes_in_any_array_are_named(tmp_path, array):
    """8 flipped bytes in one array of one episode: reading it is one DataError naming the file, the
    episode and the array (before: the uncompressed arrays read back the wrong values silently)."""
    path = _store(tmp_path / "d.h5")
    _flip(path, _chunk_offset(path, ARRAYS[array]) + 16)
    with EpisodeStore(path) as store:
        np.testing.assert_array_equal(store.arrays(0)[0], make_record(seed=0).actions)  # the others still read
        with pytest.raises(DataError) as e:
            store.episode(1)
    msg = str(e.value)
    assert str(path) in msg and "episode 1" in msg and f"{array} array" in msg and "checksum" in msg, msg


def test_damaged_store_stops_a_stage_before_it_writes(tmp_path):
    """The CLI on a store with a flipped `actions` value: one line, exit 1, no output made from it."""
    path = _store(tmp_path / "d.h5")
    _flip(path, _chunk_offset(path, "episodes/ep_000002/actions") + 4)
    r = run_dill("export", "lerobot", str(path), str(tmp_path / "ds"), cwd=tmp_path)
    _one_line_error(r, 1, str(path), "episode 2", "actions array", "checksum")
    assert _leftovers(tmp_path, {"d.h5"}) == []


def test_damaged_episode_attributes_fail_on_open(tmp_path):
    """Attributes live in heap blocks HDF5 does not checksum: the episode digest catches a changed
    instruction (which would train on the wrong text)."""
    path = _store(tmp_path / "d.h5")
    data = path.read_bytes()
    at = data.find(b"pick up the red cube")
    assert at > 0
    path.write_bytes(data[:at] + b"PICK" + data[at + 4:])
    with pytest.raises(DataError, match=r"episode ep_00000\d is damaged: its attributes"):
        EpisodeStore(path)


def test_damaged_root_metadata_fails_on_open(tmp_path):
    path = _store(tmp_path / "d.h5")
    data = path.read_bytes()
    at = data.find(b'{"k": 1}')
    assert at > 0
    path.write_bytes(data[:at] + b'{"k": 7}' + data[at + 8:])
    with pytest.raises(DataError, match="damaged header"):
        EpisodeStore(path)


def _write_legacy_store(path: Path, records) -> None:
    """The layout dill wrote before the checksums (no fletcher32, no ``checksums`` attribute, HDF5's
    default file format), written with h5py directly: old stores must keep reading."""
    with h5py.File(path, "w", track_order=True) as f:
        f.attrs.update(format="dill-episodes", format_version=1, complete=True, meta=json.dumps({"old": True}),
                       num_episodes=len(records))
        eps = f.create_group("episodes")
        for i, rec in enumerate(records):
            g = eps.create_group(f"ep_{i:06d}")
            for key in ("simulator", "task_id", "instruction", "seed", "success", "view_azimuth"):
                g.attrs[key] = getattr(rec, key)
            g.attrs["num_steps"] = rec.num_steps
            g.attrs["segmentation_labels"] = json.dumps({str(k): v for k, v in rec.segmentation_labels.items()})
            g.attrs["extra"] = json.dumps(rec.attrs)
            g["actions"], g["proprio"], g["states"] = rec.actions, rec.proprio, rec.states
            for name, track in rec.cameras.items():
                c = g.create_group(f"cameras/{name}")
                c.create_dataset("rgb", data=track.rgb, compression="gzip")
                c.create_dataset("seg", data=track.seg, compression="gzip")
                c["cam_to_world"] = track.pose.cam_to_world()
                c.attrs.update(pose=json.dumps(track.pose.to_dict()), fovy=track.pose.fovy,
                               width=track.rgb.shape[2], height=track.rgb.shape[1])


def test_store_without_checksums_reads_with_one_warning(tmp_path, capfd):
    recs = [make_record(seed=s) for s in range(2)]
    path = tmp_path / "old.h5"
    _write_legacy_store(path, recs)
    for _ in range(2):  # opened twice in one process: still one warning
        with EpisodeStore(path) as store:
            np.testing.assert_array_equal(store.episode(1).actions, recs[1].actions)
            assert store.meta == {"old": True}
    warnings = [ln for ln in capfd.readouterr().err.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1 and str(path) in warnings[0] and "without checksums" in warnings[0], warnings


# ============================================================================ 1. integrity: checkpoints

def test_flipped_bytes_in_a_checkpoint_weight_are_caught(tmp_path):
    """torch.load never checks the zip's CRCs: a flipped weight loads as a wrong value. load_checkpoint
    checks them first and names the member."""
    path = tmp_path / "policy.pt"
    save_checkpoint(path, {"kind": "dill_policy", "model": {"w": torch.arange(4096, dtype=torch.float32)}})
    data = path.read_bytes()
    at = data.find(np.arange(4096, dtype=np.float32)[1000:1002].tobytes())
    assert at > 0
    _flip(path, at)
    assert not torch.equal(torch.load(path, weights_only=False)["model"]["w"], torch.arange(4096.0))  # torch: silent
    with pytest.raises(DataError, match=r"policy.pt: damaged checkpoint: .*data/0 does not match its checksum"):
        load_checkpoint(path)


# ============================================================================ 2. disk faults

def _can_mount() -> bool:
    return os.geteuid() == 0 and sys.platform.startswith("linux")


@pytest.fixture
def small_fs(tmp_path):
    """``make(size, free=None, readonly=False)``: a tmpfs of ``size`` bytes, filled to leave ``free``
    bytes, optionally remounted read-only; unmounted at teardown. Needs root (mount)."""
    if not _can_mount():
        pytest.skip("mounting a size-limited tmpfs needs root; the RLIMIT_FSIZE cases cover this machine")
    mounts: list[Path] = []

    def make(size: int, free: int | None = None, readonly: bool = False, populate=None) -> Path:
        d = tmp_path / f"fs{len(mounts)}"
        d.mkdir()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)], capture_output=True,
                           text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
        mounts.append(d)
        if populate:
            populate(d)
        if free is not None:
            filler = os.statvfs(d).f_bavail * os.statvfs(d).f_frsize - free
            with open(d / "filler", "wb") as fh:
                fh.write(b"\0" * max(0, filler))
        if readonly:
            subprocess.run(["mount", "-o", "remount,ro", str(d)], check=True)
        return d

    yield make
    for d in mounts:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def _existing_output(d: Path) -> tuple[Path, bytes]:
    """An earlier, valid output in ``d`` that a failed run must leave byte for byte."""
    out = _store(d / "imported.h5", n=1, steps=4, size=8)
    return out, out.read_bytes()


def test_import_into_a_full_disk_stops_before_work(tmp_path, small_fs):
    src = write_robomimic(tmp_path / "src.hdf5", demos=2)
    holder = {}
    fs = small_fs(4 << 20, free=256 << 10, populate=lambda d: holder.update(zip(("out", "bytes"), _existing_output(d))))
    r = run_dill("import", "robomimic", str(src), "--out", str(holder["out"]), cwd=tmp_path)
    _one_line_error(r, 1, str(fs), "no space left on device")
    assert holder["out"].read_bytes() == holder["bytes"]
    assert _leftovers(fs, {"imported.h5", "filler"}) == []


def test_import_that_fills_the_disk_midway(tmp_path, small_fs):
    """The disk fills while HDF5 writes (before: SIGSEGV, exit 139, a temp file left): one line."""
    src = write_robomimic(tmp_path / "src.hdf5", demos=4, steps=40, size=64)  # ~4 MB of random images
    holder = {}
    fs = small_fs(3 << 20, populate=lambda d: holder.update(zip(("out", "bytes"), _existing_output(d))))
    r = run_dill("import", "robomimic", str(src), "--out", str(holder["out"]), cwd=tmp_path)
    _one_line_error(r, 1, str(holder["out"]), "no space left on device")
    assert holder["out"].read_bytes() == holder["bytes"]
    assert _leftovers(fs, {"imported.h5"}) == []
    with EpisodeStore(holder["out"]) as store:
        assert len(store) == 1


def _limit_file_size(limit: int):
    def apply() -> None:  # in the child: every write past ``limit`` bytes of a file fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_writer_past_a_file_size_limit(tmp_path):
    """A write the kernel refuses (RLIMIT_FSIZE: EFBIG, no root needed) in the middle of a store."""
    src = write_robomimic(tmp_path / "src.hdf5", demos=4, steps=40, size=64)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out, before = _existing_output(out_dir)
    r = subprocess.run([sys.executable, "-m", "dill_cli.cli", "import", "robomimic", str(src), "--out", str(out)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300, preexec_fn=_limit_file_size(1 << 20))
    _one_line_error(r, 1, str(out), "file too large")
    assert out.read_bytes() == before
    assert _leftovers(out_dir, {"imported.h5"}) == []


def test_checkpoint_on_a_full_disk(small_fs):
    from dill_cli.errors import DiskError

    holder = {}

    def populate(d):
        save_checkpoint(d / "last.pt", {"model": {"w": torch.zeros(10)}, "opt": {}, "sched": {}, "step": 1})
        holder["bytes"] = (d / "last.pt").read_bytes()

    fs = small_fs(2 << 20, free=64 << 10, populate=populate)
    with pytest.raises(DiskError, match=re.escape(str(fs / "last.pt")) + r": cannot write \(no space left on device\)"):
        save_checkpoint(fs / "last.pt", {"model": {"w": torch.randn(200_000)}, "opt": {}, "sched": {}, "step": 2})
    assert (fs / "last.pt").read_bytes() == holder["bytes"]
    assert _leftovers(fs, {"last.pt", "filler"}) == []


def test_text_output_on_a_full_disk(small_fs):
    from dill_cli.atomic import write_text_atomic
    from dill_cli.errors import DiskError

    fs = small_fs(1 << 20, free=0, populate=lambda d: (d / "metrics.json").write_text('{"old": 1}\n'))
    with pytest.raises(DiskError, match="no space left on device"):
        write_text_atomic(fs / "metrics.json", json.dumps({"x": list(range(100_000))}))
    assert (fs / "metrics.json").read_text() == '{"old": 1}\n'
    assert _leftovers(fs, {"metrics.json", "filler"}) == []


@pytest.mark.parametrize("stage", ["import", "export"])
def test_read_only_output_directory(tmp_path, small_fs, stage):
    src = write_robomimic(tmp_path / "src.hdf5", demos=2)
    store = _store(tmp_path / "d.h5")
    fs = small_fs(1 << 20, readonly=True)
    args = (("import", "robomimic", str(src), "--out", str(fs / "sub" / "x.h5")) if stage == "import"
            else ("export", "lerobot", str(store), str(fs / "ds")))
    r = run_dill(*args, cwd=tmp_path)
    _one_line_error(r, 1, str(fs), "read-only file system")
    assert os.listdir(fs) == []


# ============================================================================ 3. one writer per output

_HOLDER = """
import sys, time
from dill_cli.atomic import acquire
acquire(sys.argv[1])
print("ready", flush=True)
time.sleep(600)
"""


def test_second_writer_stops_at_once_and_a_dead_ones_lock_is_taken_over(tmp_path):
    src = write_robomimic(tmp_path / "src.hdf5", demos=2)
    out, before = _existing_output(tmp_path)
    first = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out)], stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        assert first.stdout.readline().strip() == "ready"
        t0 = time.perf_counter()
        r = run_dill("import", "robomimic", str(src), "--out", str(out), cwd=tmp_path)
        _one_line_error(r, 3, str(out), f"pid {first.pid}", "another dill process is writing it")
        assert time.perf_counter() - t0 < 60
        assert out.read_bytes() == before
    finally:
        first.send_signal(signal.SIGKILL)  # dies holding it: the lock file stays, naming a dead pid
        first.wait()
    assert (tmp_path / ".imported.h5.lock").exists()
    r = run_dill("import", "robomimic", str(src), "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert f"took over the lock of {out} from pid {first.pid}" in r.stderr and "no longer running" in r.stderr
    assert _leftovers(tmp_path, {"imported.h5", "src.hdf5"}) == []  # lock file gone after a clean finish
    with EpisodeStore(out) as store:
        assert len(store) == 2


def test_locks_are_reentrant_within_a_process(tmp_path):
    from dill_cli.atomic import acquire, lock_path_for, release

    target = tmp_path / "x.h5"
    acquire(target)
    acquire(target)
    with EpisodeWriter(target, {}) as w:  # the writer takes the same lock again
        w.append(make_record())
    release(target)
    assert lock_path_for(target).exists()
    release(target)
    assert not lock_path_for(target).exists()
    with EpisodeStore(target) as store:
        assert len(store) == 1


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_dead_writers_temporary_files_are_removed_and_said_so(tmp_path, capfd):
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    try:
        dead = tmp_path / f".x.h5.tmp-{_dead_pid()}"
        alive = tmp_path / f".x.h5.tmp-{live.pid}"
        dead.write_bytes(b"half a store")
        alive.write_bytes(b"being written")
        _store(tmp_path / "x.h5", n=1)
        assert not dead.exists() and alive.exists()
        err = capfd.readouterr().err
        assert f"removed {dead}, a temporary file left by dill process" in err and "no longer running" in err
    finally:
        live.kill()
        live.wait()


# ============================================================================ 4. checkpoint kinds

def _payloads() -> dict[str, object]:
    return {"encoder": {"kind": "task_domain_encoder", "model": {}, "encoder_config": {}},
            "policy": {"kind": "dill_policy", "model": {}},
            "training state": {"model": {}, "opt": {}, "sched": {}, "step": 3, "history": []},
            "foreign dict": {"state_dict": {"w": torch.zeros(2)}, "epoch": 4},
            "tensor": torch.zeros(3)}


FOUND = {"encoder": "it is a dill encoder checkpoint (encoder.pt", "policy": "it is a dill policy checkpoint (policy.pt",
         "training state": "it is a dill training state (last.pt",
         "foreign dict": "it is a torch file of another program (a dict of epoch, state_dict)",
         "tensor": "it is a torch file of another program (it holds a Tensor)"}


@pytest.mark.parametrize("loader,given", [("policy", "encoder"), ("policy", "training state"),
                                          ("policy", "foreign dict"), ("policy", "tensor"),
                                          ("encoder", "policy"), ("encoder", "training state"),
                                          ("encoder", "foreign dict"), ("encoder", "tensor")])
def test_loaders_name_what_they_expected_and_found(tmp_path, loader, given):
    path = tmp_path / "given.pt"
    torch.save(_payloads()[given], path)
    if loader == "policy":
        from dill_cli.inference import read_policy as load
        expected = "not a dill policy checkpoint (policy.pt"
    else:
        from dill_cli.train.encoder import load_encoder as load
        expected = "not a dill encoder checkpoint (encoder.pt"
    with pytest.raises(DataError) as e:
        load(path)
    msg = str(e.value)
    assert msg.startswith(str(path)) and expected in msg and FOUND[given] in msg, msg


def test_serve_refuses_an_encoder_as_the_policy(tmp_path):
    path = tmp_path / "encoder.pt"
    torch.save(_payloads()["encoder"], path)
    r = run_dill("serve", "--policy", str(path), "--port", "0", cwd=tmp_path, timeout=120)
    _one_line_error(r, 1, str(path), "not a dill policy checkpoint", "it is a dill encoder checkpoint")


# ============================================================================ 5. foreign files

def _lerobot_with_info(root: Path, edit) -> Path:
    root = write_lerobot(root)[0]
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info_path.write_text(json.dumps(edit(info)))
    return root


LEROBOT_CASES = {
    "top level a list": (lambda i: [i], "the top level must be an object, found an array"),
    "features a list": (lambda i: {**i, "features": list(i["features"])}, "'features' must be an object, found an array"),
    "a feature a string": (lambda i: {**i, "features": {**i["features"], "action": "float32"}},
                           "feature 'action' must be an object, found a string"),
    "fps a string": (lambda i: {**i, "fps": "10"}, "'fps' must be a number, found a string"),
    "data_path a number": (lambda i: {**i, "data_path": 3}, "'data_path' must be a string, found a number"),
}


@pytest.mark.parametrize("case", sorted(LEROBOT_CASES))
def test_lerobot_metadata_of_the_wrong_shape(tmp_path, case):
    from dill_cli.formats.common import ImportOptions
    from dill_cli.formats.run import open_reader

    edit, needle = LEROBOT_CASES[case]
    root = _lerobot_with_info(tmp_path / "ds", edit)
    with pytest.raises(DataError) as e:
        open_reader("lerobot", root, ImportOptions())
    assert str(root / "meta" / "info.json") in str(e.value) and needle in str(e.value), str(e.value)


def test_cli_lerobot_info_json_a_list(tmp_path):
    root = _lerobot_with_info(tmp_path / "ds", lambda i: [i])
    r = run_dill("import", "lerobot", str(root), "--out", str(tmp_path / "x.h5"), cwd=tmp_path)
    _one_line_error(r, 1, "info.json", "the top level must be an object, found an array")
    assert not (tmp_path / "x.h5").exists()


def _maniskill_json(tmp_path: Path, edit) -> Path:
    h5 = write_maniskill(tmp_path / "traj.h5", episodes=1)
    j = h5.with_suffix(".json")
    j.write_text(json.dumps(edit(json.loads(j.read_text()))))
    return h5


@pytest.mark.parametrize("case,edit,needle", [
    ("episode a list", lambda d: {**d, "episodes": [[1, 2]]}, "episodes[0] must be an object, found an array"),
    ("episode without id", lambda d: {**d, "episodes": [{"success": True}]}, "episodes[0] lacks 'episode_id'"),
    ("env_info a string", lambda d: {**d, "env_info": "PickCube-v1"}, "'env_info' must be an object, found a string"),
])
def test_maniskill_metadata_of_the_wrong_shape(tmp_path, case, edit, needle):
    from dill_cli.formats.common import ImportOptions
    from dill_cli.formats.run import open_reader

    h5 = _maniskill_json(tmp_path, edit)
    with pytest.raises(DataError, match=re.escape(needle)):
        open_reader("maniskill", h5, ImportOptions())


def test_robomimic_env_args_a_list(tmp_path):
    from dill_cli.formats.common import ImportOptions
    from dill_cli.formats.run import open_reader

    src = write_robomimic(tmp_path / "src.hdf5", demos=1)
    with h5py.File(src, "a") as f:
        f["data"].attrs["env_args"] = json.dumps(["Lift"])
    with pytest.raises(DataError, match=re.escape("data.attrs['env_args'] must be an object, found an array")):
        open_reader("robomimic", src, ImportOptions())



# ============================================================================ the stages' own checks

SMOKE = REPO / "configs" / "smoke.yaml"


def test_collect_locks_every_split_of_its_run_before_it_starts(tmp_path):
    """Another process writes confounded.h5: a run of source + confounded stops at once, before it
    writes source.h5 (before: both runs exit 0 and leave a mix of the two)."""
    out = tmp_path / "data"
    first = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out / "confounded.h5")], stdout=subprocess.PIPE,
                             text=True, cwd=REPO)
    try:
        assert first.stdout.readline().strip() == "ready"
        r = run_dill("collect", "--split", "source", "--split", "confounded", "--params", str(SMOKE),
                     "--set", f"collect.out_dir={out}", cwd=tmp_path, timeout=120)
        _one_line_error(r, 3, str(out / "confounded.h5"), f"pid {first.pid}")
        assert not (out / "source.h5").exists() and not list(out.glob(".source.h5*"))
    finally:
        first.kill()
        first.wait()


STAGE_OUTPUTS = {
    "collect": ("collect", "--split", "source", "--set", "collect.out_dir={fs}/data"),
    "augment": ("augment", "--set", "augment.data_dir={fs}/data"),
    "pretrain-encoder": ("pretrain-encoder", "--set", "pretrain_encoder.out_dir={fs}/encoder"),
    "finetune": ("finetune", "--variant", "base", "--split", "confounded", "--set", "finetune.out_dir={fs}/policy"),
    "evaluate": ("evaluate", "--protocol", "shortcut", "--policy", "expert", "--set", "evaluate.reports_dir={fs}/eval"),
}


def test_second_training_run_into_one_run_directory_stops_at_once(tmp_path):
    """Two `dill finetune` of one variant and split would overwrite each other's last.pt."""
    run = tmp_path / "policy" / "base" / "confounded"
    first = subprocess.Popen([sys.executable, "-c", _HOLDER, str(run)], stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        assert first.stdout.readline().strip() == "ready"
        r = run_dill("finetune", "--variant", "base", "--split", "confounded", "--params", str(SMOKE),
                     "--set", f"finetune.out_dir={tmp_path / 'policy'}", cwd=tmp_path, timeout=120)
        _one_line_error(r, 3, str(run), f"pid {first.pid}")
    finally:
        first.kill()
        first.wait()


@pytest.mark.parametrize("stage", sorted(STAGE_OUTPUTS))
def test_stage_checks_its_output_directory_before_it_computes(tmp_path, small_fs, stage):
    """A read-only output location fails in the first seconds, before simulators or training start
    (before: finetune trained until its first checkpoint, then a traceback)."""
    fs = small_fs(1 << 20, readonly=True)
    args = [a.format(fs=fs) for a in STAGE_OUTPUTS[stage]]
    r = run_dill(*args, "--params", str(SMOKE), cwd=tmp_path, timeout=120)
    _one_line_error(r, 1, str(fs), "read-only file system")


def test_yaml_syntax_error_keeps_its_line_and_column(tmp_path):
    params = tmp_path / "bad.yaml"
    params.write_text("collect:\n  seed: 1\n\tresolution: 32\n")
    r = run_dill("collect", "--params", str(params), cwd=tmp_path, timeout=120)
    _one_line_error(r, 2, f"{params}:3:1: not valid YAML", "cannot start any token")


def test_finetune_given_a_foreign_torch_file_as_its_encoder(tmp_path):
    """A torch.save dict of another program as finetune.encoder (before: a 59-line traceback)."""
    data = tmp_path / "data"
    data.mkdir()
    (data / "confounded.h5").touch()  # the split only has to exist: the encoder is read first
    foreign = tmp_path / "foreign.pt"
    torch.save(_payloads()["foreign dict"], foreign)
    r = run_dill("finetune", "--variant", "dill", "--split", "confounded", "--params", str(SMOKE),
                 "--set", f"finetune.data_dir={data}", "--set", f"finetune.encoder={foreign}",
                 "--set", f"finetune.out_dir={tmp_path / 'policy'}", cwd=tmp_path, timeout=120)
    _one_line_error(r, 1, str(foreign), "not a dill encoder checkpoint", "a dict of epoch, state_dict")
    assert not (tmp_path / "policy").exists()


def test_finetune_given_a_policy_as_its_encoder(tmp_path):
    """A policy.pt as finetune.encoder names both kinds (before: "no such pair manifest (run dill augment)")."""
    from conftest import save_tiny_policy

    data = tmp_path / "data"
    data.mkdir()
    (data / "confounded.h5").touch()
    policy = save_tiny_policy(tmp_path / "policy.pt")
    r = run_dill("finetune", "--variant", "dill", "--split", "confounded", "--params", str(SMOKE),
                 "--set", f"finetune.data_dir={data}", "--set", f"finetune.encoder={policy}",
                 "--set", f"finetune.out_dir={tmp_path / 'out'}", cwd=tmp_path, timeout=120)
    _one_line_error(r, 1, str(policy), "not a dill encoder checkpoint", "policy")
    assert not (tmp_path / "out").exists()
