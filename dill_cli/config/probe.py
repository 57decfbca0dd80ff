"""The ``probe`` section: similarity diagnostics, the final-latent probe and the suite probe."""

from __future__ import annotations

from dataclasses import dataclass, field

from dill_cli import names
from dill_cli.config.loader import ADDED_LATER, _require, check_transform_types, params_section


@dataclass
class FinalProbeConfig:
    """``dill probe --repr final``: diagnostics of a policy's action-conditioning latent
    (paper Sec. 4.3, Appendix C.1-C.3) on held-out suite scenes (``dill_cli.probe.final``)."""

    suite: str = "colour"  # the benchmark suite of the held-out scenes (= collect.suite, that the policies saw)
    scenes: int = 20  # held-out suite scenes (fresh layout seeds); scene i commands Task-L / Task-R alternately
    #: observation times: control steps of the scripted expert after reset (0: the reset state)
    expert_steps: list[int] = field(default_factory=lambda: [0, 10])
    batch: int = 64  # images per latent forward pass
    # --- similarity diagnostic: every observation under every one of `conditions` unseen domain conditions
    conditions: int = 8  # each: a camera azimuth, lights, background textures (in the simulator) + one image transform
    azimuth_range: list[float] = field(default_factory=lambda: [10.0, 70.0])
    severity_range: list[float] = field(default_factory=lambda: [0.33, 1.0])  # of the light and background changes
    texture_seed: int = 4241  # background textures of a seed that neither the training pool nor evaluation uses
    #: image transforms of the conditions (null: every type not done in the simulator)
    image_types: list[str] | None = None
    # --- cross-task linear probes (fit on Task-L scenes, test on Task-R scenes, and the reverse)
    view_bins: list[float] = field(default_factory=lambda: [10.0, 25.0, 40.0, 55.0, 70.0])  # azimuth bin edges
    views_per_bin: int = 2  # azimuths drawn in each bin per observation
    nominal_azimuth: float = 40.0  # the camera of the lighting and noise probes
    lights: list[str] = field(default_factory=lambda: ["nominal", "dim", "bright_warm", "side_cool"])
    noises: list[str] = field(default_factory=lambda: ["clean", "sensor_noise", "gaussian_blur", "motion_blur"])
    #: inverse L2 strengths of the logistic regressions (features standardised), the best by 3-fold
    #: cross-validation on the training task group (one value: that one)
    probe_cs: list[float] = field(default_factory=lambda: [0.01, 0.1, 1.0, 10.0, 100.0])


@dataclass
class SuiteProbeConfig:
    """``dill probe --on suite``: do the frozen latents follow the task or the view, on the suite's own
    frames (``dill_cli.probe.suite``; data: ``<data_dir>/suite_probe.h5``)."""

    every: int = 3  # keep every n-th step of each episode and camera
    batch: int = 64  # chunks per forward pass
    #: inverse L2 strengths of the logistic regressions, the best by 3-fold CV on the training side
    probe_cs: list[float] = field(default_factory=lambda: [0.01, 0.1, 1.0, 10.0, 100.0])


@params_section("probe")
@dataclass
class ProbeConfig:
    """Pairwise similarity diagnostics (paper Sec. 4.3, Appendix C.1) on unseen task-domain pairs."""

    seed: int = 1000  # transform seeds disjoint from pair mining's
    data_dir: str = "data"
    encoder: str = "data/encoder/encoder.pt"
    reports_dir: str = "reports/probe"
    clips_per_episode: int = 2
    conditions: int = 8  # domain conditions applied to every held-out clip
    threads: int = 2
    policy: str = "data/policy/dill/confounded/policy.pt"  # --repr final's default --policy
    final: FinalProbeConfig = field(default_factory=FinalProbeConfig)
    suite: SuiteProbeConfig = field(default_factory=SuiteProbeConfig, metadata=ADDED_LATER)

    def validate(self) -> None:
        _require(self.threads >= 1, "probe.threads", "must be >= 1")
        _require(self.suite.every >= 1 and self.suite.batch >= 1, "probe.suite", "every and batch must be >= 1")
        _require(len(self.suite.probe_cs) >= 1 and min(self.suite.probe_cs) > 0, "probe.suite.probe_cs",
                 "must list values > 0")
        f = self.final
        for key in ("batch", "views_per_bin"):
            _require(getattr(f, key) >= 1, f"probe.final.{key}", "must be >= 1")
        _require(f.scenes >= 2, "probe.final.scenes", "needs at least two scenes (one per task group)")
        _require(f.suite in names.SUITE_NAMES, "probe.final.suite", f"must be one of {', '.join(names.SUITE_NAMES)}")
        _require(f.conditions >= 2, "probe.final.conditions", "task pairs need at least two conditions")
        _require(len(f.expert_steps) >= 1 and min(f.expert_steps) >= 0
                 and all(a < b for a, b in zip(f.expert_steps, f.expert_steps[1:])), "probe.final.expert_steps",
                 "must list increasing step counts >= 0")
        for key in ("azimuth_range", "severity_range"):
            r = getattr(f, key)
            _require(len(r) == 2 and r[0] <= r[1], f"probe.final.{key}", "must be [low, high] with low <= high")
        _require(0 < f.severity_range[0] and f.severity_range[1] <= 1, "probe.final.severity_range", "must lie in (0, 1]")
        _require(len(f.view_bins) >= 3 and all(a < b for a, b in zip(f.view_bins, f.view_bins[1:])),
                 "probe.final.view_bins", "must list at least three increasing bin edges (two bins)")
        _require(len(f.probe_cs) >= 1 and min(f.probe_cs) > 0, "probe.final.probe_cs", "must list values > 0")
        in_simulator = names.PROBE_IN_SIMULATOR_TYPES
        for key, known in (("lights", names.PROBE_LIGHTS), ("noises", names.PROBE_NOISES)):
            chosen = getattr(f, key)
            _require(len(chosen) >= 2 and len(set(chosen)) == len(chosen) and set(chosen) <= set(known),
                     f"probe.final.{key}", f"must name at least two distinct settings among {', '.join(known)}")
        if f.image_types is not None:
            check_transform_types(f.image_types)
            _require(len(f.image_types) >= 1 and not set(f.image_types) & set(in_simulator),
                     "probe.final.image_types", f"must name at least one type, none of {', '.join(in_simulator)} "
                                                "(those are done in the simulator)")
