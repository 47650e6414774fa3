"""Splitting a cluster that holds one object resting on another (a box on a box).

The floor-grid clustering (``perception.segmentation``) joins everything whose footprints touch,
so an object lying on top of another comes out as one cluster. ``split_stacked`` finds the supporting
face and cuts the cluster above it. It works on the cluster's height map (per 5 mm cell of the plane,
the highest point h_top above it), because that is where a stack shows itself:

1. a supporting face: the cells whose h_top lies within ``FACE_BAND_M`` of one height h_s are a flat
   face, h_s between ``MIN_FACE_H_M`` and the cluster's top minus ``MIN_ABOVE_M``, of at least
   ``MIN_FACE_CELLS`` cells (h_s: the mode of a 4 mm histogram of h_top over that range), and an area:
   at least ``MIN_FACE_CORE_CELLS`` of them have all 8 neighbours in the face too (a 3x3 erosion), which
   the band a sloped wall (a bowl's) leaves at one height does not;
2. something on it: the points higher than h_s + ``FACE_BAND_M`` (the upper part) and those at or
   below it (the lower part) each number at least ``MIN_PART_POINTS`` and ``MIN_PART_FRACTION`` of the
   cluster (two objects, not a few stray returns over a rim, as above the PCL mug), and the lower part
   stands on the plane (its 2 % height quantile below h_s / 2: not the bottom slice of a lone object);
3. and it is a second object, not a step of one (the scale's platform on its base, the broom's handle
   in its block, the lathe tool's tip): the upper part overhangs the lower one — at least
   ``MIN_OVERHANG`` of the upper part's points lie more than ``OVERHANG_MARGIN_M`` outside the convex
   hull, on the plane, of the lower part's bare points — those in cells whose h_top is at most the cut,
   so not the upper object's own bottom edge (``overhang_fraction``). Every catalog object with a
   step has its upper part inside its lower part's footprint; a thing resting on a box and reaching
   past it, as in the mOSD scene learn41, does not.

The cut is at h_s + ``FACE_BAND_M``: points above it are the upper object, the rest the lower one,
except the upper object's bottom edge: points between h_s - ``FACE_BAND_M`` and the cut, in cells the
upper object tops, that lie more than ``SKIRT_MARGIN_M`` outside the hull of the lower object's body (its
points below the face and its bare points) go to the upper object.

Why by hand: neither open3d nor scipy segments a stack; PCL's RegionGrowing (normal smoothness) is not
installed, and on boxes it would split each object into its faces anyway, which is worse here than a
single cut at the supporting face. The height map is a max per cell in one compiled pass
(``perception.fit_kernels.height_map``); the hull is only built for a cluster with an intermediate face.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from perception.fit_kernels import height_map, histogram_counts
from perception.primitives import quantile_linear
from perception.segmentation import Cluster

FACE_BAND_M = 0.006
MIN_FACE_H_M = 0.025
MIN_ABOVE_M = 0.02
MIN_FACE_CELLS = 40
MIN_FACE_CORE_CELLS = 20
MIN_PART_POINTS = 200
MIN_PART_FRACTION = 0.15
MIN_OVERHANG = 0.25
OVERHANG_MARGIN_M = 0.015
SKIRT_MARGIN_M = 0.005


def split_stacked(xy: np.ndarray, h: np.ndarray, cell_m: float = 0.005) -> tuple[np.ndarray, np.ndarray] | None:
    """(lower, upper) index arrays into ``xy`` (N, 2) m / ``h`` (N,) m above the plane when the cluster
    is one object resting on another (module docstring), else None."""
    if len(h) < 2 * MIN_PART_POINTS:
        return None
    top = quantile_linear(h, 0.99)
    if top - MIN_ABOVE_M <= MIN_FACE_H_M:
        return None
    h_top, flat, s0, s1 = height_map(np.ascontiguousarray(xy, dtype=np.float64),
                                     np.ascontiguousarray(h, dtype=np.float64), float(cell_m))
    shape = (s0, s1)
    occupied = np.isfinite(h_top)
    tops = h_top[occupied]
    bins = np.arange(MIN_FACE_H_M, top - MIN_ABOVE_M + 0.004, 0.004)
    if len(bins) < 2:
        return None
    counts, edges = histogram_counts(tops, bins), bins  # np.histogram's counts, compiled
    if counts.max() < MIN_FACE_CELLS:
        return None
    peak = int(np.argmax(counts))
    in_peak = tops[(tops >= edges[peak]) & (tops < edges[peak + 1])]
    h_s = float(np.median(in_peak))
    face = (np.abs(h_top - h_s) < FACE_BAND_M).reshape(shape)
    if np.count_nonzero(face) < MIN_FACE_CELLS:
        return None
    # a face is an area, not a contour line of a sloped wall (a bowl's): cells whose 8 neighbours are face too
    if np.count_nonzero(ndimage.binary_erosion(face, structure=np.ones((3, 3), dtype=bool))) < MIN_FACE_CORE_CELLS:
        return None
    cut = h_s + FACE_BAND_M
    upper = np.flatnonzero(h > cut)
    lower = np.flatnonzero(h <= cut)
    least = max(MIN_PART_POINTS, MIN_PART_FRACTION * len(h))
    if len(upper) < least or len(lower) < least:
        return None
    if quantile_linear(h[lower], 0.02) >= 0.5 * h_s:
        return None
    # the lower object's footprint from its bare points: those in cells nothing higher covers (the upper
    # object's own bottom edge, up to FACE_BAND_M below the cut, stands in cells it tops)
    bare = lower[h_top[flat[lower]] <= cut]
    if len(bare) < 3 or overhang_fraction(xy[bare], xy[upper]) < MIN_OVERHANG:
        return None
    # the band just under the cut, in cells the upper object tops, is the upper object's bottom edge where
    # it lies outside the lower object's body (its points below the face, and its bare points)
    skirt = (h[lower] > h_s - FACE_BAND_M) & (h_top[flat[lower]] > cut)
    body = np.union1d(lower[~skirt & (h[lower] <= h_s - FACE_BAND_M)], bare)
    if skirt.any() and len(body) >= 3:
        away = outside_distance(xy[body], xy[lower[skirt]]) > SKIRT_MARGIN_M
        moved = lower[skirt][away]
        upper = np.union1d(upper, moved)
        lower = np.setdiff1d(lower, moved)
    return lower, upper


def overhang_fraction(lower_xy: np.ndarray, upper_xy: np.ndarray) -> float:
    """The fraction of ``upper_xy`` lying more than ``OVERHANG_MARGIN_M`` outside the convex hull of
    ``lower_xy`` (both (N, 2) m on the plane). The hull, not the lower part's occupied cells: the
    lower object's top under the upper one is hidden, and its visible sides and uncovered top still
    span its footprint. For a point outside a convex polygon the largest signed facet distance
    max_k (a_k·p + b_k) is a lower bound on its distance to the polygon, so the test is conservative."""
    return float(np.mean(outside_distance(lower_xy, upper_xy) > OVERHANG_MARGIN_M))


def outside_distance(hull_xy: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Per point of ``xy`` (M, 2), max_k (a_k·p + b_k) over the facets of the convex hull of ``hull_xy``
    (scipy ``ConvexHull``, unit outward normals a_k): > 0 outside, a lower bound on the distance to the
    hull there. A degenerate hull (collinear points) counts every point as inside (-inf)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(hull_xy)
    except (QhullError, ValueError):
        return np.full(len(xy), -np.inf)
    return (xy @ hull.equations[:, :2].T + hull.equations[:, 2]).max(axis=1)


def split_stacked_clusters(clusters: list[Cluster], cell_m: float, keep_index: bool) -> list[Cluster]:
    """Each cluster that is one object resting on another (``split_stacked``) becomes two: the lower and
    the upper object. ``keep_index``: the children index the parent's input arrays (a cloud); else (a
    refilled depth cluster, whose points are not the segmented arrays) they get ``index`` None."""
    out = []
    for c in clusters:
        parts = split_stacked(c.xy, c.h, cell_m)
        if parts is None:
            out.append(c)
            continue
        for part in parts:
            index = c.index[part] if keep_index and c.index is not None else None
            out.append(Cluster(c.xy[part], c.h[part], c.label, index))
    return out
