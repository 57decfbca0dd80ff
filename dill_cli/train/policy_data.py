"""Training data of the DILL policy (paper Sec. 3.3, Appendix A.3).

A policy training sample is one ``(episode, camera, t)`` of an episode store. From it:

* the input: the current frame ``o_t`` of that camera, the instruction ``l`` and the
  proprioception at ``t``;
* the behaviour-cloning target: the action chunk ``a_{t : t+K_a}``, padded past the
  episode's end with a validity mask (``L_act`` averages over valid steps only);
* the lookahead targets, from the *frozen* Task-Domain Encoder on the future chunk
  ``o+_t = (o_{t+1}, ..., o_{t+T_v})``: ``E_task(o+_t)`` for ``L_look`` and
  ``E_dom(o+_t)`` for ``L_dis^curr``; plus ``E_task`` of the *current* chunk
  ``(o_t, ..., o_{t+T_v-1})`` for the ``dill_current`` variant.

Because the encoder is frozen (``sg(.)`` in the paper) and source augmentation draws
from a fixed set of versions per sample (:class:`Augment`), the targets are a pure
function of (encoder weights, dataset, chunk parameters, sample index, augmentation
parameters): :func:`cache_targets` computes them once, and
:func:`load_or_compute_targets` keeps them next to the dataset keyed by a fingerprint
of exactly those inputs, so a stale cache is never reused.

Frame indices with a stride ``s``: the future chunk is frames ``t+1+k*s`` and the
current chunk frames ``t+k*s`` for ``k = 0..T_v-1``. **Clamping choice**: indices past
the episode's last frame are clamped to it (the last frame repeats), as for a robot at
rest after the demonstration ends. This keeps every step with at least one real future
frame usable (``t <= num_steps - 2``), instead of dropping the last ``T_v*s`` steps of
every episode, which are exactly the steps where the gripper closes / the task ends.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence, TypedDict, Union

import numpy as np
import torch
from torch import Tensor

from dill_cli.atomic import atomic_output
from dill_cli.data.action_stats import GRIPPER_DIM, ActionStats
from dill_cli.data.store import EpisodeStore
from dill_cli.digest import file_sha256
from dill_cli.errors import DataError
from dill_cli.interface import ACTION_DIM
from dill_cli.data.pairs import FrameBank
from dill_cli.transforms.pairs import batch_indices

__all__ = [
    "PolicySamples", "Augment", "PolicyBatch", "FrameSource",
    "cache_targets", "state_targets", "target_fingerprint", "save_targets", "load_targets", "load_or_compute_targets",
    "default_cache_path", "key_cache_path", "make_batch", "sample_batch_indices", "TARGETS_VERSION", "TARGET_KEYS",
]

#: bump when the meaning of cached targets changes (invalidates every cache)
TARGETS_VERSION = 1

FrameSource = Union[FrameBank, EpisodeStore]


# ----------------------------------------------------------------------------- the sample index

def _clamped(start: int, n: int, stride: int, last: int) -> np.ndarray:
    return np.minimum(start + stride * np.arange(n), last)


SCENE_LABELS = ("background", "floor", "table", "robot")
GROUND_TARGETS = ("instructed", "objects")


def scene_objects(labels: dict[int, str]) -> list[int]:
    """Segmentation ids of the episode's objects (not background, floor, table or robot), in id order."""
    return sorted(i for i, name in labels.items() if name not in SCENE_LABELS)


def instructed_object(instruction: str, labels: dict[int, str]) -> int:
    """The segmentation id of the one labelled object the instruction names ("pick up the
    red cube" -> ``red_cube``), or -1 when it names none or several."""
    words = f" {instruction.lower()} "
    hits = [i for i in scene_objects(labels) if f" {labels[i].replace('_', ' ')} " in words]
    return hits[0] if len(hits) == 1 else -1


