"""The grip margin of a grasp candidate: how firmly its planned contacts can hold, from the planner's own geometry
(thesis §6.2.4: rank grasps by the grasp metrics of its chapter 2, not by the arm's posture alone).

Two terms, both in [0, 1], multiplied:

- **friction-cone margin** (the contact-level core of the force-closure metrics): a straight finger turning about
  its knuckle (robots/gripper.py, the model the planner and the physics hand share) pushes its fingertip along its
  motion, perpendicular to the finger: d(θ) = (−sin θ, ±cos θ) in the TCP's (x, z) plane, θ the closure angle at
  which the tips reach the width w across the closing direction (``pinch_closure_angle_rad``). A fingertip stays
  where it touches when d lies inside the friction cone about the surface's inward normal −n: the angle
  γ = ∠(d, −n) ≤ atan μ. Margin = min over the closing fingers of (atan μ − γ) / atan μ, clipped to [0, 1].
  Surfaces in the TCP frame: a can's or box's vertical side is parallel to x (γ = θ).
- **a sloped bowl lip** instead: the lip pinch is set off centre (planner/candidates.py ``bowl_lip``), so the
  contacts are not two fingertips meeting at angle θ, and the fingers on the wall's outer face, which leans α
  from the vertical and faces down and out, push the bowl up along that face's normal. The inner face's fingers
  push it down. Margin = the net lift the normals give at full grip force against the weight,
  clip((n_out − n_in) · F · sin α / (m · g), 0, 1), F = 60 N per finger (docs/robotiq_3f.md). With B and C
  outside (the thesis's roll) the large bowl gets 28 N against 16.8 N: 1. Rolled by π, with A outside, it gets
  −28 N: 0, and the physics agrees (95 % against 35 % held on the bench). The old fingertip analysis, θ + α on
  the inner face, gave every lip 0.
  An encompassing grasp (basic or wide mode wrapped around a side or a rim) surrounds the section: the object
  cannot leave the closing plane without passing a finger or the palm, so its margin is 1.
- **contact count**: the fraction of the closing fingers whose pad (FINGER_WIDTH_M wide along the TCP's y, at the
  mode's spread) lands on the object (at least half of it): a side grasp of the small can puts one of B/C
  (±0.035 m along the vertical y) above its top.

Not in the margin: the grip force against the weight (every catalog object weighs less than a tenth of μ · 3 · 30 N
fingertip force), and the fingertip's distance below the edge (``PINCH_DEPTH_M`` for every pinch: the same for all
candidates of an object, so it does not rank them).
"""

from __future__ import annotations

import math

import numpy as np

from planner.candidates import bowl_wall_slope_rad, top_part_size
from planner.gripper_modes import MODES
from robots.catalog import default_catalog
from robots.gripper import FINGER_WIDTH_M, finger_boxes, pinch_closure_angle_rad
from robots.physics.robotiq_hand import GRIP_FORCE_MAX_N

DEFAULT_FRICTION = 0.5
"""μ for an object that is not in the catalog: the catalog's (conservative) rubber-on-steel value."""
GRAVITY_M_S2 = 9.81


def _friction(obj) -> float:
    catalog = default_catalog()
    return catalog.get(obj.name).friction if obj.from_catalog and obj.name in catalog else DEFAULT_FRICTION


def closing_fingers(mode: str) -> list[tuple[str, float, float]]:
    """(finger, y m, side ±1 along the TCP's z) of the fingers that close in ``mode`` (scissor: B and C only)."""
    out = []
    for b in finger_boxes(mode):
        f = b.name[-1]
        if mode == "scissor" and f == "a":
            continue
        out.append((f, float(b.center[1]), math.copysign(1.0, b.center[2])))
    return out


def width_across(strategy: str, obj) -> float:
    """The width (m) the fingertips close on for ``strategy``: a bowl lip's wall, a can's diameter, a box's part."""
    if strategy == "bowl_lip":
        return obj.wall_m
    if strategy == "box_top":
        return min(top_part_size(obj))
    return obj.width_across_m


