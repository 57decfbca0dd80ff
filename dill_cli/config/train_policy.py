"""The policy training sections, ``pretrain_policy`` and ``finetune``, and :class:`LossWeights`: the
weights and hyper-parameters of L_policy, defined here once, that both sections hold and that
``dill_cli.models.policy.policy_loss`` takes."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from dill_cli import names
from dill_cli.config.loader import (ADDED_LATER, _build, _check_loop, _require, added_later, check_transform_types,
                                    mark_overridden, overridden, params_section, to_dict)


@dataclass
class LossWeights:
    """The weights and hyper-parameters of L_policy's terms (paper Eq. 8-10; a term with weight 0 is
    not computed): ``dill_cli.models.policy.policy_loss`` takes them, and the policy training sections
    (:class:`TrainPolicyConfig`) hold them as their keys of the same names. The defaults are
    params.yaml's values.

    Attributes:
        l_act, l_look, l_dis: weights of the L1 action, lookahead InfoNCE and L_dis terms.
        tau: InfoNCE temperature tau_look.
        sigreg_directions, sigreg_sigma: SIGReg's M random directions (resampled every step) and sigma.
        l_ground: weight of the small backbone's grounding auxiliary: keypoints -> objects' image
            positions (0: off).
        dis_estimator: L_dis's estimator of the dependence of z_curr on sg(E_dom(o+)): "sigreg" (the
            paper's SIGReg on [z_curr; z_dom]) or "cross_correlation" (beyond the paper: their batch
            cross-correlation, direct; ``dill_cli.losses``).
    """

    l_act: float = 1.0
    l_look: float = 0.5
    l_dis: float = 0.5
    tau: float = 0.1
    sigreg_directions: int = 64
    sigreg_sigma: float = 1.0
    l_ground: float = 0.0
    #: a key the sections gained later: the runs recorded before it used sigreg (their checkpoints still resume)
    dis_estimator: str = field(default="cross_correlation", metadata=added_later(recorded_absent="sigreg"))

    @classmethod
    def of(cls, cfg: LossWeights) -> LossWeights:
        """The weights alone of a training config section (``pretrain_policy`` / ``finetune``)."""
        return LossWeights(**{f.name: getattr(cfg, f.name) for f in fields(LossWeights)})


@dataclass
class _PolicyTrainingHead:
    """The leading fields of a policy training stage (see :class:`TrainPolicyConfig`)."""

    seed: int = 0
    data_dir: str = "data"
    encoder: str = "data/encoder/encoder.pt"  # the frozen Task-Domain Encoder (targets only)
    entangled_encoder: str = "data/encoder_entangled/encoder.pt"  # entangled_la's target encoder
    out_dir: str = "data/policy"  # checkpoints: <out_dir>/<variant>/<stage or split>/policy.pt
    reports_dir: str = "reports/policy"
    init: str = "pretrain"  # finetune only: "pretrain" (the variant's source-pretrained policy) or "scratch"
    steps: int = 400
    batch: int = 64
    lr: float = 3e-4
    weight_decay: float = 0.01
    warmup_steps: int = 40


@dataclass
class _PolicyTrainingLosses(LossWeights, _PolicyTrainingHead):
    """The head, then the loss weights (:class:`LossWeights`' fields, in its order)."""


@dataclass
class _SourceAugmentation(_PolicyTrainingLosses):
    """Source augmentation (SA) of the ``base_sa`` and DILL variants: pretraining only, since
    only the multi-view source collection is augmented (a finetune split never is)."""

    sa_conditions: int = 3  # augmented versions per sample (plus the plain one)
    sa_max_parts: int = 2
    sa_transforms: list[str] | None = None  # null: every transform type


@dataclass
class _PolicyTrainingTail:
    """The trailing fields of a policy training stage (see :class:`TrainPolicyConfig`)."""

    replan_every: int = 4  # actions of each predicted chunk executed before re-planning (inference)
    shift: int = 0  # random-shift augmentation of o_t, in pixels (0: off)
    ground_target: str = "instructed"  # "instructed": keypoint 0 -> the instructed object; "objects": keypoint j -> object j
    checkpoint_every: int = 50
    threads: int = 2
    grad_clip: float = 0.0  # max global gradient norm (0: no clipping)
    ema: float = 0.0  # decay of the weights' moving average that policy.pt holds (0: none, the last weights)


# The fields come in pieces so that pretrain_policy keeps its SA fields after the loss weights: dataclass
# fields follow the reversed MRO, which is head, loss weights, tail for finetune and (since the SA piece
# derives from the head and the weights) head, loss weights, SA, tail for pretrain_policy. (Before the
# weights were one class, l_ground and dis_estimator came in the tail; nothing reads the keys' order.)
@dataclass
class TrainPolicyConfig(_PolicyTrainingTail, _PolicyTrainingLosses):
    """One policy training stage: ``pretrain_policy`` (source collection) or ``finetune``
    (a downstream split of the suite). The variant is chosen per run (``--variant``)."""

    def _validate(self, section: str) -> None:
        for key in ("steps", "batch", "checkpoint_every", "threads", "replan_every"):
            _require(getattr(self, key) >= 1, f"{section}.{key}", "must be >= 1")
        _require(self.shift >= 0, f"{section}.shift", "must be >= 0")
        _require(self.dis_estimator in names.DIS_ESTIMATORS, f"{section}.dis_estimator",
                 f"must be one of {', '.join(names.DIS_ESTIMATORS)}")
        _require(self.ground_target in ("objects", "instructed"), f"{section}.ground_target",
                 "must be 'objects' or 'instructed'")
        _require(self.batch >= 2, f"{section}.batch", "InfoNCE needs at least two samples")
        _require(self.lr > 0 and self.tau > 0, f"{section}.lr", "lr and tau must be > 0")
        _require(min(self.l_act, self.l_look, self.l_dis, self.l_ground) >= 0, f"{section}.l_act", "loss weights must be >= 0")
        _require(self.init in ("pretrain", "scratch"), f"{section}.init", "must be 'pretrain' or 'scratch'")
        _check_loop(section, self.grad_clip, self.ema)


@params_section("pretrain_policy")
@dataclass
class PretrainPolicyConfig(TrainPolicyConfig, _SourceAugmentation):
    """``pretrain_policy``: the shared fields plus source augmentation (``sa_*``)."""

    def validate(self) -> None:
        self._validate("pretrain_policy")
        for key in ("sa_conditions", "sa_max_parts"):
            _require(getattr(self, key) >= 1, f"pretrain_policy.{key}", "must be >= 1")
        if self.sa_transforms is not None:
            check_transform_types(self.sa_transforms)


@params_section("finetune")
@dataclass
class FinetuneConfig(TrainPolicyConfig):
    """``finetune``: the shared fields (no source augmentation: a downstream split is never augmented),
    and ``per_split``: keys of this section that one split sets otherwise, ``{split: {key: value}}``
    (the robustness pair tunes from its pretraining, the shortcut study from scratch)."""

    per_split: dict[str, dict] = field(default_factory=dict, metadata=ADDED_LATER)
    #: where ``init: pretrain`` finds the pretrained policies (``<start_dir>/<variant>/pretrain/policy.pt``);
    #: null: ``out_dir``. The seed runs (``*-seeds``) tune under their own out_dir from the one run's start
    start_dir: str | None = field(default=None, metadata=ADDED_LATER)

    def validate(self) -> None:
        self._validate("finetune")
        for split, over in self.per_split.items():
            _require(split in names.SPLITS, f"finetune.per_split.{split}",
                     f"is not a split (known: {', '.join(names.SPLITS)})")
            _require(isinstance(over, dict) and "per_split" not in over, f"finetune.per_split.{split}",
                     "must be a mapping of finetune keys (other than per_split) to values")
            self.for_split(split)

    def for_split(self, split: str) -> "FinetuneConfig":
        """The config that tunes on ``split``: this section with ``per_split[split]`` applied (checked
        as the section is), and no ``per_split`` left. A key that ``--set`` gave (``--set finetune.steps=10``,
        :func:`dill_cli.config.overridden`) wins over the file's ``per_split[split]`` value of it; a
        ``per_split`` value that ``--set`` gave itself (``--set finetune.per_split.original.steps=5``) applies."""
        explicit = overridden(self)

        def applies(key: str) -> bool:
            given = ("per_split", f"per_split.{split}", f"per_split.{split}.{key}")
            return key not in explicit or any(k in explicit for k in given)

        over = {k: v for k, v in (self.per_split.get(split) or {}).items() if applies(k)}
        data = {**{k: v for k, v in to_dict(self).items() if k != "per_split"}, **over}
        cfg = _build(FinetuneConfig, data, f"finetune.per_split.{split}")
        mark_overridden(cfg, {k for k in explicit if k.split(".")[0] != "per_split"})
        cfg.validate()
        return cfg
