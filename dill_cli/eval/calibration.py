"""The view-follower: a deliberately shortcut-following scripted policy, to calibrate the metric.

A policy that has learnt the shortcut of the confounded split executes the task group tied
to the view it sees, whatever the instruction says. The view-follower does exactly that,
with the scripted expert's skill: Task-L[i] and Task-R[i] are paired (pick red <-> pick
blue, pick green <-> pick purple, ...); when the view belongs to the other group's training
views it executes the paired task of the view's group, otherwise (the commanded group's
view, or a view tied to no group) the commanded task. It reads the view azimuth from
``observation.privileged["camera_azimuth"]`` (the evaluator puts it there): a calibration
tool, not a learned policy. Run through the evaluator, its counter-OOD shortcut degree must
come out near 1 and its success near 0 — a check of the executed-task detector and of the
metric.
"""

from __future__ import annotations

import numpy as np

from dill_cli.eval.protocols import GROUPS, group_of, view_group
from dill_cli.interface import Observation
from dill_cli.sim.experts import SuiteExpert
from dill_cli.sim.suite import SUITE_TASKS

_BY_INSTRUCTION = {t.instruction: t.index for t in SUITE_TASKS}


def paired_task(task: int) -> int:
    """Task-L[i] <-> Task-R[i]."""
    g = group_of(task)
    other = "R" if g == "L" else "L"
    return GROUPS[other][GROUPS[g].index(task)]


class ViewFollower:
    """A :class:`~dill_cli.interface.ChunkPolicy` that executes the task of the observed view's group."""

    def __init__(self, left_range: list[float], right_range: list[float]):
        self.left_range, self.right_range = list(left_range), list(right_range)
        self.expert = SuiteExpert()

    def reset(self) -> None:
        self.expert.reset()

    def target_task(self, commanded: int, azimuth: float) -> int:
        """The task it executes when ``commanded`` is asked for at view ``azimuth``."""
        g = view_group(azimuth, self.left_range, self.right_range)
        return paired_task(commanded) if g is not None and g != group_of(commanded) else commanded

    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        if instruction not in _BY_INSTRUCTION:
            raise ValueError(f"the view-follower only knows the suite's instructions, got {instruction!r}")
        azimuth = float(np.asarray(observation.privileged["camera_azimuth"]).reshape(-1)[0])
        task = self.target_task(_BY_INSTRUCTION[instruction], azimuth)
        return self.expert.predict_chunk(observation, SUITE_TASKS[task].instruction)
