"""Typed configuration for every ``params.yaml`` section, with strict validation.

``params.yaml`` is the single source of hyper-parameters; the profiles in ``configs/`` are overlays
of it (``base: ../params.yaml`` on their first key, then only their differences). A stage reads its
section with :func:`load_section`: the file is read with its overlays resolved, ``--set a.b.c=value``
overrides are applied, and the result is checked against the section's dataclass (unknown keys and
values of the wrong type raise :class:`~dill_cli.errors.ConfigError` naming the key).

The package: :mod:`~dill_cli.config.loader` reads, merges, overrides and builds (it knows no section);
one module per stage holds that stage's section dataclasses and their checks (``collect``,
``augment``, ``encoder`` (pretrain_encoder), ``probe``, ``evaluate``, ``policy``, ``train_policy``
(pretrain_policy, finetune and :class:`LossWeights`, the weights of L_policy that
``dill_cli.models.policy`` takes), ``study``, ``report``). Every name is re-exported here:
``from dill_cli.config import X``. Like the module it replaced, the package imports only the
bottom modules ``dill_cli.names`` and ``dill_cli.errors``.

The two model sections, ``pretrain_encoder.model`` (:class:`EncoderConfig`) and ``policy``
(:class:`PolicyConfig`), are the very configs that ``dill_cli.models`` builds from and that
checkpoints record: frozen, and checked on construction, wherever they come from (params,
a checkpoint, code).
"""

from __future__ import annotations

# the loader first; then the sections, imported in the params.yaml order that SECTIONS keeps (each module
# registers its section when imported)
from dill_cli.config.loader import (ADDED_LATER, AGREEING_KEYS, BASE_KEY, SECTIONS, added_later, apply_overrides,
                                    check_agreement, check_transform_types, check_variant, load_section,
                                    mark_overridden, merge_params, overridden, params_section, read_params,
                                    recorded_dict, to_dict)
from dill_cli.config.collect import (CollectConfig, ColourViewSplitConfig, ConfoundedSplitConfig, OriginalSplitConfig,
                                     SourceCollectConfig, SuiteProbeSplitConfig)
from dill_cli.config.augment import AugmentConfig, PairsConfig, TextureConfig, ViewsConfig
from dill_cli.config.encoder import EncoderConfig, PretrainEncoderConfig
from dill_cli.config.probe import FinalProbeConfig, ProbeConfig, SuiteProbeConfig
from dill_cli.config.evaluate import (BackgroundShiftConfig, CameraShiftConfig, ColourViewEvalConfig, EvalStepsConfig,
                                      EvaluateConfig, ExternalPolicyConfig, LightShiftConfig, NoiseShiftConfig,
                                      RobustnessEvalConfig, ShortcutEvalConfig)
from dill_cli.config.policy import PolicyConfig
from dill_cli.config.train_policy import FinetuneConfig, LossWeights, PretrainPolicyConfig, TrainPolicyConfig
from dill_cli.config.study import StudyConfig
from dill_cli.config.report import ReportConfig

__all__ = [
    # the loader
    "ADDED_LATER", "AGREEING_KEYS", "BASE_KEY", "SECTIONS", "added_later", "apply_overrides", "check_agreement",
    "check_transform_types", "check_variant", "load_section", "mark_overridden", "merge_params", "overridden",
    "params_section", "read_params", "recorded_dict", "to_dict",
    # the sections
    "CollectConfig", "ColourViewSplitConfig", "ConfoundedSplitConfig", "OriginalSplitConfig", "SourceCollectConfig",
    "SuiteProbeSplitConfig",
    "AugmentConfig", "PairsConfig", "TextureConfig", "ViewsConfig",
    "EncoderConfig", "PretrainEncoderConfig",
    "FinalProbeConfig", "ProbeConfig", "SuiteProbeConfig",
    "BackgroundShiftConfig", "CameraShiftConfig", "ColourViewEvalConfig", "EvalStepsConfig", "EvaluateConfig",
    "ExternalPolicyConfig", "LightShiftConfig", "NoiseShiftConfig", "RobustnessEvalConfig", "ShortcutEvalConfig",
    "PolicyConfig",
    "FinetuneConfig", "LossWeights", "PretrainPolicyConfig", "TrainPolicyConfig",
    "StudyConfig",
    "ReportConfig",
]

