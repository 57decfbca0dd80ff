"""What an episode did, decided from the whole episode (both benchmark suites share it).

An evaluation episode ends on the commanded task's success or at the step limit, never on
the first latch of another task's predicate, and its outcome is decided afterwards with an
explicit priority: what was *completed* beats what was only *committed to* (an object
lifted, a grasp at a task's place), which beats what was only *approached*. The suites'
detectors (:mod:`dill_cli.sim.suites.colour`, :mod:`dill_cli.sim.suites.spatial`) fill this record; the
evaluator scores it (:mod:`dill_cli.eval.metrics`).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Stages of commitment, strongest first.
STAGES: tuple[str, ...] = ("completed", "lifted", "grasped", "approached", "none")


@dataclass(frozen=True)
class EpisodeOutcome:
    """The outcome of one episode.

    ``executed``: the task completed (None: none). ``went_for``: the task the policy
    committed to: the completed one, else the one whose object it lifted, else the one at
    whose place it grasped (None: it committed to nothing). ``stage``: the strongest stage
    reached (:data:`STAGES`). ``approached``: the task whose place it came closest to
    without committing (only for stage ``approached``).
    """

    executed: int | None = None
    went_for: int | None = None
    stage: str = "none"
    approached: int | None = None

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(f"unknown outcome stage {self.stage!r} (known: {', '.join(STAGES)})")

    def to_dict(self) -> dict:
        return {"executed": self.executed, "went_for": self.went_for, "stage": self.stage, "approached": self.approached}
