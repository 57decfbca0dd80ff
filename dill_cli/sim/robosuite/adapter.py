"""robosuite behind :class:`~dill_cli.sim.base.SimAdapter`, configured to be fast on a CPU.

What this module does differently from a plain ``robosuite.make`` and why:

* **No robosuite renderer.** The environment is built with
  ``has_offscreen_renderer=False, use_camera_obs=False`` and rendered here through one
  ``MjrContext`` whose offscreen buffer is exactly the image size, with shadows,
  reflections, skybox and multisampling off (robosuite's defaults: a 640x480 buffer,
  4x multisampling and a 4096^2 shadow map for every frame).
* **Soft resets.** ``hard_reset=False``: robosuite's default re-parses the XML and
  recompiles the model at every ``reset()`` (~1.3 s here), which dominated short
  episodes and explains the ~1.8 steps/s first measured.
* **Cheap robot geometry.** The Panda's visual meshes (182k triangles, ~30 of ~37 ms per
  64x64 frame) are hidden from the renderer and its collision meshes are drawn instead,
  recoloured in the Panda's white/dark-grey scheme; visual geoms have no contacts, so
  the physics is unchanged. ``robot_render="visual"`` restores the original look.
* **Control without robosuite's per-substep plumbing.** :meth:`RobosuiteAdapter.step` runs
  robosuite's OSC + gripper control step through :mod:`dill_cli.sim.robosuite.control`: the same
  expressions and compiled kernels, the same physics bit for bit, without the name lookups,
  repeated limit computations, observable updates and observation dict of ``env.step``: ~11
  instead of ~21 ms per 10 Hz step on the 2-core CPU; ``use_fast_control(False)`` goes back to
  ``env.step``.
* **Camera slots.** MuJoCo cannot add a camera to a compiled model, so every
  environment gets :data:`NUM_CAMERA_SLOTS` spare world cameras in its XML;
  :meth:`RobosuiteAdapter.set_camera` binds a name to a slot and moves it.
* **In-simulator perturbations** (the robustness protocol): :meth:`RobosuiteAdapter.set_lighting`
  rescales, tints and turns the model's lights, :meth:`RobosuiteAdapter.set_region_textures`
  paints new pictures into the wall / floor / table textures and re-uploads them to the
  renderer. Both restore the model's own values exactly when given nothing, so unperturbed
  images stay byte-identical.

Action convention (common 7-D action -> OSC_POSE): the arm controller is configured with
``input_ref_frame="world"`` and identical input and output limits, so robosuite's
``scale_action`` is the identity and the first six numbers are exactly the world-frame
goal delta in metres and axis-angle radians that OSC adds to the *achieved* end-effector
pose at each control step (clipped to +-:data:`MAX_DPOS` m and +-:data:`MAX_DROT` rad per
step). The gripper number goes straight to robosuite's gripper (-1 open, 1 closed).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import atexit
import logging
import sys
import types
import weakref
from typing import Callable, Mapping, Sequence

import numpy as np

from dill_cli.sim.base import FIRST_OBJECT_LABEL, CameraPose, Frame, Lighting, SimAdapter, StepResult

#: Spare world cameras added to every environment's XML (see module docstring).
NUM_CAMERA_SLOTS = 8
#: Per-control-step clip of the position delta (metres) and rotation delta (radians).
MAX_DPOS = 0.05
MAX_DROT = 0.5
#: Default control frequency (Hz): few, larger steps keep episodes short; rendering
#: one frame per step is the dominant cost.
CONTROL_FREQ = 10

_HIDDEN_GROUP = 5  # geom group that the renderer never shows
_SHOWN_GROUP = 1

# Label ids, shared with every simulator (dill_cli.sim.base.SEMANTIC_LABELS).
_BACKGROUND, _FLOOR, _TABLE, _ROBOT = 0, 1, 2, 3
#: Background regions whose textures :meth:`RobosuiteAdapter.set_region_textures` replaces,
#: by semantic label (walls are labelled background).
TEXTURE_REGIONS: dict[str, int] = {"wall": _BACKGROUND, "floor": _FLOOR, "table": _TABLE}


def import_robosuite():
    """Import robosuite quietly and return the module.

    robosuite logs a screenful of INFO/WARNING lines at import and at every ``make``; its
    own mechanism for settings is a ``robosuite.macros_private`` module, which we provide
    in memory (console logging at ERROR) when the user has none of their own.
    """
    if "robosuite" not in sys.modules:
        import importlib.util

        spec = importlib.util.find_spec("robosuite")
        private = os.path.join(os.path.dirname(spec.origin), "macros_private.py") if spec and spec.origin else ""
        if not os.path.exists(private) and "robosuite.macros_private" not in sys.modules:
            mod = types.ModuleType("robosuite.macros_private")
            mod.CONSOLE_LOGGING_LEVEL = "ERROR"
            mod.FILE_LOGGING_LEVEL = None
            sys.modules["robosuite.macros_private"] = mod
    import robosuite

    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    logging.getLogger("robosuite").setLevel(logging.ERROR)
    return robosuite


def controller_config() -> dict:
    """OSC_POSE composite-controller config whose action scaling is the identity, in the world frame."""
    robosuite = import_robosuite()
    cfg = robosuite.load_composite_controller_config(controller="BASIC", robot="Panda")
    arm = cfg["body_parts"]["right"]
    limits = [MAX_DPOS] * 3 + [MAX_DROT] * 3
    arm.update(
        input_max=limits, input_min=[-x for x in limits], output_max=limits, output_min=[-x for x in limits],
        input_ref_frame="world", input_type="delta",
    )
    return cfg


def with_camera_slots(env_cls: type) -> type:
    """A subclass of a robosuite environment class that adds the spare camera slots to its XML."""

    class _WithSlots(env_cls):  # type: ignore[misc, valid-type]
        def _load_model(self):
            super()._load_model()
            import xml.etree.ElementTree as ET

            for i in range(NUM_CAMERA_SLOTS):
                # Parked high above the scene until set_camera binds the slot.
                ET.SubElement(self.model.worldbody, "camera", name=f"dill_cam{i}", mode="fixed",
                              pos="0 0 3", quat="1 0 0 0", fovy="45")

    _WithSlots.__name__ = _WithSlots.__qualname__ = env_cls.__name__
    return _WithSlots


def make_env(env_cls: type | str, control_freq: int = CONTROL_FREQ, **kwargs):
    """Build a robosuite environment (class or registered name) with the fast settings."""
    robosuite = import_robosuite()
    if isinstance(env_cls, str):
        from robosuite.environments.base import REGISTERED_ENVS

        env_cls = REGISTERED_ENVS[env_cls]
    opts = dict(
        robots="Panda", controller_configs=controller_config(), has_renderer=False, has_offscreen_renderer=False,
        use_camera_obs=False, hard_reset=False, control_freq=control_freq, ignore_done=True, horizon=10_000,
    )
    # seed=0: robosuite draws some object sizes while building the model (Lift's and Stack's
    # cubes: 2.0-2.2 cm) from env.rng, unseeded by default; soft resets keep that model for
    # every episode, so an unseeded build would make episodes differ between processes.
    opts = dict(opts, seed=0)
    opts.update(kwargs)
    del robosuite
    return with_camera_slots(env_cls)(**opts)


def _mat_to_quat(mat: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(mat, dtype=np.float64).reshape(9))
    return q


_LIVE_RENDERERS: "weakref.WeakSet[FastRenderer]" = weakref.WeakSet()
_ATEXIT_REGISTERED = False


def _close_renderers() -> None:
    # EGL contexts freed by the garbage collector at interpreter exit raise noisy errors
    # (mujoco's own atexit hook has terminated the EGL display by then): free them first.
    for r in list(_LIVE_RENDERERS):
        try:
            r.close()
        except Exception:  # noqa: BLE001 - best effort at exit
            pass


class FastRenderer:
    """RGB + semantic segmentation of a MuJoCo model through one small offscreen context.

    ``geom_label`` maps MuJoCo geom ids to semantic label ids; everything else (sky,
    unlabelled geoms) is 0.
    """

    def __init__(self, model, data, size: int, geom_label: np.ndarray):
        import mujoco

        self._mj = mujoco
        self.model, self.data, self.size = model, data, int(size)
        self.geom_label = np.asarray(geom_label, dtype=np.uint8)
        # The offscreen framebuffer is allocated from these at context creation: keep it
        # exactly as big as the images, and single-sampled.
        model.vis.global_.offwidth = self.size
        model.vis.global_.offheight = self.size
        model.vis.quality.offsamples = 0
        self._gl = mujoco.GLContext(self.size, self.size)
        global _ATEXIT_REGISTERED
        if not _ATEXIT_REGISTERED:  # after mujoco's eglTerminate hook, so that it runs before it
            atexit.register(_close_renderers)
            _ATEXIT_REGISTERED = True
        self._gl.make_current()
        self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        flags = mujoco.mjtRndFlag
        for f in (flags.mjRND_SHADOW, flags.mjRND_REFLECTION, flags.mjRND_SKYBOX, flags.mjRND_FOG, flags.mjRND_HAZE):
            self._scene.flags[f] = 0
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[:] = 0
        self._opt.geomgroup[_SHOWN_GROUP] = 1
        self._opt.sitegroup[:] = 0  # robosuite's sites (grip markers, ...) are not scenery
        self._pert = mujoco.MjvPerturb()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, self.size, self.size)
        self._rgb = np.empty((self.size, self.size, 3), np.uint8)
        self._ids = np.empty((self.size, self.size, 3), np.uint8)
        _LIVE_RENDERERS.add(self)

    def render(self, camera_id: int, segmentation: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Upright (H, W, 3) uint8 RGB and (H, W) uint8 label image from model camera ``camera_id``
        (``segmentation=False``: no second pass, the label image is all zeros)."""
        mj = self._mj
        self._gl.make_current()
        mj.mj_camlight(self.model, self.data)  # camera poses may have been moved since the last forward
        self._cam.fixedcamid = camera_id
        mj.mjv_updateScene(self.model, self.data, self._opt, self._pert, self._cam, mj.mjtCatBit.mjCAT_ALL, self._scene)
        mj.mjr_render(self._rect, self._scene, self._ctx)
        mj.mjr_readPixels(self._rgb, None, self._rect, self._ctx)
        if not segmentation:
            return np.ascontiguousarray(self._rgb[::-1]), np.zeros((self.size, self.size), np.uint8)
        # Second pass, same scene: flat colours that encode (scene geom index + 1).
        flags = mj.mjtRndFlag
        self._scene.flags[flags.mjRND_SEGMENT] = 1
        self._scene.flags[flags.mjRND_IDCOLOR] = 1
        mj.mjr_render(self._rect, self._scene, self._ctx)
        mj.mjr_readPixels(self._ids, None, self._rect, self._ctx)
        self._scene.flags[flags.mjRND_SEGMENT] = 0
        self._scene.flags[flags.mjRND_IDCOLOR] = 0
        n = self._scene.ngeom
        segid_label = np.zeros(n + 1, np.uint8)  # 0: nothing drawn -> background
        geom_type = int(mj.mjtObj.mjOBJ_GEOM)
        for g in self._scene.geoms[:n]:
            if g.segid >= 0 and g.objtype == geom_type:
                segid_label[g.segid + 1] = self.geom_label[g.objid]
        ids = self._ids.astype(np.int32)
        segid = ids[..., 0] | (ids[..., 1] << 8) | (ids[..., 2] << 16)
        seg = segid_label[np.minimum(segid, n)]
        # OpenGL rows start at the bottom: flip to the usual top-down image.
        return np.ascontiguousarray(self._rgb[::-1]), np.ascontiguousarray(seg[::-1])

    def upload_texture(self, texid: int) -> None:
        """Send model texture ``texid`` to the GPU again (the context copied it at creation)."""
        self._gl.make_current()
        self._mj.mjr_uploadTexture(self.model, self._ctx, int(texid))

    def close(self) -> None:
        if self._ctx is not None:
            self._gl.make_current()
            self._ctx.free()
            self._ctx = None
            self._gl.free()


