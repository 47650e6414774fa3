"""Primitive fits on small point sets (metres): planes, circles, rectangles, free cylinders.

Written with numpy/scipy rather than open3d because each is a few lines of linear algebra on a few
hundred points, where open3d's per-call overhead and its lack of circle/rectangle fits would cost
more than the math.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from perception.fit_kernels import (
    circle_centre_known_radius,
    circle_fit,
    circle_ransac,
    convex_hull,
    rectangle_calipers,
)


def quantile(a: np.ndarray, q: float) -> float:
    """The q-quantile (0..1) of a 1-D array by partial sort (nearest rank): ``np.percentile``'s
    interpolation costs several times more and is not needed for noisy heights."""
    if len(a) == 0:
        return 0.0
    i = int(round(q * (len(a) - 1)))
    return float(np.partition(a, i)[i])


def quantile_linear(a: np.ndarray, q: float) -> float:
    """``np.quantile(a, q)`` (linear interpolation between the order statistics at floor and ceil of
    q·(n - 1), numpy's formula to the bit) from one two-element partition: the same value at a fraction
    of ``np.quantile``'s fixed cost, which dominates on the few thousand points of a cluster."""
    n = len(a)
    if n == 0:
        raise ValueError("quantile of an empty array")
    v = (n - 1) * q
    i = int(np.floor(v))
    j = min(i + 1, n - 1)
    part = np.partition(a, [i, j] if j != i else i)
    lo, hi = float(part[i]), float(part[j])
    t = v - i
    d = hi - lo
    return hi - d * (1 - t) if t >= 0.5 else lo + d * t


def fit_plane_lsq(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares plane n·p + d = 0: unit n = the smallest singular vector of the centred points, taken
    as the eigenvector of the smallest eigenvalue of their 3x3 scatter matrix Σ (p - c)(p - c)ᵀ (the same
    vector; an SVD of the (N, 3) matrix costs ~80 ms on a 640x480 cloud's plane, the scatter matrix ~3)."""
    c = points.mean(axis=0)
    q = points - c
    _, vecs = np.linalg.eigh(q.T @ q)
    n = vecs[:, 0]
    return n, float(-n @ c)


def ransac_plane(points: np.ndarray, threshold_m: float, iterations: int, rng: np.random.Generator,
                 normal_hint: np.ndarray | None = None, max_angle_deg: float = 90.0) -> tuple[np.ndarray, float, int]:
    """RANSAC plane: sample 3 points, count |n·p + d| < threshold, keep the best; refine by least
    squares on its inliers. With ``normal_hint``, candidates more than ``max_angle_deg`` from it are
    skipped and the result is oriented along it. Returns (n, d, inlier count); count 0 = none found."""
    n_pts = len(points)
    if n_pts < 3:
        return np.array([0.0, 0.0, 1.0]), 0.0, 0
    cos_max = np.cos(np.radians(max_angle_deg))
    # all hypotheses at once: normals (iterations, 3), then one (N, 3) x (3, iterations) product
    i, j, k = rng.integers(0, n_pts, size=(3, iterations))
    normals = np.cross(points[j] - points[i], points[k] - points[i])
    norms = np.linalg.norm(normals, axis=1)
    ok = norms > 1e-12
    normals[ok] /= norms[ok, None]
    if normal_hint is not None:
        ok &= np.abs(normals @ normal_hint) >= cos_max
    best = None
    if ok.any():
        normals = normals[ok]
        ds = -np.sum(normals * points[i[ok]], axis=1)
        counts = np.count_nonzero(np.abs(points @ normals.T + ds) < threshold_m, axis=0)
        b = int(np.argmax(counts))
        best = (normals[b], float(ds[b]))
    if best is None:
        return np.array([0.0, 0.0, 1.0]), 0.0, 0
    n, d = best
    inliers = np.abs(points @ n + d) < threshold_m
    n, d = fit_plane_lsq(points[inliers])
    ref = normal_hint if normal_hint is not None else best[0]
    if n @ ref < 0:
        n, d = -n, -d
    return n, d, int(np.count_nonzero(np.abs(points @ n + d) < threshold_m))


def fit_circle(xy: np.ndarray, iterations: int = 5) -> tuple[np.ndarray, float, float]:
    """Geometric circle fit: Kåsa's algebraic fit (x² + y² + Dx + Ey + F = 0, linear least squares)
    as the start, then Gauss-Newton on the residuals e_i = |p_i - c| - r. Returns (centre, radius, rms).

    Each Gauss-Newton step solves the 3x3 normal equations built from sums: with unit vectors
    w_i = (p_i - c)/|p_i - c|, the Jacobian rows are (-w_i, -1), so JᵀJ and Jᵀe are a handful of
    sums. Data are centred first to keep the systems well conditioned. The fit runs about a hundred
    times a frame in clutter (features, merges, poses), so it is compiled
    (``perception.fit_kernels.circle_fit``): in numpy, call overhead was most of its cost."""
    if len(xy) < 3:
        c = xy.mean(axis=0) if len(xy) else np.zeros(2)
        return c, 0.0, float("inf")
    cx, cy, r, rms, _ = circle_fit(np.ascontiguousarray(xy, dtype=np.float64), iterations)
    return np.array([cx, cy]), float(r), float(rms)


def fit_circle_robust(xy: np.ndarray, rounds: int = 4, k: float = 2.5) -> tuple[np.ndarray, float, float, float]:
    """Trimmed circle fit for clutter (a mug's handle, stray points): fit, keep points whose residual
    is within k·1.4826·MAD of the median residual, refit; ``rounds`` times. Returns (centre, radius,
    rms of the kept points, fraction kept)."""
    keep = np.ones(len(xy), dtype=bool)
    c, r, rms = fit_circle(xy)
    for _ in range(rounds):
        res = np.hypot(xy[:, 0] - c[0], xy[:, 1] - c[1]) - r
        mad = 1.4826 * np.median(np.abs(res - np.median(res)))
        new = np.abs(res - np.median(res)) <= k * max(mad, 1e-4)
        if new.sum() < 8 or np.array_equal(new, keep):
            break
        keep = new
        c, r, rms = fit_circle(xy[keep])
    return c, r, rms, float(keep.mean()) if len(xy) else 0.0


def fit_circle_ransac(xy: np.ndarray, threshold_m: float = 0.004, iterations: int = 200, seed: int = 0,
                      max_radius_m: float = 0.25) -> tuple[np.ndarray, float, float, float]:
    """Circle through most of the points (a mug's body, its handle and a label seam as outliers): RANSAC
    over circles through 3 random points (seeded: same points, same answer), radius <= ``max_radius_m``,
    scored by the points within ``threshold_m`` of it, then ``fit_circle`` on those inliers and the inliers
    re-selected once. Returns (centre, radius, rms of the inliers, inlier fraction); radius 0 when no
    circle is found."""
    n = len(xy)
    if n < 8:
        return (xy.mean(axis=0) if n else np.zeros(2)), 0.0, float("inf"), 0.0
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(iterations, 3))
    # circumcentre of each triple (|p - o|² equal for its 3 points: a 2x2 linear system), scored on <= ~400
    # points (enough to rank hypotheses), the best refined: compiled (``fit_kernels.circle_ransac``)
    cx, cy, r, rms, kept, found = circle_ransac(np.ascontiguousarray(xy, dtype=np.float64), idx,
                                                float(threshold_m), float(max_radius_m))
    if not found:
        return xy.mean(axis=0), 0.0, float("inf"), 0.0
    return np.array([cx, cy]), float(r), float(rms), float(kept)


def fit_circle_known_radius(xy: np.ndarray, radius: float, center0: np.ndarray, iterations: int = 5) -> np.ndarray:
    """Centre of a circle of given radius through the points (Gauss-Newton on |p - c| - r, 2x2
    normal equations from sums as in ``fit_circle``; compiled, ``fit_kernels.circle_centre_known_radius``)."""
    cx, cy = circle_centre_known_radius(np.ascontiguousarray(xy, dtype=np.float64), float(radius),
                                        float(center0[0]), float(center0[1]), iterations)
    return np.array([cx, cy])


def min_area_rectangle(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Smallest-area enclosing rectangle (rotating calipers over the convex hull's edge directions).
    Returns (centre, (long, short) side lengths, angle of the long side in radians, in (-π/2, π/2])."""
    if len(xy) < 3:
        c = xy.mean(axis=0) if len(xy) else np.zeros(2)
        return c, np.zeros(2), 0.0
    # convex hull and rotating calipers compiled (``fit_kernels.convex_hull``, ``rectangle_calipers``)
    hull = convex_hull(np.ascontiguousarray(xy, dtype=np.float64))
    if len(hull) < 3:  # collinear points: the calipers over all of them
        hull = np.ascontiguousarray(xy, dtype=np.float64)
    a, lo_x, hi_x, lo_y, hi_y = rectangle_calipers(hull)
    lo, hi = np.array([lo_x, lo_y]), np.array([hi_x, hi_y])
    size = hi - lo
    centre_r = (lo + hi) / 2
    rot = np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    centre = rot.T @ centre_r
    angle = a if size[0] >= size[1] else a + np.pi / 2
    angle = (angle + np.pi / 2) % np.pi - np.pi / 2
    return centre, np.array([size.max(), size.min()]), float(angle)


def fit_cylinder_free(points: np.ndarray, axis0: np.ndarray, point0: np.ndarray,
                      radius0: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Cylinder with free axis: minimise Σ (dist(p, axis line) - r)² over axis point, direction and r
    (scipy least_squares, soft-L1 loss). Returns (axis point nearest point0, unit direction, radius, rms)."""
    a0 = np.asarray(axis0, float) / np.linalg.norm(axis0)
    # parameters: axis point shifted by (x0, x1) across a0, direction tilted by (x2, x3), radius x4
    e1 = np.cross(a0, [1.0, 0.0, 0.0] if abs(a0[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a0, e1)

    def unpack(x):
        d = a0 + x[2] * e1 + x[3] * e2
        return np.asarray(point0) + x[0] * e1 + x[1] * e2, d / np.linalg.norm(d), x[4]

    def residuals(x):
        p, d, r = unpack(x)
        v = points - p
        return np.linalg.norm(v - np.outer(v @ d, d), axis=1) - r

    sol = least_squares(residuals, np.array([0, 0, 0, 0, radius0], float), loss="soft_l1", f_scale=0.003)
    p, d, r = unpack(sol.x)
    res = residuals(sol.x)
    return p, d, float(abs(r)), float(np.sqrt(np.mean(res**2)))
