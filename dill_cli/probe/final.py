"""``dill probe --repr final``: diagnostics of a trained policy's action-conditioning latent.

The latent is the action head's input, ``[z_look; z_curr]`` (:meth:`LoadedPolicy.latent`,
the same layout for every variant, ``base`` included). It is probed on **held-out suite
scenes**: scene ``i`` has a fresh layout seed (:func:`probe_scenes`: drawn from
``probe.seed``, skipping any seed of the ``confounded`` / ``original`` splits in
``probe.data_dir``) and commands a Task-L and a Task-R task alternately. The scripted
expert (privileged state only, no camera) runs each scene, and the simulator state and the
robot's proprioception are kept after each of ``probe.final.expert_steps`` control steps
(0: the reset state). An *item* is one such state with its instruction; every observation
below is an item re-rendered by restoring its state, so an item is the same scene, arm pose
and instruction under every condition.

* **Similarity diagnostic** (paper Sec. 4.3, App. C.1-C.2): every item under each of
  ``probe.final.conditions`` unseen domain conditions (:func:`similarity_conditions`). A
  condition changes the physical factors in the simulator — camera azimuth, the scene
  lights and background textures of a held-out seed (the robustness protocol's
  ``light_shift`` / ``bg_shift`` draws) — and the rest by one image transform of
  ``dill_cli.transforms`` (sensor effects, blur, colour, geometric warps). Task pairs: one
  item under two conditions; domain pairs: one condition, items of two different scenes
  (:func:`final_similarities` -> :func:`~dill_cli.probe.similarity.pair_similarities`).
  Reported raw (the paper's protocol) and with the set's mean latent removed (a common
  offset, e.g. of a latent without SIGReg, pushes every raw cosine towards 1).
* **Cross-task linear probes** (App. C.3, :mod:`dill_cli.probe.linear`): every item under
  each setting of one domain factor, all else nominal — viewpoint (``views_per_bin``
  azimuths drawn in each bin of ``view_bins``), lighting (:data:`LIGHTS`) and sensor noise
  (:data:`NOISES`, applied to the nominal render) — then a logistic regression fit on the
  Task-L scenes' latents is tested on the Task-R scenes' (and the reverse).

Cost (2 shared cores, 64x64): building the scene ~5 s, an expert step ~30-50 ms, a
re-render ~8-15 ms (a background repaint ~0.15 s, so renders are grouped by textures), a
latent ~12-16 ms in batches, the six probe fits ~4 s. The defaults (20 scenes x 2 steps = 40
items; 800 renders; 320 + 320 + 160 + 160 latents) take ~40 s plus ~7 s of start-up.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dill_cli.config import BackgroundShiftConfig, LightShiftConfig, NoiseShiftConfig, ProbeConfig
from dill_cli.errors import DataError
# the name lists that dill_cli.config validates probe.final with live in the leaf module
from dill_cli.names import PROBE_IN_SIMULATOR_TYPES as IN_SIMULATOR_TYPES  # types the probe changes in the simulator
from dill_cli.names import PROBE_NOISES as NOISES  # the noise probe's settings: Noise effects at NOISE_SEVERITY
from dill_cli.sim.base import Lighting
from dill_cli.sim.suites import Suite, get_suite

#: the lighting probe's discrete settings (None: the scene's own lights); keys: names.PROBE_LIGHTS
LIGHTS: dict[str, Lighting | None] = {
    "nominal": None,
    "dim": Lighting(intensity=0.45),
    "bright_warm": Lighting(intensity=1.7, colour=(1.0, 0.8, 0.55)),
    "side_cool": Lighting(colour=(0.65, 0.8, 1.0), tilt=50.0, tilt_azimuth=90.0),
    "red_tint": Lighting(colour=(1.0, 0.5, 0.5)),
}
NOISE_SEVERITY = 0.67
CAMERA = "main"
_SALT = 0xF17A  # keeps the probe's seeds apart from collection's and evaluation's


@dataclass(frozen=True)
class Scene:
    """A held-out suite scene: a layout seed and the commanded task."""

    index: int
    task: int
    seed: int
    suite: str = "colour"  # the benchmark suite, by name (dill_cli.sim.suites)

    @property
    def group(self) -> str:
        return get_suite(self.suite).group_of(self.task)

    @property
    def instruction(self) -> str:
        return get_suite(self.suite).tasks[self.task].instruction


@dataclass(frozen=True)
class View:
    """What the simulator renders differently: camera azimuth, lights, repainted regions."""

    azimuth: float
    lighting: Lighting | None = None
    textures: tuple[tuple[str, int], ...] = ()  # (region, texture id) of make_texture(texture_seed, ...)


@dataclass(frozen=True)
class Condition:
    """One unseen domain condition of the similarity diagnostic."""

    view: View
    image: object | None = None  # a transforms.DomainCondition applied to the render

    def to_dict(self, texture_seed: int) -> dict:
        out: dict = {"azimuth": self.view.azimuth}
        if self.view.lighting is not None:
            out["lighting"] = self.view.lighting.to_dict()
        if self.view.textures:
            out["textures"] = {r: int(i) for r, i in self.view.textures}
            out["texture_seed"] = texture_seed
        if self.image is not None:
            out["image"] = self.image.to_dict()
        return out


@dataclass
class Items:
    """The probe's items: item ``k`` is scene ``scene[k]`` (of ``suite``) after ``steps[k]`` expert steps."""

    scenes: list[Scene]
    states: np.ndarray  # (K, state_dim) float64
    proprio: np.ndarray  # (K, P) float32: the robot's proprioception (the same under every view)
    scene: np.ndarray  # (K,) scene index
    steps: np.ndarray  # (K,)
    suite: Suite  # the scenes' suite

    @property
    def instructions(self) -> list[str]:
        return [self.suite.tasks[self.scenes[s].task].instruction for s in self.scene]

    @property
    def groups(self) -> np.ndarray:
        return np.array([self.suite.group_of(self.scenes[s].task) for s in self.scene])


