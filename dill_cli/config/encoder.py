"""The ``pretrain_encoder`` section and its ``model``, the Task-Domain Encoder's own config."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from dill_cli import names
from dill_cli.config.loader import ADDED_LATER, _check_loop, _require, added_later, params_section


@dataclass(frozen=True)
class EncoderConfig:
    """Architecture of the Task-Domain Encoder: the ``pretrain_encoder.model`` section, the
    config that ``dill_cli.models.encoders.build_encoder`` builds from, and what ``encoder.pt``
    records (``encoder_config``). Checked on construction (:meth:`validate`).

    Attributes:
        backbone: "conv" (small CNN from scratch, CPU) or "vjepa2" (frozen V-JEPA 2 + LoRA).
        d_z: D_z, the latent dimension of each branch (u = [z_task; z_dom] has 2 D_z).
        num_queries: R, learned queries of each pooling head.
        num_heads: attention heads of each pooling head.
        channels: conv backbone width C (tokens have 2 C channels).
        tubelet: conv backbone frames fused per tubelet.
        vjepa_model: hub id or local directory of the V-JEPA 2 checkpoint.
        vjepa_config: VJEPA2Config kwargs for a randomly initialised V-JEPA 2 (tests);
            overrides ``vjepa_model``.
        local_files_only: load V-JEPA 2 weights without network access.
        lora_rank, lora_alpha, lora_dropout: LoRA hyper-parameters of both adapters.
        lora_targets: encoder Linear layers adapted by LoRA.
    """

    backbone: str = "conv"
    d_z: int = 128
    num_queries: int = 4
    num_heads: int = 4
    channels: int = 32
    tubelet: int = 2
    vjepa_model: str = "facebook/vjepa2-vitl-fpc64-256"
    vjepa_config: dict[str, Any] | None = field(default=None, metadata=ADDED_LATER)
    local_files_only: bool = True
    lora_rank: int = 16
    lora_alpha: float = 32.0
    lora_dropout: float = field(default=0.0, metadata=ADDED_LATER)
    lora_targets: tuple[str, ...] = field(default=("query", "key", "value", "proj"), metadata=ADDED_LATER)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        backbones = names.ENCODER_BACKBONES
        _require(self.backbone in backbones, "pretrain_encoder.model.backbone", f"must be one of {backbones}")
        for name in ("d_z", "num_queries", "num_heads", "channels", "tubelet", "lora_rank"):
            _require(getattr(self, name) >= 1, f"pretrain_encoder.model.{name}", "must be >= 1")


@params_section("pretrain_encoder")
@dataclass
class PretrainEncoderConfig:
    seed: int = 0
    data_dir: str = "data"
    out_dir: str = "data/encoder"
    reports_dir: str = "reports/encoder"
    #: the entangled baseline encoder (``--objective entangled``, the entangled_la variant's target)
    entangled_out_dir: str = "data/encoder_entangled"
    entangled_reports_dir: str = "reports/encoder_entangled"
    steps: int = 300
    task_batch: int = 16  # items: 2 task pairs each
    domain_batch: int = 8  # items: 4 domain pairs each
    lr: float = 1e-3
    weight_decay: float = 0.05
    warmup_steps: int = 30
    tau: float = 0.1
    l_task: float = 1.0
    l_dom: float = 1.0
    l_dis: float = 0.5
    sigreg_directions: int = 128
    sigreg_sigma: float = 1.0
    checkpoint_every: int = 25
    threads: int = 2
    grad_clip: float = 0.0  # max global gradient norm (0: no clipping)
    ema: float = 0.0  # decay of the weights' moving average that encoder.pt holds (0: none, the last weights)
    #: L_dis's estimator of the dependence of z_task on z_dom: "sigreg" (the paper's SIGReg on [z_task; z_dom])
    #: or "cross_correlation" (beyond the paper: their batch cross-correlation, ``dill_cli.losses``)
    dis_estimator: str = field(default="sigreg", metadata=added_later(recorded_absent="sigreg"))
    #: L_task's positives: "clip" (the paper's: one clip under two domain conditions; its other windows
    #: are negatives) or, beyond the paper, every clip of the same "episode" or the same "task" in the batch
    task_positives: str = field(default="clip", metadata=added_later(recorded_absent="clip"))
    #: beyond the paper: weight of L_view, the within-task cross-correlation of E_task of the task pairs'
    #: anchors with their camera (``dill_cli.losses.view_offset``), which pays each source task's mean for
    #: being the same at every recorded camera (0: none; needs task_positives episode or task, its groups)
    l_view: float = field(default=0.0, metadata=ADDED_LATER)
    #: beyond the paper: weight of L_action, a linear read-out from E_task of every task-pair clip to the
    #: clip's own standardised actions (the common action, the robot's frame: no camera moves it); the
    #: read-out is a training head and is not in encoder.pt (0: none)
    l_action: float = field(default=0.0, metadata=ADDED_LATER)
    #: where to publish the trained encoder.pt with its provenance.json (``dill_cli.train.artifact``; "": not)
    artifact_dir: str = field(default="", metadata=ADDED_LATER)
    #: a published artifact's directory (encoder.pt + provenance.json): the stage installs that frozen
    #: encoder, checked against its provenance, instead of training one (the keys above are then unused);
    #: "": train (the entangled objective always trains)
    frozen: str = field(default="", metadata=ADDED_LATER)
    model: EncoderConfig = field(default_factory=EncoderConfig)

    def validate(self) -> None:
        self.model.validate()
        for key in ("steps", "task_batch", "domain_batch", "checkpoint_every", "threads"):
            _require(getattr(self, key) >= 1, f"pretrain_encoder.{key}", "must be >= 1")
        _require(self.task_batch >= 2 and self.domain_batch >= 1, "pretrain_encoder.task_batch",
                 "InfoNCE needs at least two pairs")
        _require(self.tau > 0, "pretrain_encoder.tau", "must be > 0")
        _require(self.lr > 0, "pretrain_encoder.lr", "must be > 0")
        _check_loop("pretrain_encoder", self.grad_clip, self.ema)
        _require(self.dis_estimator in names.DIS_ESTIMATORS, "pretrain_encoder.dis_estimator",
                 f"must be one of {', '.join(names.DIS_ESTIMATORS)}")
        _require(self.task_positives in names.TASK_POSITIVES, "pretrain_encoder.task_positives",
                 f"must be one of {', '.join(names.TASK_POSITIVES)}")
        _require(self.l_view >= 0, "pretrain_encoder.l_view", "must be >= 0")
        _require(self.l_action >= 0, "pretrain_encoder.l_action", "must be >= 0")
        _require(self.l_view == 0 or self.task_positives != "clip", "pretrain_encoder.l_view",
                 "needs pretrain_encoder.task_positives episode or task (its groups centre the latents)")
