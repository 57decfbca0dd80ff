"""``dill probe --on suite``: do the frozen latents follow the task or the view?

DILL's lookahead target ``E_task(o+_t)`` can only pull a policy away from the view's task if,
on the downstream suite's own frames, one task seen from two views is closer than two tasks
seen from one view (docs/architecture.md, "The chain DILL rests on", link 1). This probe
measures it on ``suite_probe.h5`` (``dill collect --split suite_probe``): the confounded
split's tasks, every episode rendered by a ``left`` and a ``right`` camera at the training
views, from initial states no training split uses, never trained on. Each sample is one
``(episode, camera, t)``, indexed and chunked exactly as :func:`~dill_cli.train.policy_data.
cache_targets` makes the lookahead targets (every ``probe.suite.every``-th step).

Latents probed: ``oracle_state``, the privileged target of ``dill_oracle`` (the future chunk's
simulator states through a fixed random projection; a check that the probe scores a target that
sees only the task as such); for an encoder, ``task_future`` = E_task(o+_t) (the lookahead target),
``task_current`` = E_task of the current chunk and ``domain`` = E_dom(o+_t); for a tuned
policy, ``z_look`` and ``z_curr`` of the current frame and instruction. Per latent
(:func:`suite_metrics`):

* ``cells``: mean cosine similarity of sample pairs by relation — same task / other task x
  same view / other view — over pairs of *different episodes* (so no relation is helped by
  one moment seen twice); ``same_moment_other_view`` beside it (one episode and step, the two
  cameras); ``cell_matrix``: the mean cosine between every two (task, view) cells;
* ``gap`` = same task, other view - same view, other task (> 0: task-centric);
* ``cross_view_accuracy``: a logistic regression of the task fit at one view with every task
  present, tested at the other ([left -> right, right -> left]);
* ``confound_transfer_accuracy``: fit on the confounded cells (Task-L tasks at the left view,
  Task-R at the right, as the confounded split shows them), tested on the swapped cells; 0
  for a latent that holds only the view, 1 for one that holds only the task;
* ``cross_task_view_accuracy``: the view predicted from the latent, fit on one task group and
  tested on the other ([L -> R, R -> L]); chance 0.5: what ``L_dis`` should drive ``z_curr`` to.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from dill_cli.config import ProbeConfig
from dill_cli.errors import DataError
from dill_cli.probe.linear import DEFAULT_CS, probe_accuracy

VIEWS = ("left", "right")  # the probe collection's cameras, in this order
ENCODER_LATENTS = ("task_future", "task_current", "domain")
POLICY_LATENTS = ("z_look", "z_curr")
STATE_DIM = 128  # the oracle target's projection width (= the policy's d_z; cosines do not depend on it much)
CELL_KEYS = ("same_task_same_view", "same_task_other_view", "other_task_same_view", "other_task_other_view")


# --- the metrics ------------------------------------------------------------------------------------------
def _pair_means(sim: np.ndarray, task: np.ndarray, view: np.ndarray, episode: np.ndarray) -> dict[str, float]:
    same_t, same_v = task[:, None] == task[None, :], view[:, None] == view[None, :]
    other_ep = episode[:, None] != episode[None, :]
    out = {}
    for key, t, v in zip(CELL_KEYS, (True, True, False, False), (True, False, True, False)):
        mask = other_ep & (same_t == t) & (same_v == v)
        out[key] = float(sim[mask].mean()) if mask.any() else float("nan")
    return out


def task_or_view(z: np.ndarray, task: np.ndarray, view: np.ndarray, episode: np.ndarray,
                 cs: Sequence[float] = DEFAULT_CS, sim: np.ndarray | None = None, auc: bool = False) -> dict:
    """Does ``z`` follow the task or the view? The four cosine cells (pairs of other episodes), the
    task-centric gap (same task, other view minus same view, other task) and the cross-view task
    accuracy (a read-out fit at one view, tested at the other, both ways). ``sim``: the samples'
    cosine matrix, when the caller already has it; ``auc``: also the cross-view read-outs' ROC AUC
    (``cross_view_auc``, see :func:`~dill_cli.probe.linear.probe_accuracy`)."""
    if sim is None:
        unit = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
        sim = unit @ unit.T
    cells = _pair_means(sim, task, view, episode)
    probes = [probe_accuracy(z[view == a], task[view == a], z[view == b], task[view == b], cs, auc)
              for a, b in ((0, 1), (1, 0))]
    out = {"cells": cells, "gap": cells["same_task_other_view"] - cells["other_task_same_view"],
           "cross_view_accuracy": [p["accuracy"] for p in probes]}
    if auc:
        out["cross_view_auc"] = [p["auc"] for p in probes]
    return out


def suite_metrics(z: np.ndarray, task: np.ndarray, view: np.ndarray, episode: np.ndarray, step: np.ndarray,
                  group: np.ndarray, cs: Sequence[float] = DEFAULT_CS) -> dict:
    """The suite probe's numbers for one latent.

    Args:
        z: (N, dim) latents.
        task: (N,) suite task ids; ``view``: (N,) 0 (left) / 1 (right); ``episode``: (N,) the
            episode of each sample (one episode holds both views); ``step``: (N,) its time step;
            ``group``: (N,) ``"L"`` / ``"R"``, the task's group (Task-L is trained at the left view).
    """
    z = np.asarray(z, np.float64)
    task, view, episode, step, group = (np.asarray(a) for a in (task, view, episode, step, group))
    if len(np.unique(task)) < 2 or len(np.unique(view)) < 2:
        raise DataError("the suite probe needs at least two tasks seen at both views")
    unit = z / np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    sim = unit @ unit.T
    split = task_or_view(z, task, view, episode, cs, sim)
    cells = split["cells"]
    moment = (episode[:, None] == episode[None, :]) & (step[:, None] == step[None, :]) & (view[:, None] != view[None, :])
    cells["same_moment_other_view"] = float(sim[moment].mean()) if moment.any() else float("nan")

    labels = [(int(t), int(v)) for t in np.unique(task) for v in (0, 1)]
    matrix = np.full((len(labels), len(labels)), np.nan)
    for i, (ta, va) in enumerate(labels):
        for j, (tb, vb) in enumerate(labels):
            mask = ((task == ta) & (view == va))[:, None] & ((task == tb) & (view == vb))[None, :]
            mask &= episode[:, None] != episode[None, :]
            if mask.any():
                matrix[i, j] = sim[mask].mean()

    confounded = ((group == "L") & (view == 0)) | ((group == "R") & (view == 1))
    transfer = probe_accuracy(z[confounded], task[confounded], z[~confounded], task[~confounded], cs)["accuracy"]
    view_acc = [probe_accuracy(z[group == a], view[group == a], z[group == b], view[group == b], cs)["accuracy"]
                for a, b in (("L", "R"), ("R", "L"))]
    return {
        "gap": split["gap"],
        "cells": cells,
        "cell_matrix": {"labels": [f"task {t} @ {VIEWS[v]}" for t, v in labels], "mean_cosine": matrix.tolist()},
        "cross_view_accuracy": split["cross_view_accuracy"],
        "confound_transfer_accuracy": transfer,
        "cross_task_view_accuracy": view_acc,
        "samples": int(len(z)),
    }


# --- the data ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class SuiteSamples:
    """The probe's samples: a policy sample index of the probe collection and its labels."""

    samples: object  # PolicySamples, every camera of every episode
    task: np.ndarray
    view: np.ndarray
    group: np.ndarray
    azimuths: dict[str, float]
    instructions: list[str]


