"""Whether a closing Robotiq hand holds an object, from geometry: the kinematic arm's stand-in for contact
(robots/simulated_arm.py), over the object's catalog solids (robots/objects.toml ``parts``), its base-centre pose
and the TCP pose. Metres, radians, newtons; TCP frame: +x approach, +z from finger A towards B and C.

Each closing finger of the mode (robots/physics/robotiq_hand.py's ``finger_layout``, from robots/gripper.py's
boxes) turns as one straight piece about its knuckle from open (θ = 0) to full closure: where the fingertips meet
when opposing fingers overlap along their width (pinch, scissor: ``pinch_closure_angle_rad(0)``), else the
proximal stop (basic, wide: the fingers pass each other). A finger touches at the first θ at which a point of its
inner face is within ``CONTACT_TOLERANCE_M`` of the solids (their signed distance). The object is held when
1. the open fingers on both sides of it do not already cut into it (else it is wider than the mode's opening);
2. fingers closing from opposite sides touch it (else the fingers closed beside it, by the gap);
3. the grip's friction capacity μ · 2n · F ≥ m · g, n the touching fingers on the weaker side, F the Robotiq's
   ``GRIP_FORCE_MAX_N`` per finger (two opposing sides press with the weaker side's force).
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from msgs.errors import GloveboxError
from msgs.geometry import Pose
from robots.catalog import Catalog, CatalogObject, Part, default_catalog
from robots.geometry import rotation_from_quaternion
from robots.gripper import FINGER_LENGTH_M, TCP_X_M, finger_boxes, pinch_closure_angle_rad
from robots.physics.robotiq_hand import GRIP_FORCE_MAX_N, JOINT_RANGES_RAD, finger_layout

CONTACT_TOLERANCE_M = 0.5e-3
"""A finger point this close to a solid (or inside it) touches it."""
ANGLE_STEP_RAD = 0.005
"""Closure angle between two checks: the fingertip moves ≤ 0.6 mm."""
LENGTH_SAMPLES = 61
WIDTH_SAMPLES = 7
THICKNESS_SAMPLES = 5
"""Points along each finger's length (every 2 mm), across its width and (open finger only) its thickness."""
GRAVITY_M_S2 = 9.81


class HoldVerdict(msgspec.Struct, frozen=True, kw_only=True):
    """``held`` or not and why (``reason``, "" when held); ``touching``: the fingers (a, b, c) that touch it;
    ``gap_m``: how far the nearest closing finger passes from it when none touches; ``capacity_n`` and
    ``weight_n``: the grip's friction capacity and the object's weight (0 when not reached)."""

    held: bool
    reason: str = ""
    touching: tuple[str, ...] = ()
    gap_m: float = 0.0
    capacity_n: float = 0.0
    weight_n: float = 0.0


def catalog_solid(name: str, catalog: Catalog | None = None) -> CatalogObject | None:
    """The catalog entry an object called ``name`` is (the name, or the name without an ``_<n>`` / ``#<n>``
    instance suffix: ``small_can_2``), None when the catalog has none."""
    return (catalog if catalog is not None else default_catalog()).of_instance(name)


# --- signed distance of the catalog solids (object frame: base centre, z up) ------------------------------------
def _rect(u: np.ndarray, v: np.ndarray, u0: float, u1: float, v0: float, v1: float) -> np.ndarray:
    """Signed distance in a plane to the rectangle [u0, u1] × [v0, v1] (negative inside)."""
    du = np.maximum(u0 - u, u - u1)
    dv = np.maximum(v0 - v, v - v1)
    return np.hypot(np.maximum(du, 0.0), np.maximum(dv, 0.0)) + np.minimum(np.maximum(du, dv), 0.0)