# --- plans --------------------------------------------------------------------------------------------
def training_seeds(data_dir: str | Path) -> set[int]:
    """Layout seeds of the suite's training splits in ``data_dir`` (where their files exist)."""
    from dill_cli.data.store import EpisodeStore

    seeds: set[int] = set()
    for name in ("confounded.h5", "original.h5"):
        path = Path(data_dir) / name
        if path.exists():
            with EpisodeStore(path) as store:
                seeds.update(int(i.seed) for i in store.infos)
    return seeds


def probe_scenes(cfg: ProbeConfig, exclude: set[int] | frozenset = frozenset(),
                 suite: Suite | None = None) -> list[Scene]:
    """``cfg.final.scenes`` scenes commanding Task-L and Task-R tasks alternately (every task in
    turn), with layout seeds drawn from ``cfg.seed`` that are not in ``exclude``; ``suite``: the
    suite of ``probe.final.suite`` when the caller has resolved it."""
    suite = get_suite(cfg.final.suite if suite is None else suite)
    groups = suite.groups
    order = [t for pair in zip(groups["L"], groups["R"]) for t in pair]
    scenes, draw = [], 0
    while len(scenes) < cfg.final.scenes:
        seed = int(np.random.SeedSequence([cfg.seed, _SALT, draw]).generate_state(1)[0] & 0x7FFFFFFF)
        draw += 1
        if seed in exclude or any(s.seed == seed for s in scenes):
            continue
        scenes.append(Scene(len(scenes), order[len(scenes) % len(order)], seed, suite.name))
    return scenes


def image_types(cfg: ProbeConfig) -> list[str]:
    from dill_cli.transforms import TRANSFORM_TYPES

    types = cfg.final.image_types
    return list(types) if types is not None else [t for t in TRANSFORM_TYPES if t not in IN_SIMULATOR_TYPES]


