"""The ``collect`` section: the source collection and the downstream splits of the benchmark suite."""

from __future__ import annotations

from dataclasses import dataclass, field

from dill_cli import names
from dill_cli.config.loader import ADDED_LATER, _check_task_subset, _check_view_ranges, _require, params_section


@dataclass
class SourceCollectConfig:
    """The multi-view source collection (encoder/policy pretraining data)."""

    tasks: list[str] = field(default_factory=lambda: ["maniskill/PickCube-v1", "robosuite/Lift"])
    episodes_per_task: int = 4
    #: episodes of named ``tasks`` instead of ``episodes_per_task`` (e.g. the colour suite's tasks, the
    #: suite simulator's other tabletop tasks, in larger numbers than the ManiSkill ones)
    task_episodes: dict[str, int] = field(default_factory=dict, metadata=ADDED_LATER)
    #: one camera per azimuth; every episode is rendered from all of them
    azimuths: list[float] = field(default_factory=lambda: [0.0, 30.0, 60.0, 90.0])
    #: None: the scene's default elevation
    elevation: float | None = None
    #: the paper's MimicGen part: tasks of the benchmark suite (``collect.suite``) other than the
    #: protocol's, its own simulator, robot and table, seen by the same cameras (suite task ids;
    #: the confounded and original splits' tasks are refused)
    suite_tasks: list[int] = field(default_factory=list, metadata=ADDED_LATER)
    #: episodes of each of those (None: episodes_per_task)
    suite_episodes_per_task: int | None = field(default=None, metadata=ADDED_LATER)
    #: beyond those, episodes of each suite task from a random layout (the spatial suite's
    #: ``RandomLayout``): the target anywhere within ``suite_layout_spread`` m of its task's place but
    #: clear of the protocol tasks' places, the second cube anywhere else; the instruction (the task
    #: label) stays the task's
    suite_random_layouts: int = field(default=0, metadata=ADDED_LATER)
    suite_layout_spread: float = field(default=0.08, metadata=ADDED_LATER)


@dataclass
class ConfoundedSplitConfig:
    """The shortcut-confounded downstream split: Task-L seen only left, Task-R only right."""

    episodes_per_task: int = 4
    left_range: list[float] = field(default_factory=lambda: [10.0, 25.0])
    right_range: list[float] = field(default_factory=lambda: [55.0, 70.0])
    #: suite task ids to collect (None: all ten); Xing et al.'s "one task per group" rung is e.g. [0, 4]
    tasks: list[int] | None = None


@dataclass
class OriginalSplitConfig:
    """The original downstream split: the suite's tasks at one nominal view."""

    episodes_per_task: int = 4
    azimuth: float = 40.0
    #: suite task ids to collect (None: all ten); = evaluate.robustness.tasks
    tasks: list[int] | None = None


@dataclass
class ColourViewSplitConfig:
    """The paper's real-world colour-view split (Sec. 4.4, App. D), always on the colour suite:
    pick_red and point_red only at left views, pick_blue and point_blue only at right views."""

    episodes_per_task: int = 20
    left_range: list[float] = field(default_factory=lambda: [10.0, 25.0])  # red targets' views
    right_range: list[float] = field(default_factory=lambda: [55.0, 70.0])  # blue targets' views


@dataclass
class SuiteProbeSplitConfig:
    """The suite probe's collection (never trained on): the confounded split's tasks, every episode
    rendered from both training views (a camera in ``collect.confounded.left_range`` and one in
    ``right_range``), from held-out initial states, so each task is seen at each view."""

    episodes_per_task: int = 8


