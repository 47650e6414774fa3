"""Time parameterisation: joint paths into trajectories sampled at a fixed period, within the URDF's joint
velocity limits and the stated acceleration limits (``motion_limits.toml``: values, sources and choices).

- A straight joint-space segment q(s) = q_a + s Δq, s ∈ [0, 1], rest to rest: the time-optimal profile under
  per-joint box limits |ṡ Δq_j| ≤ v_j, |s̈ Δq_j| ≤ a_j is the trapezoid (or triangle) in s with ṡ ≤ min_j v_j/|Δq_j|
  and s̈ ≤ min_j a_j/|Δq_j|, in closed form. The arm stays exactly on the checked line (transit edges).
- A curved joint path (the IK samples of a Cartesian line): a shape-preserving cubic (PCHIP) through the samples,
  timed by toppra (Pham & Pham 2018, reachability analysis) under the same limits, rest to rest; then slowed
  uniformly (t → k t, k ≥ 1: velocities ÷ k, accelerations ÷ k²) so the TCP stays under ``cartesian_speed_m_s``;
  the timed samples can be put back on the path the waypoints sample (``project``).

Every segment's duration is stretched to a whole number of sample periods (a uniform slow-down again), so segment
boundaries fall on samples. Limits are aimed at ``safety_factor`` of their value so the samples keep them between
toppra's grid points.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from pathlib import Path

import msgspec
import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from scipy.interpolate import PchipInterpolator

from msgs.errors import GloveboxError
from msgs.toml_file import decode_toml_file
from robots.robot_model import N_JOINTS, fk_frame, load_model

LIMITS_PATH = Path(__file__).with_name("motion_limits.toml")
toppra.setup_logging("WARNING")


MAX_STRETCH = 20.0
"""The most a curved path's timing is slowed uniformly to make its samples keep the limits."""


class TrajectoryLimitsError(GloveboxError):
    """The path cannot be timed within the limits (toppra found no feasible parameterisation)."""


class MotionLimits(msgspec.Struct, frozen=True, kw_only=True):
    """``velocity_rad_s`` (7,): the URDF's limits × ``velocity_scale``; ``acceleration_rad_s2`` (7,);
    ``cartesian_speed_m_s``: TCP speed on Cartesian lines; ``gripper_close_s``; ``sample_period_s``;
    ``safety_factor`` (fraction of each limit aimed at)."""

    velocity_rad_s: tuple[float, ...]
    acceleration_rad_s2: tuple[float, ...]
    cartesian_speed_m_s: float
    gripper_close_s: float
    sample_period_s: float
    safety_factor: float
    velocity_scale: float


class _LimitsFile(msgspec.Struct, forbid_unknown_fields=True):
    velocity_scale: float
    acceleration_rad_s2: list[float]
    cartesian_speed_m_s: float
    gripper_close_s: float
    sample_period_s: float
    safety_factor: float


@functools.cache
def load_limits(path: Path | str | None = None) -> MotionLimits:
    """The motion limits (``motion_limits.toml`` beside this module unless ``path``); raises GloveboxError for a
    bad file."""
    path = Path(path) if path else LIMITS_PATH
    f = decode_toml_file(path, _LimitsFile, what="motion limits")
    numbers = [f.velocity_scale, *f.acceleration_rad_s2, f.cartesian_speed_m_s, f.gripper_close_s,
               f.sample_period_s, f.safety_factor]
    if len(f.acceleration_rad_s2) != N_JOINTS or not all(math.isfinite(v) and v > 0 for v in numbers):
        raise GloveboxError(f"motion limits {path}: {N_JOINTS} accelerations and every value finite and > 0")
    if f.velocity_scale > 1 or f.safety_factor > 1:
        raise GloveboxError(f"motion limits {path}: velocity_scale and safety_factor must be ≤ 1")
    urdf_velocity = load_model().velocityLimit
    return MotionLimits(velocity_rad_s=tuple(float(v) * f.velocity_scale for v in urdf_velocity),
                        acceleration_rad_s2=tuple(f.acceleration_rad_s2), cartesian_speed_m_s=f.cartesian_speed_m_s,
                        gripper_close_s=f.gripper_close_s, sample_period_s=f.sample_period_s,
                        safety_factor=f.safety_factor, velocity_scale=f.velocity_scale)


