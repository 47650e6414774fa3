"""The back-off of an aborted pick (planner/motion/back_off.py): from where the arm stopped, a short blend to the
grasp pose, then the pick's approach line run backwards to the approach pose — a trajectory every robot source
accepts (robots/trajectory_validation.start_refusal) that ends where the approach began; and the judgement of an
aborted pick."""

from __future__ import annotations

import numpy as np
import pytest

from msgs.errors import GloveboxError
from msgs.header import Header
from msgs.robot import ExecutionResult
from planner.motion.back_off import back_off_trajectory
from planner.motion.pick_judgement import PickEvidence, judge_pick
from planner.motion.pick_run import run_local_pick
from robots.trajectory_validation import start_refusal


@pytest.fixture(scope="module")
def pick():
    from planner.grasp_requests import catalog_object, grasp_request

    out = run_local_pick(grasp_request(catalog_object("small_can", 0.45, 0.10), sender=""))
    assert out.success and out.trajectory is not None
    return out.trajectory


def test_the_back_off_blends_to_the_grasp_and_runs_the_approach_backwards(pick):
    approach = next(s for s in pick.segments if s.name == "approach")
    lift = next(s for s in pick.segments if s.name == "lift")
    q_stopped = pick.points[lift.start + 2].q  # two samples into the lift, as a stop a tick late leaves it
    back = back_off_trajectory(pick, q_stopped, Header(sender="test"))
    assert start_refusal(back, q_stopped) is None  # valid, within the limits, starts where the arm is
    assert back.id == f"back-off@{pick.id}" and back.object == "" and [s.name for s in back.segments] == ["retreat"]
    assert np.allclose(back.points[-1].q, pick.points[approach.start].q)  # at the approach pose
    times = [p.t for p in back.points]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert back_off_trajectory(pick, q_stopped) == back_off_trajectory(pick, q_stopped)  # deterministic


def test_no_approach_segment_no_back_off(pick):
    import msgspec

    transit_only = msgspec.structs.replace(pick, segments=[s for s in pick.segments if s.name != "approach"])
    with pytest.raises(GloveboxError, match="no approach segment"):
        back_off_trajectory(transit_only, pick.points[0].q)


def test_an_aborted_pick_is_not_held_for_that_reason():
    stopped = ExecutionResult(header=Header(), trajectory_id="t1", success=False, reason="stopped",
                              detail="stop by executor")
    out = judge_pick(PickEvidence(target="medium_can", result=stopped, aborted=True,
                                  stall_check="finger A stopped at 94 (expected 61 ± 12)"))
    assert not out.held and out.aborted
    assert out.reason == ("aborted: the stall pattern does not match the planned object: finger A stopped at 94 "
                          "(expected 61 ± 12); the hand opened and the arm backed off")