@params_section("collect")
@dataclass
class CollectConfig:
    seed: int = 0
    resolution: int = 64
    #: worker processes; each renders on its own core
    workers: int = 2
    #: failed expert episodes are retried with a new seed this many times
    max_retries: int = 5
    out_dir: str = "data"
    #: ManiSkill rendering: cpu (lavapipe) | gpu (SAPIEN on the CUDA device; physics and the
    #: motion planners stay on the CPU) | auto (gpu when CUDA is available); docs/scaling.md
    sim_backend: str = "auto"
    #: the benchmark suite of the confounded and original splits: spatial | colour (dill_cli.sim.suites)
    suite: str = "colour"
    source: SourceCollectConfig = field(default_factory=SourceCollectConfig)
    confounded: ConfoundedSplitConfig = field(default_factory=ConfoundedSplitConfig)
    original: OriginalSplitConfig = field(default_factory=OriginalSplitConfig)
    #: the colour-view split (always the colour suite, whatever ``suite`` says)
    colour_view: ColourViewSplitConfig = field(default_factory=ColourViewSplitConfig)
    #: the suite probe's two-view collection (``dill probe --on suite``), stored apart, never trained on
    suite_probe: SuiteProbeSplitConfig = field(default_factory=SuiteProbeSplitConfig, metadata=ADDED_LATER)

    def protocol_tasks(self) -> set[int]:
        """The suite tasks of the protocols' splits (confounded and original; None: all ten)."""
        every = range(names.SUITE_TASK_COUNT)
        return set(self.confounded.tasks if self.confounded.tasks is not None else every) | \
            set(self.original.tasks if self.original.tasks is not None else every)

    def validate(self) -> None:
        _require(self.resolution >= 16, "collect.resolution", "must be >= 16")
        _require(self.suite_probe.episodes_per_task >= 2, "collect.suite_probe.episodes_per_task",
                 "must be >= 2 (the probe needs two episodes per task and view)")
        _require(self.workers >= 1, "collect.workers", "must be >= 1")
        _require(self.max_retries >= 0, "collect.max_retries", "must be >= 0")
        _require(self.sim_backend in ("auto", "cpu", "gpu"), "collect.sim_backend", "must be auto, cpu or gpu")
        _require(self.suite in names.SUITE_NAMES, "collect.suite", f"must be one of {', '.join(names.SUITE_NAMES)}")
        if self.suite == "spatial":  # demos start from the tasks' 50 fixed training initial states
            for name in ("confounded", "original"):
                _require(getattr(self, name).episodes_per_task <= 50, f"collect.{name}.episodes_per_task",
                         "must be <= 50 on the spatial suite (50 training initial states per task)")
        for name in ("source", "confounded", "original"):
            _require(getattr(self, name).episodes_per_task >= 1, f"collect.{name}.episodes_per_task", "must be >= 1")
        _require(len(self.source.azimuths) >= 1, "collect.source.azimuths", "needs at least one camera")
        _require(len(self.source.tasks) + len(self.source.suite_tasks) >= 1, "collect.source.tasks",
                 "needs at least one task")
        for name, n in self.source.task_episodes.items():
            _require(name in self.source.tasks, "collect.source.task_episodes",
                     f"names {name}, which is not in collect.source.tasks")
            _require(isinstance(n, int) and n >= 1, "collect.source.task_episodes", f"{name}: must be an int >= 1")
        st = self.source.suite_tasks
        _require(len(set(st)) == len(st) and all(0 <= k < names.SUITE_TASK_COUNT for k in st),
                 "collect.source.suite_tasks", f"must be distinct task ids in 0..{names.SUITE_TASK_COUNT - 1}")
        _require(self.source.suite_episodes_per_task is None or self.source.suite_episodes_per_task >= 1,
                 "collect.source.suite_episodes_per_task", "must be >= 1 (or null)")
        _require(self.source.suite_random_layouts >= 0, "collect.source.suite_random_layouts", "must be >= 0")
        _require(0.0 < self.source.suite_layout_spread <= 0.15, "collect.source.suite_layout_spread",
                 "must be in (0, 0.15] m")
        _require(not self.source.suite_random_layouts or self.suite == "spatial", "collect.source.suite_random_layouts",
                 f"needs collect.suite=spatial (the {self.suite} suite has no random layouts)")
        protocol = self.protocol_tasks()
        _require(not protocol & set(self.source.suite_tasks), "collect.source.suite_tasks",
                 f"must not hold the protocol's tasks {sorted(protocol & set(self.source.suite_tasks))} "
                 "(collect.confounded.tasks, collect.original.tasks): the encoder's source never sees them")
        for key in ("left_range", "right_range"):
            r = getattr(self.confounded, key)
            _require(len(r) == 2 and r[0] <= r[1], f"collect.confounded.{key}", "must be [low, high] with low <= high")
        cv = self.colour_view
        _require(cv.episodes_per_task >= 1, "collect.colour_view.episodes_per_task", "must be >= 1")
        _check_view_ranges(cv.left_range, cv.right_range, "collect.colour_view")
        _check_task_subset(self.confounded.tasks, "collect.confounded.tasks")
        _check_task_subset(self.original.tasks, "collect.original.tasks")
