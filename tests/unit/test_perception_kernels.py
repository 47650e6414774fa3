"""The compiled kernels give what the numpy/scipy code they replace gives (perception/fit_kernels.py,
perception/cloud_kernels.py, perception.primitives.quantile_linear)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from perception.cloud_kernels import finite_rows, occupancy, plane_frame_split, plane_statistics
from perception.fit_kernels import (
    _sector,
    _sector_exact,
    convex_hull,
    envelope_fit,
    histogram_counts,
    view_histogram,
)
from perception.primitives import fit_circle_ransac, min_area_rectangle, quantile_linear
from perception.support_plane import plane_frame


@pytest.mark.parametrize("q", [0.01, 0.02, 0.25, 0.5, 0.98, 0.99])
def test_quantile_linear_is_numpy_quantile_to_the_bit(q):
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 17, 400, 2401):
        a = rng.normal(0.1, 0.03, n)
        assert quantile_linear(a, q) == np.quantile(a, q)
        r = np.round(a, 3)  # ties
        assert quantile_linear(r, q) == np.quantile(r, q)


def test_quantile_linear_refuses_an_empty_array():
    with pytest.raises(ValueError):
        quantile_linear(np.zeros(0), 0.5)


def test_histogram_counts_are_numpy_histogram_counts_edges_included():
    rng = np.random.default_rng(4)
    for _ in range(200):
        top = rng.uniform(0.05, 0.4)
        edges = np.arange(0.025, top - 0.02 + 0.004, 0.004)
        if len(edges) < 2:
            continue
        v = np.concatenate([rng.uniform(-0.01, 0.45, int(rng.integers(1, 300))), edges[[0, -1]], edges[1:-1]])
        assert np.array_equal(histogram_counts(v, edges), np.histogram(v, bins=edges)[0])


def test_sector_search_is_the_arctangent_sector_even_on_the_boundaries():
    sectors = 72
    j = np.arange(sectors + 1)
    bx, by = np.cos(2 * np.pi * j / sectors), np.sin(2 * np.pi * j / sectors)
    rng = np.random.default_rng(5)
    angles = np.concatenate([rng.uniform(-np.pi, np.pi, 5000),
                             2 * np.pi * rng.integers(0, sectors, 5000) / sectors + rng.normal(0, 1e-13, 5000)])
    r = rng.uniform(1e-4, 0.3, len(angles))
    points = [(float(a), float(b)) for a, b in zip(r * np.cos(angles), r * np.sin(angles), strict=True)]
    points += [(0.0, 0.0), (0.0, 1.0), (-0.0, -1.0), (1.0, -0.0), (-1.0, 0.0), (0.0, -0.0)]
    for x, y in points:
        assert _sector(x, y, bx, by, sectors, sectors // 4) == _sector_exact(x, y, sectors)
        assert _sector_exact(x, y, sectors) == int(math.floor((math.atan2(y, x) % (2 * math.pi))
                                                              / (2 * math.pi) * sectors)) % sectors


def test_view_histogram_counts_every_point_once():
    rng = np.random.default_rng(6)
    xy = rng.normal(0.0, 0.03, (2000, 2))
    h = rng.uniform(0.0, 0.12, 2000)
    cph, lo, hi, height = view_histogram(xy, h, 0.4, 5, 72)
    assert cph.shape == (360,) and abs(float(cph.sum()) - 1.0) < 1e-5
    assert np.all(lo < hi) and 0.1 < height <= 0.12


def _reference_rectangle(xy):
    """min_area_rectangle as it was written with scipy's ConvexHull (the reference)."""
    hull = xy[ConvexHull(xy).vertices]
    edges = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    ca, sa = np.cos(angles)[:, None], np.sin(angles)[:, None]
    px = ca * hull[None, :, 0] + sa * hull[None, :, 1]
    py = -sa * hull[None, :, 0] + ca * hull[None, :, 1]
    area = (px.max(axis=1) - px.min(axis=1)) * (py.max(axis=1) - py.min(axis=1))
    b = int(np.argmin(area))
    return sorted([px[b].max() - px[b].min(), py[b].max() - py[b].min()], reverse=True)


def test_convex_hull_and_rectangle_match_scipy():
    rng = np.random.default_rng(7)
    for n in (5, 40, 800, 3000):
        xy = rng.uniform(-0.1, 0.1, (n, 2)) * [1.0, 0.4]
        hull = convex_hull(xy)
        assert {tuple(p) for p in hull} == {tuple(p) for p in xy[ConvexHull(xy).vertices]}
        _, sides, _ = min_area_rectangle(xy)
        assert np.allclose(sides, _reference_rectangle(xy), atol=1e-12)


def test_rectangle_of_collinear_points_does_not_raise():
    xy = np.column_stack([np.linspace(0, 1, 20), 2 * np.linspace(0, 1, 20)])
    assert convex_hull(xy).shape[0] < 3
    _, sides, _ = min_area_rectangle(xy)
    assert sides[0] == pytest.approx(math.sqrt(5)) and sides[1] == pytest.approx(0.0, abs=1e-12)


def test_circle_ransac_finds_a_mug_body_despite_its_handle():
    rng = np.random.default_rng(8)
    t = rng.uniform(-2.0, 2.0, 600)
    body = np.column_stack([0.04 * np.cos(t) + 0.3, 0.04 * np.sin(t) - 0.1]) + rng.normal(0, 0.001, (600, 2))
    handle = np.column_stack([rng.uniform(0.34, 0.37, 120), rng.uniform(-0.11, -0.09, 120)])
    centre, r, rms, kept = fit_circle_ransac(np.vstack([body, handle]))
    assert abs(r - 0.04) < 0.002 and np.hypot(*(centre - [0.3, -0.1])) < 0.002
    assert 0.7 < kept < 0.9 and rms < 0.002