def friction_cone_margin(strategy: str, mode: str, obj, position: np.ndarray, rotation: np.ndarray) -> float:
    """(atan μ − worst fingertip push angle from the inward normal) / atan μ in [0, 1]; 1 for a wrap; a sloped bowl
    lip: ``lip_support_margin``."""
    if MODES[mode].encompassing:
        return 1.0
    alpha = bowl_wall_slope_rad(obj) if strategy == "bowl_lip" else 0.0
    if alpha:
        return lip_support_margin(mode, obj, position, rotation, alpha)
    cone = math.atan(_friction(obj))
    theta = pinch_closure_angle_rad(width_across(strategy, obj))
    return float(np.clip((cone - theta) / cone, 0.0, 1.0))


def lip_support_margin(mode: str, obj, position: np.ndarray, rotation: np.ndarray, alpha: float) -> float:
    """clip((n_out − n_in) · F · sin α / (m · g), 0, 1): what the normals of the fingers on the outer face (n_out)
    and the inner face (n_in) of a wall leaning ``alpha`` lift, at full grip force F, against the weight."""
    # which side of the wall a finger is on: the TCP's z points along ±(outward radial) on a lip
    outward = float(np.dot(rotation[:, 2], _radial_at(obj, position)))
    sides = [side * outward > 0 for _, _, side in closing_fingers(mode)]  # True: on the outer face
    lift_n = (sum(sides) - (len(sides) - sum(sides))) * GRIP_FORCE_MAX_N * math.sin(alpha)
    # only a catalog bowl has a known slope (bowl_wall_slope_rad), so its catalog mass is known too
    return float(np.clip(lift_n / (default_catalog().get(obj.name).mass_kg * GRAVITY_M_S2), 0.0, 1.0))


def _radial_at(obj, position: np.ndarray) -> np.ndarray:
    """The horizontal unit vector from the bowl's axis out to the TCP ``position`` of a lip candidate."""
    r = np.asarray(position, dtype=float) - np.asarray(obj.start, dtype=float)
    r[2] = 0.0
    n = float(np.linalg.norm(r))
    return r / n if n > 0 else r


def contact_fraction(strategy: str, mode: str, obj, position: np.ndarray, rotation: np.ndarray) -> float:
    """The fraction of the closing fingers whose pad band along the TCP's y meets the object's extent there."""
    fingers = closing_fingers(mode)
    y_axis = np.asarray(rotation[:, 1], dtype=float)
    touching = 0
    for _, y, _ in fingers:
        centre = np.asarray(position, dtype=float) + y * y_axis
        if abs(y_axis[2]) > 0.5:  # a side grasp: y is vertical, the object spans its base to its top
            lo, hi = obj.position[2], obj.position[2] + (obj.size[2] if obj.primitive == "box" else obj.height)
            z_lo, z_hi = sorted((centre[2] - FINGER_WIDTH_M / 2 * abs(y_axis[2]),
                                 centre[2] + FINGER_WIDTH_M / 2 * abs(y_axis[2])))
            touching += int(min(z_hi, hi) - max(z_lo, lo) >= FINGER_WIDTH_M / 2)  # half the pad on it at least
        else:  # from above: the pad within the object's half extent along y
            half = obj.radius if obj.primitive != "box" else _box_half_extent(obj, y_axis)
            touching += int(abs(y) - FINGER_WIDTH_M / 2 < half)
    return touching / len(fingers) if fingers else 0.0


def _box_half_extent(obj, direction: np.ndarray) -> float:
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    ex, ey = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    return abs(float(np.dot(direction, ex))) * obj.size[0] / 2 + abs(float(np.dot(direction, ey))) * obj.size[1] / 2


def grip_margin(strategy: str, mode: str, obj, position: np.ndarray, rotation: np.ndarray) -> float:
    """friction_cone_margin × contact_fraction, in [0, 1] (see the module docstring)."""
    cone = friction_cone_margin(strategy, mode, obj, position, rotation)
    return cone * contact_fraction(strategy, mode, obj, position, rotation)
