"""Scripted experts for the robosuite scenes, as :class:`~dill_cli.interface.ChunkPolicy`.

Experts read only ``observation.privileged`` (ground-truth poses from the adapter's
``privileged()``: ``ee_pos``, ``ee_quat``, ``gripper_opening``, ``<object>_pos``,
``<object>_quat``, ``<object>_size``) and parse the instruction text to know what to do,
so the same object can be evaluated as a policy (``RecedingHorizon(expert, 1)``):

* "pick up the red cube" / "lift the red cube": grasp the cube from above and lift it;
* "point at the red cube": hold the closed gripper just above the cube;
* "stack the red cube on the green cube": pick the first, place it on the second.

Each is a small phase machine advanced once per ``predict_chunk`` call (run it with
``replan_every=1``); a chunk of K > 1 extrapolates the current phase open loop.

``python benchmarks/bench_suites.py --seeds N`` prints the success table.
"""

from __future__ import annotations

import re

import numpy as np

from dill_cli.interface import ACTION_DIM, Observation

_COLOURS = ("red", "green", "blue", "yellow", "purple")
MAX_STEP = 0.05  # metres per action (the adapter's OSC clip)
OPEN, CLOSED = -1.0, 1.0
APPROACH_ABOVE = 0.08  # pre-grasp height of the tip above the cube top
POINT_ABOVE = 0.03  # pointing height of the tip above the cube top
LIFT_TO = 0.15  # lift the cube's centre this far above where it rested


