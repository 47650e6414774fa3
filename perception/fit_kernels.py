"""Compiled (numba) kernels of the small fits perception runs about a hundred times a frame.

In a 16-object frame the circle fits (features, merge passes, poses) and the χ² view distances run on
a few hundred points each, ~110 circle fits and ~20 χ² batches per frame. In numpy each costs a dozen
array calls whose fixed overhead (~1-2 µs each) is most of the work; compiled, one fit is a few
passes over the points with no allocation. The math is the one documented in
``perception.primitives.fit_circle`` / ``fit_circle_known_radius`` and ``perception.features``; the
results agree with the numpy versions to rounding (sums taken in another order).

Compiled once per installation (``cache=True``: numba stores the machine code next to this file, or
in its per-user cache when the package directory is read-only).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _solve3(a00, a01, a02, a11, a12, a22, b0, b1, b2):
    """x with A x = b, A symmetric 3x3, by Cramer's rule; ok False when singular."""
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    if abs(det) < 1e-300:
        return 0.0, 0.0, 0.0, False
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    return ((c00 * b0 + c01 * b1 + c02 * b2) / det, (c01 * b0 + c11 * b1 + c12 * b2) / det,
            (c02 * b0 + c12 * b1 + c22 * b2) / det, True)


@njit(cache=True)
def circle_fit(xy, iterations=5):
    """Kåsa start + Gauss-Newton geometric circle fit of ``xy`` (N, 2) float64, N >= 3.
    Returns (cx, cy, r, rms, ok); ok False = singular Kåsa system (centre = the mean, r = 0, rms = inf)."""
    n = xy.shape[0]
    mx = 0.0
    my = 0.0
    for i in range(n):
        mx += xy[i, 0]
        my += xy[i, 1]
    mx /= n
    my /= n
    sxx = syy = sxy = sx = sy = sxr = syr = sr = 0.0
    for i in range(n):
        x = xy[i, 0] - mx
        y = xy[i, 1] - my
        rr = x * x + y * y
        sxx += x * x
        syy += y * y
        sxy += x * y
        sx += x
        sy += y
        sxr += x * rr
        syr += y * rr
        sr += rr
    s0, s1, s2, ok = _solve3(sxx, sxy, sx, syy, sy, float(n), -sxr, -syr, -sr)
    if not ok:
        return mx, my, 0.0, np.inf, False
    cx, cy = -s0 / 2, -s1 / 2
    r = math.sqrt(max(cx * cx + cy * cy - s2, 1e-12))
    for _ in range(iterations):
        swxx = swxy = swyy = swx = swy = swxe = swye = se = 0.0
        for i in range(n):
            dx = xy[i, 0] - mx - cx
            dy = xy[i, 1] - my - cy
            dist = max(math.sqrt(dx * dx + dy * dy), 1e-12)
            wx = dx / dist
            wy = dy / dist
            e = dist - r
            swxx += wx * wx
            swxy += wx * wy
            swyy += wy * wy
            swx += wx
            swy += wy
            swxe += wx * e
            swye += wy * e
            se += e
        t0, t1, t2, ok = _solve3(swxx, swxy, swx, swyy, swy, float(n), swxe, swye, se)
        if not ok:
            break
        cx += t0
        cy += t1
        r += t2
        if max(abs(t0), abs(t1), abs(t2)) < 1e-5:  # 10 µm: far below the sensor noise
            break
    ss = 0.0
    for i in range(n):
        dx = xy[i, 0] - mx - cx
        dy = xy[i, 1] - my - cy
        e = math.sqrt(dx * dx + dy * dy) - r
        ss += e * e
    return cx + mx, cy + my, abs(r), math.sqrt(ss / n), True


@njit(cache=True)
def near_half_circle_fit(xy, view_x, view_y, max_points):
    """``perception.features.near_half_circle`` compiled: subsample to <= ``max_points`` (every k-th),
    fit, keep the points on the camera-facing half ((p - c)·(view - c) > 0), refit when >= 8 remain.
    ``xy`` (N, 2) float64, N >= 3. Returns (cx, cy, r, rms)."""
    n = xy.shape[0]
    step = n // max_points + 1 if n > max_points else 1
    sub = xy[::step]
    cx, cy, r, rms, _ = circle_fit(sub)
    pts = camera_facing(sub, cx, cy, view_x, view_y)
    if pts.shape[0] >= 8:
        cx, cy, r, rms, _ = circle_fit(pts)
    return cx, cy, r, rms