def _training_seeds(data_dir: Path) -> set[int]:
    from dill_cli.probe.final import training_seeds

    return training_seeds(data_dir)


def suite_task(task_id: str):
    """``(Suite, task index)`` of a stored ``<family>/<task name>`` id (DataError for another source)."""
    from dill_cli.sim.suites import FAMILIES, get_suite

    family, _, name = task_id.partition("/")
    for suite_name, fam in FAMILIES.items():
        if fam == family:
            suite = get_suite(suite_name)
            for t in suite.tasks:
                if t.name == name:
                    return suite, int(t.index)
    raise DataError(f"{task_id!r} is not a task of a benchmark suite")


def load_suite_samples(store, chunk_len: int, stride: int, every: int, exclude_seeds: set[int]) -> SuiteSamples:
    """Index ``store`` (the probe collection) as the lookahead targets are indexed, keeping every
    ``every``-th step; a store without both cameras, or sharing an initial state with a training
    split, is a DataError."""
    from dill_cli.train.policy_data import PolicySamples

    for i, info in enumerate(store.infos):
        if set(info.cameras) != set(VIEWS):
            raise DataError(f"{store.path}: episode {i} has cameras {list(info.cameras)}, the suite probe needs "
                            f"{list(VIEWS)} (collect it with `dill collect --split suite_probe`)")
        if int(info.seed) in exclude_seeds:
            raise DataError(f"{store.path}: episode {i} starts from initial state {info.seed} of a training split")
    samples = PolicySamples.build(store, 1, chunk_len, stride, multi_view=True)
    keep = np.flatnonzero(samples.t % every == 0)
    samples = dataclasses.replace(samples, ep=samples.ep[keep], cam=samples.cam[keep], t=samples.t[keep])
    task_of, group_of = {}, {}
    for e in samples.episodes:
        suite, k = suite_task(store.infos[e].task_id)
        task_of[e], group_of[e] = k, suite.group_of(k)
    first = store.episode(samples.episodes[0])  # the views' azimuths (every episode has its own draw in a range)
    azimuths = {c: float(first.cameras[c].pose.azimuth) for c in VIEWS}
    cams = np.asarray([VIEWS.index(c) for c in samples.cameras])
    return SuiteSamples(samples, np.asarray([task_of[int(e)] for e in samples.ep]), cams[samples.cam],
                        np.asarray([group_of[int(e)] for e in samples.ep]), azimuths,
                        [samples.instructions[int(e)] for e in samples.ep])