def _whole_periods(duration_s: float, dt: float) -> int:
    """Samples after the first for a segment of ``duration_s`` stretched to whole periods (≥ 1)."""
    return max(1, int(math.ceil(duration_s / dt - 1e-9)))


def line_duration_s(q_a, q_b, limits: MotionLimits) -> float:
    """Time-optimal rest-to-rest duration (s) along the straight joint line q_a → q_b (trapezoid in s)."""
    dq = np.abs(np.asarray(q_b, dtype=float) - np.asarray(q_a, dtype=float))
    if not np.any(dq > 0):
        return 0.0
    moving = dq > 0
    f = limits.safety_factor
    v = float(np.min(f * np.asarray(limits.velocity_rad_s)[moving] / dq[moving]))  # top ṡ, 1/s
    a = float(np.min(f * np.asarray(limits.acceleration_rad_s2)[moving] / dq[moving]))  # top s̈, 1/s²
    if v * v / a >= 1.0:  # triangle: full speed never reached
        return 2.0 * math.sqrt(1.0 / a)
    return 1.0 / v + v / a


def sample_line(q_a, q_b, limits: MotionLimits) -> np.ndarray:
    """The straight joint line q_a → q_b, rest to rest, sampled every ``sample_period_s``: (n + 1, 7) radians, first
    q_a and last q_b exactly."""
    q_a, q_b = np.asarray(q_a, dtype=float), np.asarray(q_b, dtype=float)
    duration = line_duration_s(q_a, q_b, limits)
    if duration == 0.0:
        return np.vstack([q_a, q_b])
    n = _whole_periods(duration, limits.sample_period_s)
    # the optimal trapezoid stretched to n periods: same shape, k = n dt / T ≥ 1 slower
    tau = np.linspace(0.0, duration, n + 1)
    s = _trapezoid_s(tau, q_a, q_b, limits, duration)
    out = q_a + s[:, None] * (q_b - q_a)
    out[-1] = q_b
    return out


def _trapezoid_s(tau: np.ndarray, q_a, q_b, limits: MotionLimits, duration: float) -> np.ndarray:
    dq = np.abs(q_b - q_a)
    moving = dq > 0
    f = limits.safety_factor
    v = float(np.min(f * np.asarray(limits.velocity_rad_s)[moving] / dq[moving]))
    a = float(np.min(f * np.asarray(limits.acceleration_rad_s2)[moving] / dq[moving]))
    t_acc = min(v / a, duration / 2.0)
    v_peak = a * t_acc
    s = np.where(tau < t_acc, 0.5 * a * tau ** 2,
                 np.where(tau <= duration - t_acc, 0.5 * a * t_acc ** 2 + v_peak * (tau - t_acc),
                          1.0 - 0.5 * a * (duration - tau) ** 2))
    return np.clip(s, 0.0, 1.0)


class _ShapePreservingPath(toppra.SplineInterpolator):
    """toppra's path through the waypoints, by the piecewise cubic Hermite interpolant that preserves each joint's
    shape (scipy's PCHIP, Fritsch–Carlson slopes) instead of the C² cubic spline: each joint stays within its
    neighbouring waypoints' range (no overshoot of a joint limit the waypoints sit on) and where the path turns
    sharply (a joint reaching its limit) the curve does not ring around it. C¹: the velocity is continuous."""

    def __init__(self, ss_waypoints: np.ndarray, waypoints: np.ndarray):
        super().__init__(ss_waypoints, waypoints)
        self.cspl = PchipInterpolator(ss_waypoints, waypoints, axis=0)
        self.cspld = self.cspl.derivative()
        self.cspldd = self.cspld.derivative()


