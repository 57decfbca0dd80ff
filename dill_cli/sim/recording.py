"""Episode records, the unit that simulators hand to the episode store.

A record is plain numpy: the store (``dill_cli.data``) writes it, simulators never see
HDF5. Alignment: ``T`` observations and ``T`` actions; ``actions[t]`` was applied after
observing ``frames[t]`` in state ``states[t]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from dill_cli.interface import ACTION_DIM
from dill_cli.sim.base import CameraPose, SimAdapter


@dataclass
class CameraTrack:
    """One camera over an episode: its pose (static within the episode) and its images."""

    pose: CameraPose
    rgb: np.ndarray  # (T, H, W, 3) uint8
    seg: np.ndarray  # (T, H, W) uint8 semantic ids


@dataclass
class EpisodeRecord:
    simulator: str
    task_id: str
    instruction: str
    seed: int
    success: bool
    actions: np.ndarray  # (T, 7) float32, common convention
    proprio: np.ndarray  # (T, P) float32
    states: np.ndarray  # (T, S) float64
    cameras: dict[str, CameraTrack]
    segmentation_labels: dict[int, str]
    view_azimuth: float  # azimuth of the first (primary) camera, degrees
    attrs: dict = field(default_factory=dict)  # extra scalars/strings (executed_task, split, ...)

    @property
    def num_steps(self) -> int:
        return int(len(self.actions))

    def validate(self) -> None:
        """Raise ValueError when the arrays disagree on length, dtype or shape."""
        t = self.num_steps
        if t == 0:
            raise ValueError("episode has no steps")
        if self.actions.shape != (t, ACTION_DIM):
            raise ValueError(f"actions have shape {self.actions.shape}, expected ({t}, {ACTION_DIM})")
        for name, arr in (("proprio", self.proprio), ("states", self.states)):
            if arr.ndim != 2 or len(arr) != t:
                raise ValueError(f"{name} has shape {arr.shape}, expected ({t}, N)")
        if not self.cameras:
            raise ValueError("episode has no cameras")
        for cam, track in self.cameras.items():
            if track.rgb.dtype != np.uint8 or track.rgb.ndim != 4 or track.rgb.shape[0] != t or track.rgb.shape[3] != 3:
                raise ValueError(f"camera {cam}: rgb has shape {track.rgb.shape} {track.rgb.dtype}, expected ({t}, H, W, 3) uint8")
            if track.seg.shape != track.rgb.shape[:3]:
                raise ValueError(f"camera {cam}: seg has shape {track.seg.shape}, expected {track.rgb.shape[:3]}")


class EpisodeSource(Protocol):
    """A task that can produce demonstration episodes (scripted expert or motion planner)."""

    simulator: str
    task_id: str
    instruction: str

    def camera_pose(self, azimuth: float, elevation: float | None = None, distance: float | None = None,
                    roll: float = 0.0) -> CameraPose:
        """A camera around this scene's workspace; None means the scene's default."""

    def generate(self, seed: int, cameras: dict[str, CameraPose], resolution: int) -> EpisodeRecord:
        """One expert episode from ``seed``, rendered by ``cameras``; ``success`` may be False."""

    def render_states(self, states: np.ndarray, cameras: dict[str, CameraPose], resolution: int) -> dict[str, CameraTrack]:
        """Re-render recorded ``states`` (T, S) of this task from other ``cameras``."""

    def close(self) -> None:
        """Free the simulator."""


class ExpertSource:
    """Shared plumbing of sources that run a scripted expert in one lazily built adapter.

    Subclasses set ``simulator``, ``task_id``, ``instruction`` and implement
    :meth:`_make_adapter`, :meth:`_expert` and :meth:`_episode_attrs`.
    """

    simulator = ""
    max_steps = 50
    settle_steps = 2
    #: Sources with the same key run the same scene: one can take over another's live adapter.
    scene_key: str | None = None

    def __init__(self) -> None:
        self._env: SimAdapter | None = None

    def adopt_scene(self, other: object) -> bool:
        """Take over ``other``'s live adapter when both run the same scene, instead of building
        a new one (a scene takes ~1.3 s to build, an episode 2-4 s). Episodes stay the same:
        every reset is seeded, and a source already reuses its adapter across its episodes."""
        if (self.scene_key is None or self._env is not None or not isinstance(other, ExpertSource)
                or other.scene_key != self.scene_key or other._env is None):
            return False
        self._env, other._env = other._env, None
        self._retarget(self._env)
        return True

    def _retarget(self, env: SimAdapter) -> None:
        """Point an adopted adapter at this source's task (sources that share scenes override it)."""
        raise NotImplementedError

    def _make_adapter(self, cameras: dict[str, CameraPose], resolution: int) -> SimAdapter:
        raise NotImplementedError

    def _expert(self) -> Callable:
        """A fresh ``act(observation, instruction) -> action`` for one episode."""
        raise NotImplementedError

    def _episode_attrs(self, env: SimAdapter) -> dict:
        return {}

    def adapter_for(self, cameras: dict[str, CameraPose], resolution: int) -> SimAdapter:
        """The scene's adapter, rendering exactly ``cameras`` at ``resolution``."""
        if self._env is None:
            self._env = self._make_adapter(cameras, resolution)
        self._env.configure_cameras(cameras, resolution)
        return self._env

    def generate(self, seed: int, cameras: dict[str, CameraPose], resolution: int) -> EpisodeRecord:
        env = self.adapter_for(cameras, resolution)
        rec = record_rollout(env, self._expert(), seed, self.max_steps, settle_steps=self.settle_steps)
        rec.attrs.update(self._episode_attrs(env))
        return rec

    def render_states(self, states: np.ndarray, cameras: dict[str, CameraPose], resolution: int) -> dict[str, CameraTrack]:
        """Re-render stored states of this task from ``cameras``."""
        return render_states(self.adapter_for(cameras, resolution), states, cameras, resolution)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None


