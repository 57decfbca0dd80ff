"""The ``study`` section: what the DVC pipeline trains and evaluates."""

from __future__ import annotations

from dataclasses import dataclass, field

from dill_cli.config.loader import _require, check_variant, params_section


@params_section("study")
@dataclass
class StudyConfig:
    """What the DVC pipeline runs: the variants trained (and evaluated) by ``dvc repro``."""

    variants: list[str] = field(default_factory=lambda: ["base", "base_sa", "entangled_la", "dill_wo_ch",
                                                         "dill_wo_la", "dill", "dill_current"])
    #: the variants also tuned on the original split and evaluated for visual robustness
    robustness_variants: list[str] = field(default_factory=lambda: ["base", "base_sa", "dill"])
    #: the variants whose final latent (confounded-split policy) ``dill probe --repr final`` diagnoses
    probe_variants: list[str] = field(default_factory=lambda: ["base", "dill"])
    #: the variants tuned on the colour-view split and evaluated on its protocol (paper Table tab:real_world_main)
    colour_view_variants: list[str] = field(default_factory=lambda: ["base", "dill", "dill_current"])
    #: the variants DVC's pretrain-policy stage trains; null: every variant of the lists above. When given it
    #: must cover them (each tuning stage starts from the variant's pretrained policy)
    pretrain_variants: list[str] | None = None
    #: training seeds of the headline comparison: each variant of ``seed_variants`` is tuned on the
    #: confounded split and evaluated on the shortcut protocol once per seed (finetune.seed, from the one
    #: run's pretrained policy when finetune.init is pretrain; DVC stages *-seeds), besides the one run
    #: every variant gets, which the report counts as the seed it records (finetune.seed, 0 by default):
    #: seeds [1, 2] make three seeds of the comparison
    seeds: list[int] = field(default_factory=lambda: [1, 2])
    #: the variants also run as the paper's pipeline (rows ``<variant>_pretrained``): tuned on the confounded
    #: split from their pretrained policy (finetune.init pretrain, the source collection with the variant's
    #: augmentation) rather than as finetune.init says, over finetune.seed and every seed of ``seeds``
    pipeline_variants: list[str] = field(default_factory=list)
    #: the variants run once per seed of ``seeds`` (a subset of ``variants``)
    seed_variants: list[str] = field(default_factory=lambda: ["base", "dill"])

    def validate(self) -> None:
        for v in self.variants + self.robustness_variants + self.probe_variants + self.colour_view_variants:
            check_variant(v)
        for v in self.seed_variants + self.pipeline_variants:
            check_variant(v)
        _require(len(set(self.pipeline_variants)) == len(self.pipeline_variants), "study.pipeline_variants",
                 "lists a variant twice")
        outside = [v for v in self.seed_variants if v not in self.variants]
        _require(not outside, "study.seed_variants", f"must be among study.variants (not: {', '.join(outside)})")
        _require(len(set(self.seed_variants)) == len(self.seed_variants), "study.seed_variants", "lists a variant twice")
        _require(bool(self.seeds) and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in self.seeds),
                 "study.seeds", "must be a non-empty list of integers >= 0")
        _require(len(set(self.seeds)) == len(self.seeds), "study.seeds", "lists a seed twice")
        if self.pretrain_variants is not None:
            for v in self.pretrain_variants:
                check_variant(v)
            missing = [v for v in self.tuned_variants() if v not in self.pretrain_variants]
            _require(not missing, "study.pretrain_variants",
                     f"must include every tuned variant (missing: {', '.join(missing)})")
            _require(len(set(self.pretrain_variants)) == len(self.pretrain_variants), "study.pretrain_variants",
                     "lists a variant twice")

    def tuned_variants(self) -> list[str]:
        """Every variant some tuning stage needs, in first-listed order."""
        out: list[str] = []
        for v in (self.variants + self.robustness_variants + self.probe_variants + self.colour_view_variants
                  + self.pipeline_variants):
            if v not in out:
                out.append(v)
        return out

    def pretrained_variants(self) -> list[str]:
        """``pretrain_variants``, or (null) :meth:`tuned_variants`."""
        return list(self.pretrain_variants) if self.pretrain_variants is not None else self.tuned_variants()