def sample_curve(qs, limits: MotionLimits, cartesian: bool = True,
                 project: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
    """A joint path through the configurations ``qs`` ((m, 7); one configuration gives itself), rest to rest, timed
    by toppra and sampled every ``sample_period_s``: (n + 1, 7) radians, first and last exactly qs[0] and qs[-1].
    ``cartesian``: keep the TCP under ``cartesian_speed_m_s``. ``project``: maps the timed samples back onto the
    path the configurations sample (the spline between them is not that path: a Cartesian line's samples go back
    on the line, planner.motion.cartesian.project_onto_line); without it the samples are clipped to the joint
    limits. When their finite differences break a limit anyway, the samples are slowed uniformly until they keep
    it. Raises TrajectoryLimitsError when toppra finds no parameterisation."""
    qs = np.asarray(qs, dtype=float)
    if len(qs) == 1:
        return qs.copy()
    if len(qs) == 2:
        return sample_line(qs[0], qs[1], limits)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(qs, axis=0), axis=1))])
    if chord[-1] == 0.0:
        return qs[[0, -1]]
    keep = np.concatenate([[True], np.diff(chord) > 1e-12])
    qs, chord = qs[keep], chord[keep]
    path = _ShapePreservingPath(chord / chord[-1], qs)
    f = limits.safety_factor
    v = f * np.asarray(limits.velocity_rad_s)
    a = f * np.asarray(limits.acceleration_rad_s2)
    instance = toppra.algorithm.TOPPRA(
        [toppra.constraint.JointVelocityConstraint(np.column_stack([-v, v])),
         toppra.constraint.JointAccelerationConstraint(np.column_stack([-a, a]))],
        path, parametrizer="ParametrizeConstAccel")
    trajectory = instance.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        raise TrajectoryLimitsError("toppra found no parameterisation within the joint velocity and acceleration "
                                    "limits")
    duration = float(trajectory.duration)
    dt = limits.sample_period_s
    stretch = 1.0
    if cartesian:
        fine = trajectory(np.linspace(0.0, duration, max(3, int(duration / dt) * 2 + 1)))
        step_t = duration / (len(fine) - 1)
        p = np.array([fk_frame(q).translation for q in fine])
        tcp_speed = float(np.linalg.norm(np.diff(p, axis=0), axis=1).max() / step_t)
        stretch = max(1.0, tcp_speed / (f * limits.cartesian_speed_m_s))
    lower, upper = load_model().lowerPositionLimit, load_model().upperPositionLimit
    v_limit, a_limit = np.asarray(limits.velocity_rad_s), np.asarray(limits.acceleration_rad_s2)
    for _ in range(4):
        n = _whole_periods(duration * stretch, dt)
        out = np.asarray(trajectory(np.linspace(0.0, duration, n + 1)))
        # the spline through samples that sit on a joint limit overshoots it by ~1e-4 rad: the limit holds
        out = np.clip(out, lower, upper)
        out[0], out[-1] = qs[0], qs[-1]
        if project is not None:
            out = project(out)
        # the samples themselves must keep the limits (clipping kinks the velocity; toppra keeps the limits at its
        # grid points only): slow down uniformly until they do (a kink's finite-difference acceleration falls as 1/k)
        velocity = np.diff(out, axis=0) / dt
        over_v = float((np.abs(velocity) / v_limit).max()) / f
        over_a = float((np.abs(np.diff(velocity, axis=0)) / dt / a_limit).max()) / f if len(out) > 2 else 0.0
        if max(over_v, over_a) <= 1.0:
            break
        stretch *= max(over_v, over_a) * 1.02
        if stretch > MAX_STRETCH:
            raise TrajectoryLimitsError(f"the samples keep the joint limits only slowed more than {MAX_STRETCH:g}× "
                                        "below the time-optimal timing (a sharp turn in the joint path)")
    return out


def sample_hold(q, duration_s: float, limits: MotionLimits) -> np.ndarray:
    """Hold ``q`` for ``duration_s`` (whole periods): (n + 1, 7)."""
    n = _whole_periods(duration_s, limits.sample_period_s)
    return np.repeat(np.asarray(q, dtype=float)[None, :], n + 1, axis=0)
