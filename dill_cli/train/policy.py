"""``dill pretrain-policy`` and ``dill finetune``: the policy trained with L_policy.

    L_policy = l_act L1(a_hat, a) + l_look InfoNCE(z_look, sg(target(o+)))
             + l_dis SIGReg([z_curr; sg(E_dom(o+))])

with the terms each variant keeps (:mod:`dill_cli.train.variants`). The frozen encoders
run once per dataset, before the first step: their latents are cached next to the
checkpoints (:func:`~dill_cli.train.policy_data.load_or_compute_targets`), so a DILL step
costs a behaviour-cloning step plus two small loss terms.

Pretraining reads the multi-view source collection (every recorded camera is a sample;
SA variants see a fixed set of augmented versions of each, :class:`Augment`); finetuning
reads one downstream split of the suite, starting from the variant's pretrained policy
(its vocabulary grown with the split's words). The steps run in the shared loop
(:func:`dill_cli.train.loop.train`); this module supplies the batch and L_policy. Every step
is a pure function of (params, step), so ``--resume`` after a kill continues exactly as the
uninterrupted run.

Under ``torchrun`` the step is data-parallel (:mod:`dill_cli.train.distributed`): rank 0
computes and caches the targets while the others wait (then load the cache); each rank
materialises its contiguous slice of the step's global batch; L_look's InfoNCE and L_dis's
SIGReg are computed on the latents gathered from every rank (the global batch's losses),
L_act on the local slice (DDP's gradient average makes it the global mean).
"""

from __future__ import annotations

import dataclasses
import json
import resource
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from dill_cli.checkpoints import ENCODER_KIND, load_checkpoint, save_checkpoint
from dill_cli.config import FinetuneConfig, PolicyConfig, TrainPolicyConfig
from dill_cli.data.action_stats import ActionStats
from dill_cli.train.policy_data import Augment, PolicySamples, load_or_compute_targets, make_batch, \
    sample_batch_indices, state_targets
from dill_cli.errors import ConfigError, DataError
from dill_cli.models.policy import DillPolicy, LossWeights, build_policy, policy_loss
from dill_cli.inference import read_policy, save_policy
from dill_cli.models.tokenizer import Tokenizer
from dill_cli.train.distributed import Dist, distributed
from dill_cli.train.loop import Step, recorded_config, train
from dill_cli.train.plots import plot_history
from dill_cli.train.variants import SPLITS, Variant, get_variant

__all__ = ["SPLITS", "run_pretrain_policy", "run_finetune", "run_dir", "PolicyData", "prepare_data", "Setup", "setup"]

POLICY_FILE, LAST_FILE = "policy.pt", "last.pt"
Progress = Callable[[str, int, int], None]  # (what, done, total)


def run_dir(cfg: TrainPolicyConfig, variant: str, split: str | None, root: str | None = None) -> Path:
    """``<out_dir>/<variant>/pretrain`` or ``<out_dir>/<variant>/<split>`` (``root`` in place of out_dir when given)."""
    return Path(root or cfg.out_dir) / variant / (split or "pretrain")


@dataclass
class PolicyData:
    """Everything a training step reads: sample index, frames, statistics, cached targets."""

    samples: PolicySamples
    bank: object  # FrameBank
    stats: ActionStats
    targets: dict[str, np.ndarray]  # "look" and/or "dom": (N, versions, D)
    augment: Augment | None
    resolution: int
    cache_seconds: float
    from_cache: bool


def _chunk_geometry(encoder_path: str) -> tuple[int, int]:
    """(T_v, frame stride) the encoder was trained on, so that targets are clips it knows."""
    ck = load_checkpoint(encoder_path, expect=ENCODER_KIND)  # a policy.pt here: one line naming both kinds
    if "chunk_len" in ck:
        return int(ck["chunk_len"]), int(ck["frame_stride"])
    from dill_cli.data.pairs import Manifest

    meta = Manifest.load(Path(ck["config"]["data_dir"]) / "pairs.npz").meta  # checkpoints before the field
    return int(meta["chunk_len"]), int(meta["frame_stride"])


