"""Carrying out a grasp plan (the executor, docs/execution.md): what is asked of it, the motion
planning step it records, and the report of how the pick went.

- ``ExecuteRequest`` (query ``executor/pick``): a successful ``GraspPlan`` and the other objects as obstacles.
- ``MotionRequest`` / ``MotionReply``: the motion planning step, from the robot state the executor read off the
  robot's joint and gripper states; recorded as an exchange (``rpc/request|reply/executor/motion``) so
  ``glovebox check`` re-plans it and compares the trajectories.
- ``ExecutionReport`` (the reply, and published on ``executor/results``): ``success`` and ``reason`` (one of
  EXECUTE_REASONS) with ``detail``, the trajectory sent, the robot's ``ExecutionResult`` and timings.

Units: radians, seconds; ``timing_ms`` in milliseconds.
"""

from __future__ import annotations

import msgspec

from msgs.grasp import GraspPlan
from msgs.header import Header
from msgs.objects import Obstacle
from msgs.robot import ExecutionResult, JointTrajectory

EXECUTE_REASONS = ("ok", "no_path", "trajectory_limits", "invalid", "holding", "not_approved", "robot_unavailable",
                   "stopped", "invalid_trajectory", "not_at_start", "busy", "gripper_failed", "not_held", "aborted")
"""Why a pick ended: ``ok`` (picked), the motion planner's refusals (``no_path`` with what blocks,
``trajectory_limits``, ``invalid``, ``holding``), ``not_approved`` (the approval gate said no, with why),
``robot_unavailable`` (no joint states, or no result in time), and the robot's own reasons
(``stopped``, ``invalid_trajectory``, ``not_at_start``, ``busy``, ``gripper_failed``); ``not_held`` (the trajectory
ran to its end but the pick was judged not held); ``aborted`` (the fingers' stall pattern at the end of the close did
not match the planned object's: the arm stopped, the hand opened and the arm backed off, docs/execution.md)."""


class ExecuteRequest(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """Carry out ``plan`` (a successful plan whose ``detected`` object is the target) among ``obstacles`` (the
    scene's other objects). ``by``: who asks (an operator identity, a node)."""

    header: Header
    plan: GraspPlan
    obstacles: list[Obstacle] = []
    by: str = ""


class MotionRequest(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """Plan the pick motion for ``plan`` from joints ``q`` (7, radians) with the gripper in ``gripper_mode`` at
    ``gripper_opening`` holding ``held`` ("" none), among ``obstacles``."""

    header: Header
    q: list[float]
    gripper_mode: str = "basic"
    gripper_opening: float = 1.0
    held: str = ""
    plan: GraspPlan
    obstacles: list[Obstacle] = []


class MotionReply(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """``ok`` with ``trajectory``, or ``reason`` (planner.motion.pick_motion.PICK_REASONS) and ``detail``."""

    header: Header
    ok: bool
    reason: str = "ok"
    detail: str = ""
    trajectory: JointTrajectory | None = None
    timing_ms: dict[str, float] = {}


class ExecutionReport(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """How the pick of ``object`` (plan ``plan_id``) went: ``success``, ``reason`` (EXECUTE_REASONS), ``detail``;
    ``trajectory_id`` and ``trajectory`` as sent to the robot (None when none was sent), ``start_q`` the joints it
    planned from, the robot's ``result``; ``timing_ms``: motion (planning), execute (robot, wall), total."""

    header: Header
    plan_id: str = ""
    object: str = ""
    success: bool
    reason: str
    detail: str = ""
    trajectory_id: str = ""
    trajectory: JointTrajectory | None = None
    start_q: list[float] = []
    result: ExecutionResult | None = None
    timing_ms: dict[str, float] = {}