class RobosuiteAdapter(SimAdapter):
    """One robosuite environment with the common action convention, cameras and labels.

    ``objects`` is an ordered mapping ``object name -> robosuite object`` (anything with
    ``root_body``; a ``size`` attribute, half extents, is reported when present): the
    order is the semantic-label order. ``success_fn(adapter)`` decides success.
    """

    simulator = "robosuite"

    def __init__(self, env, task_id: str, instruction: str, resolution: int, cameras: dict[str, CameraPose],
                 objects: dict, success_fn: Callable[["RobosuiteAdapter"], bool] | None = None,
                 robot_render: str = "collision"):
        super().__init__(task_id, instruction, resolution, {})
        import mujoco

        self._mj = mujoco
        self.env = env
        self.model = env.sim.model._model
        self.data = env.sim.data._data
        self._objects = dict(objects)
        self._success_fn = success_fn
        m = self.model
        self._obj_body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, o.root_body) for o in self._objects.values()]
        self._obj_size = [np.asarray(getattr(o, "size", (0, 0, 0)), np.float64)[:3] for o in self._objects.values()]
        robot = env.robots[0]
        self._eef_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, robot.gripper["right"].important_sites["grip_site"])
        self._arm_qpos = np.asarray(robot._ref_joint_pos_indexes)
        self._finger_qpos = np.asarray(robot._ref_gripper_joint_pos_indexes["right"])
        table_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "table")
        self.table_z = float(env.table_offset[2]) if hasattr(env, "table_offset") else float(m.body_pos[table_body][2])
        self.geom_label = self._label_geoms(robot.robot_model.root_body, table_body)
        self._setup_render_geometry(robot_render)
        self._slots: dict[str, int] = {}
        self._renderer: FastRenderer | None = None
        self._fast_control = None
        self.use_fast_control(True)
        # The model's own lights and textures, for exact restoration after a perturbation.
        head = m.vis.headlight
        self._light_defaults = {k: getattr(m, f"light_{k}").copy() for k in ("diffuse", "specular", "ambient", "dir")}
        self._headlight_defaults = {k: np.array(getattr(head, k)) for k in ("diffuse", "specular", "ambient")}
        self._region_tex = self._find_region_textures()
        self._tex_backup: dict[int, np.ndarray] = {}  # originals of the textures painted over so far
        for name, pose in cameras.items():
            self.set_camera(name, pose)

    # --- model preparation -----------------------------------------------------------
    def _ancestors(self, body: int):
        while True:
            yield body
            if body == 0:
                return
            body = int(self.model.body_parentid[body])

    def _label_geoms(self, robot_root: str, table_body: int) -> np.ndarray:
        """Semantic label of every geom, by the body it hangs from."""
        mj, m = self._mj, self.model
        robot_body = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, robot_root)
        labels = np.zeros(m.ngeom, np.uint8)
        for g in range(m.ngeom):
            chain = list(self._ancestors(int(m.geom_bodyid[g])))
            name = mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g) or ""
            if robot_body in chain:
                labels[g] = _ROBOT
            elif any(b in chain for b in self._obj_body):
                labels[g] = FIRST_OBJECT_LABEL + next(i for i, b in enumerate(self._obj_body) if b in chain)
            elif table_body in chain:
                labels[g] = _TABLE
            elif name == "floor" or m.geom_type[g] == mj.mjtGeom.mjGEOM_PLANE:
                labels[g] = _FLOOR
            else:
                labels[g] = _BACKGROUND  # walls and anything else
        self._robot_geoms = labels == _ROBOT
        return labels

    def _setup_render_geometry(self, robot_render: str) -> None:
        """Choose which geoms the renderer draws (groups only: contacts are untouched)."""
        if robot_render not in ("collision", "visual"):
            raise ValueError(f"robot_render must be 'collision' or 'visual', got {robot_render!r}")
        m = self.model
        group = m.geom_group.copy()
        shown = group == 1  # robosuite's visual geoms
        if robot_render == "collision":
            robot = self._robot_geoms
            shown = np.where(robot, group == 0, shown)
            # Panda look: white links, dark-grey hand, fingers and pedestal.
            dark = {"hand", "finger", "mount", "pedestal", "controller_box", "torso", "link7"}
            for g in np.flatnonzero(robot & shown):
                name = self._mj.mj_id2name(m, self._mj.mjtObj.mjOBJ_GEOM, g) or ""
                m.geom_rgba[g] = (0.25, 0.25, 0.27, 1.0) if any(k in name for k in dark) else (0.9, 0.9, 0.9, 1.0)
                m.geom_matid[g] = -1
        m.geom_group[:] = np.where(shown, _SHOWN_GROUP, _HIDDEN_GROUP)
        for i in range(m.nlight):
            m.light_castshadow[i] = 0

    def _find_region_textures(self) -> dict[str, list[int]]:
        """MuJoCo texture ids (RGB role) on the rendered geoms of each of :data:`TEXTURE_REGIONS`."""
        m, mj = self.model, self._mj
        role = int(mj.mjtTextureRole.mjTEXROLE_RGB)
        shown = m.geom_group == _SHOWN_GROUP
        out: dict[str, list[int]] = {}
        for region, label in TEXTURE_REGIONS.items():
            mats = {int(m.geom_matid[g]) for g in np.flatnonzero(shown & (self.geom_label == label))}
            out[region] = sorted({int(m.mat_texid[k, role]) for k in mats if k >= 0 and m.mat_texid[k, role] >= 0})
        return out

    # --- in-simulator perturbations ---------------------------------------------------
    def set_lighting(self, lighting: Lighting | None) -> None:
        """Light the scene with ``lighting`` relative to the model's own lights (None: restore them)."""
        m, head = self.model, self.model.vis.headlight
        for k, v in self._light_defaults.items():
            getattr(m, f"light_{k}")[:] = v
        for k, v in self._headlight_defaults.items():
            getattr(head, k)[:] = v
        if lighting is None or lighting.is_identity():
            return
        gain = float(lighting.intensity) * np.asarray(lighting.colour, np.float64)
        for k in ("diffuse", "specular", "ambient"):
            getattr(m, f"light_{k}")[:] = self._light_defaults[k] * gain
            getattr(head, k)[:] = self._headlight_defaults[k] * gain
        if lighting.tilt:
            # Rodrigues rotation of every light direction about a horizontal axis.
            a, t = np.radians(lighting.tilt_azimuth), np.radians(lighting.tilt)
            axis = np.array([np.cos(a), np.sin(a), 0.0])
            d = self._light_defaults["dir"]
            rot = d * np.cos(t) + np.cross(axis, d) * np.sin(t) + np.outer(d @ axis, axis) * (1 - np.cos(t))
            m.light_dir[:] = rot / np.linalg.norm(rot, axis=1, keepdims=True)

    @property
    def region_textures(self) -> dict[str, list[int]]:
        """Region name -> the MuJoCo texture ids that :meth:`set_region_textures` paints."""
        return {k: list(v) for k, v in self._region_tex.items()}

    def set_region_textures(self, images: Mapping[str, np.ndarray] | None) -> None:
        """Paint ``images`` (region -> (h, w, 3) uint8 picture) into the textures of those
        regions of :data:`TEXTURE_REGIONS`; every other region (all, for None) gets the model's
        own texture back, byte for byte. Pictures are stretched to each texture's size (every
        face of a cube texture gets the whole picture); changed textures are re-uploaded."""
        images = dict(images or {})
        unknown = sorted(set(images) - set(TEXTURE_REGIONS))
        if unknown:
            raise ValueError(f"unknown texture region {unknown[0]!r} (known: {', '.join(TEXTURE_REGIONS)})")
        m = self.model
        for region, texids in self._region_tex.items():
            for tex in texids:
                adr = int(m.tex_adr[tex])
                cur = m.tex_data[adr:adr + int(m.tex_width[tex] * m.tex_height[tex] * m.tex_nchannel[tex])]
                if region in images:
                    self._tex_backup.setdefault(tex, cur.copy())
                    new = self._fit_texture(np.asarray(images[region]), tex)
                elif tex in self._tex_backup:
                    new = self._tex_backup[tex]
                else:
                    continue  # never painted: still the model's own
                if not np.array_equal(cur, new):
                    cur[:] = new
                    if self._renderer is not None:
                        self._renderer.upload_texture(tex)

    def _fit_texture(self, image: np.ndarray, tex: int) -> np.ndarray:
        """``image`` as the flat data of model texture ``tex`` (its size, faces and channels)."""
        import cv2

        m = self.model
        w, h, c = int(m.tex_width[tex]), int(m.tex_height[tex]), int(m.tex_nchannel[tex])
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"texture images must be (h, w, 3) uint8, got {image.shape} {image.dtype}")
        faces = h // w if m.tex_type[tex] == self._mj.mjtTexture.mjTEXTURE_CUBE and h % w == 0 else 1
        face = cv2.resize(np.ascontiguousarray(image), (w, h // faces), interpolation=cv2.INTER_LINEAR)
        data = np.tile(face, (faces, 1, 1))
        if c == 4:
            data = np.concatenate([data, np.full(data.shape[:2] + (1,), 255, np.uint8)], axis=2)
        elif c == 1:
            data = cv2.cvtColor(data, cv2.COLOR_RGB2GRAY)[..., None]
        return data.reshape(-1)

    # --- episode ------------------------------------------------------------------------
    def reset(self, seed: int) -> None:
        """Deterministic reset: robosuite's placement and init-noise generator is re-seeded in place."""
        # The placement samplers hold a reference to env.rng, so reseed that very object.
        self.env.rng.bit_generator.state = np.random.default_rng(int(seed)).bit_generator.state
        np.random.seed(int(seed) % (2**32))
        self.env.reset()
        self._after_reset(int(seed))
        self.env.sim.forward()

    def _after_reset(self, seed: int) -> None:
        """Hook for subclasses that place objects themselves (called before the forward pass)."""

    def step(self, action: np.ndarray) -> StepResult:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (7,):
            raise ValueError(f"action must have 7 numbers, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action contains NaN or inf")
        cmd = np.concatenate([np.clip(a[:3], -MAX_DPOS, MAX_DPOS), np.clip(a[3:6], -MAX_DROT, MAX_DROT),
                              np.clip(a[6:], -1.0, 1.0)])
        if self._fast_control is not None:
            self._fast_control.step(cmd)
        else:
            self.env.step(cmd)
        # robosuite's lite physics ends a step with mj_step2, which integrates qpos after the
        # kinematics were computed: without this forward pass, images and object poses would
        # lag one substep behind the state (and a replay via set_state would differ).
        self._mj.mj_forward(self.model, self.data)
        return StepResult(success=self.success())

    def use_fast_control(self, on: bool = True) -> bool:
        """Step through :class:`~dill_cli.sim.robosuite.control.FastControl` (on: the default, where the
        environment's controllers are the configuration it reproduces) or through robosuite's own
        ``env.step`` (off); the same physics bit for bit, about half the CPU per step. Returns whether it is on."""
        from dill_cli.sim.robosuite.control import fast_control_for

        self._fast_control = fast_control_for(self.env) if on else None
        return self._fast_control is not None

    def success(self) -> bool:
        return bool(self._success_fn(self)) if self._success_fn is not None else False

    # --- observation -------------------------------------------------------------------
    def render(self, cameras: Sequence[str] | None = None, segmentation: bool = True) -> dict[str, Frame]:
        names = list(self.cameras) if cameras is None else list(cameras)
        if not names:
            return {}
        if self._renderer is None or self._renderer.size != self.resolution:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = FastRenderer(self.model, self.data, self.resolution, self.geom_label)
        out = {}
        for name in names:
            if name not in self._slots:
                raise KeyError(f"unknown camera '{name}' (configured: {', '.join(self.cameras)})")
            rgb, seg = self._renderer.render(self._slot_cam_id(self._slots[name]), segmentation)
            out[name] = Frame(rgb=rgb, seg=seg)
        return out

    def _slot_cam_id(self, slot: int) -> int:
        return self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_CAMERA, f"dill_cam{slot}")

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return (self.data.site_xpos[self._eef_site].copy(), self.data.site_xmat[self._eef_site].reshape(3, 3).copy())

    def gripper_opening(self) -> float:
        """Distance between the two finger joints (m): ~0.08 open, ~0 closed on nothing."""
        q = self.data.qpos[self._finger_qpos]
        return float(abs(q[0] - q[1])) if len(q) == 2 else float(np.sum(np.abs(q)))

    def proprio(self) -> np.ndarray:
        pos, mat = self.ee_pose()
        return np.concatenate([pos, _mat_to_quat(mat), [self.gripper_opening()], self.data.qpos[self._arm_qpos]]).astype(np.float32)

    def privileged(self) -> dict[str, np.ndarray]:
        """``ee_pos``, ``ee_quat`` (wxyz), ``gripper_opening``, ``table_z`` and, per object
        ``<name>``: ``<name>_pos``, ``<name>_quat`` (wxyz), ``<name>_size`` (half extents)."""
        pos, mat = self.ee_pose()
        out = {"ee_pos": pos, "ee_quat": _mat_to_quat(mat), "gripper_opening": np.array([self.gripper_opening()]),
               "table_z": np.array([self.table_z])}
        for name, body, size in zip(self._objects, self._obj_body, self._obj_size):
            out[f"{name}_pos"] = self.data.xpos[body].copy()
            out[f"{name}_quat"] = self.data.xquat[body].copy()
            out[f"{name}_size"] = size.copy()
        return out

    @property
    def object_names(self) -> list[str]:
        return list(self._objects)

    # --- cameras ------------------------------------------------------------------------
    def set_camera(self, name: str, pose: CameraPose) -> None:
        if name not in self._slots:
            if len(self._slots) >= NUM_CAMERA_SLOTS:
                raise ValueError(f"at most {NUM_CAMERA_SLOTS} cameras per robosuite scene")
            self._slots[name] = len(self._slots)
        cam = self._slot_cam_id(self._slots[name])
        mat = pose.cam_to_world()
        self.model.cam_pos[cam] = mat[:3, 3]
        self.model.cam_quat[cam] = _mat_to_quat(mat[:3, :3])
        self.model.cam_fovy[cam] = float(pose.fovy)
        self.cameras[name] = pose

    # --- replay -------------------------------------------------------------------------
    def get_state(self) -> np.ndarray:
        return np.asarray(self.env.sim.get_state().flatten(), dtype=np.float64)

    def set_state(self, state: np.ndarray) -> None:
        self.env.sim.set_state_from_flattened(np.asarray(state, dtype=np.float64))
        self.env.sim.forward()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.env is not None:
            self.env.close()
            self.env = None


def tabletop_scene_class(name: str, table_top_z: float, build_objects: Callable, place_objects: Callable) -> type:
    """A robosuite environment class: a 0.8 x 0.8 m table whose top is at ``table_top_z``, a Panda,
    and the objects ``build_objects(env)`` returns (a list of robosuite objects, built once with the
    model); every reset calls ``place_objects(env)`` to lay them out (from attributes the caller
    set on the env, e.g. a layout seed). It has no reward and no success of its own: the suites'
    detectors decide what an episode did."""
    import_robosuite()
    from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
    from robosuite.models.arenas import TableArena
    from robosuite.models.tasks import ManipulationTask

    class TabletopScene(ManipulationEnv):
        def __init__(self, **kwargs):
            self.table_full_size = (0.8, 0.8, 0.05)
            self.table_offset = np.array((0.0, 0.0, table_top_z))
            super().__init__(**kwargs)

        def _load_model(self):
            super()._load_model()
            robot = self.robots[0]
            robot.robot_model.set_base_xpos(robot.robot_model.base_xpos_offset["table"](self.table_full_size[0]))
            arena = TableArena(table_full_size=self.table_full_size, table_offset=self.table_offset)
            arena.set_origin([0, 0, 0])
            self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[r.robot_model for r in self.robots],
                                          mujoco_objects=build_objects(self))

        def _reset_internal(self):
            super()._reset_internal()
            place_objects(self)

        def reward(self, action=None):
            return 0.0

        def _check_success(self):
            return False

    TabletopScene.__name__ = TabletopScene.__qualname__ = name
    return TabletopScene


def set_free_pose(env, obj, x: float, y: float, z: float, yaw: float) -> None:
    """Put free-jointed ``obj`` of robosuite ``env`` at (x, y, z), turned by ``yaw`` about the world z axis."""
    quat = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])  # wxyz
    env.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([[x, y, z], quat]))
