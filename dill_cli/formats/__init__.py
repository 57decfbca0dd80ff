"""Importers and exporters of the field's dataset formats, one module per format.

* :mod:`~dill_cli.formats.maniskill` — ManiSkill3 ``RecordEpisode`` output, ``NAME.h5``
  (``traj_<id>`` groups) plus ``NAME.json`` (``env_info``, ``episodes``);
* :mod:`~dill_cli.formats.robomimic` — robomimic / MimicGen HDF5 (``data/demo_<i>`` groups,
  ``data.attrs["env_args"]``, optional ``mask/<filter key>``);
* :mod:`~dill_cli.formats.lerobot` — a LeRobotDataset v3.0 directory, read and written;
* :mod:`~dill_cli.formats.common` — what every reader shares: options, the action mapping, the
  reader interface and the record builder;
* :mod:`~dill_cli.formats.run` — ``dill import``: a reader's episodes into an episode store.

The readers follow each project's own file layout; docs/data-format.md has the mapping table.

Mapping decisions, and why:

* **Actions.** The store holds the common 7-D action (see :data:`dill_cli.interface.ACTION_DIM`).
  A 7-D source action is stored as given (``--action-map as-is``, the default): the importer
  cannot know whether it is normalised or in another frame, so it records the source's
  control mode in the episode's ``extra`` instead of guessing. Any other dimension is an
  error naming it: padding or truncating would silently change what an action means. Two
  explicit conversions exist: ``--action-map ee-delta`` recomputes common actions from the
  recorded end-effector poses (world-frame position delta and axis-angle rotation delta
  between consecutive observations, gripper from the source's last action column in the
  common sign), which works for any control mode; and ``--action-map`` with seven
  comma-separated ``[SCALE*]COLUMN`` terms (e.g. robomimic's normalised OSC_POSE:
  ``0.05*0,0.05*1,0.05*2,0.5*3,0.5*4,0.5*5,6``).
* **Segmentation.** Source masks (ManiSkill per-actor ids, robosuite instance/class ids) do
  not use dill's semantic ids, so they are not imported: every pixel gets
  :data:`~dill_cli.formats.common.UNLABELLED` (255) and ``segmentation_labels`` is
  ``{255: "unlabelled"}``. Not 0: id 0 is the wall/background region that mask-based background replacement repaints, so
  an all-zero mask would paint over the robot and the objects. With 255 that transform
  finds no region and leaves the image unchanged; every other transform ignores masks.
* **Cameras.** Images keep their native size. ManiSkill stores camera extrinsics and
  intrinsics, from which the episode's :class:`~dill_cli.sim.base.CameraPose` is fitted (first
  frame); other formats store none, so poses are a placeholder (``extra["camera_poses"] == "unknown"``).
* **task_id** is ``import/<format>/<name>`` so that no stage mistakes imported states
  (the source simulator's layout) for one of dill's own scenes and tries to re-render them.
"""
