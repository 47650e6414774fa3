"""Per-cluster features: the Cylindrical Projection Histogram (CPH) and scalar shape features.

All inputs are in a floor-aligned frame: ``xy`` (N, 2) metres on the support plane, ``h`` (N,) metres
above it, and ``view_xy`` the camera's position projected onto the plane.

View frame: the CPH is taken about the cluster's vertical axis in a frame whose x' axis points
horizontally from the camera towards the cluster (azimuth φ). A partial view of a rotationally
symmetric object then gives the same histogram wherever it stands, and an asymmetric object's
histogram depends only on its yaw relative to φ, which is what the trained views store.

CPH (docs/design.md §8, after O'Neil 2013): the cluster's bounding box in the view frame is split into
5 equal height slices (0 to the cluster's height H) × 72 sectors of 5° about the vertical line through
the box centre; counts per cell normalised to sum 1, then the box extents (along, across, H) appended.

Scalar features (``SCALAR_NAMES``): height, extents, a circle fitted to the side band (0.25–0.75 H)
on the camera-facing half (the only half a camera sees of a convex object, and it keeps a ring's far
inner wall out), its rms residual, a circle fitted to the top band (the top 12 mm: a can's cap edge,
a bowl's rim), and the fraction of points in each height slice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.fit_kernels import band_circles, chi2_rows, near_half_circle_fit, view_histogram
from perception.primitives import fit_circle

SLICES = 5
MAX_FIT_POINTS = 800
SECTORS = 72
SCALAR_NAMES = ("height", "along", "across", "side_radius", "side_rms", "top_radius",
                "slice0", "slice1", "slice2", "slice3", "slice4")


@dataclass
class ClusterFeatures:
    """Features of one cluster; ``view_azimuth`` (rad) is φ, ``box_centre`` the CPH axis (floor xy, m)."""

    cph: np.ndarray            # (SLICES * SECTORS,) float32, sums to 1
    extents: np.ndarray        # (3,) along, across, height (m)
    scalars: np.ndarray        # (len(SCALAR_NAMES),) float64
    view_azimuth: float
    box_centre: np.ndarray     # (2,)
    side_circle: tuple[np.ndarray, float, float]
    top_circle: tuple[np.ndarray, float, float]


def view_rotation(azimuth: float) -> np.ndarray:
    """2x2 matrix taking floor xy to view-frame (along, across) coordinates."""
    c, s = np.cos(azimuth), np.sin(azimuth)
    return np.array([[c, s], [-s, c]])


def near_half_circle(xy: np.ndarray, view_xy: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Circle through the points on the camera-facing half: fit all, keep points with
    (p - c)·(camera - c) > 0, refit. At most ``MAX_FIT_POINTS`` points (an even subsample) are used:
    beyond that the fit's noise no longer shrinks noticeably, only its cost grows. Compiled
    (``perception.fit_kernels.near_half_circle_fit``)."""
    if len(xy) < 3:
        return fit_circle(xy)
    cx, cy, r, rms = near_half_circle_fit(np.ascontiguousarray(xy, dtype=np.float64), float(view_xy[0]),
                                          float(view_xy[1]), MAX_FIT_POINTS)
    return np.array([cx, cy]), float(r), float(rms)


def cluster_features(xy: np.ndarray, h: np.ndarray, view_xy: np.ndarray) -> ClusterFeatures:
    """CPH and scalar features of one cluster (see the module docstring)."""
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    centroid = xy.mean(axis=0)
    d = centroid - view_xy
    azimuth = float(np.arctan2(d[1], d[0]))
    rot = view_rotation(azimuth)
    cph, lo, hi, height = view_histogram(xy, h, azimuth, SLICES, SECTORS)
    height = float(height)
    box_q = (lo + hi) / 2
    box_centre = rot.T @ box_q

    # both band circles in one compiled call (``fit_kernels.band_circles``): the side band's on the
    # camera-facing half, the top band's over all of it
    s_ok, scx, scy, sr, srms, t_ok, tcx, tcy, tr, trms = band_circles(xy, h, height, float(view_xy[0]),
                                                                      float(view_xy[1]), MAX_FIT_POINTS)
    side = (np.array([scx, scy]), float(sr), float(srms)) if s_ok else (centroid, 0.0, 0.0)
    top_c = (np.array([tcx, tcy]), float(tr), float(trms)) if t_ok else (centroid, 0.0, 0.0)
    profile = cph.reshape(SLICES, SECTORS).sum(axis=1)
    extents = np.array([hi[0] - lo[0], hi[1] - lo[1], height])
    # a flat face fits a circle of any large radius: clip so box faces give one consistent value
    side_r = min(side[1], 0.15)
    top_r = min(top_c[1], 0.15)
    scalars = np.array([height, extents[0], extents[1], side_r, min(side[2], 0.05), top_r, *profile])
    scalars = np.nan_to_num(scalars, nan=0.0, posinf=0.5, neginf=0.0)
    return ClusterFeatures(cph=cph, extents=extents, scalars=scalars, view_azimuth=azimuth,
                           box_centre=box_centre, side_circle=side, top_circle=top_c)


def chi2_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """χ²(a, b) = ½ Σ (a - b)² / (a + b), rows of ``b`` (K, M) against vector ``a`` (M,) (0/0 taken as 0);
    compiled (``perception.fit_kernels.chi2_rows``)."""
    b2 = np.atleast_2d(b)
    out = chi2_rows(np.ascontiguousarray(a), np.ascontiguousarray(b2))
    return out if np.ndim(b) == 2 else out[0]
