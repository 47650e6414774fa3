"""Compiled (numba) passes over a whole point cloud (a 640x480 organised cloud: ~300,000 points).

``Perception.from_points`` finds the support plane in the data and moves every point into the plane
frame. In numpy each of those steps (finite rows, inlier mask, share below, distinct cells, the plane-frame
transform, the height masks) is an array pass with an (N, 3) or (N, 2) temporary, and on 300,000 points the
dozen of them cost ~170 ms of a 200 ms frame. Here each is one loop over the points with no temporary of
that size. The math is the numpy code's (``perception.support_plane``, ``perception.pipeline``); sums are
taken in another order, so results agree to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def finite_rows(points):
    """(indices of the rows of ``points`` (N, 3) whose three coordinates are all finite, whether every other
    row holds a NaN)."""
    n = points.shape[0]
    out = np.empty(n, dtype=np.int64)
    m = 0
    all_nan = True
    for k in range(n):
        x, y, z = points[k, 0], points[k, 1], points[k, 2]
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
            out[m] = k
            m += 1
        elif not (math.isnan(x) or math.isnan(y) or math.isnan(z)):
            all_nan = False
    return out[:m], all_nan


@njit(cache=True)
def inlier_scatter(points, n, d, threshold):
    """(count, centroid (3,), scatter matrix Σ (p - c)(p - c)ᵀ (3, 3)) of the points with |n·p + d| <
    ``threshold``: the least-squares plane's inputs (``perception.primitives.fit_plane_lsq``) without
    gathering the inliers."""
    count = 0
    c = np.zeros(3)
    for k in range(points.shape[0]):
        if abs(points[k, 0] * n[0] + points[k, 1] * n[1] + points[k, 2] * n[2] + d) < threshold:
            count += 1
            c[0] += points[k, 0]
            c[1] += points[k, 1]
            c[2] += points[k, 2]
    s = np.zeros((3, 3))
    if count == 0:
        return 0, c, s
    c /= count
    for k in range(points.shape[0]):
        if abs(points[k, 0] * n[0] + points[k, 1] * n[1] + points[k, 2] * n[2] + d) < threshold:
            q0, q1, q2 = points[k, 0] - c[0], points[k, 1] - c[1], points[k, 2] - c[2]
            s[0, 0] += q0 * q0
            s[0, 1] += q0 * q1
            s[0, 2] += q0 * q2
            s[1, 1] += q1 * q1
            s[1, 2] += q1 * q2
            s[2, 2] += q2 * q2
    s[1, 0], s[2, 0], s[2, 1] = s[0, 1], s[0, 2], s[1, 2]
    return count, c, s


@njit(cache=True)
def plane_statistics(points, n, d, threshold, above_m, below_m, frame, cell):
    """The support-plane test's numbers (``perception.support_plane.support_plane``): signed distance
    s = n·p + d per point; (points with |s| < ``threshold``, points with s < -``below_m``, distinct ``cell``
    cells of the plane-frame xy ((p - o)·e1, (p - o)·e2; ``frame`` = [e1 e2 n | o]) of the inliers, and of
    the points with s > ``above_m``). Two passes (the cells' bounds, then a grid per set), no per-point
    array. A cell count is -1 when its grid would exceed 50M cells (the caller counts those in numpy)."""
    m = points.shape[0]
    n_on = n_below = n_above = 0
    big = np.iinfo(np.int64).max
    lo_i = np.full(2, big)
    lo_j = np.full(2, big)
    hi_i = np.full(2, -big)
    hi_j = np.full(2, -big)
    o0, o1, o2 = frame[0, 3], frame[1, 3], frame[2, 3]
    for rep in range(2):
        if rep == 1:  # the grids, now that their bounds are known
            sizes = np.zeros(2, dtype=np.int64)
            for g in range(2):
                if hi_i[g] >= lo_i[g]:
                    sizes[g] = (hi_i[g] - lo_i[g] + 1) * (hi_j[g] - lo_j[g] + 1)
            if sizes[0] > 50_000_000 or sizes[1] > 50_000_000:
                return n_on, n_below, -1, -1
            grid_on = np.zeros(sizes[0], dtype=np.bool_)
            grid_above = np.zeros(sizes[1], dtype=np.bool_)
            cells = np.zeros(2, dtype=np.int64)
        for k in range(m):
            s = points[k, 0] * n[0] + points[k, 1] * n[1] + points[k, 2] * n[2] + d
            on = abs(s) < threshold
            above = s > above_m
            if rep == 0:
                if on:
                    n_on += 1
                if s < -below_m:
                    n_below += 1
                if above:
                    n_above += 1
            if not (on or above):
                continue
            q0, q1, q2 = points[k, 0] - o0, points[k, 1] - o1, points[k, 2] - o2
            x = q0 * frame[0, 0] + q1 * frame[1, 0] + q2 * frame[2, 0]
            y = q0 * frame[0, 1] + q1 * frame[1, 1] + q2 * frame[2, 1]
            i = int(math.floor(x / cell))
            j = int(math.floor(y / cell))
            for g in range(2):
                if (g == 0 and not on) or (g == 1 and not above):
                    continue
                if rep == 0:
                    lo_i[g] = min(lo_i[g], i)
                    hi_i[g] = max(hi_i[g], i)
                    lo_j[g] = min(lo_j[g], j)
                    hi_j[g] = max(hi_j[g], j)
                else:
                    f = (i - lo_i[g]) * (hi_j[g] - lo_j[g] + 1) + (j - lo_j[g])
                    grid = grid_on if g == 0 else grid_above
                    if not grid[f]:
                        grid[f] = True
                        cells[g] += 1
    return n_on, n_below, cells[0], cells[1]


@njit(cache=True)
def plane_frame_split(points, frame, min_h, max_h, band):
    """Every point in the plane frame ``frame`` = [e1 e2 n | o] (local = (p - o)·[e1 e2 n]), split as the
    cloud pipeline uses them: (indices, xy (M, 2), h (M,)) of the points with ``min_h`` < h < ``max_h``
    (what stands on the plane) and xy (K, 2) of those with |h| < ``band`` (the plane itself). Two passes
    (count, then fill), so the outputs are allocated at their size."""
    m = points.shape[0]
    o0, o1, o2 = frame[0, 3], frame[1, 3], frame[2, 3]
    n_in = n_flat = 0
    for k in range(m):
        h = (points[k, 0] - o0) * frame[0, 2] + (points[k, 1] - o1) * frame[1, 2] + (points[k, 2] - o2) * frame[2, 2]
        if h > min_h and h < max_h:
            n_in += 1
        if abs(h) < band:
            n_flat += 1
    idx = np.empty(n_in, dtype=np.int64)
    xy = np.empty((n_in, 2))
    hs = np.empty(n_in)
    near = np.empty((n_flat, 2))
    a = b = 0
    for k in range(m):
        q0, q1, q2 = points[k, 0] - o0, points[k, 1] - o1, points[k, 2] - o2
        h = q0 * frame[0, 2] + q1 * frame[1, 2] + q2 * frame[2, 2]
        inside = h > min_h and h < max_h
        flat = abs(h) < band
        if not (inside or flat):
            continue
        x = q0 * frame[0, 0] + q1 * frame[1, 0] + q2 * frame[2, 0]
        y = q0 * frame[0, 1] + q1 * frame[1, 1] + q2 * frame[2, 1]
        if inside:
            idx[a] = k
            xy[a, 0] = x
            xy[a, 1] = y
            hs[a] = h
            a += 1
        if flat:
            near[b, 0] = x
            near[b, 1] = y
            b += 1
    return idx, xy, hs, near


@njit(cache=True)
def occupancy(xy, origin, cell, shape0, shape1):
    """Boolean (shape0, shape1) grid: cell floor((p - origin) / cell) of every point of ``xy`` (N, 2) set
    (points outside the grid are skipped)."""
    grid = np.zeros((shape0, shape1), dtype=np.bool_)
    for k in range(xy.shape[0]):
        i = int(math.floor((xy[k, 0] - origin[0]) / cell))
        j = int(math.floor((xy[k, 1] - origin[1]) / cell))
        if 0 <= i < shape0 and 0 <= j < shape1:
            grid[i, j] = True
    return grid


def warm_up() -> None:
    """Run each kernel once so numba's compile (or cache load) happens at start-up, not in the first cloud."""
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    n = np.array([0.0, 0.0, 1.0])
    frame = np.column_stack([np.eye(3), np.zeros(3)])
    finite_rows(pts)
    inlier_scatter(pts, n, 0.0, 0.01)
    plane_statistics(pts, n, 0.0, 0.01, 0.012, 0.02, frame, 0.01)
    plane_frame_split(pts, frame, 0.012, 0.6, 0.01)
    occupancy(pts[:, :2].copy(), np.zeros(2), 0.02, 4, 4)
