"""Backbones, attention-pooling heads and the task/domain encoders (the policy joins later)."""

from dill_cli.models.backbones import ConvVideoBackbone
from dill_cli.models.encoders import EncoderConfig, TaskDomainEncoder, VideoEncoder, build_encoder
from dill_cli.models.pooling import AttentionPooling

__all__ = [
    "AttentionPooling",
    "ConvVideoBackbone",
    "EncoderConfig",
    "TaskDomainEncoder",
    "VideoEncoder",
    "build_encoder",
]
