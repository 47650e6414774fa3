"""Every Zenoh key expression of the pipeline, in one place. ``ns`` is the namespace (default "glovebox")."""

from __future__ import annotations

DEFAULT_NAMESPACE = "glovebox"


def camera_depth(ns: str, camera_id: str) -> str:
    return f"{ns}/camera/{camera_id}/depth"


def camera_points(ns: str, camera_id: str) -> str:
    return f"{ns}/camera/{camera_id}/points"


def camera_any(ns: str) -> str:
    """Every camera stream (depth and points) of the namespace."""
    return f"{ns}/camera/*/*"


def objects(ns: str) -> str:
    return f"{ns}/perception/objects"


def planner_grasp(ns: str) -> str:
    """Queryable: GraspRequest → GraspPlan."""
    return f"{ns}/planner/grasp"


def planner_plans(ns: str) -> str:
    """Every plan the planner produced, published for the recorder and viewers."""
    return f"{ns}/planner/plans"


def ik_check(ns: str) -> str:
    """Queryable: IKBatchRequest → IKBatchResult."""
    return f"{ns}/ik/check"


def sim_truth(ns: str) -> str:
    return f"{ns}/sim/truth"


def node_liveliness(ns: str, name: str) -> str:
    return f"{ns}/nodes/{name}"


def node_status(ns: str, name: str) -> str:
    return f"{ns}/status/{name}"


def rpc_request(ns: str, service_key: str) -> str:
    """Where a request to the queryable ``service_key`` is mirrored for the recorder (queries are not
    seen by subscribers). ``service_key`` is the full key, e.g. ``glovebox/ik/check``."""
    return f"{ns}/rpc/request/{service_key.removeprefix(ns + '/')}"


def rpc_reply(ns: str, service_key: str) -> str:
    return f"{ns}/rpc/reply/{service_key.removeprefix(ns + '/')}"


def everything(ns: str) -> str:
    return f"{ns}/**"


def robot_trajectory(ns: str) -> str:
    """JointTrajectory to execute (robot contract, docs/robots.md)."""
    return f"{ns}/robot/trajectory"


def robot_gripper(ns: str) -> str:
    """GripperCommand."""
    return f"{ns}/robot/gripper"


def robot_stop(ns: str) -> str:
    """StopCommand: halt at once."""
    return f"{ns}/robot/stop"


def robot_release(ns: str) -> str:
    """HoldRelease: let a trajectory held by the robot's ``hold_at`` go on."""
    return f"{ns}/robot/release"


def robot_joint_states(ns: str) -> str:
    """JointState, published at ≥ 50 Hz."""
    return f"{ns}/robot/joint_states"


def robot_gripper_state(ns: str) -> str:
    """GripperState."""
    return f"{ns}/robot/gripper_state"


def robot_result(ns: str) -> str:
    """ExecutionResult, one per trajectory."""
    return f"{ns}/robot/result"


def robot_sim_truth(ns: str) -> str:
    """SimTruth: object poses, contacts and slip, from a simulated robot only."""
    return f"{ns}/robot/sim_truth"


def executor_pick(ns: str) -> str:
    """Queryable: ExecuteRequest → ExecutionReport (plan, move, report)."""
    return f"{ns}/executor/pick"


def executor_motion(ns: str) -> str:
    """The executor's motion planning step (MotionRequest → MotionReply), mirrored on rpc_request / rpc_reply of
    this key for the recorder and ``glovebox check``; nothing serves it."""
    return f"{ns}/executor/motion"


def executor_results(ns: str) -> str:
    """ExecutionReport, one per pick the executor was asked for."""
    return f"{ns}/executor/results"


def pick_outcome(ns: str) -> str:
    """PickOutcome, one per executed pick."""
    return f"{ns}/pick/outcome"


def operator_proposals(ns: str) -> str:
    """Proposal: a plan waiting for a person (docs/operator.md)."""
    return f"{ns}/operator/proposals"


def operator_approvals(ns: str) -> str:
    """Approval of a plan id by an operator identity."""
    return f"{ns}/operator/approvals"


def operator_rejections(ns: str) -> str:
    """Rejection of a plan id, with why."""
    return f"{ns}/operator/rejections"


def operator_plan(ns: str) -> str:
    """PlanCommand: plan an object again (the console's plan button)."""
    return f"{ns}/operator/plan"


def operator_proposal_list(ns: str) -> str:
    """Queryable: ProposalListRequest → ProposalList."""
    return f"{ns}/operator/proposals/list"