class _DeviceEncoder:
    """The frozen encoder of ``path`` on an accelerator, as :func:`cache_targets` uses it:
    loaded on first use (a cache hit never loads it), CPU clips in, float32 CPU latents
    out, bf16 autocast on CUDA. The CPU path does not use it (the encoder runs as loaded)."""

    def __init__(self, path: str, device: torch.device):
        self.path, self.device, self.training, self._model = path, device, False, None

    def eval(self) -> "_DeviceEncoder":
        self.training = False
        return self

    def train(self, mode: bool = True) -> "_DeviceEncoder":
        self.training = mode
        return self

    def _encode(self, branch: str, clips: torch.Tensor) -> torch.Tensor:
        if self._model is None:
            from dill_cli.train.encoder import load_encoder

            self._model = load_encoder(self.path)[0].to(self.device)
        with torch.no_grad(), Dist(device=self.device).autocast():
            z = getattr(self._model, branch)(clips.to(self.device, non_blocking=True))
        return z.float().cpu()

    def encode_task(self, clips: torch.Tensor) -> torch.Tensor:
        return self._encode("encode_task", clips)

    def encode_domain(self, clips: torch.Tensor) -> torch.Tensor:
        return self._encode("encode_domain", clips)


def prepare_data(cfg: TrainPolicyConfig, variant: Variant, split: str | None, d_z: int, chunk: int,
                 progress: Progress | None = None, device: torch.device | None = None) -> PolicyData:
    """Index the stage's dataset and load (or compute and cache) the variant's targets
    (with the frozen encoder on ``device``; default: the CPU)."""
    from dill_cli.data.pairs import FrameBank
    from dill_cli.data.store import EpisodeStore

    data = Path(cfg.data_dir)
    main = data / ("source.h5" if split is None else f"{split}.h5")
    if not main.exists():
        stage = "dill collect --split source" if split is None else f"dill collect --split {split}"
        raise DataError(f"{main}: no such dataset (run `{stage}` first)")
    stores = [main] + ([data / "source_views.h5"] if split is None and (data / "source_views.h5").exists() else [])
    encoders = {}
    if variant.needs_task_domain_encoder:
        encoders["tdd"] = cfg.encoder
    if variant.lookahead == "entangled":
        encoders["entangled"] = cfg.entangled_encoder
    for name, path in encoders.items():
        if not Path(path).exists():
            how = "dill pretrain-encoder" + (" --objective entangled" if name == "entangled" else "")
            raise DataError(f"{path}: no encoder checkpoint for variant {variant.name} (run `{how}` first)")
    geometry = {_chunk_geometry(p) for p in encoders.values()}
    if len(geometry) > 1:
        raise DataError(f"the encoders were trained on different clip geometries {sorted(geometry)}")
    chunk_len, stride = geometry.pop() if geometry else (1, 1)

    opened = [EpisodeStore(p) for p in stores]
    try:
        samples = PolicySamples.build(opened[0], chunk, chunk_len, stride, multi_view=split is None)
        bank = FrameBank(opened, samples.episodes)
        # the oracle's privileged targets: the future simulator state, no encoder (fast: no cache)
        state_look = state_targets(opened[0], samples, d_z) if variant.lookahead == "state" else None
        resolution = int(opened[0].frames(0, samples.cameras[0], 0, 1)[0].shape[1])
    finally:
        for s in opened:
            s.close()
    augment = None
    if split is None and variant.source_augmentation:
        from dill_cli.transforms.textures import TexturePool

        pool_path = data / "textures.npz"
        if not pool_path.exists():
            raise DataError(f"{pool_path}: no texture pool (run `dill augment` first)")
        augment = Augment(TexturePool.load(pool_path), seed=cfg.seed, conditions=cfg.sa_conditions,
                          types=tuple(cfg.sa_transforms) if cfg.sa_transforms else None, max_parts=cfg.sa_max_parts)
        stores.append(pool_path)

    targets: dict[str, np.ndarray] = {}
    t0, hits = time.perf_counter(), []
    for name, path in encoders.items():
        if name == "tdd":
            keys = tuple(k for k, need in (("task", variant.lookahead == "task"), ("dom", variant.disentangle),
                                           ("task_current", variant.lookahead == "task_current")) if need)
        else:
            keys = ("task",)
        cache = Path(cfg.out_dir) / "cache" / f"{main.stem}.{name}{'.sa' if augment else ''}"
        done = [0]

        def tick(n: int, what: str = f"{name} encoder targets") -> None:
            done[0] += n
            if progress:
                progress(what, done[0], len(samples))

        on_device = {} if device is None or device.type == "cpu" else {"encoder": _DeviceEncoder(path, device)}
        got, hit = load_or_compute_targets(path, stores, bank, samples, cache, augment=augment, keys=keys,
                                           progress=tick, **on_device)
        hits.append(hit)
        dims = {v.shape[-1] for v in got.values()}
        if dims != {d_z}:
            raise ConfigError(f"policy d_z={d_z} but the {name} encoder's D_z is {dims.pop()}: they must match")
        if name == "tdd":
            if variant.lookahead in ("task", "task_current"):
                targets["look"] = got[variant.lookahead]
            if variant.disentangle:
                targets["dom"] = got["dom"]
        else:
            targets["look"] = got["task"]
    if state_look is not None:
        if augment is not None:  # one target per augmented version: the state is the same under every one
            state_look = np.repeat(state_look, 1 + augment.conditions, axis=1)
        targets["look"] = state_look
    return PolicyData(samples, bank, ActionStats.from_samples(samples), targets, augment, resolution,
                      time.perf_counter() - t0, all(hits))


