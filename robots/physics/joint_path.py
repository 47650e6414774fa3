"""Timed joint paths for the physics arm: ``JointWaypoints`` (a trajectory's points as the servos track them: times
in s, 7-joint vectors in rad, interpolated linearly), a smooth joint-space move, and the TCP's straight lines
(approach → grasp, the lift) tracked with the project's IK so the arm moves where the IK checker verified."""

from __future__ import annotations

import functools
import math

import msgspec
import numpy as np

from msgs.errors import GloveboxError
from robots.robot_model import ARM_JOINTS, fk_frame, joint_limits

APPROACH_SPEED_M_S = 0.10
LIFT_SPEED_M_S = 0.10
LINE_STEP_M = 0.005


class JointWaypoints(msgspec.Struct, frozen=True, kw_only=True):
    """A timed joint path: ``t_s`` increasing from 0 (s) and one 7-vector ``q`` (rad, s…t) per time."""

    t_s: list[float]
    q: list[list[float]]

    def validate(self, what: str) -> None:
        if len(self.t_s) != len(self.q) or not self.t_s:
            raise GloveboxError(f"{what}: t_s and q must have the same, non-zero length")
        t = np.asarray(self.t_s, dtype=float)
        q = np.asarray(self.q, dtype=float)
        if q.ndim != 2 or q.shape[1] != len(ARM_JOINTS):
            raise GloveboxError(f"{what}: every q needs {len(ARM_JOINTS)} joint angles")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise GloveboxError(f"{what}: times and joint angles must be finite")
        if t[0] != 0 or np.any(np.diff(t) <= 0):
            raise GloveboxError(f"{what}: t_s must start at 0 and increase")
        lo, hi = joint_limits()
        if np.any(q < lo - 1e-6) or np.any(q > hi + 1e-6):
            raise GloveboxError(f"{what}: a joint vector is outside the URDF's limits")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def at(self, t: float) -> np.ndarray:
        q = np.asarray(self.q, dtype=float)
        return np.array([np.interp(t, self.t_s, q[:, j]) for j in range(q.shape[1])])


def smooth_move(q_from, q_to, duration_s: float, samples: int = 50) -> JointWaypoints:
    """Joint-space move with the smoothstep timing s = 3τ² − 2τ³ (zero velocity at both ends)."""
    q0, q1 = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    tau = np.linspace(0.0, 1.0, samples)
    s = 3 * tau**2 - 2 * tau**3
    return JointWaypoints(t_s=(tau * duration_s).tolist(), q=[(q0 + si * (q1 - q0)).tolist() for si in s])


def line_path(q_from, offset_m, speed_m_s: float, what: str) -> JointWaypoints:
    """The TCP's straight line from where ``q_from`` puts it, by ``offset_m`` (3,) in the base frame, with its
    orientation kept; tracked with the project's IK in LINE_STEP_M steps from ``q_from`` (the arm stays on its
    branch) and timed so the TCP follows smoothstep along the line at ``speed_m_s`` on average."""
    solver = _ik_solver()
    q = np.asarray(q_from, dtype=float)
    start = fk_frame(q)
    offset = np.asarray(offset_m, dtype=float)
    length = float(np.linalg.norm(offset))
    n = max(2, int(math.ceil(length / LINE_STEP_M)))
    qs = [q]
    for k in range(1, n + 1):
        q_next = solver.track(start.translation + offset * k / n, start.rotation, q)
        if q_next is None:
            raise GloveboxError(f"{what}: no IK for the TCP {length * k / n:.3f} m along the line")
        qs.append(q_next)
        q = q_next
    duration = max(length / speed_m_s, 0.2)
    grid = np.linspace(0.0, 1.0, 200)
    t = np.interp(np.linspace(0.0, 1.0, len(qs)), 3 * grid**2 - 2 * grid**3, grid)  # invert smoothstep
    return JointWaypoints(t_s=(t * duration).tolist(), q=[x.tolist() for x in qs])


def approach_path(q_approach, q_eef, speed_m_s: float = APPROACH_SPEED_M_S) -> JointWaypoints:
    """Approach → grasp along the TCP's straight line (what the IK checker verified), ending exactly at q_eef."""
    line = line_path(q_approach, fk_frame(np.asarray(q_eef, dtype=float)).translation
                     - fk_frame(np.asarray(q_approach, dtype=float)).translation, speed_m_s, "approach")
    q = [*line.q[:-1], list(map(float, q_eef))]
    return JointWaypoints(t_s=line.t_s, q=q)


def lift_path(q_grasp, lift_m: float, speed_m_s: float = LIFT_SPEED_M_S) -> JointWaypoints:
    """Straight up by ``lift_m`` from the grasp."""
    return line_path(q_grasp, [0.0, 0.0, lift_m], speed_m_s, "lift")


@functools.cache
def _ik_solver():
    """One IK solver per process (building one compiles or loads the numba kernel)."""
    from robots.ik_solver import IKSolver

    return IKSolver()
