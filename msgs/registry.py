"""Which schema travels on which key: the recorder attaches it to each MCAP channel, replay and check
decode with it. One table, so a new key is one new line here."""

from __future__ import annotations

from msgs.camera import DepthImage, PointCloud
from msgs.execution import ExecuteRequest, ExecutionReport, MotionReply, MotionRequest
from msgs.grasp import GraspPlan, GraspRequest
from msgs.ik import IKBatchRequest, IKBatchResult
from msgs.objects import ObjectList
from msgs.operator import Approval, PlanCommand, PlanRejection, Proposal, ProposalList, ProposalListRequest
from msgs.pick_outcome import PickOutcome
from msgs.robot import (
    ExecutionResult,
    GripperCommand,
    GripperState,
    HoldRelease,
    JointState,
    JointTrajectory,
    SimTruth,
    StopCommand,
)
from msgs.status import NodeStatus

# (pattern relative to the namespace, schema); "*" matches exactly one key chunk.
_TABLE: list[tuple[str, type]] = [
    ("camera/*/depth", DepthImage),
    ("camera/*/points", PointCloud),
    ("perception/objects", ObjectList),
    ("planner/plans", GraspPlan),
    ("sim/truth", ObjectList),
    ("status/*", NodeStatus),
    ("rpc/request/planner/grasp", GraspRequest),
    ("rpc/reply/planner/grasp", GraspPlan),
    ("rpc/request/ik/check", IKBatchRequest),
    ("rpc/reply/ik/check", IKBatchResult),
    ("planner/grasp", GraspRequest),
    ("ik/check", IKBatchRequest),
    ("robot/trajectory", JointTrajectory),
    ("robot/gripper", GripperCommand),
    ("robot/stop", StopCommand),
    ("robot/release", HoldRelease),
    ("robot/joint_states", JointState),
    ("robot/gripper_state", GripperState),
    ("robot/result", ExecutionResult),
    ("robot/sim_truth", SimTruth),
    ("executor/pick", ExecuteRequest),
    ("executor/results", ExecutionReport),
    ("rpc/request/executor/pick", ExecuteRequest),
    ("rpc/reply/executor/pick", ExecutionReport),
    ("rpc/request/executor/motion", MotionRequest),
    ("rpc/reply/executor/motion", MotionReply),
    ("pick/outcome", PickOutcome),
    ("operator/proposals", Proposal),
    ("operator/approvals", Approval),
    ("operator/rejections", PlanRejection),
    ("operator/plan", PlanCommand),
    ("operator/proposals/list", ProposalListRequest),
    ("rpc/request/operator/proposals/list", ProposalListRequest),
    ("rpc/reply/operator/proposals/list", ProposalList),
]

SCHEMAS: dict[str, type] = {kind.__name__: kind for _, kind in _TABLE}
"""Every schema by name (the MCAP schema name)."""


def schema_for_key(ns: str, key: str) -> type | None:
    """The schema of messages on ``key`` in namespace ``ns``, or None for a key we do not know."""
    if not key.startswith(ns + "/"):
        return None
    parts = key[len(ns) + 1 :].split("/")
    for pattern, kind in _TABLE:
        chunks = pattern.split("/")
        if len(chunks) == len(parts) and all(c == "*" or c == p for c, p in zip(chunks, parts, strict=True)):
            return kind
    return None
