"""Shared fixtures: synthetic episode records keep store tests independent of simulators."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from dill_cli.sim.base import CameraPose, segmentation_labels
from dill_cli.sim.recording import CameraTrack, EpisodeRecord


def make_record(seed: int = 0, steps: int = 6, size: int = 16, cameras=("az000", "az045")) -> EpisodeRecord:
    rng = np.random.default_rng(seed)
    tracks = {
        name: CameraTrack(CameraPose(azimuth=float(i * 45)),
                          rng.integers(0, 256, (steps, size, size, 3), dtype=np.uint8),
                          rng.integers(0, 6, (steps, size, size), dtype=np.uint8))
        for i, name in enumerate(cameras)
    }
    return EpisodeRecord(simulator="robosuite", task_id="suite/pick_red", instruction="pick up the red cube",
                         seed=seed, success=True, actions=rng.normal(size=(steps, 7)).astype(np.float32),
                         proprio=rng.normal(size=(steps, 9)).astype(np.float32),
                         states=rng.normal(size=(steps, 20)), cameras=tracks,
                         segmentation_labels=segmentation_labels(["red", "green"]), view_azimuth=0.0,
                         attrs={"executed_task": 0})


@pytest.fixture
def record_factory():
    return make_record