@njit(cache=True)
def camera_facing(xy, cx, cy, view_x, view_y):
    """The points of ``xy`` (N, 2) on the half of the circle centred (cx, cy) that faces the camera at
    (view_x, view_y): (p - c)·(view - c) > 0, in their order, as a new (M, 2) array."""
    m = xy.shape[0]
    near = np.empty(m, dtype=np.bool_)
    count = 0
    for i in range(m):
        near[i] = (xy[i, 0] - cx) * (view_x - cx) + (xy[i, 1] - cy) * (view_y - cy) > 0
        if near[i]:
            count += 1
    pts = np.empty((count, 2))
    j = 0
    for i in range(m):
        if near[i]:
            pts[j, 0] = xy[i, 0]
            pts[j, 1] = xy[i, 1]
            j += 1
    return pts


@njit(cache=True)
def circle_centre_known_radius(xy, radius, cx, cy, iterations=5):
    """Gauss-Newton centre of a circle of given ``radius`` through ``xy`` (N, 2) from (cx, cy); the 2x2
    normal equations from sums. Returns (cx, cy)."""
    n = xy.shape[0]
    for _ in range(iterations):
        a00 = a01 = a11 = b0 = b1 = 0.0
        for i in range(n):
            dx = xy[i, 0] - cx
            dy = xy[i, 1] - cy
            dist = max(math.sqrt(dx * dx + dy * dy), 1e-12)
            wx = dx / dist
            wy = dy / dist
            e = dist - radius
            a00 += wx * wx
            a01 += wx * wy
            a11 += wy * wy
            b0 += wx * e
            b1 += wy * e
        det = a00 * a11 - a01 * a01
        if abs(det) < 1e-300:
            break
        s0 = (a11 * b0 - a01 * b1) / det
        s1 = (a00 * b1 - a01 * b0) / det
        cx += s0
        cy += s1
        if max(abs(s0), abs(s1)) < 1e-5:  # 10 µm: far below the sensor noise
            break
    return cx, cy


@njit(cache=True)
def row_totals(b):
    """Σ_i b_ki per row of ``b`` (K, M), float64 sums in the order ``chi2_rows`` takes them."""
    k, m = b.shape
    out = np.zeros(k)
    for j in range(k):
        total = 0.0
        for i in range(m):
            total += b[j, i]
        out[j] = total
    return out


@njit(cache=True)
def chi2_rows(a, b):
    """χ²(a, b_k) = ½ Σ_i (a_i - b_ki)² / (a_i + b_ki) for each row of ``b`` (K, M) against ``a`` (M,)
    (0/0 taken as 0), float64 sums. A bin where a_i = 0 contributes b_ki, so with S_k = Σ_i b_ki

        χ²(a, b_k) = ½ [Σ_{a_i > 0} (a_i - b_ki)² / (a_i + b_ki) + S_k - Σ_{a_i > 0} b_ki],

    a loop over a's occupied bins only (a partial view fills about half of a CPH's bins)."""
    nz = np.flatnonzero(a > 0)
    totals = row_totals(b)
    out = np.zeros(b.shape[0])
    for j in range(b.shape[0]):
        out[j] = _chi2_occupied(a, nz, b[j], totals[j])
    return out


@njit(cache=True, inline="always")
def _chi2_occupied(a, nz, row, total):
    """χ²(a, row) by ``chi2_rows``'s sum over a's occupied bins ``nz``, given ``total`` = Σ_i row_i."""
    s = 0.0
    for i in nz:
        t = a[i] + row[i]
        d = a[i] - row[i]
        s += d * d / t
        total -= row[i]
    return 0.5 * (s + total)