def _new_tokenizer(model_cfg: PolicyConfig, instructions: list[str]):
    """The small backbone's word vocabulary of the instructions, or the Qwen2.5-VL tokenizer
    (from ``policy.qwen_model``, offline when ``policy.local_files_only``)."""
    if model_cfg.backbone == "small":
        return Tokenizer.build(instructions, max_len=model_cfg.max_text_len)
    from dill_cli.models.hf_tokenizer import HFTokenizer

    return HFTokenizer.load(model_cfg.qwen_model, max_len=model_cfg.max_text_len,
                            local_files_only=model_cfg.local_files_only)


def _initial_model(cfg: TrainPolicyConfig, model_cfg: PolicyConfig, variant: Variant, split: str | None,
                   instructions: list[str]) -> tuple[DillPolicy, Tokenizer, dict]:
    """The model to train: fresh for pretraining (or ``init: scratch``), else the variant's
    pretrained policy with its vocabulary grown by the split's instructions."""
    torch.manual_seed(cfg.seed)
    if split is None or cfg.init == "scratch":
        tok = _new_tokenizer(model_cfg, instructions)
        return build_policy(model_cfg, tok.vocab_size, getattr(tok, "table", None)), tok, {"init": "scratch"}
    # finetune.start_dir (finetune only): the seed runs start from the one run's pretraining
    src = run_dir(cfg, variant.name, None, root=getattr(cfg, "start_dir", None)) / POLICY_FILE
    if not src.exists():
        raise DataError(f"{src}: no pretrained policy for variant {variant.name} "
                        f"(run `dill pretrain-policy --variant {variant.name}` first, or set finetune.init=scratch)")
    model, tok, _, meta = read_policy(src)
    if meta.get("variant") != variant.name:
        raise DataError(f"{src}: holds variant {meta.get('variant')!r}, not {variant.name!r}")
    if isinstance(tok, Tokenizer):  # a sub-word tokenizer (Qwen's) has a fixed vocabulary: nothing to grow
        tok = tok.extend(instructions)
        model.backbone.resize_vocab(tok.vocab_size, tok.table)
    return model, tok, {"init": str(src)}


