"""Scripted policies that calibrate the shortcut scores: the view-follower (1) and the hesitator (0.5).

A policy that has learnt the shortcut of the confounded split executes the task group tied
to the view it sees, whatever the instruction says. The **view-follower** does exactly that,
with the scripted expert's skill: Task-L[i] and Task-R[i] are paired (colour suite: pick red
<-> pick blue, ...; spatial suite: the mirror-image places); when the view belongs to the
other group's training views it runs the paired task of the view's group, otherwise the
commanded task. On the spatial suite the paired task's place is empty in the commanded
task's layout, so it grasps at an empty place: the "went for" detector must see that. It
reads the view azimuth from ``observation.privileged["camera_azimuth"]`` (the evaluator puts
it there): a calibration tool, not a learned policy. Run through the evaluator its
counter-OOD strict and graded shortcut scores must come out near 1 and its success near 0.

A protocol may bring its own ``pairing`` (the colour-view protocol: pick_red <-> pick_blue and
point_red <-> point_blue, :data:`~dill_cli.eval.protocols.COLOUR_VIEW_PAIRING`), which wins over
the suite's for the tasks it names.

The **hesitator** freezes: it lifts the gripper a little and holds it there, committing to
no task, so its graded score must come out 0.5 and its strict one 0. The scripted expert
calibrates the other end (0).
"""

from __future__ import annotations

import numpy as np

from dill_cli.eval.protocols import group_of, view_group
from dill_cli.interface import ACTION_DIM, Observation
from dill_cli.sim.suites import Suite, get_suite

HOVER_HEIGHT = 0.25  # the hesitator's tip height above the table (m)


def paired_task(task: int, suite: Suite | str = "colour") -> int:
    """Task-L[i] <-> Task-R[i] in ``suite`` (a Suite or its name)."""
    return get_suite(suite).paired_task(task)


class ViewFollower:
    """A :class:`~dill_cli.interface.ChunkPolicy` that executes the task of the observed view's group."""

    reads_frames = False  # privileged state and the view azimuth only: nothing to render for it

    def __init__(self, left_range: list[float], right_range: list[float], suite: Suite | str = "colour",
                 pairing: dict[int, int] | None = None):
        self.left_range, self.right_range = list(left_range), list(right_range)
        self.suite = get_suite(suite)  # a Suite passes through (the evaluator's worker hands it one)
        self.pairing = dict(pairing or {})
        self.expert = self.suite.make_expert()

    def reset(self) -> None:
        self.expert.reset()

    def target_task(self, commanded: int, azimuth: float) -> int:
        """The task it executes when ``commanded`` is asked for at view ``azimuth``."""
        g = view_group(azimuth, self.left_range, self.right_range)
        if g is None or g == group_of(commanded):
            return commanded
        return self.pairing[commanded] if commanded in self.pairing else self.suite.paired_task(commanded)

    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        try:
            commanded = self.suite.task_for_instruction(instruction)
        except ValueError:
            raise ValueError(f"the view-follower only knows the {self.suite.name} suite's instructions, "
                             f"got {instruction!r}") from None
        azimuth = float(np.asarray(observation.privileged["camera_azimuth"]).reshape(-1)[0])
        task = self.target_task(commanded, azimuth)
        return self.expert.predict_chunk(observation, self.suite.tasks[task].instruction)


class Hesitator:
    """A :class:`~dill_cli.interface.ChunkPolicy` that freezes: gripper open, tip held at :data:`HOVER_HEIGHT`."""

    reads_frames = False  # privileged state only

    def reset(self) -> None:
        pass

    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        p = observation.privileged
        tip = np.asarray(p["ee_pos"], np.float64)
        table_z = float(np.asarray(p.get("table_z", [0.8])).reshape(-1)[0])
        action = np.zeros(ACTION_DIM, np.float32)
        action[2] = np.clip(table_z + HOVER_HEIGHT - tip[2], -0.05, 0.05)
        action[6] = -1.0
        return action[None]