def test_envelope_fit_of_a_cylinder_and_a_box():
    rng = np.random.default_rng(9)
    t = rng.uniform(0, 2 * np.pi, 500)
    rel = np.column_stack([0.03 * np.cos(t), 0.03 * np.sin(t)])
    z = rng.uniform(0.0, 0.1, 500)
    axial = np.array([[0.035, -0.005, 0.105, 0, 0, 0]], dtype=float)
    idx, out, own = envelope_fit(rel, z, np.array([0.0]), np.array([0]), axial, axial, 0.04)
    assert idx == 0 and out == 0.0 and own[0] == 1.0
    # a 10 x 4 cm box seen at the wrong yaw: the search finds the yaw where it fits (the first one)
    pts = np.column_stack([rng.uniform(-0.05, 0.05, 500), rng.uniform(-0.02, 0.02, 500)])
    c, s = math.cos(1.0), math.sin(1.0)
    turned = pts @ np.array([[c, s], [-s, c]])  # rotated by +1 rad
    box = np.array([[0.0, 0.0, 0.05, 0.05, 0.02, 0.05]])
    yaws = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    grown = box * [1, 1, 1, 1.05, 1.1, 1.05]
    idx, out, own = envelope_fit(turned, z, yaws, np.array([1]), grown, box, 0.04)
    # the reference: the fraction outside the grown box at each yaw, in numpy; the first yaw within 4 %
    cy, sy = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    x = cy * turned[None, :, 0] + sy * turned[None, :, 1]
    y = -sy * turned[None, :, 0] + cy * turned[None, :, 1]
    outside = np.mean(~((np.abs(x) <= grown[0, 3]) & (np.abs(y) <= grown[0, 4]) & (np.abs(z - 0.05) <= grown[0, 5])),
                      axis=1)
    first = int(np.flatnonzero(outside <= 0.04)[0])
    assert idx == first and out == outside[first] and own[0] == 1.0 - outside[first]
    assert abs(((yaws[idx] - 1.0 + np.pi) % (2 * np.pi)) - np.pi) < 0.2


def _cloud():
    rng = np.random.default_rng(10)
    table = np.column_stack([rng.uniform(-0.5, 0.5, 20000), rng.uniform(-0.4, 0.4, 20000),
                             rng.normal(0.0, 0.002, 20000)])
    box = np.column_stack([rng.uniform(-0.05, 0.05, 3000), rng.uniform(0.1, 0.2, 3000), rng.uniform(0.0, 0.1, 3000)])
    pts = np.vstack([table, box])
    pts[::97] = np.nan
    return pts


def test_cloud_passes_match_numpy():
    pts = _cloud()
    fin, all_nan = finite_rows(pts)
    assert np.array_equal(fin, np.flatnonzero(np.all(np.isfinite(pts), axis=1))) and all_nan
    with_inf = pts.copy()
    with_inf[5] = (np.inf, 0.0, 0.0)
    assert not finite_rows(with_inf)[1] and len(finite_rows(with_inf)[0]) == len(fin) - 1
    p = pts[fin]
    n, d = np.array([0.0, 0.0, 1.0]), 0.0
    frame = plane_frame(n, d)
    n_on, n_below, on_cells, above_cells = plane_statistics(p, n, d, 0.01, 0.012, 0.02, frame, 0.01)
    dist = p @ n + d
    local = (p - frame[:, 3]) @ frame[:, :3]
    assert n_on == np.count_nonzero(np.abs(dist) < 0.01) and n_below == np.count_nonzero(dist < -0.02)

    def cells(xy):
        return len(np.unique(np.floor(xy / 0.01).astype(np.int64), axis=0))

    assert on_cells == cells(local[np.abs(dist) < 0.01, :2]) and above_cells == cells(local[dist > 0.012, :2])
    idx, xy, h, near = plane_frame_split(p, frame, 0.012, 0.6, 0.01)
    want = np.flatnonzero((local[:, 2] > 0.012) & (local[:, 2] < 0.6))
    assert np.array_equal(idx, want)
    assert np.allclose(xy, local[want, :2], atol=1e-12) and np.allclose(h, local[want, 2], atol=1e-12)
    assert np.allclose(near, local[np.abs(local[:, 2]) < 0.01, :2], atol=1e-12)


def test_occupancy_marks_the_cells_of_the_points():
    xy = np.array([[0.005, 0.005], [0.031, 0.012], [5.0, 5.0]])
    grid = occupancy(xy, np.zeros(2), 0.01, 4, 4)
    assert grid.sum() == 2 and grid[0, 0] and grid[3, 1]


def test_identifying_a_frame_at_once_is_identifying_each_cluster():
    from perception.features import cluster_features
    from perception.kinect_simulator import KinectSimulator
    from perception.pipeline import Perception
    from perception.scene import clutter_scene

    perception = Perception()
    sim = KinectSimulator(clutter_scene(2, 8), seed=2)
    clusters, _, _ = perception.depth_clusters(sim.render(0), sim.intrinsics, sim.camera_pose)
    view = np.asarray(sim.camera_pose.position, dtype=float)[:2]
    features = [cluster_features(c.xy, c.h, view) for c in clusters]
    batch = perception.models.identify_many(features)
    assert len(batch) == len(clusters) >= 6
    for f, b in zip(features, batch, strict=True):
        one = perception.models.identify(f)
        assert (one.label, one.confidence, one.relative_yaw, one.z_rms, one.chi2_ratio) == \
            (b.label, b.confidence, b.relative_yaw, b.z_rms, b.chi2_ratio)
    assert perception.models.identify_many([]) == []
