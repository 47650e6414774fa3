"""What perception warms up on: a simulated frame like the ones a camera will send.

A ``WarmUpView`` names the camera's frames as far as the warm-up needs them: depth or points, the pinhole
intrinsics (pixels), the optical frame's pose in ``base_link`` and the scene whose objects it sees.
``simulated_frame`` renders that view with the simulated Kinect (``perception.kinect_simulator``), so the
warm-up frame has the dtypes, size and clutter of a real one and every stage of the pipeline runs on it.
A pose is turned into the simulator's look-at camera with look_at = p + R e_z and up = −R e_y (the optical
y axis points down), which gives back the same rotation R.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import msgspec
import numpy as np

from msgs.camera import CameraIntrinsics
from msgs.geometry import Pose
from robots.geometry import rotation_from_quaternion


@dataclass(frozen=True)
class WarmUpView:
    """The frames a camera will send. ``intrinsics`` / ``camera_pose`` None: the scene's own (the Kinect v1 at
    640x480 outside the glovebox window). For ``points`` without a pose the cloud stays in the camera's optical
    frame, as a file camera without extrinsics delivers it; ``scene_path`` "" = perception's default scene."""

    kind: Literal["depth", "points"] = "depth"
    intrinsics: CameraIntrinsics | None = None
    camera_pose: Pose | None = None
    scene_path: str = ""
    seed: int = 0
    source: str = field(default="the default simulated Kinect", compare=False)
    """Where the view came from, for the log line (``camera node 'camera' (sim)``)."""


@dataclass(frozen=True)
class SimulatedFrame:
    """A rendered warm-up frame: uint16 millimetre depth (H, W, read-only like a decoded message's), its
    intrinsics and the pose it was seen from."""

    depth_mm: np.ndarray
    intrinsics: CameraIntrinsics
    camera_pose: Pose


def simulated_frame(view: WarmUpView) -> SimulatedFrame:
    """Frame 0 of the simulated Kinect looking at ``view``'s scene with ``view``'s intrinsics and pose."""
    from perception.kinect_simulator import KinectSimulator
    from perception.scene import Scene, default_scene_path

    scene = Scene.load(view.scene_path or default_scene_path())
    camera = scene.camera
    if view.intrinsics is not None:
        camera = msgspec.structs.replace(camera, intrinsics=view.intrinsics)
    if view.camera_pose is not None:
        r = rotation_from_quaternion(view.camera_pose.orientation)
        p = np.asarray(view.camera_pose.position, dtype=float)
        camera = msgspec.structs.replace(camera, position=tuple(float(v) for v in p),
                                         look_at=tuple(float(v) for v in p + r[:, 2]),
                                         up=tuple(float(v) for v in -r[:, 1]))
    simulator = KinectSimulator(msgspec.structs.replace(scene, camera=camera), seed=view.seed)
    return SimulatedFrame(_read_only(simulator.render(0)), simulator.intrinsics, simulator.camera_pose)


def optical_frame_cloud(frame: SimulatedFrame) -> np.ndarray:
    """The frame's valid pixels as float32 (N, 3) metres in the optical frame: ((u − cx) z / fx, (v − cy) z / fy, z),
    what a point-cloud camera delivers."""
    k = frame.intrinsics
    v, u = np.nonzero(frame.depth_mm)
    z = frame.depth_mm[v, u].astype(np.float64) * 0.001
    xyz = np.column_stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z])
    return _read_only(np.ascontiguousarray(xyz, dtype=np.float32))


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only, as an array decoded from a message is (a view of its bytes): numba compiles a
    separate kernel for read-only arrays, and that one must be the one warmed up."""
    a.setflags(write=False)
    return a