def encoder_latents(encoder, store, data: SuiteSamples, batch: int = 64) -> dict[str, np.ndarray]:
    """E_task(o+_t), E_task(current chunk) and E_dom(o+_t) of every sample, by :func:`cache_targets`."""
    from dill_cli.train.policy_data import cache_targets

    s = data.samples
    got = cache_targets(encoder, store, s, s.chunk_len, s.stride, batch, keys=("task", "task_current", "dom"))
    return {"task_future": got["task"][:, 0], "task_current": got["task_current"][:, 0], "domain": got["dom"][:, 0]}


def policy_suite_latents(policy, store, data: SuiteSamples, batch: int = 64, progress=None) -> dict[str, np.ndarray]:
    """``z_look`` and ``z_curr`` of the policy on every sample's current frame and instruction."""
    from dill_cli.probe.final import policy_outputs

    s = data.samples
    images = np.stack([store.frames(int(e), s.cameras[int(c)], int(t), int(t) + 1)[0][0]
                       for e, c, t in zip(s.ep, s.cam, s.t)])
    proprio = np.stack([s.proprio[int(e)][int(t)] for e, t in zip(s.ep, s.t)]).astype(np.float32)
    out = policy_outputs(policy, images, data.instructions, proprio, POLICY_LATENTS, batch, progress)
    for name in POLICY_LATENTS:
        if out.get(name) is None:
            raise DataError(f"the policy has no {name} head to probe")
    return out


