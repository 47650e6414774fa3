"""The robot's hold (``robot.hold_at``): the bookkeeping of ``robots.trajectory_hold`` and the robot node in-process
(tests/helpers/fake_node.py), which runs a trajectory to the start of the named segment, keeps it there with its
states still published, and lets it go on at a ``HoldRelease`` or ends it at a stop."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.fake_node import NodeHarness
from helpers.launch import wait_until

from msgs.codec import decode, encode
from msgs.header import Header
from msgs.robot import ExecutionResult, HoldRelease, JointState, JointTrajectory, StopCommand, TrajectoryPoint
from msgs.robot import TrajectorySegment as Segment
from nodes import robot_node
from robots.robot_model import ARM_JOINTS
from robots.robot_state import load_home
from robots.trajectory_hold import TrajectoryHold

NS = "harness"
PATIENCE_S = 60.0  # ceiling of a wait on a condition, for a loaded machine


def _two_segments(name: str, transit_s: float = 0.4, approach_s: float = 0.4,
                  period_s: float = 0.01) -> JointTrajectory:
    """From home, joint_s +0.2 rad in ``transit`` then +0.1 rad in ``approach`` (linear in time in each)."""
    home = np.array(load_home().q)
    n1, n2 = int(round(transit_s / period_s)), int(round(approach_s / period_s))
    t = np.r_[np.linspace(0.0, transit_s, n1 + 1), transit_s + np.linspace(0.0, approach_s, n2 + 1)[1:]]
    s = np.r_[np.linspace(0.0, 0.2, n1 + 1), 0.2 + np.linspace(0.0, 0.1, n2 + 1)[1:]]
    points = [TrajectoryPoint(t=float(ti), q=(home + np.r_[si, np.zeros(6)]).tolist())
              for ti, si in zip(t, s, strict=True)]
    return JointTrajectory(header=Header(sender="test", seq=1), id=name, joint_names=list(ARM_JOINTS), points=points,
                           segments=[Segment("transit", 0, n1), Segment("approach", n1, n1 + n2)],
                           sample_period_s=period_s)


def test_the_hold_lets_the_clock_run_to_the_segment_start_and_no_further_until_released():
    hold = TrajectoryHold("approach")
    hold.begin(_two_segments("a", transit_s=0.4))
    assert hold.at_s == pytest.approx(0.4)
    steps = [hold.advance(0.15) for _ in range(4)]
    assert steps == pytest.approx([0.15, 0.15, 0.1, 0.0])  # 0.15 + 0.15 + 0.1 = the approach's start
    assert hold.holding and hold.elapsed_s == pytest.approx(0.4)
    assert hold.release()
    assert not hold.holding and hold.advance(0.15) == pytest.approx(0.15)
    hold.end()
    assert not hold.release()  # nothing runs: nothing to release
    other = TrajectoryHold("lift")
    other.begin(_two_segments("b"))  # no lift segment: never held
    assert other.at_s is None and other.advance(5.0) == 5.0 and not other.holding
    with pytest.raises(ValueError, match="not a segment"):
        TrajectoryHold("approch")


def _messages(session, key: str, kind):
    return [decode(data, kind) for k, data in list(session.puts) if k == key]


@pytest.fixture()
def holding_robot():
    harness = NodeHarness("robot", namespace=NS, params={"hold_at": "approach"})
    harness.start(robot_node.main_loop, robot_node.PARAMS)
    yield harness
    harness.stop()


def _held(session, trajectory: JointTrajectory, n: int) -> list[JointState]:
    """``n`` joint states once the robot said it holds ``trajectory`` (the states published after that)."""
    key = f"{NS}/robot/joint_states"
    session.put(f"{NS}/robot/trajectory", encode(trajectory))
    assert wait_until(lambda: any(s.trajectory_id == trajectory.id and s.t >= 0.4 - 1e-9
                                  for s in _messages(session, key, JointState)), PATIENCE_S)
    start = len(_messages(session, key, JointState))
    assert wait_until(lambda: len(_messages(session, key, JointState)) >= start + n, PATIENCE_S)
    return _messages(session, key, JointState)[start:start + n]


def _result(session, trajectory_id: str) -> ExecutionResult:
    key = f"{NS}/robot/result"
    assert wait_until(lambda: any(r.trajectory_id == trajectory_id for r in _messages(session, key, ExecutionResult)),
                      PATIENCE_S)
    return next(r for r in _messages(session, key, ExecutionResult) if r.trajectory_id == trajectory_id)


def test_a_held_trajectory_waits_at_its_approach_then_runs_to_its_end_when_released(holding_robot):
    session = holding_robot.session
    trajectory = _two_segments("released")
    states = _held(session, trajectory, 20)
    at_approach = np.array(trajectory.points[40].q)
    # still running, standing at the approach's first point, not moving
    assert all(s.trajectory_id == "released" and s.t == pytest.approx(0.4) for s in states)
    assert all(np.allclose(s.position, at_approach) and not np.any(s.velocity) for s in states)
    assert not _messages(session, f"{NS}/robot/result", ExecutionResult)
    assert holding_robot.node.counters["holds"] == 1
    session.put(f"{NS}/robot/release", encode(HoldRelease(header=Header(sender="test"), by="tester")))
    result = _result(session, "released")
    assert result.success and result.reason == "ok"
    assert np.allclose(result.final_q, trajectory.points[-1].q)
    assert holding_robot.node.counters["releases"] == 1


def test_a_stop_ends_a_held_trajectory_in_its_held_segment_and_a_release_then_has_nothing_to_release(holding_robot):
    session = holding_robot.session
    trajectory = _two_segments("stopped")
    _held(session, trajectory, 5)
    session.put(f"{NS}/robot/stop", encode(StopCommand(header=Header(sender="test"), by="tester", why="look done")))
    result = _result(session, "stopped")
    assert (result.reason, result.segment) == ("stopped", "approach") and not result.success
    assert np.allclose(result.final_q, trajectory.points[40].q)
    session.put(f"{NS}/robot/release", encode(HoldRelease(header=Header(sender="test"), by="tester")))
    assert wait_until(lambda: holding_robot.node.counters.get("releases_ignored", 0) == 1, PATIENCE_S)
