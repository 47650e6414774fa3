"""Segmentation: the points standing on a support plane → one cluster per object.

The objects stand on the plane, so Euclidean clustering reduces to 2-D: points with height h in
(``min_height_m``, ``MAX_HEIGHT_M``) are binned into a ``cell_m`` (5 mm) occupancy grid on the plane and
the 8-connected components of occupied cells (``scipy.ndimage.label``) are the clusters. Points in
touching cells are at most 2·√2·cell = 1.4 cm apart, so this is Euclidean clustering with a tolerance
under 1.4 cm — safely below the 3 cm objects keep apart even after a few mm of sensor noise eat into the
gap — at the cost of a bincount instead of a DBSCAN over a k-d tree.

Pieces of one object (a bowl's walls split by its low inner bottom, sides lost to dropout) are merged
back by three passes, in this order:

1. fragments: a small component within ``MERGE_M`` (exact k-d tree distance) of a neighbour joins it;
2. rim arcs: components whose top bands lie on one rim circle are one object;
3. inside circles: a small component inside a larger one's round footprint is part of it.

Components with fewer than ``min_points`` points are dropped (no phantoms from strays).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from perception.features import near_half_circle
from perception.fit_kernels import nearest_gap
from perception.primitives import fit_circle, quantile, quantile_linear

#: Components with fewer points than this are candidates for the fragment and inside-circle merges.
FRAGMENT_POINTS = 400
#: Largest gap (metres) between a fragment and the component it joins; objects stand >= 3 cm apart.
MERGE_M = 0.015
#: A rim circle's rms residual bound as a fraction of its radius (dimensionless).
RIM_RMS = 0.08
#: Points higher than this above the plane (metres) are not on an object in the glovebox.
MAX_HEIGHT_M = 0.6


@dataclass
class Cluster:
    """One segmented cluster in the plane frame: ``xy`` (N, 2) m, ``h`` (N,) m above the plane;
    ``label`` its id on the occupancy grid, ``index`` its points in the segmented arrays."""

    xy: np.ndarray
    h: np.ndarray
    label: int = 0
    index: np.ndarray | None = None


@dataclass
class OccupancyGrid:
    """The occupancy grid of one frame: cell (i, j) covers origin + cell * [i, i+1) x [j, j+1) (metres);
    ``labels`` the cluster label of each cell (0 = free)."""

    origin: np.ndarray
    cell: float
    labels: np.ndarray

    def label_at(self, xy: np.ndarray) -> np.ndarray:
        """The label of the cell under each point (N, 2) m; 0 outside the grid."""
        ij = np.floor((xy - self.origin) / self.cell).astype(np.int64)
        ok = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < self.labels.shape[0]) & (ij[:, 1] < self.labels.shape[1])
        out = np.zeros(len(xy), dtype=self.labels.dtype)
        out[ok] = self.labels[ij[ok, 0], ij[ok, 1]]
        return out


class _Merges:
    """Which component joined which (label → label it was merged into), followed to the root."""

    def __init__(self):
        self.into: dict[int, int] = {}

    def root(self, lab: int) -> int:
        while lab in self.into:
            lab = self.into[lab]
        return lab


def segment(xy: np.ndarray, h: np.ndarray, view_xy: np.ndarray | None = None, cell_m: float = 0.005,
            min_height_m: float = 0.012, min_points: int = 40) -> tuple[OccupancyGrid | None, list[Cluster]]:
    """Clusters of the points standing on the plane (module docstring): ``xy`` (N, 2) m in the plane,
    ``h`` (N,) m above it, ``view_xy`` the sensor's position in the plane (for the inside-circle merge;
    None skips it). ``Cluster.index`` indexes the input arrays. The grid's labels are dilated by one
    cell, so a refilled full-resolution point that lands next to its cluster still finds it."""
    above = np.flatnonzero((h > min_height_m) & (h < MAX_HEIGHT_M))
    if len(above) < min_points:
        return None, []
    pxy = xy[above].astype(np.float64)
    cell = cell_m
    # per column: the same values as min/max over axis 0, without numpy's strided (N, 2) reduction
    origin = np.array([pxy[:, 0].min(), pxy[:, 1].min()]) - cell
    ij = np.floor((pxy - origin) / cell).astype(np.int64)
    shape = np.array([ij[:, 0].max(), ij[:, 1].max()]) + 2
    if shape[0] * shape[1] > 25_000_000:
        return None, []
    flat = ij[:, 0] * shape[1] + ij[:, 1]
    occupied = np.bincount(flat, minlength=int(shape[0] * shape[1])).reshape(shape) > 0
    labels, count = ndimage.label(occupied, structure=np.ones((3, 3), dtype=bool))
    merges = _Merges()
    point_label = labels.reshape(-1)[flat]
    # stable: each component's points in input order; as uint16 numpy sorts by radix, O(N)
    order = np.argsort(point_label.astype(np.uint16) if count < 65536 else point_label, kind="stable")
    sizes = np.bincount(point_label, minlength=count + 1)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    members = {lab: order[starts[lab]:starts[lab + 1]] for lab in range(1, count + 1) if sizes[lab] > 0}
    _merge_fragments(members, labels, pxy, merges)
    ph = h[above].astype(np.float64)
    _merge_rim_arcs(members, pxy, ph, merges, min_points)
    if view_xy is not None:
        _merge_inside_circles(members, pxy, ph, np.asarray(view_xy, dtype=float), merges, min_points)
    if merges.into:
        remap = np.arange(count + 1)
        for lab in merges.into:
            remap[lab] = merges.root(lab)
        labels = remap[labels]
    clusters = []
    for lab, idx in members.items():
        if len(idx) < min_points:
            continue
        sel = above[idx]
        clusters.append(Cluster(xy[sel].astype(np.float64), h[sel].astype(np.float64), lab, sel))
    # a refilled full-resolution point may land in an empty cell next to its cluster
    near = np.where(labels > 0, labels, ndimage.grey_dilation(labels, size=(3, 3)))
    return OccupancyGrid(origin, cell, near), clusters


def _merge_fragments(members: dict[int, np.ndarray], labels: np.ndarray, xy: np.ndarray, merges: _Merges) -> None:
    """Merge each small component (< ``FRAGMENT_POINTS``) into a neighbour whose points come within
    ``MERGE_M`` of its own: an object seen in pieces (a bowl whose near and far walls meet only at
    grazing, dropped-out sides) is one object. Objects stand >= 3 cm apart, so MERGE_M (1.5 cm) is safe.
    Neighbours are found on the grid (components within three cells), distances on the points (compiled:
    ``perception.fit_kernels.nearest_gap``)."""

    slices = ndimage.find_objects(labels)
    for lab in sorted(members, key=lambda k: len(members[k])):
        idx = members.get(lab)
        if idx is None or len(idx) >= FRAGMENT_POINTS or len(idx) < 3:
            continue  # (specks of 1-2 points are dropped below anyway)
        sl = slices[lab - 1]
        win = tuple(slice(max(s.start - 3, 0), s.stop + 3) for s in sl)
        near = [merges.root(int(o)) for o in np.unique(labels[win])]
        near = [o for o in near if o not in (0, lab) and o in members]
        if not near:
            continue
        best, best_d = None, MERGE_M
        for other in near:
            dmin = nearest_gap(xy, idx, members[other], MERGE_M)
            if dmin < best_d:
                best, best_d = other, dmin
        if best is not None:
            members[best] = np.concatenate([members[best], idx])
            del members[lab]
            merges.into[lab] = best


def _merge_rim_arcs(members: dict[int, np.ndarray], xy: np.ndarray, h: np.ndarray, merges: _Merges,
                    min_points: int) -> None:
    """Merge components that are arcs of one rim: a bowl's (or open tin's) near wall and far inner
    wall are separated by its inner bottom (too low to tell from the floor) and, at grazing sides,
    by dropout. A rim is a component whose top band (the top 12 mm) lies on a circle of radius
    2-13 cm (rms < max(4 mm, 8 % of r): real Kinect rims are noisier than simulated ones; a can's
    top is a filled disc, rms ≈ 30 % of r) and spans more than r (an arc, not a small flat top).
    Another component joins it when its top is within 8 mm of the rim's height and its top band
    lies on the rim's circle (same rms bound), or, for two rims, when one circle through both fits
    (same bound) and agrees with each one's own circle (radius within 15 %, centre within 0.2 r):
    single real arcs give biased circles. A separate object's top is off the circle by at least
    the 3 cm gap. Top bands are subsampled to <= 200 points, enough for a circle."""
    tops = {}
    for k, idx in members.items():
        if len(idx) < 20:
            continue
        hk = h[idx]
        top = quantile(hk, 0.99)
        band = idx[hk > top - 0.012]
        band = band[:: len(band) // 200 + 1]
        if len(band) >= 8:
            tops[k] = (top, band)
    rims = {}
    for k, (_top, band) in tops.items():
        if len(members[k]) < min_points:  # a speck can join a rim but is not one
            continue
        c, r, rms = fit_circle(xy[band])
        if 0.02 < r < 0.13 and rms < max(0.004, RIM_RMS * r) and np.ptp(xy[band], axis=0).max() > r:
            rims[k] = (c, r)
    for a in sorted(rims, key=lambda k: -len(members[k])):
        if a not in members:
            continue
        c, r = rims[a]
        for b in list(tops):
            if b == a or b not in members or abs(tops[a][0] - tops[b][0]) > 0.008:
                continue
            pb = xy[tops[b][1]]
            res = np.hypot(pb[:, 0] - c[0], pb[:, 1] - c[1]) - r
            on_rim = np.sqrt(np.mean(res**2)) < max(0.004, RIM_RMS * r)
            if not on_rim and b in rims:  # two long arcs: one circle through both that each agrees with
                cu, ru, rmsu = fit_circle(np.vstack([xy[tops[a][1]], pb]))
                on_rim = (rmsu < max(0.004, RIM_RMS * ru) and 0.02 < ru < 0.13 and
                          all(abs(rk - ru) < 0.15 * ru and np.linalg.norm(ck - cu) < 0.2 * ru
                              for ck, rk in (rims[a], rims[b])))
            if on_rim:
                members[a] = np.concatenate([members[a], members[b]])
                del members[b]
                merges.into[b] = a


def _merge_inside_circles(members: dict[int, np.ndarray], xy: np.ndarray, h: np.ndarray, view_xy: np.ndarray,
                          merges: _Merges, min_points: int) -> None:
    """Merge a component into a larger one whose round footprint holds it: when the larger one's
    side band (0.25-0.75 of its height) fits a circle on its camera-facing half (rms < max(4 mm,
    10 % of r), r 1.5-13 cm) and its width across the line of sight is 1.7-2.3 r, a smaller
    component (< ``FRAGMENT_POINTS``) with >= 90 % of its points within r + 5 mm of that centre is part of the same
    object (a ring's far inner wall seen through its hole, a can's far rim cut off by dropout).
    A separate object stands >= 3 cm outside that circle."""
    keys = sorted((k for k in members if len(members[k]) >= 20), key=lambda k: -len(members[k]))
    if not keys:
        return
    slot = {k: i for i, k in enumerate(keys)}
    # per key, kept current through the merges below: centroid (of its points at the start), size, alive
    centroid = np.array([xy[members[k]].mean(axis=0) for k in keys])
    size = np.array([len(members[k]) for k in keys])
    alive = np.ones(len(keys), dtype=bool)
    for a in keys:
        if a not in members:
            continue
        idx = members[a]
        if len(idx) < 2 * min_points:
            continue
        # cheap test first: only fit a circle when a smaller component could lie inside it. The circle's
        # radius r is at most a's width / 1.7 (the silhouette test below), so at most its bounding-box
        # diagonal D / 1.7, and a's centroid lies within r of the centre: a component held by the circle
        # has its centroid within 2 r + 5 mm < 1.2 D + 1 cm of a's centroid (and always < 28 cm).
        pa = xy[idx]
        reach = min(0.28, 1.2 * float(np.linalg.norm(pa.max(axis=0) - pa.min(axis=0))) + 0.01)
        gap = centroid - centroid[slot[a]]
        held = alive & (size < min(len(idx), FRAGMENT_POINTS)) & (np.hypot(gap[:, 0], gap[:, 1]) < reach)
        held[slot[a]] = False
        if not held.any():
            continue
        ha = h[idx]
        top = quantile(ha, 0.99)
        band = idx[(ha > 0.25 * top) & (ha < 0.75 * top)]
        if len(band) < 20:
            continue
        c, r, rms = near_half_circle(xy[band[:: len(band) // 200 + 1]], view_xy)
        if not (0.015 < r < 0.13 and rms < max(0.004, 0.1 * r)):
            continue
        # a round object of radius r shows a silhouette about 2r wide across the line of sight
        across = np.array([-(c - view_xy)[1], (c - view_xy)[0]]) / max(np.linalg.norm(c - view_xy), 1e-9)
        spread = xy[idx] @ across
        width = quantile_linear(spread, 0.99) - quantile_linear(spread, 0.01)
        if not 1.7 * r <= width <= 2.3 * r:
            continue
        for b in keys:
            if b == a or b not in members or len(members[b]) >= min(len(idx), FRAGMENT_POINTS):
                continue
            pb = xy[members[b]]
            inside = np.hypot(pb[:, 0] - c[0], pb[:, 1] - c[1]) < r + 0.005
            if inside.mean() >= 0.9:
                members[a] = idx = np.concatenate([idx, members[b]])
                del members[b]
                merges.into[b] = a
                alive[slot[b]] = False
                size[slot[a]] = len(idx)