def similarity_conditions(cfg: ProbeConfig) -> list[Condition]:
    """The similarity diagnostic's unseen domain conditions: each a camera azimuth drawn in
    ``azimuth_range``, a light change and repainted background regions (the robustness
    protocol's draws, :func:`~dill_cli.eval.perturbations.light_shift` / ``bg_shift``, at a
    severity drawn in ``severity_range``; textures of ``texture_seed``) and one image transform."""
    from dill_cli.eval.perturbations import bg_shift, light_shift
    from dill_cli.transforms import sample_condition

    f = cfg.final
    rng = np.random.default_rng([cfg.seed, _SALT, 1])
    types, bg_cfg = image_types(cfg), BackgroundShiftConfig(texture_seed=f.texture_seed)
    out = []
    for _ in range(f.conditions):
        azimuth = round(float(rng.uniform(*f.azimuth_range)), 2)
        lighting = light_shift(rng, float(rng.uniform(*f.severity_range)), LightShiftConfig())
        bg = bg_shift(rng, float(rng.uniform(*f.severity_range)), bg_cfg)
        image = sample_condition(rng, types, max_parts=1)
        out.append(Condition(View(azimuth, lighting, bg.textures), image))
    return out


def viewpoint_views(cfg: ProbeConfig, items: int) -> tuple[list[list[View]], np.ndarray]:
    """Per item, ``views_per_bin`` azimuths drawn uniformly in every bin of ``view_bins``, and their bins."""
    f = cfg.final
    rng = np.random.default_rng([cfg.seed, _SALT, 2])
    edges = f.view_bins
    views = [[View(round(float(rng.uniform(edges[b], edges[b + 1])), 2))
              for b in range(len(edges) - 1) for _ in range(f.views_per_bin)] for _ in range(items)]
    labels = np.repeat(np.arange(len(edges) - 1), f.views_per_bin)
    return views, labels


def noise_conditions(cfg: ProbeConfig) -> list:
    """The noise probe's settings as transforms conditions (None: clean), fixed by ``cfg.seed``."""
    from dill_cli.eval.perturbations import noise_condition

    out = []
    for i, name in enumerate(cfg.final.noises):
        rng = np.random.default_rng([cfg.seed, _SALT, 3, i])
        out.append(None if name == "clean" else noise_condition(rng, NOISE_SEVERITY, NoiseShiftConfig(), name))
    return out


# --- the simulator ------------------------------------------------------------------------------------
class ProbeScene:
    """One suite scene object that records item states and re-renders them under views."""

    def __init__(self, resolution: int, suite: Suite | str = "colour"):
        self.suite = get_suite(suite)  # a Suite passes through
        self.resolution, self._camera = int(resolution), self.suite.camera
        self.env = self.suite.make_env(0, resolution=self.resolution, cameras={CAMERA: self.suite.camera(40.0)})
        self._textures: dict[tuple, np.ndarray] = {}

    def record(self, scenes: list[Scene], expert_steps: list[int], progress=None) -> Items:
        """Run the expert in every scene and keep the state after each of ``expert_steps`` steps."""
        from dill_cli.interface import RecedingHorizon

        task = progress.add_task("probe scenes (expert)", total=len(scenes)) if progress else None
        states, proprio, owner, steps = [], [], [], []
        for scene in scenes:
            if scene.suite != self.suite.name:
                raise ValueError(f"scene {scene.index} is of the {scene.suite} suite, this scene object "
                                 f"of the {self.suite.name} suite")
            self.env.set_task(scene.task)
            self.env.reset(scene.seed)
            controller = RecedingHorizon(self.suite.make_expert(), replan_every=1)
            controller.reset()
            done = 0
            for target in expert_steps:
                while done < target:
                    self.env.step(controller.act(self.env.observe(cameras=[]), self.env.instruction))
                    done += 1
                states.append(self.env.get_state())
                proprio.append(self.env.proprio())
                owner.append(scene.index)
                steps.append(target)
            if progress:
                progress.update(task, advance=1)
        return Items(scenes, np.stack(states), np.stack(proprio).astype(np.float32), np.asarray(owner),
                     np.asarray(steps), self.suite)

    def _texture(self, seed: int, region: str, texture_id: int, size: int) -> np.ndarray:
        key = (seed, region, texture_id, size)
        if key not in self._textures:
            from dill_cli.transforms.textures import make_texture

            self._textures[key] = make_texture(seed, region, texture_id, size)
        return self._textures[key]

    def render(self, items: Items, requests: list[tuple[int, View]], texture_seed: int, progress=None) -> np.ndarray:
        """(len(requests), H, W, 3) uint8: item ``k`` rendered under ``view`` for each ``(k, view)``.

        Requests are rendered grouped by their textures (a repaint costs more than many renders)."""
        size = BackgroundShiftConfig().texture_size
        out = np.empty((len(requests), self.resolution, self.resolution, 3), np.uint8)
        order = sorted(range(len(requests)), key=lambda i: (requests[i][1].textures, requests[i][0]))
        task = progress.add_task("renders", total=len(requests)) if progress else None
        painted = None
        for i in order:
            k, view = requests[i]
            if view.textures != painted:
                self.env.set_region_textures({r: self._texture(texture_seed, r, t, size) for r, t in view.textures})
                painted = view.textures
            self.env.configure_cameras({CAMERA: self._camera(view.azimuth)}, self.resolution)
            self.env.set_lighting(view.lighting)
            self.env.set_state(items.states[k])
            out[i] = self.env.render([CAMERA])[CAMERA].rgb
            if progress:
                progress.update(task, advance=1)
        self.env.set_region_textures(None)
        self.env.set_lighting(None)
        return out

    def close(self) -> None:
        self.env.close()