def ground_labels(samples: "PolicySamples", episode: int, target: str) -> list[int]:
    """The segmentation ids whose image positions the keypoints are trained towards:
    ``instructed``: the instructed object (keypoint 0; it tells the task), ``objects``:
    every object in id order (keypoint j -> object j; task-agnostic perception, which a
    pretrained VLM brings and the instruction-to-object binding is left to the policy)."""
    if target == "instructed":
        return [samples.instructed.get(episode, -1)]
    if target == "objects":
        return list(samples.objects.get(episode, []))
    raise ValueError(f"ground target must be one of {GROUND_TARGETS}, got {target!r}")


def object_centroid(seg: np.ndarray, label: int) -> tuple[np.ndarray, bool]:
    """Image position (x, y) in [-1, 1] of the pixels of ``label`` in (H, W) ``seg``, and
    whether any is visible. The policy's grounding target (``l_ground``)."""
    if label < 0:
        return np.zeros(2, np.float32), False
    ys, xs = np.nonzero(seg == label)
    if len(xs) == 0:
        return np.zeros(2, np.float32), False
    h, w = seg.shape
    # pixel centres on SpatialSoftmax's grid: column 0 -> -1, column w-1 -> +1
    return np.array([xs.mean() / max(w - 1, 1) * 2 - 1, ys.mean() / max(h - 1, 1) * 2 - 1], np.float32), True


