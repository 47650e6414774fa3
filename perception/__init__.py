"""Perception: a simulated Kinect v1 looking into the glovebox, and the pipeline that turns a depth
frame (or a cloud of unknown pose) into identified objects with poses. Pure numpy/scipy/open3d; no
Zenoh (the camera and perception nodes in ``nodes/`` wrap these).

- ``scene``: scene TOML files, ``default_scene_path()``, seeded ``random_scene``.
- ``meshes``: open3d meshes of the catalog parts and the glovebox.
- ``kinect_simulator``: ``KinectSimulator`` (cast once, noise per frame) and the noise model.
- ``pipeline``: ``Perception.from_depth`` / ``from_points`` → ``PerceptionResult``, composed of the
  stages ``depth_backprojection``, ``support_plane``, ``segmentation`` (grid clustering and its merge
  passes), ``refill``, ``split_stacked`` (one object resting on another) and ``identification``
  (with ``catalog_agreement``, the open-set check, and ``confidence``, the calibrated confidence).
- ``distractors``: non-catalog shapes the simulator can render: trained negatives (bottle, jug, a box) and
  calibration-only shapes (mug, tall box, size variants of catalog shapes).
- ``features`` (CPH + shape features), ``classifier`` (trained models), ``pose``, ``primitives``.
- ``training`` (``glovebox train``), ``cloud_io`` (PCD/PLY reading by open3d, extra PCD fields kept).
- ``benchmarks.simulated`` (``glovebox bench perception``), ``benchmarks.real_clouds``
  (``glovebox bench real``).
"""
