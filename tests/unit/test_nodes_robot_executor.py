"""The robot node and the executor node in-process (tests/helpers/fake_node.py's NodeHarness: their real main
loops, decoding, replies and mirroring on an in-process session): the robot's refusals with the contract's reasons,
its state rate, a stop that halts at once; the executor's refusals (not approved, no robot) and a stop during a pick
reported as ``stopped``, with its PickOutcome (not held, why)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from helpers.fake_node import NodeHarness
from helpers.launch import wait_until

from msgs.codec import decode, encode
from msgs.execution import ExecuteRequest, ExecutionReport
from msgs.header import Header
from msgs.pick_outcome import PickOutcome
from msgs.robot import ExecutionResult, JointState, JointTrajectory, StopCommand, TrajectoryPoint, TrajectorySegment
from nodes import executor_node, robot_node
from nodes.approval import gate
from nodes.runtime import rpc
from robots.robot_model import ARM_JOINTS
from robots.robot_state import load_home

NS = "harness"


def _messages(session, key: str, kind):
    return [decode(data, kind) for k, data in list(session.puts) if k == key]


def _line(q0, dq, duration_s: float, period_s: float = 0.01, name="t1", dt_override=None) -> JointTrajectory:
    """A straight joint-space move from ``q0`` by ``dq`` (rad) over ``duration_s``."""
    n = int(round(duration_s / period_s)) + 1
    ts = np.linspace(0.0, duration_s, n)
    q = np.asarray(q0)[None, :] + (ts / duration_s)[:, None] * np.asarray(dq)[None, :]
    points = [TrajectoryPoint(t=float(t), q=[float(v) for v in row]) for t, row in zip(ts, q, strict=True)]
    return JointTrajectory(header=Header(sender="test", seq=1), id=name, joint_names=list(ARM_JOINTS), points=points,
                           segments=[TrajectorySegment("transit", 0, n - 1)], sample_period_s=period_s)


@pytest.fixture()
def robot():
    harness = NodeHarness("robot", namespace=NS).start(robot_node.main_loop, robot_node.PARAMS)
    yield harness
    harness.stop()


def _result_for(session, trajectory_id: str, timeout_s: float = 5.0) -> ExecutionResult:
    key = f"{NS}/robot/result"
    assert wait_until(lambda: any(r.trajectory_id == trajectory_id for r in _messages(session, key, ExecutionResult)),
                      timeout_s), f"no result for {trajectory_id}"
    return next(r for r in _messages(session, key, ExecutionResult) if r.trajectory_id == trajectory_id)


def test_robot_publishes_states_at_its_rate_and_refuses_bad_trajectories_with_the_reason(robot):
    session = robot.session
    home = np.array(load_home().q)
    time.sleep(0.5)
    states = _messages(session, f"{NS}/robot/joint_states", JointState)
    stamps = np.array([s.header.stamp_ns for s in states]) / 1e9
    assert len(states) >= 2
    assert (len(stamps) - 1) / (stamps[-1] - stamps[0]) >= 50.0
    assert np.allclose(states[-1].position, home)

    good = _line(home, np.r_[0.2, np.zeros(6)], 1.0)
    nan = JointTrajectory(header=good.header, id="nan", joint_names=good.joint_names,
                          points=[good.points[0], TrajectoryPoint(t=0.01, q=[float("nan")] * 7)])
    short = JointTrajectory(header=good.header, id="six", joint_names=good.joint_names,
                            points=[TrajectoryPoint(t=t, q=home[:6].tolist()) for t in (0.0, 0.01)])
    jump = _line(home, np.r_[1.0, np.zeros(6)], 0.05, name="jump")  # 20 rad/s on joint_s
    elsewhere = _line(home + np.r_[0.1, np.zeros(6)], np.zeros(7), 0.5, name="elsewhere")
    for trajectory in (nan, short, jump, elsewhere):
        session.put(f"{NS}/robot/trajectory", encode(trajectory))
    reasons = {t.id: _result_for(session, t.id) for t in (nan, short, jump, elsewhere)}
    assert reasons["nan"].reason == "invalid_trajectory" and "NaN" in reasons["nan"].detail
    assert reasons["six"].reason == "invalid_trajectory" and "6 joint angles" in reasons["six"].detail
    assert reasons["jump"].reason == "invalid_trajectory" and "beyond its limit" in reasons["jump"].detail
    assert reasons["elsewhere"].reason == "not_at_start"
    assert not any(r.success for r in reasons.values())
    assert np.allclose(_messages(session, f"{NS}/robot/joint_states", JointState)[-1].position, home)  # never moved


def test_a_stop_during_motion_halts_the_arm_at_once(robot):
    session = robot.session
    home = np.array(load_home().q)
    trajectory = _line(home, np.r_[0.3, np.zeros(6)], 3.0, name="long")
    session.put(f"{NS}/robot/trajectory", encode(trajectory))
    key = f"{NS}/robot/joint_states"
    assert wait_until(lambda: any(s.trajectory_id == "long" and s.t > 0.3 for s in _messages(session, key, JointState)),
                      5.0)
    stopped_at = time.monotonic()
    session.put(f"{NS}/robot/stop", encode(StopCommand(header=Header(sender="test", seq=2), by="tester", why="test")))
    result = _result_for(session, "long")
    assert result.reason == "stopped" and not result.success and "tester" in result.detail
    assert 0.3 <= result.duration_s < 3.0
    n = len(_messages(session, key, JointState))
    time.sleep(0.3)
    after = _messages(session, key, JointState)[n - 1:]
    assert len(after) >= 10 and all(s.trajectory_id == "" for s in after[1:])
    assert all(np.allclose(s.position, result.final_q) for s in after)  # holding where it stopped
    assert time.monotonic() - stopped_at < 2.0


class _RefuseAll:
    def check(self, request: ExecuteRequest) -> str:
        return f"refused by the test gate for {request.plan.object}"


def _small_can_plan():
    from planner.grasp_planner import plan_grasp
    from planner.grasp_requests import catalog_object, grasp_request
    from robots.ik_checker import InProcessIKChecker

    plan = plan_grasp(grasp_request(catalog_object("small_can", 0.45, 0.10)), InProcessIKChecker())
    assert plan.success
    return plan


def _ask(session, plan, timeout_s=60.0) -> ExecutionReport:
    return rpc.call(session, f"{NS}/executor/pick", ExecuteRequest(header=Header(sender="test", seq=7), plan=plan),
                    ExecutionReport, timeout_s)


def test_executor_refusals_come_with_a_reason_and_a_gate_plugs_into_the_hook(monkeypatch):
    plan = _small_can_plan()
    monkeypatch.setitem(gate.GATES, "refuse", lambda node: _RefuseAll())
    refusing = NodeHarness("executor", namespace=NS, params={"approval": "refuse"})
    refusing.start(executor_node.main_loop, executor_node.PARAMS)
    try:
        report = _ask(refusing.session, plan)
        assert (report.success, report.reason) == (False, "not_approved")
        assert "test gate" in report.detail and report.trajectory is None
        assert wait_until(lambda: _messages(refusing.session, f"{NS}/executor/results", ExecutionReport), 2.0)
    finally:
        refusing.stop()
    alone = NodeHarness("executor", namespace=NS, params={"robot_wait_s": 0.3})
    alone.start(executor_node.main_loop, executor_node.PARAMS)
    try:
        report = _ask(alone.session, plan)
        assert report.reason == "robot_unavailable" and "no joint states" in report.detail
    finally:
        alone.stop()
    with pytest.raises(Exception, match="unknown approval policy"):
        NodeHarness("executor", namespace=NS, params={"approval": "nobody"}).start(executor_node.main_loop,
                                                                                  executor_node.PARAMS)


def test_executor_reports_stopped_when_the_arm_is_stopped_mid_pick(robot):
    plan = _small_can_plan()
    executor = NodeHarness("executor", namespace=NS, session=robot.session)
    executor.start(executor_node.main_loop, executor_node.PARAMS)
    session = robot.session
    try:
        out: dict = {}
        asker = threading.Thread(target=lambda: out.update(report=_ask(session, plan)))
        asker.start()
        key = f"{NS}/robot/joint_states"
        assert wait_until(lambda: any(s.trajectory_id and s.t > 0.2 for s in _messages(session, key, JointState)),
                          30.0)
        session.put(f"{NS}/robot/stop", encode(StopCommand(header=Header(sender="test", seq=3), by="operator-1")))
        asker.join(10.0)
        report = out["report"]
        assert (report.success, report.reason) == (False, "stopped") and "operator-1" in report.detail
        assert report.trajectory is not None and report.result is not None and report.result.held == ""
        assert report.trajectory_id == report.trajectory.id and report.trajectory.plan_id == plan.header.id
        assert report.start_q == pytest.approx(list(load_home().q))
        # the motion step is mirrored as an exchange for the recorder and `glovebox check`
        keys = {k for k, _ in session.puts}
        assert {f"{NS}/rpc/request/executor/motion", f"{NS}/rpc/reply/executor/motion"} <= keys
        # an executed pick always gets its outcome, here not held because the robot stopped
        outcomes = _messages(session, f"{NS}/pick/outcome", PickOutcome)
        assert [(o.held, o.trajectory_id, o.object) for o in outcomes] == [(False, report.trajectory_id, plan.object)]
        assert outcomes[0].reason.startswith("stopped: stop by operator-1") and outcomes[0].source == "kinematic"
    finally:
        executor.stop()


def test_the_operator_line_says_picked_or_why_not():
    from nodes.operator_node import describe_execution

    def report(success, reason, detail="", total_ms=0.0):
        return ExecutionReport(header=Header(), success=success, reason=reason, detail=detail,
                               timing_ms={"total": total_ms})

    assert describe_execution("small_can", report(True, "ok", "picked small_can", 3140.0)) == "small_can: picked, 3.1 s"
    blocked = report(False, "no_path", "no path to the approach pose: the straight line hits the wall")
    assert describe_execution("small_can", blocked) == "small_can: no path to the approach pose: the straight line " \
                                                       "hits the wall"
    assert describe_execution("small_can", report(False, "stopped", "stop by operator-1")) == \
        "small_can: not picked (stopped): stop by operator-1"