@dataclass
class PolicySamples:
    """Every training sample ``(episode, camera, t)`` of one episode store, plus the small
    per-episode arrays (actions, proprio, instruction) that batches need.

    Attributes:
        ep, cam, t: (N,) int arrays; ``cam`` indexes :attr:`cameras`.
        cameras: camera names used by the samples.
        action_horizon: K_a; chunk_len: T_v; stride: frame stride inside a chunk.
        actions, proprio: episode -> (num_steps, 7) / (num_steps, P) float32.
        instructions: episode -> instruction.
        num_steps: episode -> number of steps.
        instructed: episode -> segmentation id of the object the instruction names
            (:func:`instructed_object`), -1 when it names none.
        objects: episode -> segmentation ids of its objects (:func:`scene_objects`).
    """

    ep: np.ndarray
    cam: np.ndarray
    t: np.ndarray
    cameras: list[str]
    action_horizon: int
    chunk_len: int
    stride: int
    actions: dict[int, np.ndarray] = field(repr=False)
    proprio: dict[int, np.ndarray] = field(repr=False)
    instructions: dict[int, str] = field(repr=False)
    num_steps: dict[int, int] = field(repr=False)
    instructed: dict[int, int] = field(default_factory=dict, repr=False)
    objects: dict[int, list[int]] = field(default_factory=dict, repr=False)

    @classmethod
    def build(cls, store: EpisodeStore, action_horizon: int, chunk_len: int, stride: int = 1,
              multi_view: bool = False, camera: str | None = None,
              episodes: Sequence[int] | None = None) -> "PolicySamples":
        """Index ``store``.

        Args:
            action_horizon: K_a (>= 1).
            chunk_len: T_v, frames of the encoder's chunks (>= 1).
            stride: frame stride inside a chunk (the encoder's ``frame_stride``).
            multi_view: every recorded camera of each episode (the multi-view source
                collection: the same steps seen from several views are distinct samples);
                otherwise one camera per episode.
            camera: with ``multi_view=False``, the camera to use (default: each episode's
                first recorded camera); an episode without it is an error.
            episodes: the episodes to index (default all, e.g. the train split).

        Every ``t`` in ``0 .. num_steps - 2`` is a sample: ``o_{t+1}`` is the first future frame and
        must be a real frame; later future frames and actions past the end are clamped / padded.
        """
        if action_horizon < 1 or chunk_len < 1 or stride < 1:
            raise ValueError("action_horizon, chunk_len and stride must all be >= 1")
        episodes = list(range(len(store))) if episodes is None else [int(e) for e in episodes]
        cam_names: list[str] = []
        rows: list[tuple[int, str, int]] = []
        acts, prop, instr, steps, named, objs = {}, {}, {}, {}, {}, {}
        for e in episodes:
            info = store.infos[e]
            if multi_view:
                cams = list(info.cameras)
            elif camera is not None:
                if camera not in info.cameras:
                    raise DataError(f"{store.path}: episode {e} has no camera {camera!r} (has {list(info.cameras)})")
                cams = [camera]
            else:
                cams = [info.cameras[0]]
            a, p, _ = store.arrays(e)  # no images decoded
            acts[e], prop[e] = a.astype(np.float32), p.astype(np.float32)
            instr[e], steps[e] = info.instruction, info.num_steps
            labels = store.segmentation_labels(e)
            named[e], objs[e] = instructed_object(info.instruction, labels), scene_objects(labels)
            for c in cams:
                if c not in cam_names:
                    cam_names.append(c)
                rows += [(e, c, t) for t in range(info.num_steps - 1)]
        if not rows:
            raise DataError(f"{store.path}: no policy sample (every episode has fewer than 2 steps)")
        cam_index = {c: i for i, c in enumerate(cam_names)}
        return cls(ep=np.array([r[0] for r in rows], np.int32), cam=np.array([cam_index[r[1]] for r in rows], np.int32),
                   t=np.array([r[2] for r in rows], np.int32), cameras=cam_names, action_horizon=int(action_horizon),
                   chunk_len=int(chunk_len), stride=int(stride), actions=acts, proprio=prop, instructions=instr,
                   num_steps=steps, instructed=named, objects=objs)

    def __len__(self) -> int:
        return int(len(self.t))

    @property
    def episodes(self) -> list[int]:
        return sorted(self.actions)

    @property
    def proprio_dim(self) -> int:
        """The widest proprioception of the indexed episodes (simulators differ; batches
        zero-pad narrower ones to it)."""
        return max(p.shape[1] if p.ndim == 2 else 0 for p in self.proprio.values())

    def sample(self, i: int) -> tuple[int, str, int]:
        """``(episode, camera name, t)`` of sample ``i``."""
        return int(self.ep[i]), self.cameras[int(self.cam[i])], int(self.t[i])

    def future_indices(self, i: int) -> np.ndarray:
        """Frame indices of ``o+_t``: ``t+1+k*stride`` (k < T_v), clamped at the last frame."""
        e, _, t = self.sample(i)
        return _clamped(t + 1, self.chunk_len, self.stride, self.num_steps[e] - 1)

    def current_indices(self, i: int) -> np.ndarray:
        """Frame indices of the current chunk ``(o_t, ..., o_{t+T_v-1})`` (strided, clamped)."""
        e, _, t = self.sample(i)
        return _clamped(t, self.chunk_len, self.stride, self.num_steps[e] - 1)

    def action_chunk(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Raw ``a_{t:t+K_a}`` (K_a, 7) float32 and its validity mask (K_a,) bool.

        Padding past the end: zero motion (the delta convention's "stay still") with the
        last gripper command held, so even an unmasked loss sees a physically sensible target;
        the mask is what ``L_act`` should use.
        """
        e, _, t = self.sample(i)
        a = self.actions[e]
        k = self.action_horizon
        out = np.zeros((k, ACTION_DIM), np.float32)
        real = a[t:t + k]
        out[:len(real)] = real
        out[len(real):, GRIPPER_DIM] = a[-1, GRIPPER_DIM]
        valid = np.zeros(k, bool)
        valid[:len(real)] = True
        return out, valid

    def index_digest(self) -> str:
        """Hash of the sample index and chunk parameters (part of the target fingerprint)."""
        h = hashlib.sha256()
        for a in (self.ep, self.cam, self.t):
            h.update(np.ascontiguousarray(a, dtype=np.int64).tobytes())
        h.update(json.dumps({"cameras": self.cameras, "chunk_len": self.chunk_len, "stride": self.stride,
                             "num_steps": {str(k): v for k, v in sorted(self.num_steps.items())}},
                            sort_keys=True).encode())
        return h.hexdigest()


def sample_batch_indices(samples: PolicySamples, batch_size: int, step: int, seed: int) -> np.ndarray:
    """Sample rows of training step ``step``: a seeded permutation per epoch
    (:func:`dill_cli.transforms.pairs.batch_indices`), so a resumed run draws the same batches."""
    return batch_indices(len(samples), batch_size, step, seed)


# ----------------------------------------------------------------------------- frames

def _frames(source: FrameSource, episode: int, camera: str, indices: np.ndarray,
            with_seg: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """RGB (n, H, W, 3) (and seg (n, H, W)) of ``indices`` of one (episode, camera)."""
    if isinstance(source, FrameBank):
        rgb = source.rgb[(episode, camera)][indices]
        return rgb, source.seg[(episode, camera)][indices] if with_seg else None
    lo, hi = int(indices.min()), int(indices.max()) + 1  # one contiguous HDF5 read
    rgb, seg = source.frames(episode, camera, lo, hi)
    return rgb[indices - lo], seg[indices - lo] if with_seg else None


def _source_cameras(source: FrameSource, episode: int) -> list[str]:
    if isinstance(source, FrameBank):
        return source.cameras(episode)
    return list(source.infos[episode].cameras)


def _to_clip(rgb: np.ndarray) -> Tensor:
    """(..., T, H, W, 3) uint8 -> (..., T, 3, H, W) uint8 tensor (the encoders' layout)."""
    return torch.from_numpy(np.ascontiguousarray(np.moveaxis(rgb, -1, -3)))


# ----------------------------------------------------------------------------- encoder targets

TARGET_KEYS = ("task", "dom", "task_current")


def _chunk(bank: FrameSource, e: int, c: str, indices: np.ndarray, with_seg: bool, views: Sequence[str]):
    from dill_cli.transforms import Chunk

    rgb, seg = _frames(bank, e, c, indices, with_seg)
    return Chunk(rgb=rgb, seg=seg, camera=c, views={v: _frames(bank, e, v, indices, True) for v in views})


@torch.no_grad()
def cache_targets(encoder: torch.nn.Module, bank_or_store: FrameSource, samples: PolicySamples,
                  chunk_len: int, stride: int, batch: int = 64, augment: "Augment | None" = None,
                  keys: Sequence[str] = TARGET_KEYS, progress=None) -> dict[str, np.ndarray]:
    """The frozen encoder's targets for every sample and augmented version, row-aligned with ``samples``.

    Returns, for each of ``keys``, an (N, V, D_z) float32 array: ``task = E_task(o+_t)``,
    ``dom = E_dom(o+_t)``, ``task_current = E_task`` of the current chunk. ``V`` is 1
    without ``augment``, else ``1 + augment.conditions``: version 0 is the plain chunk and
    version k the chunk under the sample's k-th domain condition (the *same* condition
    :func:`make_batch` applies to ``o_t``, so the current frame and its targets share a
    domain). Computed under ``no_grad`` in eval mode (the previous mode is restored).
    ``progress``: optional callable advanced with the number of samples done.
    """
    from dill_cli.transforms import apply

    if (chunk_len, stride) != (samples.chunk_len, samples.stride):
        raise ValueError(f"chunk params ({chunk_len}, {stride}) differ from the sample index's "
                         f"({samples.chunk_len}, {samples.stride})")
    unknown = set(keys) - set(TARGET_KEYS)
    if unknown or not keys:
        raise ValueError(f"target keys must be among {TARGET_KEYS}, got {list(keys)}")
    versions = 1 + (augment.conditions if augment is not None else 0)
    need_cur, need_fut = "task_current" in keys, bool({"task", "dom"} & set(keys))
    was_training = encoder.training
    encoder.eval()
    try:
        out: dict[str, list[np.ndarray]] = {k: [] for k in keys}
        for lo in range(0, len(samples), batch):
            rows = range(lo, min(lo + batch, len(samples)))
            fut, cur = [], []
            for i in rows:
                e, c, _ = samples.sample(i)
                fi, ci = samples.future_indices(i), samples.current_indices(i)
                if augment is None:
                    fut.append(_frames(bank_or_store, e, c, fi)[0])
                    if need_cur:
                        cur.append(_frames(bank_or_store, e, c, ci)[0])
                    continue
                views = augment.views_of(bank_or_store, e, c)
                f_chunk = _chunk(bank_or_store, e, c, fi, True, views)
                c_chunk = _chunk(bank_or_store, e, c, ci, True, views) if need_cur else None
                for k in range(versions):
                    eta = augment.condition(i, k, views)
                    fut.append(f_chunk.rgb if eta is None else apply(eta, f_chunk, augment.pool))
                    if need_cur:
                        cur.append(c_chunk.rgb if eta is None else apply(eta, c_chunk, augment.pool))
            n = len(rows)
            if need_fut:
                f = _to_clip(np.stack(fut))
                if "task" in keys:
                    out["task"].append(encoder.encode_task(f).float().numpy().reshape(n, versions, -1))
                if "dom" in keys:
                    out["dom"].append(encoder.encode_domain(f).float().numpy().reshape(n, versions, -1))
            if need_cur:
                out["task_current"].append(encoder.encode_task(_to_clip(np.stack(cur))).float().numpy()
                                           .reshape(n, versions, -1))
            if progress is not None:
                progress(n)
        return {k: np.concatenate(v).astype(np.float32) for k, v in out.items()}
    finally:
        encoder.train(was_training)


def state_targets(store: EpisodeStore, samples: PolicySamples, d_z: int, seed: int = 0) -> np.ndarray:
    """(N, 1, d_z) float32: the oracle's lookahead targets, view-invariant by construction.

    The simulator state (robot and objects) of the future chunk's frames ``o+_t`` (the same
    indices as E_task's target, :meth:`PolicySamples.future_indices`), each state dimension
    standardised over the split's frames (constant dimensions dropped), flattened and passed
    through a fixed Gaussian random projection to ``d_z`` (seeded by ``seed``, so every run and
    seed of the study sees the same targets). No camera is involved: two views of one moment
    have the same target. Privileged: a deployed policy has no such target."""
    states = {e: store.arrays(e)[2].astype(np.float64) for e in samples.episodes}
    width = max(a.shape[1] for a in states.values())  # a source collection mixes simulators: zero-pad
    states = {e: np.pad(a, ((0, 0), (0, width - a.shape[1]))) for e, a in states.items()}
    frames = np.concatenate(list(states.values()))
    mean, std = frames.mean(0), frames.std(0)
    keep = std > 1e-8
    if not keep.any():
        raise DataError(f"{store.path}: every state dimension is constant; no state target to learn")
    rows = np.stack([((states[e][samples.future_indices(i)] - mean) / np.where(keep, std, 1.0))[:, keep].ravel()
                     for i, e in enumerate(samples.ep.tolist())])
    rng = np.random.default_rng([int(seed), 0x57A7E])
    projection = rng.normal(size=(rows.shape[1], int(d_z))) / np.sqrt(rows.shape[1])
    return (rows @ projection).astype(np.float32)[:, None, :]


def target_fingerprint(encoder_path: str | os.PathLike, dataset_paths: Sequence[str | os.PathLike],
                       samples: PolicySamples, augment: "Augment | None" = None,
                       keys: Sequence[str] = TARGET_KEYS) -> str:
    """What the cached targets are a function of: the encoder checkpoint's bytes, every
    dataset file's bytes (source, re-rendered views, texture pool), the sample index, the
    chunk parameters, the augmentation's parameters and the target keys. Content hashes,
    not paths or mtimes: a re-trained encoder at the same path invalidates, a copied
    dataset does not."""
    d = {"version": TARGETS_VERSION, "encoder": file_sha256(encoder_path),
         "datasets": [file_sha256(p) for p in dataset_paths], "index": samples.index_digest(),
         "chunk_len": samples.chunk_len, "stride": samples.stride,
         "augment": None if augment is None else augment.describe(), "keys": sorted(keys)}
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def default_cache_path(dataset_path: str | os.PathLike) -> Path:
    """``<dataset dir>/<dataset stem>.policy_targets``: the prefix of a dataset's cache
    files (one per target key, overwritten when stale so stale caches do not pile up)."""
    p = Path(dataset_path)
    return p.with_name(f"{p.stem}.policy_targets")


def key_cache_path(prefix: str | os.PathLike, key: str) -> Path:
    """The cache file of one target key: ``<prefix>.<key>.npz``."""
    p = Path(prefix)
    return p.with_name(f"{p.name}.{key}.npz")


def save_targets(path: str | os.PathLike, targets: dict[str, np.ndarray], fingerprint: str) -> None:
    """Write the cache atomically, with its fingerprint."""
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, fingerprint=np.array(fingerprint), **targets)


def load_targets(path: str | os.PathLike, fingerprint: str) -> dict[str, np.ndarray] | None:
    """The cached targets if ``path`` holds a readable cache with this fingerprint, else None
    (missing, stale or damaged caches are all simply recomputed)."""
    p = Path(path)
    if not p.exists():
        return None
    try:
        with np.load(p, allow_pickle=False) as z:
            if str(z["fingerprint"]) != fingerprint:
                return None
            return {k: z[k].astype(np.float32) for k in z.files if k in TARGET_KEYS}
    except Exception:  # noqa: BLE001 - any unreadable cache is just recomputed
        return None


def load_or_compute_targets(encoder_path: str | os.PathLike, dataset_paths: Sequence[str | os.PathLike],
                            bank_or_store: FrameSource, samples: PolicySamples,
                            cache_path: str | os.PathLike | None = None, batch: int = 64,
                            encoder: torch.nn.Module | None = None, augment: "Augment | None" = None,
                            keys: Sequence[str] = TARGET_KEYS, progress=None) -> tuple[dict[str, np.ndarray], bool]:
    """Targets from the cache when their fingerprints match, else computed with the encoder
    loaded from ``encoder_path`` and saved. Returns ``(targets, all_from_cache)``.

    Each key has its own cache file (``key_cache_path(cache_path, key)``; the prefix
    defaults to :func:`default_cache_path` of ``dataset_paths[0]``), so a variant computes
    only the targets it uses, and variants that share a key share its file. ``encoder``:
    an already loaded copy of that checkpoint; with ``augment``, put the texture pool's
    file in ``dataset_paths`` too."""
    from dill_cli.train.encoder import load_encoder

    prefix = Path(cache_path) if cache_path is not None else default_cache_path(dataset_paths[0])
    out: dict[str, np.ndarray] = {}
    fps = {k: target_fingerprint(encoder_path, dataset_paths, samples, augment, [k]) for k in keys}
    for k in keys:
        cached = load_targets(key_cache_path(prefix, k), fps[k])
        if cached is not None and k in cached and len(cached[k]) == len(samples):
            out[k] = cached[k]
    missing = [k for k in keys if k not in out]
    if not missing:
        return out, True
    if encoder is None:
        encoder, _ = load_encoder(encoder_path)
    fresh = cache_targets(encoder, bank_or_store, samples, samples.chunk_len, samples.stride, batch,
                          augment, missing, progress)
    for k in missing:  # computed together (one pass over the frames), saved apart
        save_targets(key_cache_path(prefix, k), {k: fresh[k]}, fps[k])
    return {**out, **fresh}, False


# ----------------------------------------------------------------------------- batches

@dataclass(frozen=True)
class Augment:
    """Source augmentation (SA): a fixed set of augmented versions of every sample.

    Sample ``i`` has ``1 + conditions`` versions: version 0 is the plain frame, version
    ``k >= 1`` applies the domain condition drawn from ``default_rng([seed, i, k])`` with
    :func:`dill_cli.transforms.sample_condition`. A training step draws each sample's
    version from ``default_rng([seed, step, i])``. A fixed, finite set (rather than a new
    condition every step) is what lets the frozen encoder's targets of the *augmented*
    future chunk be cached once (:func:`cache_targets` with the same ``Augment``), so the
    current frame and its lookahead/domain targets always share one domain condition.
    Every batch is a pure function of (seed, step, sample rows): a resumed run sees the
    same images.
    """

    pool: Any  # TexturePool
    seed: int
    conditions: int = 3
    types: tuple[str, ...] | None = None  # None: every transform type
    max_parts: int = 2
    use_views: bool = True  # allow rendered_view with the episode's other cameras

    def __post_init__(self) -> None:
        if self.conditions < 1:
            raise ValueError(f"source augmentation needs conditions >= 1, got {self.conditions}")

    def views_of(self, bank: FrameSource, episode: int, camera: str) -> list[str]:
        """The episode's other cameras, usable by ``rendered_view``."""
        return [v for v in _source_cameras(bank, episode) if v != camera] if self.use_views else []

    def condition(self, i: int, k: int, views: Sequence[str]):
        """Domain condition of version ``k`` of sample ``i`` (None for the plain version 0)."""
        from dill_cli.transforms import sample_condition

        if k == 0:
            return None
        rng = np.random.default_rng([int(self.seed), int(i), int(k)])
        return sample_condition(rng, self.types, self.max_parts, list(views), self.pool)

    def version(self, step: int, i: int) -> int:
        """The version of sample ``i`` that training step ``step`` uses."""
        return int(np.random.default_rng([int(self.seed), int(step), int(i)]).integers(0, 1 + self.conditions))

    def describe(self) -> dict[str, Any]:
        """Parameters that determine the versions (the texture pool is hashed as a file)."""
        return {"seed": self.seed, "conditions": self.conditions, "types": list(self.types or []) or None,
                "max_parts": self.max_parts, "use_views": self.use_views}


class PolicyBatch(TypedDict, total=False):
    """What :func:`make_batch` returns (``task``/``dom``/``task_current`` only with targets)."""

    images: Tensor        # (B, 3, H, W) uint8, current frame o_t
    ids: Tensor           # (B, L) long
    mask: Tensor          # (B, L) bool
    proprio: Tensor       # (B, P) float32
    actions: Tensor       # (B, K_a, 7) float32, normalised
    action_valid: Tensor  # (B, K_a) bool
    task: Tensor          # (B, D_z) float32, E_task(o+_t)
    dom: Tensor           # (B, D_z) float32, E_dom(o+_t)
    task_current: Tensor  # (B, D_z) float32, E_task(current chunk)
    index: Tensor         # (B,) long, sample rows
    version: Tensor       # (B,) long, augmented version of each sample (0: plain)
    ground: Tensor        # (B, J, 2) float32, image positions of the grounded objects (with ``ground``)
    ground_valid: Tensor  # (B, J) bool: plain version, object present and visible


def random_shift(image: np.ndarray, pad: int, rng: np.random.Generator) -> np.ndarray:
    """(H, W[, C]) image padded by ``pad`` edge pixels and cropped back at a random offset
    (DrQ's shift): small-data image policies otherwise memorise pixel positions. The same
    ``rng`` state shifts an image and its segmentation alike."""
    if pad <= 0:
        return image
    h, w = image.shape[:2]
    dy, dx = rng.integers(0, 2 * pad + 1, size=2)
    widths = ((pad, pad), (pad, pad)) + ((0, 0),) * (image.ndim - 2)
    return np.pad(image, widths, mode="edge")[dy:dy + h, dx:dx + w]


def make_batch(samples: PolicySamples, idx: Sequence[int] | np.ndarray, bank: FrameSource, tokenizer,
               stats: ActionStats, targets: dict[str, np.ndarray] | None = None,
               augment: Augment | None = None, step: int = 0, shift: int = 0, seed: int = 0,
               ground: str | None = None, ground_slots: int = 1) -> PolicyBatch:
    """Materialise sample rows ``idx`` as tensors (see :class:`PolicyBatch`).

    ``targets``: :func:`cache_targets`'s (N, V, D) arrays (any subset of keys), indexed at
    each sample's version. ``step`` picks the versions with ``augment`` and, with ``shift``
    > 0, each o_t's random shift of up to ``shift`` pixels (from ``rng([seed, step, i, 1])``;
    the cached targets stay those of the unshifted future chunk). ``ground``
    (``instructed`` | ``objects``, :func:`ground_labels`): also the image positions in o_t of
    up to ``ground_slots`` objects (:func:`object_centroid`, shifted with the image), valid
    on plain versions only (an augmented view moves the objects).
    """
    from dill_cli.transforms import apply

    idx = np.array(idx, dtype=np.int64).reshape(-1)  # a copy: reversed views have negative strides
    images, proprio, acts, valid, texts, versions, spots, seen = [], [], [], [], [], [], [], []
    p_dim = samples.proprio_dim  # a max over episodes: once per batch, not per sample
    for i in idx:
        e, c, t = samples.sample(int(i))
        k = augment.version(step, int(i)) if augment is not None else 0
        if k:
            views = augment.views_of(bank, e, c)
            rgb = apply(augment.condition(int(i), k, views), _chunk(bank, e, c, np.array([t]), True, views),
                        augment.pool)
            seg = None
        else:
            rgb, seg = _frames(bank, e, c, np.array([t]), with_seg=bool(ground))
        shift_seed = [int(seed), int(step), int(i), 1]
        images.append(random_shift(rgb[0], shift, np.random.default_rng(shift_seed)) if shift else rgb[0])
        if ground:
            spot, ok = np.zeros((ground_slots, 2), np.float32), np.zeros(ground_slots, bool)
            if seg is not None:
                seg0 = random_shift(seg[0], shift, np.random.default_rng(shift_seed))
                for j, label in enumerate(ground_labels(samples, e, ground)[:ground_slots]):
                    spot[j], ok[j] = object_centroid(seg0, label)
            spots.append(spot)
            seen.append(ok)
        versions.append(k)
        p = np.zeros(p_dim, np.float32)
        p[:samples.proprio[e].shape[1]] = samples.proprio[e][t]
        proprio.append(p)
        a, m = samples.action_chunk(int(i))
        acts.append(stats.normalize(a))
        valid.append(m)
        texts.append(samples.instructions[e])
    ids, mask = tokenizer.encode(texts)
    ver = np.asarray(versions, dtype=np.int64)
    out: PolicyBatch = {
        "images": torch.from_numpy(np.ascontiguousarray(np.stack(images).transpose(0, 3, 1, 2))),
        "ids": ids, "mask": mask,
        "proprio": torch.from_numpy(np.stack(proprio).astype(np.float32)),
        "actions": torch.from_numpy(np.stack(acts).astype(np.float32)),
        "action_valid": torch.from_numpy(np.stack(valid)),
        "index": torch.from_numpy(idx), "version": torch.from_numpy(ver),
    }
    if ground:
        out["ground"] = torch.from_numpy(np.stack(spots))
        out["ground_valid"] = torch.from_numpy(np.stack(seen))
    for key, arr in (targets or {}).items():
        if arr.ndim != 3 or ver.max() >= arr.shape[1]:
            raise ValueError(f"targets[{key!r}] has shape {arr.shape}: expected (N, versions, D) covering "
                             f"version {int(ver.max())}")
        out[key] = torch.from_numpy(np.ascontiguousarray(arr[idx, ver], dtype=np.float32))
    return out