def parse_instruction(instruction: str) -> tuple[str, list[str]]:
    """(verb, colours named in order) of an instruction; verb in pick/point/stack."""
    text = instruction.lower()
    colours = [m.group(1) for m in re.finditer(r"\b(" + "|".join(_COLOURS) + r")\b", text)]
    if "stack" in text or " on the " in text:
        verb = "stack"
    elif "point" in text:
        verb = "point"
    elif "pick" in text or "lift" in text or "grasp" in text:
        verb = "pick"
    else:
        raise ValueError(f"cannot parse instruction {instruction!r}")
    if not colours or (verb == "stack" and len(colours) < 2):
        raise ValueError(f"instruction {instruction!r} names no (or too few) cube colours")
    return verb, colours


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _rotvec(r: np.ndarray) -> np.ndarray:
    """Axis-angle vector of a rotation matrix."""
    cos = np.clip((np.trace(r) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(cos)
    if angle < 1e-8:
        return np.zeros(3)
    if np.pi - angle < 1e-4:  # near 180 deg: axis from the diagonal
        axis = np.sqrt(np.maximum((np.diag(r) + 1) / 2, 0))
        axis *= np.sign(np.array([1.0, r[0, 1] + 1e-12, r[0, 2] + 1e-12]))
        return axis / np.linalg.norm(axis) * angle
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (2 * np.sin(angle))
    return axis * angle


def _yaw(q: np.ndarray) -> float:
    m = _quat_to_mat(q)
    return float(np.arctan2(m[1, 0], m[0, 0]))


def _down(theta: float) -> np.ndarray:
    """Gripper pointing straight down, turned by ``theta`` about the world z axis."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, -1.0])


class SuiteExpert:
    """Pick / point / stack expert for any cube colour (see module docstring)."""

    #: it reads privileged state only: an evaluator need not render for it
    reads_frames = False

    def __init__(self, chunk_size: int = 1, gain: float = 1.5):
        self.chunk_size = int(chunk_size)
        self.gain = float(gain)
        self.reset()

    def reset(self) -> None:
        self._phase = "approach"
        self._count = 0
        self._rest_z: dict[str, float] = {}
        self._yaw: float | None = None
        self._key: str | None = None
        self._last_opening: float | None = None

    # --- helpers --------------------------------------------------------------------------
    def _target_yaw(self, p: dict, obj: str, ee_quat: np.ndarray) -> float:
        """Gripper yaw that matches the cube's faces, the closest (mod 90 deg) to the current one."""
        # The EE x axis of a down-pointing gripper at yaw theta is (cos, sin, 0).
        m = _quat_to_mat(ee_quat)
        cur = float(np.arctan2(m[1, 0], m[0, 0]))
        cube = _yaw(p[f"{obj}_quat"])
        k = np.round((cur - cube) / (np.pi / 2))
        return cube + k * np.pi / 2

    def _action(self, ee: np.ndarray, ee_quat: np.ndarray, target: np.ndarray, grip: float) -> np.ndarray:
        delta = self.gain * (target - ee)
        n = np.linalg.norm(delta)
        if n > MAX_STEP:
            delta *= MAX_STEP / n
        rot = _rotvec(_down(self._yaw) @ _quat_to_mat(ee_quat).T) if self._yaw is not None else np.zeros(3)
        return np.concatenate([delta, np.clip(rot, -0.5, 0.5), [grip]])

    # --- policy --------------------------------------------------------------------------
    def predict_chunk(self, observation: Observation, instruction: str) -> np.ndarray:
        p = observation.privileged
        verb, colours = parse_instruction(instruction)
        obj = f"{colours[0]}_cube"
        if f"{obj}_pos" not in p:
            raise ValueError(f"the scene has no {colours[0]} cube (instruction {instruction!r})")
        for name in [f"{c}_cube" for c in colours]:
            self._rest_z.setdefault(name, float(p[f"{name}_pos"][2]))
        ee, ee_quat = np.asarray(p["ee_pos"], np.float64), np.asarray(p["ee_quat"], np.float64)
        if self._yaw is None or self._key != instruction:
            self._key = instruction
            self._yaw = self._target_yaw(p, obj, ee_quat)
        pos = np.asarray(p[f"{obj}_pos"], np.float64)
        half = float(np.asarray(p[f"{obj}_size"])[2]) or 0.02
        if verb == "point":
            action = self._point(ee, ee_quat, pos, half)
        else:
            place = None
            if verb == "stack":
                base = f"{colours[1]}_cube"
                bpos = np.asarray(p[f"{base}_pos"], np.float64)
                bhalf = float(np.asarray(p[f"{base}_size"])[2]) or 0.02
                place = bpos + np.array([0, 0, bhalf + half + 0.005])
            action = self._pick(ee, ee_quat, pos, half, obj, float(p["gripper_opening"][0]), place)
        self._count += 1
        target, grip = action
        chunk = [self._action(ee, ee_quat, target, grip)]
        virtual = ee.copy()
        for _ in range(self.chunk_size - 1):
            # Open-loop continuation of the current phase: assume each step reaches its goal.
            virtual = virtual + chunk[-1][:3]
            nxt = self._action(virtual, ee_quat, target, grip)
            nxt[3:6] = 0.0
            chunk.append(nxt)
        return np.asarray(chunk, dtype=np.float32).reshape(-1, ACTION_DIM)

    def _goto(self, phase: str) -> None:
        self._phase, self._count = phase, 0

    def _point(self, ee, ee_quat, pos, half) -> tuple[np.ndarray, float]:
        target = pos + np.array([0, 0, half + POINT_ABOVE])
        return target, CLOSED

    def _pick(self, ee, ee_quat, pos, half, obj, opening, place) -> tuple[np.ndarray, float]:
        """(tip target, gripper command) of the current pick/stack phase."""
        top = pos[2] + half
        horiz = np.linalg.norm(ee[:2] - pos[:2])
        if self._phase == "approach":
            target = np.array([pos[0], pos[1], top + APPROACH_ABOVE])
            if horiz < 0.01 and abs(ee[2] - target[2]) < 0.02:
                self._goto("descend")
            return target, OPEN
        if self._phase == "descend":
            target = pos + np.array([0, 0, -0.005])
            if horiz > 0.03:  # the cube moved away (pushed): approach again
                self._goto("approach")
            elif abs(ee[2] - target[2]) < 0.01 and horiz < 0.012:
                self._goto("close")
            return target, OPEN
        if self._phase == "close":
            # Squeeze until the fingers stop moving (they rest on the cube), at least 2 steps.
            settled = self._last_opening is not None and self._last_opening - opening < 0.002
            self._last_opening = opening
            if self._count >= 6 or (self._count >= 2 and settled):
                self._goto("lift")
            return ee, CLOSED
        rest = self._rest_z[obj]
        if self._phase == "lift":
            if place is None:
                return np.array([ee[0], ee[1], rest + LIFT_TO]), CLOSED
            carry_z = max(place[2] + 0.06, rest + 0.08)
            if ee[2] > carry_z - 0.02:
                self._goto("carry")
            return np.array([ee[0], ee[1], carry_z + 0.01]), CLOSED
        # Stacking only from here on; offsets are of the held cube relative to the tip.
        offset = ee - pos
        if self._phase == "carry":
            goal = np.array([place[0], place[1], place[2] + 0.06]) + offset
            if np.linalg.norm(pos[:2] - place[:2]) < 0.008:
                self._goto("lower")
            return goal, CLOSED
        if self._phase == "lower":
            goal = place + offset
            if pos[2] - place[2] < 0.008 or self._count > 12:
                self._goto("release")
            return goal, CLOSED
        if self._phase == "release":
            if self._count >= 3:
                self._goto("retreat")
            return ee, OPEN
        return ee + np.array([0, 0, 0.05]), OPEN


#: The robosuite source tasks use the same expert: their instructions name the cubes.
LiftExpert = SuiteExpert
StackExpert = SuiteExpert