# --- the policy ---------------------------------------------------------------------------------------
def load_probe_policy(path: str | Path):
    """The policy at ``path`` (DataError, one line, for a missing or foreign file)."""
    from dill_cli.inference import load_policy

    path = Path(path)
    if not path.is_file():
        raise DataError(f"policy file not found: {path} (train one with dill finetune, or pass --policy)")
    policy = load_policy(path)
    if not isinstance(policy.resolution, int) or policy.resolution < 16:
        raise DataError(f"{path}: the policy does not say which image size it was trained on "
                        f"(resolution {policy.resolution!r})")
    return policy


def default_run(policy, path: str | Path) -> str:
    """``<variant>_<split>`` (``<variant>_<stage>`` for a pretrained policy), else the file's folder."""
    meta = policy.meta
    variant, where = meta.get("variant"), meta.get("split") or meta.get("stage")
    return f"{variant}_{where}" if variant and where else Path(path).resolve().parent.name


def policy_outputs(policy, images: np.ndarray, instructions: list[str], proprio: np.ndarray | None = None,
                   keys: tuple[str, ...] = ("cond",), batch: int = 64, progress=None) -> dict[str, np.ndarray | None]:
    """(N, dim) float32 arrays of the policy model's outputs ``keys`` (``cond`` = :meth:`LoadedPolicy.latent`,
    ``z_look``, ``z_curr``; None for a head the policy lacks) of each (image, instruction,
    proprioception), computed in batches of one instruction (so that every input is exactly the
    one-observation input). Each observation goes through the policy's own input preparation
    (:meth:`LoadedPolicy.inputs`: image size check, tokenizer, proprioception, device)."""
    import torch

    from dill_cli.interface import Frame, Observation

    seg = np.zeros(images.shape[1:3], np.uint8)
    if proprio is None:
        proprio = np.zeros((len(images), 0), np.float32)
    task = progress.add_task("latents", total=len(images)) if progress else None
    out: dict[str, np.ndarray | None] = {}
    text = np.asarray(instructions, dtype=object)
    with torch.no_grad():
        for instruction in sorted(set(instructions)):
            rows = np.flatnonzero(text == instruction)
            for i in range(0, len(rows), batch):
                chunk = rows[i:i + batch]
                parts = [policy.inputs(Observation({CAMERA: Frame(images[j], seg)}, proprio[j]), instruction)
                         for j in chunk]
                got = policy.model(*[torch.cat(column) for column in zip(*parts)])
                for key in keys:
                    if got.get(key) is None:
                        out[key] = None
                        continue
                    z = got[key].float().cpu().numpy()
                    if out.get(key) is None:
                        out[key] = np.empty((len(images), z.shape[1]), np.float32)
                    out[key][chunk] = z
                if progress:
                    progress.update(task, advance=len(chunk))
    if not len(images):
        raise DataError("no observations to compute latents of")
    return out


