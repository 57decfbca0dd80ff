"""Task and domain encoders (paper Sec. 3.2, Appendix A.4).

``E_task`` and ``E_dom`` are two separate video encoders, each a video backbone followed by
its own multi-query attention pooling head. Backbone per branch:

* ``conv`` (CPU default, trained from scratch): two separate ``ConvVideoBackbone``s, no
  shared trunk. The paper's branches share only a *frozen* V-JEPA 2 and differ by their
  LoRA adapters; with a from-scratch trunk, sharing it would make every trunk weight
  trainable by both objectives, i.e. no branch-specific backbone at all, so the faithful
  analogue is two independent small backbones.
* ``vjepa2`` (paper scale): one frozen V-JEPA 2 encoder with a ``task`` and a ``domain``
  LoRA adapter (``dill_cli.models.vjepa``).

The architecture is :class:`dill_cli.config.EncoderConfig` (re-exported here): the
``pretrain_encoder.model`` section of ``params.yaml`` itself.
"""

from __future__ import annotations

from torch import Tensor, nn

from dill_cli.config import EncoderConfig  # the pretrain_encoder.model section, checked on construction
from dill_cli.models.backbones import ConvVideoBackbone
from dill_cli.models.pooling import AttentionPooling
from dill_cli.names import ENCODER_BACKBONES as BACKBONES  # the list lives in the leaf module dill_cli.config validates with

__all__ = ["EncoderConfig", "VideoEncoder", "TaskDomainEncoder", "build_encoder", "BACKBONES"]


class VideoEncoder(nn.Module):
    """E(x) = Head(backbone(x)): clips (B, T, 3, H, W) -> z (B, D_z).

    ``backbone`` maps clips to tokens (B, N, C) and has an ``out_dim`` attribute (C);
    ``pooling`` maps tokens to z.
    """

    def __init__(self, backbone: nn.Module, pooling: AttentionPooling) -> None:
        super().__init__()
        self.backbone = backbone
        self.pooling = pooling

    @property
    def d_z(self) -> int:
        """The latent dimension."""
        return self.pooling.out_dim

    def forward(self, clips: Tensor) -> Tensor:
        """clips (B, T, 3, H, W), uint8 or float in [0, 1] -> z (B, D_z)."""
        return self.pooling(self.backbone(clips))


class TaskDomainEncoder(nn.Module):
    """The two branches E_task and E_dom (separate parameters, see module docstring)."""

    def __init__(self, task: VideoEncoder, domain: VideoEncoder) -> None:
        super().__init__()
        self.task = task
        self.domain = domain

    def encode_task(self, clips: Tensor) -> Tensor:
        """z_task = E_task(clips), (B, D_z)."""
        return self.task(clips)

    def encode_domain(self, clips: Tensor) -> Tensor:
        """z_dom = E_dom(clips), (B, D_z)."""
        return self.domain(clips)

    def forward(self, clips: Tensor) -> tuple[Tensor, Tensor]:
        """clips (B, T, 3, H, W) -> (z_task, z_dom), each (B, D_z)."""
        return self.encode_task(clips), self.encode_domain(clips)


def _head(in_dim: int, cfg: EncoderConfig) -> AttentionPooling:
    return AttentionPooling(in_dim, cfg.num_queries, cfg.d_z, num_heads=cfg.num_heads)


def build_encoder(cfg: EncoderConfig) -> TaskDomainEncoder:
    """Build the Task-Domain Encoder described by ``cfg`` (parameters from torch's RNG:
    seed it first for a reproducible initialisation)."""
    if cfg.backbone == "conv":
        branches = []
        for _ in ("task", "domain"):
            bb = ConvVideoBackbone(cfg.channels, cfg.tubelet)
            branches.append(VideoEncoder(bb, _head(bb.out_dim, cfg)))
        return TaskDomainEncoder(*branches)
    from dill_cli.models.vjepa import VJEPA2Branch, VJEPA2LoRA  # optional extra

    shared = VJEPA2LoRA(
        model=cfg.vjepa_model,
        config=cfg.vjepa_config,
        adapters=("task", "domain"),
        lora_rank=cfg.lora_rank,
        lora_alpha=cfg.lora_alpha,
        lora_dropout=cfg.lora_dropout,
        lora_targets=cfg.lora_targets,
        local_files_only=cfg.local_files_only,
    )
    task_bb, dom_bb = VJEPA2Branch(shared, "task"), VJEPA2Branch(shared, "domain")
    return TaskDomainEncoder(
        VideoEncoder(task_bb, _head(task_bb.out_dim, cfg)),
        VideoEncoder(dom_bb, _head(dom_bb.out_dim, cfg)),
    )