class _Forward(torch.nn.Module):
    """The policy's pass on a training batch as one module call ``net(batch)``, the way the
    loop calls it (and DDP hooks ``forward``); proprioception cut to the policy's dims."""

    def __init__(self, model: DillPolicy):
        super().__init__()
        self.model = model

    def forward(self, b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor | None]:
        p_dim = self.model.cfg.proprio_dim
        return self.model(b["images"], b["ids"], b["mask"], b["proprio"][:, :p_dim] if p_dim else None)


def _run(cfg: TrainPolicyConfig, model_cfg: PolicyConfig, variant_name: str, split: str | None,
         resume: bool, on_step: Callable[[int, dict], None] | None, progress: Progress | None,
         device: str = "auto", run: str | None = None) -> dict:
    variant = get_variant(variant_name)
    if split is not None and split not in SPLITS:
        raise ConfigError(f"unknown split '{split}' (known: {', '.join(SPLITS)})")
    with distributed(device) as dist:
        return _train(cfg, model_cfg, variant, split, resume, on_step, progress, dist, run)


@dataclass
class Setup:
    """What a policy training run steps through: its data, model, tokenizer, where the model
    came from (``init``) and the loop's :class:`~dill_cli.train.loop.Step` (batch, forward, L_policy)."""

    data: PolicyData
    model: DillPolicy
    tokenizer: object
    init: dict
    step: Step


def setup(cfg: TrainPolicyConfig, model_cfg: PolicyConfig, variant: Variant, split: str | None, dist: Dist,
          progress: Progress | None = None) -> Setup:
    """The run's data (targets cached by rank 0 first), its initial model on ``dist.device``
    and the step the loop runs: what :func:`run_finetune` trains, for benchmarks to time too."""
    with dist.main_first():  # rank 0 computes and caches the targets; the others then load them
        data = prepare_data(cfg, variant, split, model_cfg.d_z, model_cfg.chunk, progress if dist.is_main else None,
                            dist.device)
    model, tok, init = _initial_model(cfg, model_cfg, variant, split, sorted(set(data.samples.instructions.values())))
    p_dim = model.cfg.proprio_dim
    ground = cfg.ground_target if cfg.l_ground and model.cfg.keypoints else None
    if p_dim > data.samples.proprio_dim:
        raise ConfigError(f"policy.proprio_dim={p_dim} but the dataset's proprioception has {data.samples.proprio_dim} dims")
    if model.cfg.backbone == "small" and data.resolution % model.cfg.image_stride:
        raise ConfigError(f"policy.image_stride={model.cfg.image_stride} does not divide the dataset's "
                          f"{data.resolution} px images")
    if model.cfg.chunk != data.samples.action_horizon:
        raise DataError(f"the pretrained policy predicts chunks of {model.cfg.chunk}, policy.chunk is "
                        f"{data.samples.action_horizon}")
    model.to(dist.device)

    weights = LossWeights.of(cfg)

    def losses(pred: dict, b: dict, gen: torch.Generator) -> dict[str, torch.Tensor]:
        return policy_loss(pred, b["actions"], b.get("look"), b.get("dom"), weights, action_valid=b["action_valid"],
                           target_ground=b.get("ground"), ground_valid=b.get("ground_valid"), generator=gen,
                           gather=dist.gather)

    def batch(i: int) -> dict:
        idx = dist.shard(sample_batch_indices(data.samples, cfg.batch, i, cfg.seed))
        return make_batch(data.samples, idx, data.bank, tok, data.stats, data.targets, data.augment, i, cfg.shift,
                          cfg.seed, ground, model.cfg.keypoints)

    return Setup(data, model, tok, init, Step(batch, _Forward(model), losses))


