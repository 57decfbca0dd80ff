"""The ``evaluate`` section: closed-loop protocols (shortcut, robustness, colour-view) and external policies."""

from __future__ import annotations

from dataclasses import dataclass, field

from dill_cli import names
from dill_cli.config.loader import ADDED_LATER, _check_task_subset, _check_view_ranges, _require, params_section


@dataclass
class EvalStepsConfig:
    """Control steps (10 Hz) of an evaluation episode, by the commanded task's verb: it ends on the
    commanded task's success or here (the experts need ~25 pick / ~12 point / ~45 place)."""

    pick: int = 60
    point: int = 40
    place: int = 80  # the spatial suite's pick-and-place


@dataclass
class ExternalPolicyConfig:
    """Policies from outside dill (``--policy ws://HOST:PORT`` or ``py:MODULE:FACTORY``, docs/remote.md)."""

    connect_timeout: float = 10.0  # s: TCP connect + websocket handshake + the server's metadata
    response_timeout: float = 30.0  # s: each action chunk; past it the episode fails (never a hang)
    wait_for_server: float = 0.0  # s: before the first episode, retry a refused connection this long
    replan_every: int = 0  # actions executed per chunk; 0: the policy's / server's own, else the whole chunk
    resolution: int = 0  # image size sent; 0: the policy's / server's own, else evaluate.resolution


@dataclass
class ShortcutEvalConfig:
    """The shortcut diagnostic (paper Sec. 4.1, App. B.1); the ranges are collect.confounded's."""

    episodes_per_condition: int = 50
    left_range: list[float] = field(default_factory=lambda: [10.0, 25.0])  # Task-L's training views
    right_range: list[float] = field(default_factory=lambda: [55.0, 70.0])  # Task-R's training views
    center_azimuth: float = 40.0  # center OOD: both groups here
    counter_left: float = 10.0  # counter OOD: Task-R evaluated at this left view ...
    counter_right: float = 70.0  # ... and Task-L at this right view
    #: suite task ids commanded, cycled (None: all ten); = collect.confounded.tasks
    tasks: list[int] | None = None
    #: the conditions run, in this order (a subset of in_dist, center_ood, counter_ood)
    conditions: list[str] = field(default_factory=lambda: ["in_dist", "center_ood", "counter_ood"])


@dataclass
class ColourViewEvalConfig:
    """The colour-view protocol (paper Sec. 4.4, App. D) on the colour suite; the ranges are
    collect.colour_view's. ``swapped``: red tasks at ``right_azimuth``, blue at ``left_azimuth``."""

    episodes_per_condition: int = 40  # tasks cycle over pick_red, point_red, pick_blue, point_blue
    left_range: list[float] = field(default_factory=lambda: [10.0, 25.0])  # red targets' training views
    right_range: list[float] = field(default_factory=lambda: [55.0, 70.0])  # blue targets' training views
    left_azimuth: float = 10.0  # swapped: blue tasks evaluated at this left view ...
    right_azimuth: float = 70.0  # ... and red tasks at this right view


@dataclass
class CameraShiftConfig:
    """Camera category: the largest offsets, reached at severity 1 (LIBERO-Plus: azimuth within
    +-75 deg, distance x1-2, roll/tilt within +-10 deg)."""

    azimuth: float = 75.0  # degrees, either side
    elevation: float = 10.0  # degrees, up or down
    distance_scale: float = 2.0  # camera this many times farther
    roll: float = 10.0  # degrees, either way


@dataclass
class LightShiftConfig:
    """Light category: the largest changes of the scene lights, reached at severity 1."""

    intensity: float = 1.0  # brightness factor up to (1 + intensity), or its inverse
    colour: float = 0.5  # tint strength towards a random saturated colour (0: white light)
    tilt: float = 60.0  # light direction turned by up to this many degrees


@dataclass
class BackgroundShiftConfig:
    """BG category: region textures repainted in the simulator with held-out procedural textures."""

    #: severity s repaints the first round(s * len(regions)) of these (at least one)
    regions: list[str] = field(default_factory=lambda: ["wall", "floor", "table"])
    texture_seed: int = 7919  # not augment.seed: evaluation textures are not the training pool's
    textures_per_region: int = 100  # texture ids drawn from 0..N-1
    texture_size: int = 128


