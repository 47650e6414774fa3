"""Pose of an identified cluster: base centre on the floor, yaw, measured radius and dimensions.

Which fit gives the pose follows from the object's catalog parts (no per-name code):

- bowl: circle through the rim band (the top 12 mm; near-side outer wall and far-side inner wall
  meet there), centre = base centre; radius = the rim circle + half the wall thickness.
- otherwise, when a vertical cylinder or tube part stands on the object's axis: the circle of that
  part's catalog radius through its points on the camera-facing half, taken in the height band of
  that part which no other part reaches (the t-fitting above its branch, the broom's handle above the
  head); centre = base centre. Radius reported = the free circle fit (a measurement, not the catalog).
- otherwise (box primitives): the minimum-area rectangle of the points near the top face of the box
  part with the largest exposed top; its centre minus the part's offset gives the base centre, its
  long side gives the yaw up to the box's 180° symmetry, resolved by the best-matching trained view.

Yaw for asymmetric objects starts from the best-matching trained view (view azimuth + the view's
relative yaw); symmetric objects report yaw 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.features import MAX_FIT_POINTS, ClusterFeatures
from perception.fit_kernels import axial_centre
from perception.primitives import fit_circle, min_area_rectangle
from robots.catalog import CatalogObject, Part


@dataclass
class PoseEstimate:
    centre_xy: np.ndarray
    yaw_rad: float
    radius_m: float
    dimensions_m: tuple[float, float, float]


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def _axis_part(obj: CatalogObject) -> tuple[Part, float, float] | None:
    """The tallest cylinder/tube part on the axis and its exclusive height band (z_lo, z_hi)."""
    axial = [p for p in obj.parts if p.shape in ("cylinder", "tube")]
    if not axial:
        return None
    part = max(axial, key=lambda p: p.height)
    z_lo, z_hi = part.z0 + 0.2 * part.height, part.z0 + part.height - 0.01
    for other in obj.parts:
        if other is part:
            continue
        top = other.center[2] + other.size[2] / 2 if other.shape == "box" else (
            other.center[2] + other.radius if other.shape == "hcylinder" else other.z0 + other.height)
        if top < part.z0 + part.height - 0.02:
            z_lo = max(z_lo, top + 0.005)
    return part, z_lo, z_hi


def top_box(obj: CatalogObject) -> Part | None:
    """The box part whose top face has the largest area not covered by a part standing on it."""
    boxes = [p for p in obj.parts if p.shape == "box"]
    best, best_area = None, -1.0
    for b in boxes:
        top = b.center[2] + b.size[2] / 2
        area = b.size[0] * b.size[1]
        for o in boxes:
            if o is b or o.center[2] - o.size[2] / 2 < top - 1e-4:
                continue
            ox = max(0.0, min(b.center[0] + b.size[0] / 2, o.center[0] + o.size[0] / 2)
                     - max(b.center[0] - b.size[0] / 2, o.center[0] - o.size[0] / 2))
            oy = max(0.0, min(b.center[1] + b.size[1] / 2, o.center[1] + o.size[1] / 2)
                     - max(b.center[1] - b.size[1] / 2, o.center[1] - o.size[1] / 2))
            area -= ox * oy
        if area > best_area:
            best, best_area = b, area
    return best


def estimate_pose(obj: CatalogObject, xy: np.ndarray, h: np.ndarray, view_xy: np.ndarray,
                  f: ClusterFeatures, relative_yaw: float) -> PoseEstimate:
    """See the module docstring; ``xy``/``h`` floor-frame points (m), ``view_xy`` the camera on the floor."""
    height = float(f.extents[2])
    yaw = 0.0 if obj.symmetric else _wrap(f.view_azimuth + relative_yaw)
    if obj.primitive == "bowl":
        band = h > height - 0.012
        c, r, _ = fit_circle(xy[band]) if band.sum() >= 8 else (f.box_centre, 0.0, 0.0)
        t = max((p.thickness for p in obj.parts if p.shape == "bowl"), default=0.0)
        r = r + t / 2
        return PoseEstimate(c, 0.0, r, (2 * r, 2 * r, height))
    axis = _axis_part(obj)
    if axis is not None and obj.primitive == "cylinder":
        part, z_lo, z_hi = axis
        # band, camera-facing-half circle, known-radius centre: one compiled call (``fit_kernels.axial_centre``)
        ok, cx, cy, r_free = axial_centre(np.ascontiguousarray(xy, dtype=np.float64),
                                          np.ascontiguousarray(h, dtype=np.float64), float(z_lo), float(z_hi),
                                          float(view_xy[0]), float(view_xy[1]), float(part.radius), MAX_FIT_POINTS)
        c, r_free = (np.array([cx, cy]), float(r_free)) if ok else (f.box_centre, 0.0)
        return PoseEstimate(c, yaw, r_free, (2 * r_free, 2 * r_free, height))
    box = top_box(obj)
    if box is not None:
        top = box.center[2] + box.size[2] / 2
        band = (h > top - 0.008) & (h < top + 0.004)
        if band.sum() >= 8:
            centre, sides, angle = min_area_rectangle(xy[band])
            # the part's long side is its x (size[0] >= size[1]) or y; candidates every 180°
            base = angle if box.size[0] >= box.size[1] else angle - np.pi / 2
            ref = yaw
            cand = [base, base + np.pi]
            yaw = _wrap(min(cand, key=lambda a: abs(_wrap(a - ref))))
            cy, sy = np.cos(yaw), np.sin(yaw)
            offset = np.array([cy * box.center[0] - sy * box.center[1], sy * box.center[0] + cy * box.center[1]])
            dims = (float(sides[0]), float(sides[1]), height)
            return PoseEstimate(centre - offset, yaw, 0.0, dims)
    return PoseEstimate(f.box_centre, yaw, 0.0, (float(f.extents[0]), float(f.extents[1]), height))