def warm_up() -> None:
    """Run each kernel once so numba's compile (or cache load) happens here, not in the first frame."""
    xy = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    circle_fit(xy)
    near_half_circle_fit(xy, 3.0, 0.0, 800)
    circle_centre_known_radius(xy, 1.0, 0.1, 0.0)
    chi2_rows(np.ones(3, dtype=np.float32), np.ones((2, 3), dtype=np.float32))
    view_histogram(np.ascontiguousarray(xy), np.ones(4), 0.5, 5, 72)
    height_map(np.ascontiguousarray(xy), np.ones(4), 0.005)
    band_circles(np.ascontiguousarray(xy), np.ones(4), 1.0, 3.0, 0.0, 800)
    views = np.ones((2, 3), dtype=np.float32)
    chi2_nearest(np.ones(3, dtype=np.float32), views, row_totals(views), np.array([0, 2]), np.array([0]), 3)
    chi2_nearest_many(np.ones((1, 3), dtype=np.float32), views, row_totals(views), np.array([0, 2]),
                      np.ones((1, 1), dtype=np.bool_), 3)
    ring = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0.0, 6.0, 12)])
    circle_ransac(ring, np.array([[0, 4, 8]]), 0.004, 0.25)
    rectangle_calipers(convex_hull(ring))
    bounds = np.array([[1.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
    envelope_fit(ring, np.ones(12), np.array([0.0, 1.0]), np.array([0]), bounds, bounds, 0.04)
    histogram_counts(np.ones(3), np.array([0.0, 1.0, 2.0]))
    nearest_gap(np.ascontiguousarray(xy), np.array([0, 1]), np.array([2, 3]), 0.5)
    # the refill with the dtypes of a frame: uint16 depth, float32 rays and plane, ndimage's int32 labels
    grid = np.ones((2, 2), dtype=np.int32)
    refill_points(np.ones((2, 2), dtype=np.uint16), np.ones((4, 3), dtype=np.float32), np.zeros(3, dtype=np.float32),
                  np.array([0.0, 0.0, 1.0], dtype=np.float32), np.float32(0.0), np.array([[0, 2, 0, 2]]),
                  np.array([1]), grid, np.zeros(2), 0.005, 0.012, 0.6)
    axial_centre(ring, np.ones(12), 0.0, 2.0, 3.0, 0.0, 1.0, 800)
    box = np.array([-1.0, -1.0, -1.0], dtype=np.float32), np.array([1.0, 1.0, 1.0], dtype=np.float32)
    rays = np.ones((4, 3), dtype=np.float32)
    for depth in (np.ones((2, 2), dtype=np.uint16), np.ones((2, 2)), np.ones((2, 2), dtype=np.float32)):
        backproject_in_box(depth, 1, rays, np.zeros(3, dtype=np.float32), *box)


@njit(cache=True)
def refill_points(depth, rays, t, n, d, boxes, labels, grid, origin, cell, min_h, max_h):
    """The refill (``perception.refill``) of all clusters in one pass. For cluster c, its image window
    ``boxes[c]`` = (v0, v1, u0, u1) (half-open) in raster order; a pixel with depth z mm (finite, > 0)
    gives p = rays[v·W + u] · z·1e-3 + t and h = n·p + d (float32, as the numpy back-projection); it is
    kept for c when min_h < h < max_h and its ``grid`` cell (origin + cell·[i, j], metres) holds
    ``labels[c]``. Returns (xy (M, 2) float64, h (M,) float64, count per cluster)."""
    width = depth.shape[1]
    total = 0
    for c in range(boxes.shape[0]):
        total += (boxes[c, 1] - boxes[c, 0]) * (boxes[c, 3] - boxes[c, 2])
    xy = np.empty((total, 2))
    hs = np.empty(total)
    counts = np.zeros(boxes.shape[0], dtype=np.int64)
    gi, gj = grid.shape
    m = 0
    scale = np.float32(1e-3)
    for c in range(boxes.shape[0]):
        lab = labels[c]
        for v in range(boxes[c, 0], boxes[c, 1]):
            for u in range(boxes[c, 2], boxes[c, 3]):
                z = np.float32(depth[v, u])
                if not (z > 0 and z < np.inf):  # 0, NaN, inf: no reading
                    continue
                z = z * scale
                k = v * width + u
                px = rays[k, 0] * z + t[0]
                py = rays[k, 1] * z + t[1]
                pz = rays[k, 2] * z + t[2]
                h = px * n[0] + py * n[1] + pz * n[2] + d
                if not (h > min_h and h < max_h):
                    continue
                i = int(math.floor((np.float64(px) - origin[0]) / cell))
                j = int(math.floor((np.float64(py) - origin[1]) / cell))
                if i < 0 or j < 0 or i >= gi or j >= gj or grid[i, j] != lab:
                    continue
                xy[m, 0] = px
                xy[m, 1] = py
                hs[m] = h
                m += 1
                counts[c] += 1
    return xy[:m], hs[:m], counts


@njit(cache=True)
def height_map(xy, h, cell):
    """The highest h per ``cell`` (metres) of the plane over ``xy`` (N, 2) (``perception.split_stacked``):
    origin = the points' minimum, cell (i, j) = floor((p - origin) / cell), flat index i·shape[1] + j.
    Returns (h_top (shape[0]·shape[1],) with -inf in empty cells, flat index per point, shape[0], shape[1])."""
    n = xy.shape[0]
    ox, oy = xy[0, 0], xy[0, 1]
    for k in range(n):
        ox = min(ox, xy[k, 0])
        oy = min(oy, xy[k, 1])
    ii = np.empty(n, dtype=np.int64)
    jj = np.empty(n, dtype=np.int64)
    si = 0
    sj = 0
    for k in range(n):
        ii[k] = int(math.floor((xy[k, 0] - ox) / cell))
        jj[k] = int(math.floor((xy[k, 1] - oy) / cell))
        si = max(si, ii[k])
        sj = max(sj, jj[k])
    si += 1
    sj += 1
    h_top = np.full(si * sj, -np.inf)
    flat = np.empty(n, dtype=np.int64)
    for k in range(n):
        f = ii[k] * sj + jj[k]
        flat[k] = f
        if h[k] > h_top[f]:
            h_top[f] = h[k]
    return h_top, flat, si, sj


@njit(cache=True)
def _nearest_rank(a, q):
    """The q-quantile (0..1) of ``a`` by nearest rank (``perception.primitives.quantile``)."""
    i = int(round(q * (len(a) - 1)))
    return np.partition(a, i)[i]


@njit(cache=True)
def _nearest_ranks(a, q_lo, q_hi):
    """The q_lo- and q_hi-quantiles of ``a`` by nearest rank, from one partition (the same values as two
    ``_nearest_rank`` calls at half the cost)."""
    i = int(round(q_lo * (len(a) - 1)))
    j = int(round(q_hi * (len(a) - 1)))
    p = np.partition(a, np.array([i, j]))
    return p[i], p[j]


@njit(cache=True)
def _sector_exact(x, y, sectors):
    """⌊(atan2(y, x) mod 2π) / 2π · sectors⌋ mod sectors: the sector of direction (x, y)."""
    two_pi = 2 * math.pi
    ang = math.atan2(y, x) % two_pi
    return int(math.floor(ang / two_pi * sectors)) % sectors


@njit(cache=True)
def _sector(x, y, bx, by, sectors, quarter):
    """``_sector_exact`` without the arctangent: the quadrant from the signs, then a binary search over its
    ``quarter`` = sectors / 4 sector boundaries (unit vectors (bx, by)[j] at angle 2πj/sectors) by the sign
    of the cross product b_j × p. A direction within 1e-9 rad of a boundary or an axis (the arctangent's
    rounding is ~1e-16) takes ``_sector_exact``, so the sector is always the arctangent's; several times
    cheaper per point. ``quarter`` 0 (sectors not a multiple of 4): always ``_sector_exact``."""
    eps = 1e-9 * max(abs(x), abs(y))
    if quarter == 0 or abs(x) <= eps or abs(y) <= eps:
        return _sector_exact(x, y, sectors)
    if x > 0:
        lo = 0 if y > 0 else 3 * quarter
    else:
        lo = quarter if y > 0 else 2 * quarter
    hi = lo + quarter
    while hi - lo > 1:  # invariant: p is counter-clockwise of boundary lo and clockwise of boundary hi
        mid = (lo + hi) // 2
        if bx[mid] * y - by[mid] * x >= 0:
            lo = mid
        else:
            hi = mid
    if abs(bx[lo] * y - by[lo] * x) <= eps or abs(bx[lo + 1] * y - by[lo + 1] * x) <= eps:
        return _sector_exact(x, y, sectors)
    return lo


@njit(cache=True)
def view_histogram(xy, h, azimuth, slices, sectors):
    """The CPH of ``perception.features.cluster_features`` in one pass: view-frame coordinates
    q = R(azimuth) p, the 1 %/99 % quantile box of q and the 99 % height H; each point's sector
    ⌊atan2 / 2π · sectors⌋ about the box centre and height slice ⌊h / H · slices⌋ (clipped), counted
    and normalised to sum 1. Returns (cph float32, lo (2,), hi (2,), H)."""
    n = xy.shape[0]
    if n == 0:
        return np.zeros(slices * sectors, dtype=np.float32), np.zeros(2), np.zeros(2), 0.0
    c = math.cos(azimuth)
    s = math.sin(azimuth)
    qa = np.empty(n)
    qb = np.empty(n)
    for k in range(n):
        qa[k] = c * xy[k, 0] + s * xy[k, 1]
        qb[k] = -s * xy[k, 0] + c * xy[k, 1]
    lo0, hi0 = _nearest_ranks(qa, 0.01, 0.99)
    lo1, hi1 = _nearest_ranks(qb, 0.01, 0.99)
    height = float(_nearest_rank(h, 0.99))
    b0 = (lo0 + hi0) / 2
    b1 = (lo1 + hi1) / 2
    counts = np.zeros(slices * sectors, dtype=np.float32)
    hmax = max(height, 1e-3)
    bx = np.empty(sectors + 1)
    by = np.empty(sectors + 1)
    for j in range(sectors + 1):
        bx[j] = math.cos(2 * math.pi * j / sectors)
        by[j] = math.sin(2 * math.pi * j / sectors)
    quarter = sectors // 4 if sectors % 4 == 0 else 0
    f_slices = float(slices)
    for k in range(n):
        sec = _sector(qa[k] - b0, qb[k] - b1, bx, by, sectors, quarter)
        sl = int(h[k] / hmax * f_slices)
        sl = min(max(sl, 0), slices - 1)
        counts[sl * sectors + sec] += 1
    total = max(counts.sum(), np.float32(1.0))
    counts /= total
    return counts, np.array([lo0, lo1]), np.array([hi0, hi1]), height


@njit(cache=True)
def nearest_gap(xy, a_idx, b_idx, bound):
    """The smallest distance (metres) between the points ``xy[a_idx]`` and ``xy[b_idx]``, or inf when none
    is under ``bound`` (``perception.segmentation``'s fragment merge): only points of b within ``bound``
    of a's bounding box are compared, each against every point of a (a is a fragment, < 400 points)."""
    lo0 = hi0 = xy[a_idx[0], 0]
    lo1 = hi1 = xy[a_idx[0], 1]
    for k in a_idx:
        lo0 = min(lo0, xy[k, 0])
        hi0 = max(hi0, xy[k, 0])
        lo1 = min(lo1, xy[k, 1])
        hi1 = max(hi1, xy[k, 1])
    best2 = bound * bound
    found = False
    for m in b_idx:
        x, y = xy[m, 0], xy[m, 1]
        if x < lo0 - bound or x > hi0 + bound or y < lo1 - bound or y > hi1 + bound:
            continue
        for k in a_idx:
            dx = x - xy[k, 0]
            dy = y - xy[k, 1]
            d2 = dx * dx + dy * dy
            if d2 < best2:
                best2 = d2
                found = True
    return math.sqrt(best2) if found else np.inf


@njit(cache=True)
def band_circles(xy, h, height, view_x, view_y, max_points):
    """The two circles of ``perception.features.cluster_features`` in one call: the side band (0.25 H < h
    < 0.75 H) through ``near_half_circle_fit`` (camera-facing half, <= ``max_points``) and the top band
    (h > H - 12 mm) through ``circle_fit``, each only with >= 8 points. ``xy`` (N, 2) float64, ``h`` (N,).
    Returns (side ok, cx, cy, r, rms, top ok, cx, cy, r, rms)."""
    n = xy.shape[0]
    n_side = 0
    n_top = 0
    for k in range(n):
        if h[k] > 0.25 * height and h[k] < 0.75 * height:
            n_side += 1
        if h[k] > height - 0.012:
            n_top += 1
    side = np.empty((n_side, 2))
    top = np.empty((n_top, 2))
    a = 0
    b = 0
    for k in range(n):
        if h[k] > 0.25 * height and h[k] < 0.75 * height:
            side[a, 0] = xy[k, 0]
            side[a, 1] = xy[k, 1]
            a += 1
        if h[k] > height - 0.012:
            top[b, 0] = xy[k, 0]
            top[b, 1] = xy[k, 1]
            b += 1
    s_cx = s_cy = s_r = s_rms = 0.0
    t_cx = t_cy = t_r = t_rms = 0.0
    if n_side >= 8:
        s_cx, s_cy, s_r, s_rms = near_half_circle_fit(side, view_x, view_y, max_points)
    if n_top >= 8:
        t_cx, t_cy, t_r, t_rms, _ = circle_fit(top, 5)
    return n_side >= 8, s_cx, s_cy, s_r, s_rms, n_top >= 8, t_cx, t_cy, t_r, t_rms


@njit(cache=True)
def chi2_nearest(a, views, totals, starts, classes, k):
    """For each class c of ``classes``: the mean of the ``k`` smallest χ² distances (``chi2_rows``) from
    ``a`` (M,) to its views, rows starts[c]:starts[c + 1] of ``views`` (views grouped by class; ``totals``
    their ``row_totals``), and the row of the nearest. Returns (mean χ² (len(classes),), nearest row)."""
    nz = np.flatnonzero(a > 0)
    out = np.empty(classes.shape[0])
    nearest = np.empty(classes.shape[0], dtype=np.int64)
    for ci in range(classes.shape[0]):
        c = classes[ci]
        s0, s1 = starts[c], starts[c + 1]
        kk = min(k, s1 - s0)
        if kk <= 0:  # a class without views
            out[ci] = np.inf
            nearest[ci] = -1
            continue
        small = np.full(kk, np.inf)
        rows = np.full(kk, -1, dtype=np.int64)
        for j in range(s0, s1):
            dist = _chi2_occupied(a, nz, views[j], totals[j])
            if dist < small[kk - 1]:  # insert into the sorted k smallest
                m = kk - 1
                while m > 0 and small[m - 1] > dist:
                    small[m] = small[m - 1]
                    rows[m] = rows[m - 1]
                    m -= 1
                small[m] = dist
                rows[m] = j
        total_k = 0.0
        for m in range(kk):
            total_k += small[m]
        out[ci] = total_k / kk
        nearest[ci] = rows[0]
    return out, nearest


@njit(cache=True)
def circle_ransac(xy, triples, threshold, max_radius):
    """``perception.primitives.fit_circle_ransac`` after its sampling: the circumcircle of each row of
    ``triples`` (indices into ``xy`` (N, 2), N >= 8), radius in (3 mm, ``max_radius``]; the one with the most
    of the scoring points (every (N // 400 + 1)-th) within ``threshold`` of it (the first such); then twice:
    ``circle_fit`` on the points within ``threshold``. Returns (cx, cy, r, rms, inlier fraction, found);
    found False: no circle (r 0)."""
    n = xy.shape[0]
    step = n // 400 + 1
    best = -1
    best_count = -1
    bx = by = br = 0.0
    for t in range(triples.shape[0]):
        ia, ib, ic = triples[t, 0], triples[t, 1], triples[t, 2]
        ax, ay = xy[ia, 0], xy[ia, 1]
        bx_, by_ = xy[ib, 0], xy[ib, 1]
        cx, cy = xy[ic, 0], xy[ic, 1]
        d = 2 * ((ax - cx) * (by_ - cy) - (bx_ - cx) * (ay - cy))
        if not abs(d) > 1e-12:
            continue
        sa = ax * ax + ay * ay
        sb = bx_ * bx_ + by_ * by_
        sc = cx * cx + cy * cy
        ox = ((sa - sc) * (by_ - cy) - (sb - sc) * (ay - cy)) / d
        oy = ((sb - sc) * (ax - cx) - (sa - sc) * (bx_ - cx)) / d
        r = math.hypot(ax - ox, ay - oy)
        if not (r > 0.003 and r <= max_radius):
            continue
        count = 0
        for k in range(0, n, step):  # sqrt, not hypot: no overflow at these sizes, and several times cheaper
            dx, dy = xy[k, 0] - ox, xy[k, 1] - oy
            if abs(math.sqrt(dx * dx + dy * dy) - r) < threshold:
                count += 1
        if count > best_count:
            best, best_count = t, count
            bx, by, br = ox, oy, r
    if best < 0:
        return 0.0, 0.0, 0.0, np.inf, 0.0, False
    rms = np.inf
    for _ in range(2):
        m = 0
        for k in range(n):
            if abs(math.hypot(xy[k, 0] - bx, xy[k, 1] - by) - br) < threshold:
                m += 1
        if m < 8:
            return bx, by, 0.0, np.inf, 0.0, True
        pts = np.empty((m, 2))
        j = 0
        for k in range(n):
            if abs(math.hypot(xy[k, 0] - bx, xy[k, 1] - by) - br) < threshold:
                pts[j, 0] = xy[k, 0]
                pts[j, 1] = xy[k, 1]
                j += 1
        bx, by, br, rms, _ = circle_fit(pts, 5)
    m = 0
    for k in range(n):
        if abs(math.hypot(xy[k, 0] - bx, xy[k, 1] - by) - br) < threshold:
            m += 1
    return bx, by, br, rms, m / n, True


@njit(cache=True)
def _cross(o0, o1, a0, a1, b0, b1):
    return (a0 - o0) * (b1 - o1) - (a1 - o1) * (b0 - o0)


@njit(cache=True)
def convex_hull(xy):
    """Vertices of the convex hull of ``xy`` (N, 2), counter-clockwise, collinear points dropped (Andrew's
    monotone chain); fewer than 3 rows when the points are collinear."""
    # Akl-Toussaint: a point strictly inside the quadrilateral of the extreme points (leftmost, lowest,
    # rightmost, highest) is no hull vertex, so it is dropped before the sort (most of a big cluster)
    m_all = xy.shape[0]
    ex = np.zeros(4, dtype=np.int64)
    for k in range(m_all):
        if xy[k, 0] < xy[ex[0], 0]:
            ex[0] = k
        if xy[k, 1] < xy[ex[1], 1]:
            ex[1] = k
        if xy[k, 0] > xy[ex[2], 0]:
            ex[2] = k
        if xy[k, 1] > xy[ex[3], 1]:
            ex[3] = k
    # "strictly" with a margin far above the cross products' rounding: a point that close to an edge is kept
    extent = max(xy[ex[2], 0] - xy[ex[0], 0], xy[ex[3], 1] - xy[ex[1], 1])
    margin = 1e-9 * extent * extent
    keep = np.empty(m_all, dtype=np.int64)
    n = 0
    for k in range(m_all):
        inside = True
        for e in range(4):
            a, b = ex[e], ex[(e + 1) % 4]
            if _cross(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[k, 0], xy[k, 1]) <= margin:
                inside = False
                break
        if not inside:
            keep[n] = k
            n += 1
    keep = keep[:n]
    sub = xy[keep]
    order = np.argsort(sub[:, 1], kind="mergesort")
    order = keep[order[np.argsort(sub[order, 0], kind="mergesort")]]  # by x, ties by y
    hull = np.empty(2 * n, dtype=np.int64)
    k = 0
    for i in range(n):
        p = order[i]
        while k >= 2 and _cross(xy[hull[k - 2], 0], xy[hull[k - 2], 1], xy[hull[k - 1], 0], xy[hull[k - 1], 1],
                                xy[p, 0], xy[p, 1]) <= 0:
            k -= 1
        hull[k] = p
        k += 1
    lower = k + 1
    for i in range(n - 2, -1, -1):
        p = order[i]
        while k >= lower and _cross(xy[hull[k - 2], 0], xy[hull[k - 2], 1], xy[hull[k - 1], 0],
                                    xy[hull[k - 1], 1], xy[p, 0], xy[p, 1]) <= 0:
            k -= 1
        hull[k] = p
        k += 1
    m = max(k - 1, 0)
    out = np.empty((m, 2))
    for i in range(m):
        out[i, 0] = xy[hull[i], 0]
        out[i, 1] = xy[hull[i], 1]
    return out


@njit(cache=True)
def rectangle_calipers(hull):
    """The minimum-area rectangle over the edge directions of ``hull`` (M, 2) (``perception.primitives.
    min_area_rectangle``): the distinct edge angles mod π/2, ascending; per angle a the hull's extent in
    the rotated axes (x' = cos a·x + sin a·y, y' = -sin a·x + cos a·y); the first angle of least area.
    Returns (a, lo x', hi x', lo y', hi y')."""
    m = hull.shape[0]
    angles = np.empty(m)
    for i in range(m):
        j = i + 1 if i + 1 < m else 0
        angles[i] = np.mod(np.arctan2(hull[j, 1] - hull[i, 1], hull[j, 0] - hull[i, 0]), np.pi / 2)
    angles = np.unique(angles)
    best_area = np.inf
    out = (0.0, 0.0, 0.0, 0.0, 0.0)
    for a in angles:
        ca, sa = math.cos(a), math.sin(a)
        lo_x = lo_y = np.inf
        hi_x = hi_y = -np.inf
        for i in range(m):
            px = ca * hull[i, 0] + sa * hull[i, 1]
            py = -sa * hull[i, 0] + ca * hull[i, 1]
            lo_x, hi_x = min(lo_x, px), max(hi_x, px)
            lo_y, hi_y = min(lo_y, py), max(hi_y, py)
        area = (hi_x - lo_x) * (hi_y - lo_y)
        if area < best_area:
            best_area = area
            out = (a, lo_x, hi_x, lo_y, hi_y)
    return out


@njit(cache=True)
def _in_part(kind, b, x, y, z):
    """Whether object-frame point (x, y, z) lies in a part with bounds row ``b`` (``catalog_agreement.
    part_bounds``): kind 0 axial (radius, z_lo, z_hi), 1 box (centre, half sizes), 2 hcylinder along x
    (centre, half length, radius)."""
    if kind == 0:
        return math.hypot(x, y) <= b[0] and z >= b[1] and z <= b[2]
    if kind == 1:
        return abs(x - b[0]) <= b[3] and abs(y - b[1]) <= b[4] and abs(z - b[2]) <= b[5]
    return abs(x - b[0]) <= b[3] and math.hypot(y - b[1], z - b[2]) <= b[4]


@njit(cache=True)
def envelope_fit(rel, z, yaws, kinds, grown, exact, fit_fraction):
    """The envelope check of ``perception.catalog_agreement`` at the yaws it tries: for each yaw in order
    (object frame x = cos·rel_x + sin·rel_y, y = -sin·rel_x + cos·rel_y) the fraction of the points (``rel``
    (M, 2) from the base centre, ``z`` (M,)) outside every ``grown`` part; the first yaw at most
    ``fit_fraction`` out, else the least. Then at that yaw, per part, the fraction of the points inside it
    (grown) and inside no other part (exact). Returns (index of the yaw, its outside fraction, own
    fraction per part (P,))."""
    m = rel.shape[0]
    n_parts = kinds.shape[0]
    best, best_out = 0, np.inf
    for t in range(yaws.shape[0]):
        c, s = math.cos(yaws[t]), math.sin(yaws[t])
        out = 0
        for k in range(m):
            x = c * rel[k, 0] + s * rel[k, 1]
            y = -s * rel[k, 0] + c * rel[k, 1]
            inside = False
            for p in range(n_parts):
                if _in_part(kinds[p], grown[p], x, y, z[k]):
                    inside = True
                    break
            if not inside:
                out += 1
        frac = out / m
        if frac < best_out:
            best, best_out = t, frac
        if frac <= fit_fraction:
            best, best_out = t, frac
            break
    own = np.zeros(n_parts)
    c, s = math.cos(yaws[best]), math.sin(yaws[best])
    ex = np.empty(n_parts, dtype=np.bool_)
    for k in range(m):
        x = c * rel[k, 0] + s * rel[k, 1]
        y = -s * rel[k, 0] + c * rel[k, 1]
        n_exact = 0
        for p in range(n_parts):
            ex[p] = _in_part(kinds[p], exact[p], x, y, z[k])
            if ex[p]:
                n_exact += 1
        for p in range(n_parts):
            # inside p (grown) and in no other part (exact)
            if _in_part(kinds[p], grown[p], x, y, z[k]) and n_exact - (1 if ex[p] else 0) == 0:
                own[p] += 1
    return best, best_out, own / m


@njit(cache=True)
def backproject_in_box(depth, stride, rays, t, lo, hi):
    """Stage 1 and 2 of ``perception.pipeline`` in one pass: every ``stride``-th pixel (u, v) in raster
    order with a depth reading z mm (finite, > 0) gives p = rays[i] · (z·1e-3) + t, float32 as the numpy
    back-projection (``rays`` the ``DepthRays`` of that stride, i the sampled pixel's index); p is kept when
    ``lo`` <= p <= ``hi`` on every axis. Returns (points (M, 3) float32, flat pixel index v·W + u (M,),
    number of pixels with a reading)."""
    height, width = depth.shape
    n_rays = rays.shape[0]
    points = np.empty((n_rays, 3), dtype=np.float32)
    pixels = np.empty(n_rays, dtype=np.int64)
    scale = np.float32(1e-3)
    i = 0
    m = 0
    readings = 0
    for v in range(0, height, stride):
        for u in range(0, width, stride):
            raw = depth[v, u]
            if raw > 0 and raw < np.inf:  # 0, NaN, inf: no reading
                readings += 1
                z = np.float32(raw) * scale
                px = rays[i, 0] * z + t[0]
                py = rays[i, 1] * z + t[1]
                pz = rays[i, 2] * z + t[2]
                if lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1] and lo[2] <= pz <= hi[2]:
                    points[m, 0] = px
                    points[m, 1] = py
                    points[m, 2] = pz
                    pixels[m] = v * width + u
                    m += 1
            i += 1
    return points[:m], pixels[:m], readings


@njit(cache=True)
def histogram_counts(values, edges):
    """``np.histogram(values, bins=edges)``'s counts for strictly increasing ``edges``: bin i holds
    edges[i] <= v < edges[i + 1], the last bin also v = edges[-1]; values outside are not counted."""
    nb = edges.shape[0] - 1
    counts = np.zeros(max(nb, 0), dtype=np.int64)
    if nb < 1:
        return counts
    for v in values:
        if v < edges[0] or v > edges[nb]:
            continue
        i = np.searchsorted(edges, v, side="right") - 1
        counts[min(i, nb - 1)] += 1
    return counts


@njit(cache=True)
def axial_centre(xy, h, z_lo, z_hi, view_x, view_y, radius, max_points):
    """The cylinder pose fit of ``perception.pose.estimate_pose``: the points with ``z_lo`` <= h <= ``z_hi``
    (>= 8 of them, else ok False), their camera-facing-half circle (``near_half_circle_fit``, free radius
    r), then the centre of the circle of the catalog ``radius`` (``circle_centre_known_radius`` from the
    free centre c0) through those of them on the camera's side of c0 ((p - c0)·(view - c0) > 0; all of
    them when fewer than 8). Returns (ok, cx, cy, r free)."""
    n = xy.shape[0]
    m = 0
    for k in range(n):
        if h[k] >= z_lo and h[k] <= z_hi:
            m += 1
    if m < 8:
        return False, 0.0, 0.0, 0.0
    band = np.empty((m, 2))
    j = 0
    for k in range(n):
        if h[k] >= z_lo and h[k] <= z_hi:
            band[j, 0] = xy[k, 0]
            band[j, 1] = xy[k, 1]
            j += 1
    c0x, c0y, r_free, _ = near_half_circle_fit(band, view_x, view_y, max_points)
    pts = camera_facing(band, c0x, c0y, view_x, view_y)
    if pts.shape[0] < 8:
        pts = band
    cx, cy = circle_centre_known_radius(pts, radius, c0x, c0y, 5)
    return True, cx, cy, r_free


@njit(cache=True)
def chi2_nearest_many(cphs, views, totals, starts, contend, k):
    """``chi2_nearest`` for each row of ``cphs`` (M, bins) over the classes where ``contend`` (M, classes)
    holds. Returns (mean χ² of the k nearest views (M, classes), inf where not contending; nearest row
    (M, classes), -1 there)."""
    m, n_classes = contend.shape
    chi = np.full((m, n_classes), np.inf)
    rows = np.full((m, n_classes), -1, dtype=np.int64)
    for i in range(m):
        classes = np.flatnonzero(contend[i])
        mean_k, nearest = chi2_nearest(cphs[i], views, totals, starts, classes, k)
        for j in range(classes.shape[0]):
            chi[i, classes[j]] = mean_k[j]
            rows[i, classes[j]] = nearest[j]
    return chi, rows