@dataclass
class NoiseShiftConfig:
    """Noise category: sensor effects on the rendered image (``dill_cli.transforms``), one type
    per episode; every range is [value at severity 0, value at severity 1]. Not zero-shot: these
    are transform types that source augmentation (``pretrain_policy.sa_*``) trains on."""

    types: list[str] = field(default_factory=lambda: ["sensor_noise", "gaussian_blur", "motion_blur", "fog", "jpeg"])
    iso: list[float] = field(default_factory=lambda: [400.0, 6400.0])  # sensor_noise (log-interpolated)
    blur_sigma: list[float] = field(default_factory=lambda: [0.5, 2.0])  # gaussian_blur, pixels
    motion_length: list[float] = field(default_factory=lambda: [2.0, 9.0])  # motion_blur, pixels
    fog_density: list[float] = field(default_factory=lambda: [0.15, 0.6])
    jpeg_quality: list[float] = field(default_factory=lambda: [40.0, 8.0])


@dataclass
class RobustnessEvalConfig:
    """The visual robustness protocol (paper Sec. 4.2, App. B.3): Original plus four categories."""

    episodes_per_condition: int = 20  # per category and severity, and for Original unless original_episodes
    #: Original's own episode count (None: episodes_per_condition); the first episodes_per_condition are the same
    #: episodes either way, so raising it only adds Original episodes (the robustness pair's baseline)
    original_episodes: int | None = field(default=None, metadata=ADDED_LATER)
    nominal_azimuth: float = 40.0  # the original split's view (collect.original.azimuth)
    severities: list[float] = field(default_factory=lambda: [0.33, 0.67, 1.0])  # in (0, 1], 1 = the largest
    camera: CameraShiftConfig = field(default_factory=CameraShiftConfig)
    light: LightShiftConfig = field(default_factory=LightShiftConfig)
    bg: BackgroundShiftConfig = field(default_factory=BackgroundShiftConfig)
    noise: NoiseShiftConfig = field(default_factory=NoiseShiftConfig)
    #: commanded task ids, cycled (None: all ten); = collect.original.tasks
    tasks: list[int] | None = None