# --- the figure -------------------------------------------------------------------------------------------
def plot_cell_matrices(latents: dict[str, dict], title: str, path: Path) -> None:
    """One heat map per latent: the mean cosine between every two (task, view) cells."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dill_cli.atomic import atomic_output

    names = list(latents)
    fig, axes = plt.subplots(1, len(names), figsize=(3.6 * len(names), 3.4), squeeze=False)
    for ax, name in zip(axes[0], names):
        m = latents[name]["cell_matrix"]
        values = np.asarray(m["mean_cosine"], float)
        ax.imshow(values, vmin=-1, vmax=1, cmap="coolwarm")
        ax.set_xticks(range(len(m["labels"])), m["labels"], rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(m["labels"])), m["labels"], fontsize=7)
        for i in range(len(values)):
            for j in range(len(values)):
                ax.text(j, i, f"{values[i, j]:.2f}", ha="center", va="center", fontsize=7)
        ax.set_title(f"{name}\ngap {latents[name]['gap']:+.2f}", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


# --- the stage --------------------------------------------------------------------------------------------
def run_probe_suite(cfg: ProbeConfig, kind: str, path: str | Path, run: str, progress=None) -> dict:
    """Probe the encoder (``kind="encoder"``), policy (``"policy"``) or the oracle's state target
    (``"state"``, chunked as the encoder at ``path``) on the suite probe collection; writes ``<reports_dir>/suite_<run>.json`` and ``suite_<run>.png``."""
    import torch

    from dill_cli.atomic import write_text_atomic
    from dill_cli.data.store import EpisodeStore

    t0 = time.perf_counter()
    torch.set_num_threads(cfg.threads)
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{kind} file not found: {path}")
    data_path = Path(cfg.data_dir) / "suite_probe.h5"
    if not data_path.exists():
        raise DataError(f"{data_path}: no suite probe collection (run `dill collect --split suite_probe` first)")
    if kind == "encoder":
        from dill_cli.train.encoder import load_encoder
        from dill_cli.train.policy import _chunk_geometry

        model, _ = load_encoder(path)
        chunk_len, stride = _chunk_geometry(str(path))
        source = {"kind": "encoder", "path": str(path)}
    elif kind == "state":  # dill_oracle's privileged target, chunked as the encoder at ``path`` chunks it
        from dill_cli.train.policy import _chunk_geometry

        model = None
        chunk_len, stride = _chunk_geometry(str(path))
        source = {"kind": "state", "path": str(path), "privileged": True}
    elif kind == "policy":
        from dill_cli.probe.final import load_probe_policy

        model = load_probe_policy(path)
        chunk_len, stride = 1, 1
        meta = model.meta
        source = {"kind": "policy", "path": str(path), "variant": meta.get("variant"), "split": meta.get("split")}
    else:
        raise ValueError(f"unknown kind {kind!r}")
    with EpisodeStore(data_path) as store:
        data = load_suite_samples(store, chunk_len, stride, cfg.suite.every, _training_seeds(Path(cfg.data_dir)))
        if kind == "encoder":
            latents = encoder_latents(model, store, data, cfg.suite.batch)
        elif kind == "state":
            from dill_cli.train.policy_data import state_targets

            latents = {"oracle_state": state_targets(store, data.samples, STATE_DIM)[:, 0]}
        else:
            if model.resolution != store.frames(0, VIEWS[0], 0, 1)[0].shape[1]:
                raise DataError(f"{path}: the policy was trained at {model.resolution} px, the probe collection "
                                f"is {store.frames(0, VIEWS[0], 0, 1)[0].shape[1]} px")
            latents = policy_suite_latents(model, store, data, cfg.suite.batch, progress)
    s = data.samples
    results = {name: suite_metrics(z, data.task, data.view, s.ep, s.t, data.group, cfg.suite.probe_cs)
               for name, z in latents.items()}
    report = {
        "run": run, "source": source, "latents": results, "samples": int(len(s)),
        "episodes": int(len(s.episodes)), "tasks": sorted(int(t) for t in np.unique(data.task)),
        "views": data.azimuths, "chunk_len": int(chunk_len), "frame_stride": int(stride), "every": cfg.suite.every,
        "seconds": round(time.perf_counter() - t0, 2),
    }
    out = Path(cfg.reports_dir)
    write_text_atomic(out / f"suite_{run}.json", json.dumps(report, indent=2) + "\n")
    plot_cell_matrices(results, f"suite probe, {run}: mean cosine between (task, view) cells", out / f"suite_{run}.png")
    return report
