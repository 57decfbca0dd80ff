"""The one small interface every simulator adapter implements.

Simulators and models never meet: an adapter speaks numpy only. Everything a stage
needs from a simulator goes through :class:`SimAdapter`:

* ``reset(seed)`` / ``step(action)`` with the common action convention
  (end-effector delta pose + gripper, see :data:`ACTION_DIM`);
* ``render()`` of the configured cameras as RGB + *semantic* segmentation
  (label ids from :data:`SEMANTIC_LABELS`, objects from :data:`FIRST_OBJECT_LABEL` on;
  ``segmentation=False``: RGB only, ``seg`` all zeros);
* ``get_state()`` / ``set_state()`` for replay and re-rendering from another camera;
* ``set_camera(name, pose)`` to place a camera on a sphere around the workspace.
"""

from __future__ import annotations

import abc
import math
from dataclasses import asdict, dataclass, field
from typing import Sequence

import numpy as np

from dill_cli.interface import ACTION_DIM, Frame, Observation  # noqa: F401 - re-exported

#: Semantic region ids shared by every simulator. Ids >= FIRST_OBJECT_LABEL are the task
#: objects, in the order of the adapter's ``object_names``.
SEMANTIC_LABELS: dict[int, str] = {0: "background", 1: "floor", 2: "table", 3: "robot"}
FIRST_OBJECT_LABEL = 4


def segmentation_labels(object_names: Sequence[str]) -> dict[int, str]:
    """The full id -> region name map for a scene with these objects."""
    labels = dict(SEMANTIC_LABELS)
    for i, name in enumerate(object_names):
        labels[FIRST_OBJECT_LABEL + i] = name
    return labels