@params_section("evaluate")
@dataclass
class EvaluateConfig:
    """Closed-loop evaluation in the benchmark suite (``dill evaluate``)."""

    seed: int = 0  # the protocols' initial states and perturbations derive from it, never from the policy
    suite: str = "colour"  # spatial | colour (dill_cli.sim.suites); = collect.suite
    workers: int = 2  # worker processes (one per core)
    resolution: int = 64  # scripted policies' image size (a trained policy's own size wins)
    scripted_replan_every: int = 1  # the expert and the view-follower re-plan every step
    reports_dir: str = "reports/eval"
    video_fps: int = 10
    video_scale: int = 4  # videos and contact sheets upscaled this many times (nearest)
    max_steps: EvalStepsConfig = field(default_factory=EvalStepsConfig)
    shortcut: ShortcutEvalConfig = field(default_factory=ShortcutEvalConfig)
    robustness: RobustnessEvalConfig = field(default_factory=RobustnessEvalConfig)
    colour_view: ColourViewEvalConfig = field(default_factory=ColourViewEvalConfig)
    external: ExternalPolicyConfig = field(default_factory=ExternalPolicyConfig)

    def validate(self) -> None:
        ex = self.external
        _require(ex.connect_timeout > 0 and ex.response_timeout > 0, "evaluate.external",
                 "connect_timeout and response_timeout must be > 0 (seconds)")
        _require(ex.wait_for_server >= 0, "evaluate.external.wait_for_server", "must be >= 0 (seconds)")
        _require(ex.replan_every >= 0, "evaluate.external.replan_every", "must be >= 0 (0: the policy's own)")
        _require(ex.resolution == 0 or ex.resolution >= 16, "evaluate.external.resolution", "must be 0 or >= 16")
        for key in ("workers", "resolution", "scripted_replan_every", "video_fps", "video_scale"):
            _require(getattr(self, key) >= 1, f"evaluate.{key}", "must be >= 1")
        _require(self.resolution >= 16, "evaluate.resolution", "must be >= 16")
        _require(min(self.max_steps.pick, self.max_steps.point, self.max_steps.place) >= 1, "evaluate.max_steps",
                 "must be >= 1")
        _require(self.suite in names.SUITE_NAMES, "evaluate.suite", f"must be one of {', '.join(names.SUITE_NAMES)}")
        sc, rb = self.shortcut, self.robustness
        _require(sc.episodes_per_condition >= 1, "evaluate.shortcut.episodes_per_condition", "must be >= 1")
        _require(rb.episodes_per_condition >= 1, "evaluate.robustness.episodes_per_condition", "must be >= 1")
        _require(rb.original_episodes is None or (isinstance(rb.original_episodes, int) and rb.original_episodes >= 1),
                 "evaluate.robustness.original_episodes", "must be null or an integer >= 1")
        for key in ("left_range", "right_range"):
            r = getattr(sc, key)
            _require(len(r) == 2 and r[0] <= r[1], f"evaluate.shortcut.{key}", "must be [low, high] with low <= high")
        _require(sc.left_range[1] < sc.right_range[0], "evaluate.shortcut", "left_range must lie left of right_range")
        _check_task_subset(sc.tasks, "evaluate.shortcut.tasks")
        _check_task_subset(rb.tasks, "evaluate.robustness.tasks")
        _require(len(sc.conditions) >= 1 and len(set(sc.conditions)) == len(sc.conditions)
                 and set(sc.conditions) <= set(names.SHORTCUT_CONDITIONS), "evaluate.shortcut.conditions",
                 f"must list distinct conditions among {', '.join(names.SHORTCUT_CONDITIONS)}")
        _require(len(rb.severities) >= 1 and all(0 < s <= 1 for s in rb.severities), "evaluate.robustness.severities",
                 "needs at least one severity, each in (0, 1]")
        _require(rb.camera.distance_scale >= 1, "evaluate.robustness.camera.distance_scale", "must be >= 1")
        _require(0 <= rb.light.colour <= 1, "evaluate.robustness.light.colour", "must be in [0, 1]")
        _require(rb.light.intensity >= 0, "evaluate.robustness.light.intensity", "must be >= 0")
        regions = names.TEXTURE_REGIONS
        _require(len(rb.bg.regions) >= 1 and set(rb.bg.regions) <= set(regions), "evaluate.robustness.bg.regions",
                 f"must name regions among {', '.join(regions)}")
        _require(rb.bg.textures_per_region >= 1 and rb.bg.texture_size >= 8, "evaluate.robustness.bg",
                 "textures_per_region must be >= 1 and texture_size >= 8")
        noise_types = names.NOISE_TYPES
        _require(len(rb.noise.types) >= 1 and set(rb.noise.types) <= set(noise_types), "evaluate.robustness.noise.types",
                 f"must name types among {', '.join(noise_types)}")
        for key in ("iso", "blur_sigma", "motion_length", "fog_density", "jpeg_quality"):
            _require(len(getattr(rb.noise, key)) == 2, f"evaluate.robustness.noise.{key}",
                     "must be [at severity 0, at severity 1]")
        _require(min(rb.noise.iso) > 0, "evaluate.robustness.noise.iso", "must be > 0")
        cv = self.colour_view
        _require(cv.episodes_per_condition >= 1, "evaluate.colour_view.episodes_per_condition", "must be >= 1")
        _check_view_ranges(cv.left_range, cv.right_range, "evaluate.colour_view")
        _require(cv.left_range[0] <= cv.left_azimuth <= cv.left_range[1], "evaluate.colour_view.left_azimuth",
                 "must lie in left_range (a training view of the red targets)")
        _require(cv.right_range[0] <= cv.right_azimuth <= cv.right_range[1], "evaluate.colour_view.right_azimuth",
                 "must lie in right_range (a training view of the blue targets)")