def _part_distance(part: Part, p: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points ``p`` (…, 3) to one solid. A solid of revolution about z is a rectangle in the
    (ρ, z) half-plane, ρ = √(x² + y²), and the distance in that plane is the distance in space."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    rho = np.hypot(x, y)
    if part.shape == "cylinder":
        return _rect(rho, z, -part.radius, part.radius, part.z0, part.z0 + part.height)
    if part.shape == "tube":
        return _rect(rho, z, part.inner_radius, part.radius, part.z0, part.z0 + part.height)
    if part.shape == "bowl":  # base disk, and a wall of ``thickness`` inside the frustum from the disk to the rim
        t = part.thickness
        base = _rect(rho, z, -part.base_radius, part.base_radius, part.z0, part.z0 + t)
        r_low = part.base_radius + (part.radius - part.base_radius) * t / part.height
        d_rho, d_z = part.radius - r_low, part.height - t
        slant = math.hypot(d_rho, d_z)
        along = ((rho - r_low) * d_rho + (z - part.z0 - t) * d_z) / slant
        out = ((rho - r_low) * d_z - (z - part.z0 - t) * d_rho) / slant  # along the outward normal
        return np.minimum(base, _rect(along, out, 0.0, slant, -t, 0.0))
    if part.shape == "box":
        q = np.abs(p - np.asarray(part.center)) - np.asarray(part.size) / 2
        return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
    if part.shape == "hcylinder":  # axis along the object's x
        cx, cy, cz = part.center
        return _rect(np.hypot(y - cy, z - cz), x - cx, -part.radius, part.radius, -part.length / 2, part.length / 2)
    raise GloveboxError(f"part shape {part.shape!r} has no solid")


def solid_distance(obj: CatalogObject, p: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points ``p`` (…, 3, object frame) to the union of ``obj``'s parts."""
    return np.min([_part_distance(part, p) for part in obj.parts], axis=0)


# --- the closing fingers (TCP frame) -----------------------------------------------------------------------------
class _Finger:
    """One closing finger: knuckle (3,), closing direction c (3,), width axis w (3,), width and thickness (m), and
    ``meet_rad``: where its tip meets the opposing fingers' tips when both close freely (None: they pass)."""

    def __init__(self, name: str, knuckle: np.ndarray, closing: np.ndarray, size: np.ndarray):
        self.name, self.knuckle, self.closing = name, knuckle, closing
        self.width_axis = np.abs(np.cross(closing, [1.0, 0.0, 0.0]))
        self.width = float(size @ self.width_axis)
        self.thickness = float(size @ np.abs(closing))
        self.meets: list[str] = []
        self.meet_rad: float | None = None

    def points(self, theta: np.ndarray, across: np.ndarray) -> np.ndarray:
        """(len(θ), n, 3) points a·u(θ) + b·v(θ) + s·w beyond the knuckle, for rows (a, b, s) of ``across``:
        u = cos θ x̂ + sin θ c along the finger, v = −sin θ x̂ + cos θ c towards the closing side."""
        x = np.array([1.0, 0.0, 0.0])
        c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
        u, v = c * x + s * self.closing, -s * x + c * self.closing  # (k, 3)
        a, b, w = across[:, 0], across[:, 1], across[:, 2]
        return (self.knuckle + a[None, :, None] * u[:, None] + b[None, :, None] * v[:, None]
                + w[None, :, None] * self.width_axis)

    def grid(self, thickness_samples: int) -> np.ndarray:
        """Rows (a, b, s): along the length, through the thickness (1 sample: the inner face) and the width."""
        b = np.linspace(-self.thickness / 2, self.thickness / 2, thickness_samples) if thickness_samples > 1 \
            else np.array([self.thickness / 2])
        a, bb, s = np.meshgrid(np.linspace(0.0, FINGER_LENGTH_M, LENGTH_SAMPLES), b,
                               np.linspace(-self.width / 2, self.width / 2, WIDTH_SAMPLES), indexing="ij")
        return np.stack([a.ravel(), bb.ravel(), s.ravel()], axis=1)


PROXIMAL_STOP_RAD = JOINT_RANGES_RAD[0][1]
"""A finger that meets nothing closes to its proximal phalanx's stop (70°)."""


def closing_fingers(mode: str) -> list[_Finger]:
    """The fingers that close in ``mode`` in the TCP frame, with the opposing fingers whose tips they meet."""
    boxes = {b.name[-1]: b for b in finger_boxes(mode)}
    tcp_from_palm = np.array([TCP_X_M, 0.0, 0.0])
    fingers = [_Finger(f, knuckle - tcp_from_palm, closing, np.asarray(boxes[f].size, dtype=float))
               for f, (knuckle, closing) in finger_layout(mode).items() if np.any(closing)]
    for f in fingers:
        for g in fingers:
            opposed = float(f.closing @ g.closing) < 0
            along = float((f.knuckle - g.knuckle) @ f.width_axis)
            if opposed and abs(along) < (f.width + g.width) / 2:  # overlapping along the width: the tips meet
                f.meets.append(g.name)
                f.meet_rad = pinch_closure_angle_rad(0.0, abs(float(f.knuckle @ f.closing)))
    return fingers


def _first_touch(f: _Finger, distance, end_rad: float) -> float | None:
    """The first closure angle in [0, ``end_rad``] at which ``f``'s inner face touches (None: it does not). The
    signed distance is 1-Lipschitz and no face point is further than R from the knuckle, so no point comes nearer
    than d − R·Δθ within Δθ of an angle where the face is d away: step by max(d / R, ANGLE_STEP_RAD)."""
    grid = f.grid(1)
    reach = float(np.linalg.norm(grid[:, :2], axis=1).max())
    theta = 0.0
    while True:
        d = float(distance(f.points(np.array([theta]), grid)).min())
        if d <= CONTACT_TOLERANCE_M:
            return theta
        if theta >= end_rad:
            return None
        theta = min(theta + max((d - CONTACT_TOLERANCE_M) / reach, ANGLE_STEP_RAD), end_rad)


def _gap(f: _Finger, distance, end_rad: float) -> float:
    """How near (m) ``f``'s inner face comes to the solids closing from 0 to ``end_rad``."""
    theta = np.append(np.arange(0.0, end_rad, ANGLE_STEP_RAD), end_rad)
    return max(float(distance(f.points(theta, f.grid(1))).min()), 0.0)


def opening_m(mode: str) -> float:
    """Distance (m) between the inner faces of the open fingers across the closing direction."""
    f = closing_fingers(mode)[0]
    return 2 * (abs(float(f.knuckle @ f.closing)) - f.thickness / 2)


def _names(fingers: list[str]) -> str:
    up = [f.upper() for f in fingers]
    return up[0] if len(up) == 1 else ", ".join(up[:-1]) + " and " + up[-1]


def kinematic_hold(obj: CatalogObject, object_pose: Pose, tcp_position_m, tcp_rotation, mode: str) -> HoldVerdict:
    """Does the hand in ``mode`` closing at the TCP (position (3,) m, rotation (3, 3) of the TCP axes in the base
    frame) hold ``obj`` standing at ``object_pose`` (its base centre)? See the module docstring."""
    rot_obj = rotation_from_quaternion(object_pose.orientation)
    tcp_r = np.asarray(tcp_rotation, dtype=float).reshape(3, 3)
    # TCP frame → object frame: p_obj = R_objᵀ (R_tcp p + t_tcp − t_obj)
    rot = rot_obj.T @ tcp_r
    shift = rot_obj.T @ (np.asarray(tcp_position_m, dtype=float) - np.asarray(object_pose.position, dtype=float))

    def distance(points_tcp: np.ndarray) -> np.ndarray:
        return solid_distance(obj, points_tcp @ rot.T + shift)

    fingers = closing_fingers(mode)
    cut_in = {f.name: float(distance(f.points(np.zeros(1), f.grid(THICKNESS_SAMPLES))).min()) < -CONTACT_TOLERANCE_M
              for f in fingers}
    touch_at = {f.name: _first_touch(f, distance, PROXIMAL_STOP_RAD) for f in fingers}

    def free_at(name: str, theta: float) -> bool:
        return not cut_in[name] and (touch_at[name] is None or touch_at[name] > theta)

    # fingers whose tips meet stop each other there, unless one of them has stopped on the object first
    end = {f.name: PROXIMAL_STOP_RAD for f in fingers}
    for f in fingers:
        if f.meet_rad is not None and free_at(f.name, f.meet_rad) and any(free_at(g, f.meet_rad) for g in f.meets):
            end[f.name] = f.meet_rad
    for f in fingers:
        if touch_at[f.name] is not None and touch_at[f.name] > end[f.name]:
            touch_at[f.name] = None
    sides: dict[tuple, list[_Finger]] = {}
    for f in fingers:
        sides.setdefault(tuple(np.round(f.closing, 6)), []).append(f)
    touching = tuple(f.name for f in fingers if cut_in[f.name] or touch_at[f.name] is not None)
    name = obj.name
    if all(any(cut_in[f.name] for f in side) for side in sides.values()):
        cutting = [f.name for f in fingers if cut_in[f.name]]
        return HoldVerdict(held=False, touching=touching,
                           reason=f"{name} is wider than the {mode} opening: the open fingers {_names(cutting)} "
                                  f"land on it ({opening_m(mode) * 100:.1f} cm between their inner faces)")
    per_side = [sum(1 for f in side if f.name in touching) for side in sides.values()]
    if not touching:
        g = min(_gap(f, distance, end[f.name]) for f in fingers)
        return HoldVerdict(held=False, gap_m=g, reason=f"the fingers closed {g * 100:.1f} cm beside {name}")
    if min(per_side) == 0:
        missing = [f.name for f in fingers if f.name not in touching]
        g = min(_gap(f, distance, end[f.name]) for f in fingers if f.name in missing)
        reach = f"finger {_names(list(touching))} reaches" if len(touching) == 1 else \
            f"fingers {_names(list(touching))} reach"
        closed = f"finger {_names(missing)}" if len(missing) == 1 else f"fingers {_names(missing)}"
        return HoldVerdict(held=False, touching=touching, gap_m=g,
                           reason=f"only {reach} {name}: it is not between the fingers ({closed} closed "
                                  f"{g * 100:.1f} cm beside it)")
    n = min(per_side)
    capacity = obj.friction * 2 * n * GRIP_FORCE_MAX_N
    weight = obj.mass_kg * GRAVITY_M_S2
    if capacity < weight:
        return HoldVerdict(held=False, touching=touching, capacity_n=capacity, weight_n=weight,
                           reason=f"{name}'s weight {weight:.0f} N is beyond the grip's friction capacity "
                                  f"{capacity:.0f} N (μ {obj.friction:g} × {2 * n} × {GRIP_FORCE_MAX_N:.0f} N)")
    return HoldVerdict(held=True, touching=touching, capacity_n=capacity, weight_n=weight)