def _train(cfg: TrainPolicyConfig, model_cfg: PolicyConfig, variant: Variant, split: str | None,
           resume: bool, on_step: Callable[[int, dict], None] | None, progress: Progress | None, dist: Dist,
           run_name: str | None = None) -> dict:
    from dill_cli.atomic import write_text_atomic

    stage = "pretrain" if split is None else "finetune"
    dist.check_divisible(cfg.batch, f"{'pretrain_policy' if split is None else 'finetune'}.batch")
    torch.set_num_threads(cfg.threads)
    folder = run_name or variant.name  # the run's folder: one variant may be tuned several ways (study.pipeline_variants)
    out = run_dir(cfg, folder, split)
    run_setup = setup(cfg, model_cfg, variant, split, dist, progress)
    data, model, tok, init = run_setup.data, run_setup.model, run_setup.tokenizer, run_setup.init
    identity = {"config": recorded_config(cfg), "model_config": dataclasses.asdict(model.cfg), "variant": variant.name,
                "split": split}
    run = train(cfg, dist, model, run_setup.step, out / LAST_FILE, identity, resume, on_step)

    metrics = {
        "variant": variant.name, "run": folder, "stage": stage, "split": split, "seed": cfg.seed, "steps": cfg.steps,
        "resumed_from": run.start,
        "samples": len(data.samples), "episodes": len(data.samples.episodes),
        "augmented_versions": 1 + (data.augment.conditions if data.augment else 0),
        "terms": sorted(k for k in run.final if k != "loss"),
        "first": run.first, "final": run.final,
        "seconds_per_step": run.seconds_per_step, "data_share": run.data_share,
        "train_seconds": run.train_seconds, "target_seconds": data.cache_seconds, "targets_from_cache": data.from_cache,
        "world_size": dist.world_size, "device": dist.device.type,
        # max RSS of this process so far (Linux reports KiB): the training's peak memory, for the cost table
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        **init,
    }
    model.eval()
    if dist.is_main:
        save_policy(out / POLICY_FILE, model, tok, data.stats, variant=variant.name, stage=stage, split=split,
                    resolution=data.resolution, replan_every=cfg.replan_every, extra={"metrics": metrics, **identity})
        name = stage if split is None else split
        reports = Path(cfg.reports_dir) / folder
        write_text_atomic(reports / f"{name}.json", json.dumps(metrics, indent=2) + "\n")
        plot_history(run.history, reports / f"{name}_loss.png",
                     {"act": "L_act (CE)" if model.cfg.action_bins else "L_act (L1)", "look": "L_look (InfoNCE)",
                      "dis": "L_dis (SIGReg)",
                      "ground": "L_ground (L1, aux.)"},
                     f"{variant.label}: {name}")
    dist.barrier()
    return metrics


def run_pretrain_policy(cfg: TrainPolicyConfig, model_cfg: PolicyConfig, variant: str, resume: bool = False,
                        on_step: Callable[[int, dict], None] | None = None, progress: Progress | None = None,
                        device: str = "auto") -> dict:
    """Pretrain ``variant`` on the source collection; returns the metrics (also in
    ``<reports_dir>/<variant>/pretrain.json``). ``device``: auto | cpu | cuda; under
    torchrun, data-parallel (rank 0 writes the files and calls ``on_step``)."""
    return _run(cfg, model_cfg, variant, None, resume, on_step, progress, device)


def run_finetune(cfg: TrainPolicyConfig, model_cfg: PolicyConfig, variant: str, split: str,
                 resume: bool = False, on_step: Callable[[int, dict], None] | None = None,
                 progress: Progress | None = None, device: str = "auto", run: str | None = None) -> dict:
    """Tune ``variant`` on downstream ``split`` (``confounded`` or ``original``); see
    :func:`run_pretrain_policy` for ``device`` and DDP. ``finetune.per_split[split]`` applies first.
    ``run``: the folder under out_dir and reports_dir (default the variant's name), so one variant
    can be tuned from two starts (``dill_pretrained`` beside ``dill``)."""
    if isinstance(cfg, FinetuneConfig):
        cfg = cfg.for_split(split)
    return _run(cfg, model_cfg, variant, split, resume, on_step, progress, device, run)

