"""The frozen encoder artifact: ``pretrain_encoder.artifact_dir`` publishes encoder.pt with its provenance,
and ``pretrain_encoder.frozen`` installs a published one instead of training."""

import json

from dill_cli.digest import file_sha256


def test_publish_records_what_made_the_encoder(smoke_encoders, tmp_path):
    from dill_cli.data.store import EpisodeStore
    from dill_cli.train.artifact import publish_encoder
    from dill_cli.train.encoder import load_encoder

    data = smoke_encoders
    art = tmp_path / "artifact"
    rec = publish_encoder(data / "encoder" / "encoder.pt", data, art, 12.34, ["dill", "pretrain-encoder", "--set", "a=b c"])
    assert json.loads((art / "provenance.json").read_text()) == json.loads(json.dumps(rec, sort_keys=True))
    assert rec["encoder"]["sha256"] == file_sha256(art / "encoder.pt") == file_sha256(data / "encoder" / "encoder.pt")
    model, ck = load_encoder(art / "encoder.pt")  # the published file is the checkpoint itself
    assert rec["params"]["pretrain_encoder"] == ck["config"] and rec["encoder"]["objective"] == "tdd"
    with EpisodeStore(data / "source.h5") as store:
        assert rec["params"]["collect"] == store.meta["collect"] and rec["data"]["episodes"] == len(store)
    assert rec["data"]["sha256"]["source.h5"] == file_sha256(data / "source.h5")
    assert set(rec["data"]["sha256"]) >= {"source.h5", "pairs.npz", "textures.npz"}
    assert rec["command"] == "dill pretrain-encoder --set 'a=b c'" and rec["wall_s"] == 12.3
    assert rec["metrics"]["steps"] == ck["metrics"]["steps"]


def test_frozen_installs_the_published_encoder_and_refuses_a_changed_one(smoke_encoders, tmp_path):
    from conftest import SMOKE, run_dill

    from dill_cli.train.artifact import publish_encoder

    data = smoke_encoders
    art = tmp_path / "artifact"
    publish_encoder(data / "encoder" / "encoder.pt", data, art, 1.0, ["dill", "pretrain-encoder"])
    out, rep = tmp_path / "installed", tmp_path / "rep"
    args = ("pretrain-encoder", "--params", str(SMOKE), "--set", f"pretrain_encoder.data_dir={data}",
            "--set", f"pretrain_encoder.out_dir={out}", "--set", f"pretrain_encoder.reports_dir={rep}",
            "--set", f"pretrain_encoder.frozen={art}")
    r = run_dill(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "installed the frozen encoder" in r.stdout
    assert file_sha256(out / "encoder.pt") == file_sha256(art / "encoder.pt")
    m = json.loads((rep / "metrics.json").read_text())
    assert m["frozen"] == str(art) and m["build_wall_s"] == 1.0 and "final" in m
    assert not (out / "last.pt").exists()  # nothing was trained
    before = (out / "encoder.pt").read_bytes()
    with open(art / "encoder.pt", "ab") as fh:  # changed after publication
        fh.write(b"\0")
    r = run_dill(*args, cwd=tmp_path)
    assert r.returncode == 1 and "SHA-256" in r.stderr and "Traceback" not in r.stderr
    assert (out / "encoder.pt").read_bytes() == before  # the installed encoder is left as it was
    r = run_dill(*args[:-1], f"pretrain_encoder.frozen={tmp_path / 'none'}", cwd=tmp_path)
    assert r.returncode == 1 and "no such file" in r.stderr and "Traceback" not in r.stderr
