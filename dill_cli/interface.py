"""The tiny interface between tasks and methods: observations in, action chunk out.

Simulators produce :class:`Observation`; scripted experts and learned policies both
implement :class:`ChunkPolicy`; :class:`RecedingHorizon` turns any of them into the
step-by-step ``reset()`` / ``act()`` controller that collection and evaluation run.
This module imports neither simulators nor models, so both can depend on it.

**The public policy interface, version** :data:`INTERFACE_VERSION` (``dill evaluate --policy
py:MODULE:FACTORY``, ``dill serve --policy py:MODULE:FACTORY``; see ``docs/remote.md``). A
policy written outside this package implements :class:`ChunkPolicy`:

* ``reset()`` — called before every episode;
* ``predict_chunk(observation, instruction) -> (K, 7)`` float array, K >= 1, of
  :data:`ACTION_DIM` actions ``[dx, dy, dz, rx, ry, rz, gripper]`` (see below);
* optional attributes: ``interface_version`` (int, the version it was written against; a newer
  one than this module's is refused), ``replan_every`` (actions executed per chunk),
  ``resolution`` (the square image size it wants).

An :class:`Observation` handed to a plug-in holds ``frames`` (camera name -> :class:`Frame`;
``rgb`` uint8 (H, W, 3), ``seg`` all zeros: no ground truth) and ``proprio`` (float32 (15,) in the
suite); ``privileged`` is empty. Version 1 changes only by additions; anything else bumps it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

#: Common action: [dx, dy, dz] in metres (world frame), [rx, ry, rz] axis-angle rotation
#: delta in radians (world frame), gripper command in [-1 (open), 1 (closed)].
ACTION_DIM = 7

#: version of the public policy interface described above (plug-ins may declare ``interface_version``)
INTERFACE_VERSION = 1


@dataclass
class Frame:
    """One camera's image at one step: ``rgb`` (H, W, 3) uint8, ``seg`` (H, W) uint8 semantic ids."""

    rgb: np.ndarray
    seg: np.ndarray


@dataclass
class Observation:
    """What the robot sees and feels at one step.

    ``privileged`` is simulator ground truth (object poses, ...): scripted experts and
    detectors may read it, learned policies must not.
    """

    frames: dict[str, Frame]
    proprio: np.ndarray
    privileged: dict[str, np.ndarray] = field(default_factory=dict)


@runtime_checkable
class ChunkPolicy(Protocol):
    """Anything that maps an observation and an instruction to an action chunk."""

    def reset(self) -> None:
        """Forget the previous episode."""

    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        """A (K, ACTION_DIM) float array of the next K actions."""


class RecedingHorizon:
    """Execute a :class:`ChunkPolicy` step by step, re-planning every ``replan_every`` steps.

    Between re-plans :meth:`act` replays the current chunk and does not look at its
    observation, so a caller may skip building one: :meth:`needs_observation` says whether the
    next :meth:`act` re-plans (otherwise ``act(None, instruction)`` is fine), and
    :attr:`reads_frames` whether the policy reads camera frames at all (a policy that declares
    ``reads_frames = False``, as the scripted experts do, reads only ``proprio`` and
    ``privileged``; every other policy is assumed to read frames).
    """

    def __init__(self, policy: ChunkPolicy, replan_every: int = 1):
        if replan_every < 1:
            raise ValueError("replan_every must be >= 1")
        self.policy = policy
        self.replan_every = int(replan_every)
        self._chunk: np.ndarray | None = None
        self._i = 0
        self.chunk_seconds: list[float] = []  # wall time of each predict_chunk since reset (inference latency)

    def reset(self) -> None:
        self.policy.reset()
        self._chunk, self._i = None, 0
        self.chunk_seconds = []

    @property
    def reads_frames(self) -> bool:
        """Whether the policy reads ``observation.frames`` (its ``reads_frames``, default True)."""
        return bool(getattr(self.policy, "reads_frames", True))

    def needs_observation(self) -> bool:
        """Whether the next :meth:`act` asks the policy for a new chunk, and so reads its observation."""
        return self._chunk is None or self._i >= min(self.replan_every, len(self._chunk))

    def act(self, observation: Observation | None, instruction: str) -> np.ndarray:
        """The next action: from a new chunk of ``observation`` when :meth:`needs_observation`, else the
        current chunk's next one (``observation`` unread; None is fine)."""
        if self.needs_observation():
            if observation is None:
                raise TypeError("RecedingHorizon.act needs an observation when it re-plans (needs_observation())")
            t0 = time.perf_counter()
            chunk = np.asarray(self.policy.predict_chunk(observation, instruction), dtype=np.float32)
            self.chunk_seconds.append(time.perf_counter() - t0)
            if chunk.ndim != 2 or chunk.shape[1] != ACTION_DIM or len(chunk) == 0:
                raise ValueError(f"policy returned a chunk of shape {chunk.shape}, expected (K, {ACTION_DIM})")
            self._chunk, self._i = chunk, 0
        action = self._chunk[self._i]
        self._i += 1
        return action
