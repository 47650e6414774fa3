"""Depth frame → robot-base points, with the unit-depth rays cached per camera.

A pixel (u, v) with depth z metres seen from a camera at (R, t) (optical frame in the base frame) is

    p_base = R (z · [(u - cx)/fx, (v - cy)/fy, 1]) + t = z · r(u, v) + t,

with r(u, v) = R · ``robots.geometry.pixel_rays(u, v, …)`` the base-frame ray of unit optical depth.
The rays depend only on the intrinsics and the camera's orientation, so for a static camera they are
computed once (``DepthRays``) and a frame costs one multiply-add per point and no matrix product.
Depth frames are millimetres (uint16, or float with NaN/inf = no reading); 0 = no reading.
"""

from __future__ import annotations

import numpy as np

from msgs.camera import CameraIntrinsics
from msgs.geometry import Pose
from perception.fit_kernels import backproject_in_box
from robots.geometry import pixel_rays, rotation_from_quaternion


class DepthRays:
    """Cache of (flat pixel index, float32 base-frame unit-depth ray) of every ``stride``-th pixel, keyed by
    intrinsics, stride and orientation (at most a few entries: one per camera in use)."""

    def __init__(self, max_entries: int = 8):
        self.max_entries = int(max_entries)
        self._cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    def get(self, k: CameraIntrinsics, pose: Pose, stride: int) -> tuple[np.ndarray, np.ndarray]:
        """(flat pixel index v·width + u, ray (N, 3) float32) for u, v = 0, stride, 2·stride, …"""
        q = np.asarray(pose.orientation, dtype=float)
        key = (k.width, k.height, k.fx, k.fy, k.cx, k.cy, stride, tuple(q))
        hit = self._cache.get(key)
        if hit is None:
            u, v = np.meshgrid(np.arange(0, k.width, stride), np.arange(0, k.height, stride))
            dirs = pixel_rays(u, v, k.fx, k.fy, k.cx, k.cy).reshape(-1, 3)
            if len(self._cache) > self.max_entries:
                self._cache.clear()
            hit = ((v * k.width + u).reshape(-1), (dirs @ rotation_from_quaternion(q).T).astype(np.float32))
            self._cache[key] = hit
        return hit


def backproject_depth(depth_mm: np.ndarray, k: CameraIntrinsics, pose: Pose, stride: int,
                      rays: DepthRays, box_m: tuple[np.ndarray, np.ndarray] | None = None,
                      ) -> tuple[np.ndarray, np.ndarray, int]:
    """Base-frame points (float32, m) and flat pixel indices of the valid ``stride``-sampled pixels, and
    how many pixels had a reading. With ``box_m`` = (lo, hi) (float32, m) only the points inside that box
    (lo <= p <= hi on every axis) are returned: the crop in the same compiled pass
    (``perception.fit_kernels.backproject_in_box``), the frame's ~77,000 points never gathered twice.

    Raises ValueError for a frame that is not a non-empty numeric 2-D array of the intrinsics' size,
    intrinsics without finite fx, fy > 0, or a non-finite pose; robots.geometry.InvalidRotation
    (a GloveboxError) for an orientation that is not a unit quaternion."""
    depth = np.asarray(depth_mm)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"depth must be a non-empty 2-D array, got shape {depth.shape}")
    if depth.shape != (k.height, k.width):
        raise ValueError(f"depth shape {depth.shape} does not match intrinsics {k.height}x{k.width}")
    # fx = 0 or NaN would make every ray infinite and end in a misleading "the camera sees no floor"
    if not (k.fx > 0 and k.fy > 0 and np.isfinite([k.fx, k.fy, k.cx, k.cy]).all()):
        raise ValueError(f"intrinsics need finite fx, fy > 0 and finite cx, cy (pixels), got fx={k.fx} "
                         f"fy={k.fy} cx={k.cx} cy={k.cy}")
    if depth.dtype.kind not in "uif":
        raise ValueError(f"depth dtype {depth.dtype} is not numeric")
    q = np.asarray(pose.orientation, dtype=float)
    t = np.asarray(pose.position, dtype=float)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t)) and np.linalg.norm(q) > 1e-9):
        raise ValueError("camera pose is not finite or its quaternion is zero")
    _, ray = rays.get(k, pose, stride)
    if box_m is None:
        box_m = (np.full(3, -np.inf, dtype=np.float32), np.full(3, np.inf, dtype=np.float32))
    lo, hi = (np.asarray(b, dtype=np.float32) for b in box_m)
    if depth.dtype not in (np.uint16, np.float32, np.float64):
        depth = depth.astype(np.float64)  # other int or float frames: exact in float64, one compiled variant
    depth = np.ascontiguousarray(depth)
    return backproject_in_box(depth, int(stride), ray, t.astype(np.float32), lo, hi)
