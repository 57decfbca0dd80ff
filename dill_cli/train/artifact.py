"""The frozen encoder artifact: a trained ``encoder.pt`` published with its provenance, and installed.

The paper's Task-Domain Encoder is pretrained once and kept frozen. An encoder whose source costs
more than a study's budget can be too: ``pretrain_encoder.artifact_dir`` publishes the trained
``encoder.pt`` with ``provenance.json`` beside it (the parameters of every stage, the encoder's
and the collection's and pair mining's as their outputs record them; a digest of every input
file; the command; the wall time; the code's commit), for committing; ``pretrain_encoder.frozen``
makes a study's ``dill pretrain-encoder`` install that file, checked against its record,
instead of training.
"""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

from dill_cli.atomic import atomic_output, write_text_atomic
from dill_cli.digest import file_sha256

__all__ = ["install_encoder", "provenance", "publish_encoder", "run_encoder_stage"]

PROVENANCE_FILE = "provenance.json"
#: the inputs of ``dill pretrain-encoder`` whose digests the record holds (those present)
INPUT_FILES = ("source.h5", "source_views.h5", "pairs.npz", "textures.npz")


def _commit(cwd: Path) -> str | None:
    """The code's git commit (None outside a git checkout), with ``+dirty`` for uncommitted changes."""
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "dill_cli"], cwd=cwd,
                               capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def provenance(encoder_pt: Path, data_dir: Path, command: list[str], wall_s: float) -> dict:
    """The provenance record of ``encoder_pt``, trained on ``data_dir``'s files by ``command``."""
    from dill_cli.checkpoints import load_checkpoint
    from dill_cli.data.pairs import Manifest
    from dill_cli.data.store import EpisodeStore

    ck = load_checkpoint(encoder_pt)
    with EpisodeStore(data_dir / "source.h5") as store:
        collect = store.meta.get("collect", {})
        episodes, frames = len(store), int(sum(i.num_steps * len(i.cameras) for i in store.infos))
    pairs = {k: v for k, v in Manifest.load(data_dir / "pairs.npz").meta.items() if k not in ("episodes", "holdout")}
    return {
        "encoder": {"file": encoder_pt.name, "sha256": file_sha256(encoder_pt), "objective": ck.get("objective"),
                    "architecture": ck["encoder_config"], "chunk_len": ck.get("chunk_len"),
                    "frame_stride": ck.get("frame_stride")},
        "params": {"pretrain_encoder": ck["config"], "collect": collect, "pairs": pairs},
        "data": {"episodes": episodes, "frames": frames,
                 "sha256": {f: file_sha256(data_dir / f) for f in INPUT_FILES if (data_dir / f).exists()}},
        "command": shlex.join(command),
        "wall_s": round(float(wall_s), 1),
        "metrics": ck.get("metrics", {}),
        "code_commit": _commit(Path.cwd()),
    }


def publish_encoder(encoder_pt: Path, data_dir: Path, artifact_dir: Path, wall_s: float,
                    command: list[str] | None = None) -> dict:
    """Copy ``encoder_pt`` to ``artifact_dir`` and write its provenance beside it (both atomically);
    returns the record. ``command`` defaults to this process's (``dill ...``)."""
    command = command or ["dill", *sys.argv[1:]]
    record = provenance(encoder_pt, data_dir, command, wall_s)
    artifact_dir.mkdir(parents=True, exist_ok=True)
    with atomic_output(artifact_dir / encoder_pt.name) as tmp:
        shutil.copyfile(encoder_pt, tmp)
    write_text_atomic(artifact_dir / PROVENANCE_FILE, json.dumps(record, indent=2, sort_keys=True) + "\n")
    return record


def install_encoder(artifact_dir: Path, encoder_pt: Path, metrics_json: Path) -> dict:
    """Install the frozen encoder of ``artifact_dir`` as ``encoder_pt`` (``pretrain_encoder.frozen``), after
    checking it against its provenance; ``metrics_json`` gets the artifact's training metrics, marked
    ``frozen`` (the report shows the build outside the run's time). Returns those metrics."""
    from dill_cli.errors import DataError

    src, prov_path = artifact_dir / encoder_pt.name, artifact_dir / PROVENANCE_FILE
    for p in (src, prov_path):
        if not p.is_file():
            raise DataError(f"{p}: no such file (pretrain_encoder.frozen names the folder of a published "
                            "encoder artifact: one that pretrain_encoder.artifact_dir wrote)")
    try:
        prov = json.loads(prov_path.read_text())
        want = prov["encoder"]["sha256"]
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise DataError(f"{prov_path}: not a readable provenance record ({type(e).__name__})") from None
    if file_sha256(src) != want:
        raise DataError(f"{src}: its SHA-256 is not the one {prov_path.name} records: the file was changed "
                        "after it was published")
    metrics = {**prov.get("metrics", {}), "frozen": str(artifact_dir), "build_wall_s": prov.get("wall_s"),
               "encoder_sha256": want}
    encoder_pt.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(encoder_pt) as tmp:
        shutil.copyfile(src, tmp)
    metrics_json.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(metrics_json, json.dumps(metrics, indent=2) + "\n")
    return metrics


def run_encoder_stage(cfg, resume: bool = False, on_step: Callable[[int, dict], None] | None = None,
                      objective: str = "tdd", device: str = "auto") -> dict:
    """``dill pretrain-encoder``: with ``pretrain_encoder.frozen`` (objective tdd) install that artifact's
    encoder; otherwise train (:func:`~dill_cli.train.encoder.run_pretrain_encoder`) and, with
    ``pretrain_encoder.artifact_dir`` (objective tdd, rank 0), publish the result with its provenance.
    Returns the stage's metrics."""
    from dill_cli.console import main_rank
    from dill_cli.train.encoder import ENCODER_FILE, output_dirs, run_pretrain_encoder

    out, reports = output_dirs(cfg, objective)
    if cfg.frozen and objective == "tdd":
        return install_encoder(Path(cfg.frozen), out / ENCODER_FILE, reports / "metrics.json")
    t0 = time.perf_counter()
    metrics = run_pretrain_encoder(cfg, resume=resume, on_step=on_step, objective=objective, device=device)
    if cfg.artifact_dir and objective == "tdd" and main_rank():
        publish_encoder(out / ENCODER_FILE, Path(cfg.data_dir), Path(cfg.artifact_dir), time.perf_counter() - t0)
    return metrics
