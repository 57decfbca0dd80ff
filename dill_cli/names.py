"""Name lists that parameter validation needs, in a leaf module that imports nothing.

``dill_cli.config`` checks params against these; the modules that own the things named import
their list from here (or, where the list is the keys of a richer table they must keep,
assert that their keys match it, see tests/test_names.py). So validating a params file
never imports a model, a simulator adapter or a probe, and nothing imports dill_cli.config back
through a name list (docs/architecture.md: the bottom modules import nothing above them).
"""

from __future__ import annotations

#: every transform type of ``dill_cli.transforms``, in registry order (viewpoint, environment
#: appearance, camera heterogeneity, visual degradation; ``transforms.registry`` asserts it)
TRANSFORM_TYPES: tuple[str, ...] = (
    "rendered_view", "random_crop", "focal_change", "radial_distortion", "perspective_warp", "affine_warp",
    "background_replacement", "lighting", "colour_shift",
    "camera_pipeline", "sensor_noise", "colour_response", "vignetting",
    "gaussian_blur", "motion_blur", "defocus_blur", "fog", "rain", "snow", "jpeg", "pixelate", "contrast_loss",
    "dead_pixels", "impulse_noise", "elastic",
)

#: video backbones of the Task-Domain Encoder (``dill_cli.models.encoders``)
ENCODER_BACKBONES: tuple[str, ...] = ("conv", "vjepa2")
#: vision-language backbones of the policy (``dill_cli.models.policy``)
POLICY_BACKBONES: tuple[str, ...] = ("small", "qwen2_5_vl")

#: the policy variants (``dill_cli.train.variants.VARIANTS``, same order)
VARIANTS: tuple[str, ...] = ("base", "base_sa", "entangled_la", "dill_wo_ch", "dill_wo_la", "dill", "dill_current",
                             "dill_oracle")
#: the benchmark suites (``dill_cli.sim.suites.SUITES``' keys)
SUITE_NAMES: tuple[str, ...] = ("colour", "spatial")
#: tasks per benchmark suite (both suites have ten) and their groups, the same in both suites
SUITE_TASK_COUNT: int = 10
TASK_GROUPS: dict[str, tuple[int, ...]] = {"L": (0, 1, 3, 5, 8), "R": (2, 4, 6, 7, 9)}
#: the colour-view split's and protocol's tasks (colour suite) by the view side they are trained at: the red
#: targets (pick_red, point_red) only at left views, the blue ones (pick_blue, point_blue) only at right views
COLOUR_VIEW_TASKS: dict[str, tuple[int, ...]] = {"left": (0, 5), "right": (2, 7)}
#: the shortcut protocol's conditions (``dill_cli.eval.protocols``)
SHORTCUT_CONDITIONS: tuple[str, ...] = ("in_dist", "center_ood", "counter_ood")
#: the downstream splits of the benchmark suite that a policy is tuned on
SPLITS: tuple[str, ...] = ("confounded", "original", "colour_view")

#: scene regions whose textures the simulator repaints (``dill_cli.sim.robosuite.adapter.TEXTURE_REGIONS``' keys)
TEXTURE_REGIONS: tuple[str, ...] = ("wall", "floor", "table")
#: image effects of the robustness protocol's Noise category (``dill_cli.eval.perturbations``)
NOISE_TYPES: tuple[str, ...] = ("sensor_noise", "gaussian_blur", "motion_blur", "fog", "jpeg")

#: ``dill probe --repr final``: transform types whose factor the probe changes in the simulator instead
PROBE_IN_SIMULATOR_TYPES: tuple[str, ...] = ("rendered_view", "background_replacement", "lighting")
#: its lighting probe's settings (``dill_cli.probe.final.LIGHTS``' keys)
PROBE_LIGHTS: tuple[str, ...] = ("nominal", "dim", "bright_warm", "side_cool", "red_tint")
#: its noise probe's settings
PROBE_NOISES: tuple[str, ...] = ("clean", "sensor_noise", "gaussian_blur", "motion_blur", "fog", "jpeg")

#: L_dis's estimators (dill_cli.losses): the paper's SIGReg, and the direct cross-correlation beyond it
DIS_ESTIMATORS: tuple[str, ...] = ("sigreg", "cross_correlation")
#: the encoder's task positives (pretrain_encoder.task_positives): the paper's one clip under two conditions,
#: or beyond it every clip of the pair's episode / task in the batch
TASK_POSITIVES: tuple[str, ...] = ("clip", "episode", "task")


def is_run_name(run: str) -> bool:
    """Whether ``run`` (``--run`` of evaluate, finetune, probe) names one folder: not empty, no separator."""
    import os

    return bool(run) and run not in (".", "..") and "/" not in run and os.sep not in run


#: the suffix of a pipeline row's run name (``study.pipeline_variants``: ``dill`` -> ``dill_pretrained``),
#: the folder its tuning and evaluation write (DVC stages ``*-pipeline*``)
PIPELINE_SUFFIX = "_pretrained"


def pipeline_base(run: str) -> str | None:
    """The variant a pipeline row's run name (``<variant>_pretrained``) was tuned from; None for any other name."""
    return run[: -len(PIPELINE_SUFFIX)] if run.endswith(PIPELINE_SUFFIX) and run[: -len(PIPELINE_SUFFIX)] else None
