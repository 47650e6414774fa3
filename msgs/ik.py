"""The IK validator's batch: candidate (approach, grasp) pose pairs in, one result per candidate out.

Poses are of the gripper TCP frame (+x = approach direction) in the robot base frame. Joint vectors
are the 7 arm joints in the order s, l, e, u, r, b, t, radians.
"""

from __future__ import annotations

import msgspec

from msgs.geometry import Pose
from msgs.header import Header
from msgs.objects import Obstacle

REASONS = ("ok", "unreachable", "joint_limits", "collision", "no_convergence", "line_blocked", "invalid")
"""Failure reasons an IK result can carry."""


class IKCandidate(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """One candidate: reach ``approach``, then ``grasp`` (seeded from the approach solution), then check
    the straight line between them when ``check_line``. ``mode`` is the gripper mode (finger geometry).
    ``lift_m`` > 0 (metres, at most 0.5): the TCP's straight line from the grasp up by ``lift_m`` (base +z,
    orientation kept) must be followable too, from the joints the arm arrives with (the pick's lift); 0: not
    checked."""

    approach: Pose
    grasp: Pose
    mode: str = "basic"
    check_line: bool = True
    lift_m: float = 0.0


class IKBatchRequest(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """Candidates to check, in order. ``obstacles`` are scene objects the arm and gripper must not hit;
    ``target`` is the object being grasped (the fingers may surround it; palm and arm must not hit it).
    ``stop_at_first``: stop after the first feasible candidate (the thesis's first-feasible order)."""

    header: Header
    candidates: list[IKCandidate]
    obstacles: list[Obstacle] = []
    target: Obstacle | None = None
    seed: list[float] | None = None
    stop_at_first: bool = False
    time_budget_ms: float = 5.0


class IKPoseResult(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """IK of one pose: ``q`` when ``ok``; otherwise ``reason`` (one of REASONS) and ``detail``."""

    ok: bool
    reason: str
    q: list[float] | None = None
    position_error_m: float = 0.0
    rotation_error_rad: float = 0.0
    detail: str = ""
    elapsed_ms: float = 0.0


class IKCandidateResult(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """A candidate is ``ok`` when both poses solve and the line between them is clear."""

    ok: bool
    reason: str
    approach: IKPoseResult | None = None
    grasp: IKPoseResult | None = None
    detail: str = ""


class IKBatchResult(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """One result per candidate checked, in request order (fewer when ``stop_at_first`` stopped early)."""

    header: Header
    results: list[IKCandidateResult]
    urdf: str = ""
    tcp_frame: str = ""
    error: str = ""
    elapsed_ms: float = 0.0