def record_rollout(adapter: SimAdapter, act: Callable, seed: int, max_steps: int,
                   stop_on_success: bool = True, settle_steps: int = 0) -> EpisodeRecord:
    """Run ``act(observation, instruction) -> action`` in ``adapter`` and record everything.

    The adapter's configured cameras are rendered at every step. After the first
    success the episode runs ``settle_steps`` more steps (so that the demo shows the
    achieved state) and stops when ``stop_on_success``.
    """
    adapter.reset(seed)
    frames: dict[str, list] = {name: [] for name in adapter.cameras}
    segs: dict[str, list] = {name: [] for name in adapter.cameras}
    actions, proprio, states = [], [], []
    success, after = False, 0
    for _ in range(max_steps):
        obs = adapter.observe()
        for name, fr in obs.frames.items():
            frames[name].append(fr.rgb)
            segs[name].append(fr.seg)
        states.append(adapter.get_state())
        proprio.append(obs.proprio)
        action = np.asarray(act(obs, adapter.instruction), dtype=np.float32)
        actions.append(action)
        adapter.step(action)
        if adapter.success():
            success = True
        if success:
            after += 1
            if stop_on_success and after > settle_steps:
                break
    names = list(adapter.cameras)
    rec = EpisodeRecord(
        simulator=adapter.simulator, task_id=adapter.task_id, instruction=adapter.instruction, seed=int(seed),
        success=bool(success and adapter.success()),
        actions=np.stack(actions).astype(np.float32), proprio=np.stack(proprio).astype(np.float32),
        states=np.stack(states).astype(np.float64),
        cameras={n: CameraTrack(adapter.cameras[n], np.stack(frames[n]), np.stack(segs[n])) for n in names},
        segmentation_labels=adapter.segmentation_labels, view_azimuth=float(adapter.cameras[names[0]].azimuth),
    )
    rec.validate()
    return rec


def render_states(adapter: SimAdapter, states: np.ndarray, cameras: dict[str, CameraPose],
                  resolution: int) -> dict[str, CameraTrack]:
    """Restore each recorded state in ``adapter`` and render it from every camera in ``cameras``."""
    if not cameras:
        raise ValueError("render_states needs at least one camera")
    adapter.configure_cameras(cameras, resolution)
    rgb: dict[str, list] = {n: [] for n in cameras}
    seg: dict[str, list] = {n: [] for n in cameras}
    for state in states:
        adapter.set_state(state)
        for name, frame in adapter.render(list(cameras)).items():
            rgb[name].append(frame.rgb)
            seg[name].append(frame.seg)
    return {n: CameraTrack(cameras[n], np.stack(rgb[n]), np.stack(seg[n])) for n in cameras}
