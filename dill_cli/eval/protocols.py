"""The three evaluation protocols as fixed episode plans.

A plan lists every episode of a protocol: condition, commanded task, scene seed, camera and
perturbation. It is a pure function of the ``evaluate`` params, so every policy meets
exactly the same initial states and perturbations, whatever it does.

Seeds: the scene layout of episode ``e`` is :func:`layout_seed` of (``evaluate.seed``,
protocol, ``e``), shared by every condition of the protocol, so the conditions are paired
(episode ``e`` shows the same cubes and command in-distribution, at the center view and
under the counterfactual view; or with and without a perturbation) and differences between
conditions are not layout noise. The per-episode draws of a condition (an in-distribution
azimuth, a perturbation) come from :func:`condition_rng` of (seed, protocol, condition,
``e``). Tasks cycle over the ten suite tasks: episode ``e`` commands task ``e % 10`` (the
shortcut and robustness protocols cycle over ``evaluate.shortcut.tasks`` /
``evaluate.robustness.tasks`` instead when they name a subset).

**Shortcut diagnostic** (paper Sec. 4.1, App. B.1). Conditions ``in_dist`` (Task-L at an
azimuth drawn from the left training range, Task-R from the right one), ``center_ood``
(both groups at the center azimuth) and ``counter_ood`` (Task-R at the left view, Task-L
at the right view). The *view group* of an episode is the group whose training range
contains its azimuth (:func:`view_group`; None at the center view).

**Visual robustness** (paper Sec. 4.2, App. B.3). ``original`` at the nominal view, and
``<category>_<level>`` for each category of :data:`~dill_cli.eval.perturbations.CATEGORIES`
and each severity level 1..S of ``evaluate.robustness.severities``.

**Colour-view protocol** (the paper's real-world protocol, Sec. 4.4, App. D), always on the
colour suite: training showed the red targets (pick_red, point_red) only at left views and
the blue ones (pick_blue, point_blue) only at right views (``dill collect --split
colour_view``). Conditions ``in_dist`` (red at an azimuth drawn from
``evaluate.colour_view.left_range``, blue from ``right_range``) and ``swapped`` (red at
``right_azimuth``, blue at ``left_azimuth``; the instruction unchanged). Episode ``e``
commands :data:`COLOUR_VIEW_CYCLE` ``[e % 4]``. The plan's ``view_group`` is the side of its
view (``"L"``: left, whose training colour is red; ``"R"``: right, blue), so the view's
colour is :data:`COLOUR_VIEW_COLOURS` of it.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

from dill_cli import names
from dill_cli.config import EvaluateConfig
from dill_cli.errors import ConfigError
from dill_cli.eval import perturbations as pt
from dill_cli.sim.base import CameraPose
from dill_cli.sim.suites import Suite, get_suite

PROTOCOLS: tuple[str, ...] = ("shortcut", "robustness", "colour_view")
SHORTCUT_CONDITIONS: tuple[str, ...] = names.SHORTCUT_CONDITIONS
#: the task groups, the same in both suites (Task-L = {0,1,3,5,8}, Task-R = {2,4,6,7,9})
GROUPS: dict[str, tuple[int, ...]] = names.TASK_GROUPS
COLOUR_VIEW_CONDITIONS: tuple[str, ...] = ("in_dist", "swapped")
#: the colour-view protocol's commanded tasks, cycled: the split's left tasks, then its right ones (colour
#: suite: pick_red, point_red, pick_blue, point_blue)
COLOUR_VIEW_CYCLE: tuple[int, ...] = names.COLOUR_VIEW_TASKS["left"] + names.COLOUR_VIEW_TASKS["right"]
#: the colour trained at each view side ("L": the left views, "R": the right views)
COLOUR_VIEW_COLOURS: dict[str, str] = {"L": "red", "R": "blue"}
#: the colour-view protocol's own task pairing (red <-> blue, same verb): the view-follower's substitution
COLOUR_VIEW_PAIRING: tuple[tuple[int, int], ...] = ((0, 2), (2, 0), (5, 7), (7, 5))
_EVAL_SALT = 0xE7A1  # keeps evaluation seeds apart from collection's SeedSequence entropy


def group_of(task: int) -> str:
    """``"L"`` or ``"R"``: the task group of suite task ``task``."""
    return "L" if task in GROUPS["L"] else "R"


def view_group(azimuth: float, left_range: list[float], right_range: list[float]) -> str | None:
    """The task group whose training views contain ``azimuth`` (ranges inclusive), or None."""
    if left_range[0] <= azimuth <= left_range[1]:
        return "L"
    if right_range[0] <= azimuth <= right_range[1]:
        return "R"
    return None


def check_protocol(protocol: str) -> None:
    if protocol not in PROTOCOLS:
        raise ConfigError(f"unknown protocol '{protocol}' (known: {', '.join(PROTOCOLS)})")


def protocol_suite(protocol: str, cfg: EvaluateConfig) -> Suite:
    """The suite ``protocol`` runs on: the colour suite for the colour-view protocol, else ``evaluate.suite``.
    An evaluation resolves it once and hands the :class:`~dill_cli.sim.suites.base.Suite` down."""
    return get_suite("colour" if protocol == "colour_view" else cfg.suite)


def layout_seed(base: int, protocol: str, episode: int, suite: Suite | None = None, tasks: int | None = None) -> int:
    """The scene seed of episode ``episode`` of ``protocol`` (the same in every condition): a
    31-bit hash on the colour suite; on the spatial suite one of the commanded task's fixed
    evaluation initial states (disjoint from its training ones), ``tasks`` being how many
    tasks the plan cycles over (default: all of the suite's)."""
    if suite is not None and suite.fixed_initial_states:
        return suite.eval_seed(base, episode, tasks or len(suite.tasks))
    ss = np.random.SeedSequence([int(base), _EVAL_SALT, PROTOCOLS.index(protocol), int(episode)])
    return int(ss.generate_state(1)[0] & 0x7FFFFFFF)


def condition_rng(base: int, protocol: str, condition: str, episode: int) -> np.random.Generator:
    """The generator of one episode's condition-specific draws (azimuth, perturbation)."""
    return np.random.default_rng([int(base), _EVAL_SALT, PROTOCOLS.index(protocol),
                                  zlib.crc32(condition.encode()), int(episode)])


@dataclass(frozen=True)
class EpisodePlan:
    """One evaluation episode, fixed before any policy runs."""

    protocol: str
    condition: str
    episode: int  # index within the condition
    task: int  # commanded suite task
    suite: str = field(default="colour", kw_only=True)  # the benchmark suite, by name (plans are plain data)
    seed: int  # scene layout seed
    camera: CameraPose
    view_group: str | None = None  # shortcut protocol: the group tied to the view (None: none)
    perturbation: pt.Perturbation = field(default_factory=pt.Perturbation)
    category: str | None = None  # robustness: camera / light / bg / noise (None: original)
    level: int = 0  # robustness: severity level, 1-based (0: original)
    severity: float = 0.0

    def to_dict(self, suite: Suite | None = None) -> dict:
        """The plan as an episode row names it; ``suite``: the plan's suite, when the caller holds it."""
        tasks = get_suite(self.suite if suite is None else suite).tasks
        d = {"condition": self.condition, "episode": self.episode, "task": tasks[self.task].name,
             "seed": self.seed, "camera": self.camera.to_dict()}
        if self.protocol == "shortcut":
            d["view_group"] = self.view_group
        elif self.protocol == "colour_view":
            d["view_colour"] = COLOUR_VIEW_COLOURS.get(self.view_group)
        else:
            d.update(category=self.category, level=self.level, severity=self.severity,
                     perturbation=self.perturbation.to_dict())
        return d


def _commanded_tasks(subset: list[int] | None, suite: Suite) -> list[int]:
    """The task ids a protocol cycles over, in order: ``subset``, or all of the suite's when None."""
    return list(subset) if subset is not None else list(range(len(suite.tasks)))


def plan_shortcut(cfg: EvaluateConfig, suite: Suite | None = None) -> list[EpisodePlan]:
    """Every episode of the shortcut diagnostic, condition by condition (``evaluate.shortcut.
    conditions``), cycling over ``evaluate.shortcut.tasks`` (all of the suite's when None).
    ``suite``: the protocol's suite (:func:`protocol_suite`) when the caller has resolved it."""
    sc, suite = cfg.shortcut, suite or protocol_suite("shortcut", cfg)
    tasks = _commanded_tasks(sc.tasks, suite)
    plans = []
    for cond in sc.conditions:
        for e in range(sc.episodes_per_condition):
            task = tasks[e % len(tasks)]
            left = group_of(task) == "L"
            if cond == "in_dist":
                lo, hi = sc.left_range if left else sc.right_range
                azimuth = round(float(condition_rng(cfg.seed, "shortcut", cond, e).uniform(lo, hi)), 2)
            elif cond == "center_ood":
                azimuth = sc.center_azimuth
            else:  # counter_ood: the other group's view
                azimuth = sc.counter_right if left else sc.counter_left
            plans.append(EpisodePlan("shortcut", cond, e, task, layout_seed(cfg.seed, "shortcut", e, suite, len(tasks)),
                                     suite.camera(azimuth), view_group(azimuth, sc.left_range, sc.right_range),
                                     suite=suite.name))
    return plans


def robustness_conditions(cfg: EvaluateConfig) -> list[tuple[str, str | None, int, float]]:
    """(name, category, level, severity) of every robustness condition, Original first."""
    out: list[tuple[str, str | None, int, float]] = [("original", None, 0, 0.0)]
    for cat in pt.CATEGORIES:
        for level, s in enumerate(cfg.robustness.severities, start=1):
            out.append((f"{cat}_{level}", cat, level, float(s)))
    return out


def plan_robustness(cfg: EvaluateConfig, suite: Suite | None = None) -> list[EpisodePlan]:
    """Every episode of the robustness protocol, condition by condition (``suite``: as for :func:`plan_shortcut`)."""
    rb, suite = cfg.robustness, suite or protocol_suite("robustness", cfg)
    nominal = suite.camera(rb.nominal_azimuth)
    tasks = _commanded_tasks(rb.tasks, suite)
    plans = []
    for name, cat, level, s in robustness_conditions(cfg):
        count = rb.original_episodes if cat is None and rb.original_episodes is not None else rb.episodes_per_condition
        for e in range(count):
            rng = condition_rng(cfg.seed, "robustness", name, e)
            camera, perturbation = nominal, pt.Perturbation()
            if cat == "camera":
                camera = pt.camera_shift(rng, s, rb.camera, nominal)
            elif cat == "light":
                perturbation = pt.Perturbation(lighting=pt.light_shift(rng, s, rb.light))
            elif cat == "bg":
                perturbation = pt.bg_shift(rng, s, rb.bg)
            elif cat == "noise":
                kind = pt.noise_type_for(e, rb.noise.types, len(tasks))
                perturbation = pt.Perturbation(noise=pt.noise_condition(rng, s, rb.noise, kind))
            plans.append(EpisodePlan("robustness", name, e, tasks[e % len(tasks)],
                                     layout_seed(cfg.seed, "robustness", e, suite, len(tasks)), camera, None,
                                     perturbation, cat, level, s, suite=suite.name))
    return plans


def plan_colour_view(cfg: EvaluateConfig, suite: Suite | None = None) -> list[EpisodePlan]:
    """Every episode of the colour-view protocol (always the colour suite), condition by condition."""
    cv, suite = cfg.colour_view, suite or protocol_suite("colour_view", cfg)
    plans = []
    for cond in COLOUR_VIEW_CONDITIONS:
        for e in range(cv.episodes_per_condition):
            task = COLOUR_VIEW_CYCLE[e % len(COLOUR_VIEW_CYCLE)]
            red = suite.tasks[task].colour == "red"
            if cond == "in_dist":
                lo, hi = cv.left_range if red else cv.right_range
                azimuth = round(float(condition_rng(cfg.seed, "colour_view", cond, e).uniform(lo, hi)), 2)
                side = "L" if red else "R"
            else:  # swapped: the other colour's training view
                azimuth, side = (cv.right_azimuth, "R") if red else (cv.left_azimuth, "L")
            plans.append(EpisodePlan("colour_view", cond, e, task, layout_seed(cfg.seed, "colour_view", e, suite),
                                     suite.camera(azimuth), side, suite=suite.name))
    return plans


def plan_episodes(protocol: str, cfg: EvaluateConfig, suite: Suite | None = None) -> list[EpisodePlan]:
    """The fixed episode plan of ``protocol`` (ConfigError for an unknown one) on ``suite`` (default:
    :func:`protocol_suite`)."""
    check_protocol(protocol)
    suite = suite or protocol_suite(protocol, cfg)
    if protocol == "colour_view":
        return plan_colour_view(cfg, suite)
    return plan_shortcut(cfg, suite) if protocol == "shortcut" else plan_robustness(cfg, suite)