def policy_latents(policy, images: np.ndarray, instructions: list[str], proprio: np.ndarray | None = None,
                   batch: int = 64, progress=None) -> np.ndarray:
    """(N, dim) float32: :meth:`LoadedPolicy.latent` (the action head's input) of each observation
    (:func:`policy_outputs`)."""
    return policy_outputs(policy, images, instructions, proprio, ("cond",), batch, progress)["cond"]


# --- the stage ----------------------------------------------------------------------------------------
@dataclass
class ProbeSets:
    """Everything rendered for one policy: images (N, H, W, 3) with their item and purpose."""

    images: np.ndarray
    item: np.ndarray  # (N,)
    slices: dict[str, slice] = field(default_factory=dict)  # "similarity", "viewpoint", "lighting", "noise"
    #: per purpose, aligned with its slice: the condition (similarity) or the domain label (probes)
    labels: dict[str, np.ndarray] = field(default_factory=dict)


def final_similarities(z: np.ndarray, sets: ProbeSets, items: Items, centre: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Task-pair and domain-pair cosine similarities of the similarity observations' latents ``z``
    (all observations, (N, dim)): task pairs are one item under two conditions, domain pairs one
    condition and items of two different scenes. ``centre``: the set's mean latent removed first."""
    import torch

    from dill_cli.probe.similarity import pair_similarities

    s = sets.slices["similarity"]
    item, condition = sets.item[s], sets.labels["similarity"]
    K, D = len(items.states), int(condition.max()) + 1
    grid = np.empty((K, D, z.shape[1]), np.float64)
    grid[item, condition] = z[s]
    if not np.array_equal(np.sort(item * D + condition), np.arange(K * D)):
        raise AssertionError("the similarity observations must hold every item under every condition once")
    return pair_similarities(torch.from_numpy(grid), items.scene, centre=centre)


def build_probe_sets(cfg: ProbeConfig, scene: ProbeScene, items: Items, conditions: list[Condition],
                     progress=None) -> ProbeSets:
    """Render and transform every observation of the diagnostic and of the three probes.

    Layout: ``similarity`` is condition-major (D, K); each probe is item-major (K, settings)."""
    from dill_cli.eval.perturbations import apply_noise

    f, K = cfg.final, len(items.states)
    requests: list[tuple[int, View]] = []
    index: dict[tuple[int, View], int] = {}

    def ask(k: int, view: View) -> int:
        if (k, view) not in index:
            index[(k, view)] = len(requests)
            requests.append((k, view))
        return index[(k, view)]

    plan: dict[str, list[tuple[int, int, object | None]]] = {}  # purpose -> [(item, request, image transform)]
    plan["similarity"] = [(k, ask(k, c.view), c.image) for c in conditions for k in range(K)]
    views, view_labels = viewpoint_views(cfg, K)
    plan["viewpoint"] = [(k, ask(k, v), None) for k in range(K) for v in views[k]]
    plan["lighting"] = [(k, ask(k, View(f.nominal_azimuth, LIGHTS[name])), None) for k in range(K) for name in f.lights]
    noises = noise_conditions(cfg)
    plan["noise"] = [(k, ask(k, View(f.nominal_azimuth)), n) for k in range(K) for n in noises]
    renders = scene.render(items, requests, f.texture_seed, progress)

    images, item, slices, start = [], [], {}, 0
    for purpose, rows in plan.items():
        for n, (k, r, image) in enumerate(rows):
            # per-frame noise (sensor noise) draws a fresh pattern per observation
            images.append(renders[r] if image is None else apply_noise(renders[r], image, k * 1000 + n))
            item.append(k)
        slices[purpose] = slice(start, start + len(rows))
        start += len(rows)
    labels = {"similarity": np.repeat(np.arange(len(conditions)), K), "viewpoint": np.tile(view_labels, K),
              "lighting": np.tile(np.arange(len(f.lights)), K), "noise": np.tile(np.arange(len(f.noises)), K)}
    return ProbeSets(np.stack(images), np.asarray(item), slices, labels)


def run_probe_final(cfg: ProbeConfig, policy_path: str | Path, run: str | None = None, progress=None) -> dict:
    """``dill probe --repr final``: the similarity diagnostic and the cross-task linear probes of
    the policy at ``policy_path``; writes ``final_<run>.json`` and ``final_<run>_hist.png``."""
    import torch

    from dill_cli.atomic import write_text_atomic
    from dill_cli.probe.linear import cross_task_probe, mean_probe
    from dill_cli.probe.similarity import plot_histograms, similarity_report

    t0 = time.perf_counter()
    torch.set_num_threads(cfg.threads)
    policy = load_probe_policy(policy_path)
    run = run or default_run(policy, policy_path)
    f = cfg.final
    suite = get_suite(f.suite)  # resolved once: the plan and the scene object are handed the Suite
    exclude = training_seeds(cfg.data_dir)
    scenes = probe_scenes(cfg, exclude, suite)
    conditions = similarity_conditions(cfg)
    seconds: dict[str, float] = {}
    t = time.perf_counter()
    scene = ProbeScene(policy.resolution, suite)
    try:
        seconds["scene_build"] = time.perf_counter() - t
        t = time.perf_counter()
        items = scene.record(scenes, f.expert_steps, progress)
        seconds["expert"] = time.perf_counter() - t
        t = time.perf_counter()
        sets = build_probe_sets(cfg, scene, items, conditions, progress)
        seconds["render"] = time.perf_counter() - t
    finally:
        scene.close()
    t = time.perf_counter()
    instructions = [items.instructions[k] for k in sets.item]
    z = policy_latents(policy, sets.images, instructions, items.proprio[sets.item], f.batch, progress)
    seconds["latents"] = time.perf_counter() - t

    t = time.perf_counter()
    K = len(items.states)
    task_sims, domain_sims = final_similarities(z, sets, items)
    report = similarity_report(task_sims, domain_sims)
    # the same with the set's mean latent removed: a common offset (a latent without SIGReg,
    # an undertrained policy) pushes every raw cosine towards 1
    centered = similarity_report(*final_similarities(z, sets, items, centre=True))
    groups = items.groups
    probes = {}
    for name in ("viewpoint", "lighting", "noise"):
        s = sets.slices[name]
        probes[name] = cross_task_probe(z[s], sets.labels[name], groups[sets.item[s]], cs=f.probe_cs)
    probes["viewpoint"]["classes"] = [f"{a:g}-{b:g} deg" for a, b in zip(f.view_bins, f.view_bins[1:])]
    probes["lighting"]["classes"] = list(f.lights)
    probes["noise"]["classes"] = list(f.noises)
    seconds["probes"] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t0

    meta = policy.meta
    report.update(
        repr="final", run=run,
        policy={"path": str(policy_path), "variant": meta.get("variant"), "stage": meta.get("stage"),
                "split": meta.get("split"), "resolution": policy.resolution},
        latent_dim=int(z.shape[1]), scenes=len(scenes), expert_steps=list(f.expert_steps), items=K,
        conditions=len(conditions), observations=int(len(z)),
        held_out_scenes=[{"seed": s.seed, "task": s.task, "group": suite.group_of(s.task)} for s in scenes],
        excluded_training_seeds=len(exclude),
        similarity_centered=centered, similarity_conditions=[c.to_dict(f.texture_seed) for c in conditions],
        linear_probes=probes, linear_probe_mean=mean_probe(probes.values()),
        seconds={k: round(v, 2) for k, v in seconds.items()},
    )
    out = Path(cfg.reports_dir)
    write_text_atomic(out / f"final_{run}.json", json.dumps(report, indent=2) + "\n")
    plot_histograms(task_sims, domain_sims, f"final latent, {run}", out / f"final_{run}_hist.png")
    return report
