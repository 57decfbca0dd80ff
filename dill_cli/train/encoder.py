"""``dill pretrain-encoder``: the Task-Domain Encoder trained with L_TDD (paper Eq. 6).

    L_TDD = l_task * InfoNCE(task pairs) + l_dom * InfoNCE(domain pairs)
          + l_dis * SIGReg([z_task; z_dom])

``dis_estimator="cross_correlation"`` (beyond the paper) replaces SIGReg by the batch
cross-correlation of z_task and z_dom, which measures their dependence directly (SIGReg's
random directions hardly see a code the two halves share; ``dill_cli.losses``).

``task_positives`` other than "clip" (beyond the paper) makes L_task multi-positive: every
clip of the pair's episode, or of its task, in the batch is a positive (:func:`~dill_cli.losses.info_nce`'s
groups), so the task latent is no longer rewarded for telling the moments of one episode apart.

``l_action`` > 0 (beyond the paper) adds L_action: a linear read-out (a training head, not in
``encoder.pt``) from E_task of every task-pair clip to that clip's standardised actions, so the
task latent carries the motion in the robot's frame, which no camera moves.

``objective="entangled"`` trains the *entangled* baseline encoder instead (the target of
the ``entangled_la`` variant, our from-scratch stand-in for the paper's mean-pooled
V-JEPA 2 features): the task branch alone, with a plain time-contrastive InfoNCE between
the two *untransformed* windows of each task item (same episode and camera). Negatives
from other episodes and cameras make it keep whatever tells clips apart, the view and
scene appearance included; nothing asks it to drop them.

The steps run in the shared loop (:func:`dill_cli.train.loop.train`: optimiser, resume,
checkpoints, DDP, timing); this module supplies the batch and the losses. Every step is a
pure function of (params, step): batches come from :func:`~dill_cli.transforms.pairs.batch_indices`
and SIGReg's directions from the step's generator
(:func:`~dill_cli.train.loop.step_generator`), so a run resumed from its last checkpoint
continues exactly as the uninterrupted run would have.

Under ``torchrun`` the step is data-parallel (:mod:`dill_cli.train.distributed`): each rank
materialises its contiguous slice of the step's global batch and runs the encoder passes
on it (:class:`_Objective`, wrapped in DDP); the losses are computed on the latents gathered
from every rank, so every term equals the single-process value on the global batch.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from dill_cli.checkpoints import ENCODER_KIND, load_checkpoint, save_checkpoint
from dill_cli.config import EncoderConfig, PretrainEncoderConfig
from dill_cli.errors import ConfigError, DataError
from dill_cli.losses import dis_loss, info_nce, view_offset
from dill_cli.models.encoders import TaskDomainEncoder, build_encoder
from dill_cli.train.distributed import Dist, distributed
from dill_cli.train.loop import Step, recorded_config, train
from dill_cli.train.plots import plot_history

ENCODER_FILE, LAST_FILE = "encoder.pt", "last.pt"


def _checkpoint_encoder_config(d: dict) -> EncoderConfig:
    """The architecture an ``encoder.pt`` recorded (keys it lacks take their defaults)."""
    d = dict(d)
    if d.get("lora_targets") is not None:
        d["lora_targets"] = tuple(d["lora_targets"])
    return EncoderConfig(**d)


def load_encoder(path: str | Path) -> tuple[TaskDomainEncoder, dict]:
    """The trained encoder (eval mode) and its checkpoint metadata from ``encoder.pt``."""
    ck = load_checkpoint(path, expect=ENCODER_KIND)  # verified, and of the encoder kind
    try:
        model = build_encoder(_checkpoint_encoder_config(ck["encoder_config"]))
        model.load_state_dict(ck["model"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise DataError(f"{path}: damaged encoder checkpoint ({type(e).__name__}: "
                        f"{str(e).splitlines()[0][:120]})") from None
    model.eval()
    return model, ck


def tdd_embeddings(model: TaskDomainEncoder, task: torch.Tensor, domain: torch.Tensor,
                   action_head: torch.nn.Module | None = None) -> dict[str, torch.Tensor]:
    """The encoder passes of one L_TDD step (the half of :func:`tdd_loss` that DDP wraps).

    ``task``: (2B, 2, T, 3, H, W) task-positive pairs; ``domain``: (4B, 2, ...) domain pairs.
    Returns ``zt`` (2B, 2, D), ``zd`` (4B, 2, D), and the other branch on the anchors:
    ``dom_of_task`` = E_dom(task anchors), ``task_of_dom`` = E_task(domain anchors); with
    ``action_head`` (``l_action`` > 0) also ``action`` = its read-out of ``zt`` (2B, 2, A).
    """
    emb = {"zt": model.encode_task(task.flatten(0, 1)).unflatten(0, (len(task), 2)),
           "zd": model.encode_domain(domain.flatten(0, 1)).unflatten(0, (len(domain), 2)),
           "dom_of_task": model.encode_domain(task[:, 0]),
           "task_of_dom": model.encode_task(domain[:, 0])}
    if action_head is not None:
        emb["action"] = action_head(emb["zt"])
    return emb


def _same(x: torch.Tensor) -> torch.Tensor:
    return x


def tdd_terms(emb: dict[str, torch.Tensor], cfg: PretrainEncoderConfig, generator: torch.Generator,
              gather: Callable[[torch.Tensor], torch.Tensor] = _same,
              task_groups: torch.Tensor | None = None,
              task_cameras: torch.Tensor | None = None,
              task_actions: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """The three terms of L_TDD and their weighted sum, in float32, from :func:`tdd_embeddings`.

    ``gather`` (DDP: :meth:`~dill_cli.train.distributed.Dist.gather`) concatenates every
    rank's rows, so that InfoNCE's negatives and SIGReg's statistics are the global batch's.
    L_dis sees u = [z_task; z_dom] of the same clips: the anchors of both kinds of pair.
    ``task_groups`` (the global batch's pair labels, ``task_positives`` other than "clip")
    makes every pair of one group a positive of L_task; with ``task_cameras`` (the anchors' camera
    indices, ``l_view`` > 0) the sum also holds ``l_view`` times L_view of the anchors, and with
    ``task_actions`` (the global batch's (2B, A) clip targets, ``l_action`` > 0) ``l_action`` times
    L_action, the mean squared error of ``emb["action"]`` at both clips of every pair.
    """
    zt, zd = gather(emb["zt"].float()), gather(emb["zd"].float())
    l_task = info_nce(zt[:, 0], zt[:, 1], cfg.tau, task_groups)
    l_dom = info_nce(zd[:, 0], zd[:, 1], cfg.tau)
    # the other branch on the anchors, so that every u_i pairs two latents of one clip
    u = torch.cat([torch.cat([zt[:, 0], gather(emb["dom_of_task"].float())], 1),
                   torch.cat([gather(emb["task_of_dom"].float()), zd[:, 0]], 1)], 0)
    l_dis = dis_loss(u[:, :zt.shape[-1]], u[:, zt.shape[-1]:], cfg.dis_estimator,
                     num_directions=cfg.sigreg_directions, sigma=cfg.sigreg_sigma, generator=generator)
    total = cfg.l_task * l_task + cfg.l_dom * l_dom + cfg.l_dis * l_dis
    terms = {"task": l_task, "dom": l_dom, "dis": l_dis}
    if cfg.l_view > 0:
        terms["view"] = view_offset(zt[:, 0], task_groups, task_cameras)
        total = total + cfg.l_view * terms["view"]
    if cfg.l_action > 0:
        pred = gather(emb["action"].float())
        terms["action"] = torch.nn.functional.mse_loss(pred, task_actions[:, None].expand_as(pred).to(pred))
        total = total + cfg.l_action * terms["action"]
    return {"loss": total, **terms}


def tdd_loss(model: TaskDomainEncoder, task: torch.Tensor, domain: torch.Tensor, cfg: PretrainEncoderConfig,
             generator: torch.Generator) -> dict[str, torch.Tensor]:
    """The three terms of L_TDD and their weighted sum on one collated batch (one process).

    ``task``: (2B, 2, T, 3, H, W) task-positive pairs; ``domain``: (4B, 2, ...) domain pairs.
    """
    return tdd_terms(tdd_embeddings(model, task, domain), cfg, generator)


def _open_data(cfg: PretrainEncoderConfig):
    """Manifest, frame bank and texture pool of ``dill augment``'s outputs."""
    from dill_cli.data.pairs import FrameBank, Manifest, PairDataset
    from dill_cli.data.store import EpisodeStore
    from dill_cli.transforms.textures import TexturePool

    data = Path(cfg.data_dir)
    manifest = Manifest.load(data / "pairs.npz")
    pool = TexturePool.load(data / "textures.npz")
    stores = [EpisodeStore(data / "source.h5")]
    if (data / "source_views.h5").exists():
        stores.append(EpisodeStore(data / "source_views.h5"))
    try:
        bank = FrameBank(stores, manifest.meta["episodes"])
    finally:
        for s in stores:
            s.close()
    return PairDataset(manifest, bank, pool, int(manifest.meta.get("max_parts", 2)))


OBJECTIVES = ("tdd", "entangled")


def entangled_embeddings(model: TaskDomainEncoder, pairs: torch.Tensor) -> dict[str, torch.Tensor]:
    """Task-branch latents (B, 2, D) of untransformed window pairs (B, 2, T, 3, H, W)."""
    return {"z": model.encode_task(pairs.flatten(0, 1)).unflatten(0, (len(pairs), 2))}


def entangled_terms(emb: dict[str, torch.Tensor], cfg: PretrainEncoderConfig,
                    gather: Callable[[torch.Tensor], torch.Tensor] = _same) -> dict[str, torch.Tensor]:
    """Time-contrastive InfoNCE (float32) of :func:`entangled_embeddings`, over the global batch."""
    z = gather(emb["z"].float())
    l_task = info_nce(z[:, 0], z[:, 1], cfg.tau)
    return {"loss": l_task, "task": l_task}


def entangled_loss(model: TaskDomainEncoder, pairs: torch.Tensor, cfg: PretrainEncoderConfig) -> dict[str, torch.Tensor]:
    """Time-contrastive InfoNCE of the task branch on untransformed window pairs (B, 2, T, 3, H, W)."""
    return entangled_terms(entangled_embeddings(model, pairs), cfg)


class _Objective(torch.nn.Module):
    """One step's encoder passes as a single module call: DDP hooks ``forward``, so the
    passes of ``encode_task`` / ``encode_domain`` must run inside it to be synchronised."""

    def __init__(self, model: TaskDomainEncoder, objective: str, action_head: torch.nn.Module | None = None):
        super().__init__()
        self.model, self.objective, self.action_head = model, objective, action_head

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        if self.objective == "entangled":
            return entangled_embeddings(self.model, batch["pairs"])
        return tdd_embeddings(self.model, batch["task"], batch["domain"], self.action_head)


def _global_batches(cfg: PretrainEncoderConfig, objective: str) -> dict[str, int]:
    """Items per step of each kind (summed over the ranks), keyed by their parameter."""
    if objective == "entangled":
        return {"pretrain_encoder.task_batch": 2 * cfg.task_batch}
    return {"pretrain_encoder.task_batch": cfg.task_batch, "pretrain_encoder.domain_batch": cfg.domain_batch}


def _batch(ds, step: int, cfg: PretrainEncoderConfig, objective: str = "tdd",
           shard: Callable[[np.ndarray], np.ndarray] | None = None) -> dict:
    """The pairs of training step ``step``; with ``shard`` (DDP), only this rank's slice of
    the global batch is materialised."""
    from dill_cli.transforms.pairs import batch_indices, stack_pairs

    shard = shard or (lambda idx: idx)
    # the entangled encoder sees as many clips per step as L_TDD's task pairs do
    every = batch_indices(len(ds), cfg.task_batch * (2 if objective == "entangled" else 1), step, cfg.seed)
    ti = shard(every)
    if objective == "entangled":
        return {"pairs": torch.from_numpy(np.ascontiguousarray(
            np.stack([ds.window_pair(int(i)) for i in ti]).transpose(0, 1, 2, 5, 3, 4)))}
    di = shard(batch_indices(ds.num_domain_items, cfg.domain_batch, step, cfg.seed + 1))
    batch = {"task": stack_pairs([ds.task_item(int(i)) for i in ti]),
             "domain": stack_pairs([ds.domain_item(int(i)) for i in di])}
    if cfg.task_positives != "clip":  # the labels of the *global* batch's pairs, in the gathered order
        batch["task_groups"] = torch.from_numpy(np.repeat([ds.task_group(int(i), cfg.task_positives) for i in every], 2))
    if cfg.l_view > 0:  # the anchors' cameras, in the same order
        batch["task_cameras"] = torch.from_numpy(np.repeat([ds.task_camera(int(i)) for i in every], 2))
    if cfg.l_action > 0:  # (2B, A): item i's window w is row 2i + w, as stack_pairs orders the pairs
        batch["task_actions"] = torch.from_numpy(np.concatenate([ds.task_actions(int(i)) for i in every]))
    return batch


def output_dirs(cfg: PretrainEncoderConfig, objective: str = "tdd") -> tuple[Path, Path]:
    """(checkpoint dir, reports dir) of ``objective``'s encoder."""
    if objective not in OBJECTIVES:
        raise ConfigError(f"unknown encoder objective '{objective}' (known: {', '.join(OBJECTIVES)})")
    if objective == "entangled":
        return Path(cfg.entangled_out_dir), Path(cfg.entangled_reports_dir)
    return Path(cfg.out_dir), Path(cfg.reports_dir)


def run_pretrain_encoder(cfg: PretrainEncoderConfig, resume: bool = False,
                         on_step: Callable[[int, dict], None] | None = None, objective: str = "tdd",
                         device: str = "auto") -> dict:
    """Train, checkpointing atomically every ``checkpoint_every`` steps; returns the metrics.

    ``objective``: "tdd" (the Task-Domain Encoder, L_TDD) or "entangled" (the baseline
    encoder, see the module docstring). ``device``: auto | cpu | cuda. Under torchrun the
    run is data-parallel (:mod:`dill_cli.train.distributed`): the same losses as one
    process on the same global batch; rank 0 alone writes files and calls ``on_step``."""
    output_dirs(cfg, objective)  # an unknown objective fails before anything starts
    with distributed(device) as dist:
        return _train(cfg, resume, on_step, objective, dist)


def _train(cfg: PretrainEncoderConfig, resume: bool, on_step: Callable[[int, dict], None] | None, objective: str,
           dist: Dist) -> dict:
    from dill_cli.atomic import write_text_atomic

    out, reports = output_dirs(cfg, objective)
    for key, size in _global_batches(cfg, objective).items():
        dist.check_divisible(size, key)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    ds = _open_data(cfg)
    model = build_encoder(cfg.model).to(dist.device)
    # L_action's read-out: trained beside the encoder, left out of encoder.pt (the probe reads E_task itself)
    head = (torch.nn.Linear(cfg.model.d_z, ds.action_dim).to(dist.device)
            if cfg.l_action > 0 and objective == "tdd" else None)

    def losses(emb: dict[str, torch.Tensor], batch: dict, gen: torch.Generator) -> dict[str, torch.Tensor]:
        # on the global batch (gathered; see Dist.gather for the gradients)
        if objective == "entangled":
            return entangled_terms(emb, cfg, dist.gather)
        return tdd_terms(emb, cfg, gen, dist.gather, batch.get("task_groups"), batch.get("task_cameras"),
                         batch.get("task_actions"))

    # the entangled objective never runs the domain branch: DDP must not wait for its gradients
    step = Step(lambda i: _batch(ds, i, cfg, objective, dist.shard), _Objective(model, objective, head), losses,
                find_unused_parameters=objective == "entangled")
    identity = {"config": recorded_config(cfg), "objective": objective}
    # checkpoints from before the entangled objective hold no "objective": they are L_TDD runs
    # the loop optimises (and checkpoints) the head with the encoder; encoder.pt below holds the encoder alone
    trained = model if head is None else torch.nn.ModuleDict({"encoder": model, "action_head": head})
    run = train(cfg, dist, trained, step, out / LAST_FILE, identity, resume, on_step, legacy={"objective": "tdd"})

    clips = cfg.task_batch * 4 + (0 if objective == "entangled" else cfg.domain_batch * 8)
    metrics = {
        "objective": objective, "steps": cfg.steps, "resumed_from": run.start, "final": run.final, "first": run.first,
        "clips_per_step": clips, "seconds_per_step": run.seconds_per_step, "data_share": run.data_share,
        "clips_per_s": clips * run.done / max(run.train_seconds, 1e-9),
        "world_size": dist.world_size, "device": dist.device.type,
    }
    if dist.is_main:
        save_checkpoint(out / ENCODER_FILE, {"kind": ENCODER_KIND, "model": model.state_dict(),
                                             "encoder_config": dataclasses.asdict(cfg.model),
                                             "config": identity["config"], "metrics": metrics, "objective": objective,
                                             # the clip geometry the encoder was trained on: policy targets match it
                                             "chunk_len": ds.T, "frame_stride": ds.stride})
        write_text_atomic(reports / "metrics.json", json.dumps(metrics, indent=2) + "\n")
        write_text_atomic(reports / "history.json", json.dumps(run.history) + "\n")
        plot_history(run.history, reports / "loss.png",
                     {"task": "L_task (InfoNCE)", "dom": "L_dom (InfoNCE)", "dis": "L_dis (SIGReg)",
                      "view": "L_view", "action": "L_action (MSE)"})
    dist.barrier()
    return metrics