@dataclass(frozen=True)
class CameraPose:
    """A camera on a sphere around ``target``, looking at it.

    ``azimuth`` is measured in degrees counter-clockwise seen from above, from the
    world +x axis (for the robot at -x facing +x, azimuth 0 faces the robot);
    ``elevation`` is the angle above the horizontal plane through ``target``;
    ``roll`` turns the image about the optical axis; ``fovy`` is the vertical field of
    view in degrees.
    """

    azimuth: float
    elevation: float = 35.0
    distance: float = 1.2
    roll: float = 0.0
    fovy: float = 45.0
    target: tuple[float, float, float] = (0.0, 0.0, 0.8)

    def position(self) -> np.ndarray:
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        offset = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        return np.asarray(self.target, dtype=np.float64) + self.distance * offset

    def cam_to_world(self) -> np.ndarray:
        """4x4 camera-to-world transform in the OpenGL convention.

        Camera axes: +x right, +y up, looking along -z (MuJoCo's convention; SAPIEN's
        adapter converts).
        """
        pos = self.position()
        forward = np.asarray(self.target, dtype=np.float64) - pos
        forward /= np.linalg.norm(forward)
        world_up = np.array([0.0, 0.0, 1.0])
        right = np.cross(forward, world_up)
        if np.linalg.norm(right) < 1e-8:  # looking straight down: any right works
            right = np.array([0.0, -1.0, 0.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        r = math.radians(self.roll)
        right, up = (math.cos(r) * right + math.sin(r) * up, -math.sin(r) * right + math.cos(r) * up)
        mat = np.eye(4)
        mat[:3, 0], mat[:3, 1], mat[:3, 2], mat[:3, 3] = right, up, -forward, pos
        return mat

    def to_dict(self) -> dict:
        d = asdict(self)
        d["target"] = list(self.target)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "CameraPose":
        d = dict(d)
        if "target" in d:
            d["target"] = tuple(float(x) for x in d["target"])
        return cls(**d)


@dataclass(frozen=True)
class Lighting:
    """A change of a scene's lights relative to the scene's own (the default is no change).

    ``intensity`` and ``colour`` multiply every light's diffuse, specular and ambient
    colour (the camera headlight's too): ``intensity`` 0.5 halves the light, ``colour``
    (1, 0.8, 0.6) makes it warm. ``tilt`` turns the direction of the scene's lights by
    that many degrees about the horizontal axis at ``tilt_azimuth`` degrees (same
    convention as :class:`CameraPose`), so the light falls in from another side.
    """

    intensity: float = 1.0
    colour: tuple[float, float, float] = (1.0, 1.0, 1.0)
    tilt: float = 0.0
    tilt_azimuth: float = 0.0

    def is_identity(self) -> bool:
        return self.intensity == 1.0 and tuple(self.colour) == (1.0, 1.0, 1.0) and self.tilt == 0.0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["colour"] = list(self.colour)
        return d


@dataclass
class StepResult:
    success: bool
    info: dict = field(default_factory=dict)


class SimAdapter(abc.ABC):
    """A simulator scene with one task, cameras and the common action convention."""

    #: "robosuite" or "maniskill"
    simulator: str = ""

    def __init__(self, task_id: str, instruction: str, resolution: int, cameras: dict[str, CameraPose]):
        self.task_id = task_id
        self.instruction = instruction
        self.resolution = int(resolution)
        self.cameras: dict[str, CameraPose] = dict(cameras)

    # --- episode ---------------------------------------------------------------
    @abc.abstractmethod
    def reset(self, seed: int) -> None:
        """Start an episode whose initial state is a pure function of ``seed``."""

    @abc.abstractmethod
    def step(self, action: np.ndarray) -> StepResult:
        """Apply one common-convention action (see :data:`ACTION_DIM`)."""

    @abc.abstractmethod
    def success(self) -> bool:
        """Whether the task of this adapter is achieved in the current state."""

    # --- observation -----------------------------------------------------------
    @abc.abstractmethod
    def render(self, cameras: Sequence[str] | None = None, segmentation: bool = True) -> dict[str, Frame]:
        """RGB + semantic segmentation of the named cameras (all configured ones by default).
        ``segmentation=False``: the caller reads RGB only; ``seg`` is all zeros and the adapter
        skips what only the segmentation needs (the RGB is the same)."""

    @abc.abstractmethod
    def privileged(self) -> dict[str, np.ndarray]:
        """Ground truth for experts and success/executed-task detectors (object poses, ...)."""

    def observe(self, cameras: Sequence[str] | None = None, segmentation: bool = True) -> Observation:
        """Everything a policy or an expert may look at, at the current state. ``cameras=()``:
        proprioception and privileged state only, nothing rendered; ``segmentation``: as in :meth:`render`."""
        frames = self.render(cameras, segmentation) if cameras is None or len(cameras) else {}
        return Observation(frames=frames, proprio=self.proprio(), privileged=self.privileged())

    @abc.abstractmethod
    def proprio(self) -> np.ndarray:
        """Proprioception (float32): end-effector position (3), quaternion wxyz (4), gripper opening (>=1), joints."""

    @abc.abstractmethod
    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector position (3,) and rotation matrix (3, 3) in the world frame."""

    @property
    @abc.abstractmethod
    def object_names(self) -> list[str]:
        """Task objects, in segmentation-label order."""

    @property
    def segmentation_labels(self) -> dict[int, str]:
        return segmentation_labels(self.object_names)

    # --- cameras -----------------------------------------------------------------
    @abc.abstractmethod
    def set_camera(self, name: str, pose: CameraPose) -> None:
        """Add camera ``name`` at ``pose``, or move it there if it exists."""

    def set_resolution(self, resolution: int) -> None:
        """Render square images of ``resolution`` pixels from now on."""
        self.resolution = int(resolution)

    def keep_cameras(self, names: Sequence[str]) -> None:
        """Stop rendering every camera not in ``names``."""
        for name in [n for n in self.cameras if n not in names]:
            del self.cameras[name]

    def configure_cameras(self, cameras: dict[str, CameraPose], resolution: int) -> None:
        """Render exactly ``cameras`` at ``resolution`` from now on."""
        self.set_resolution(resolution)
        self.keep_cameras(list(cameras))
        for name, pose in cameras.items():
            self.set_camera(name, pose)

    # --- replay --------------------------------------------------------------------
    @abc.abstractmethod
    def get_state(self) -> np.ndarray:
        """Flat float64 simulator state, enough to re-render the scene exactly."""

    @abc.abstractmethod
    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state` (rendering then shows that state)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Free simulator resources."""

    def __enter__(self) -> "SimAdapter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
