"""The grasp planner refuses a candidate whose lift the arm cannot follow and plans the next one, so the pick does
not close on the object and then get stuck (planner.grasp_planner.LIFT_CHECK_M)."""

from planner.grasp_planner import LIFT_CHECK_M, plan_grasp
from planner.grasp_requests import catalog_object, grasp_request
from planner.motion.pick_motion import PickOptions
from robots.ik_checker import InProcessIKChecker
from robots.physics.joint_path import lift_path


def test_the_lift_checked_is_the_picks_lift():
    assert LIFT_CHECK_M == PickOptions().lift_m


def test_a_rim_wrap_whose_lift_fails_is_refused_and_the_plan_lifts():
    # the leaning rim wraps first in order cannot rise 10 cm here (the wrist at the edge of the reach)
    plan = plan_grasp(grasp_request(catalog_object("small_bowl", 0.568, -0.308, 0.0)), InProcessIKChecker())
    assert plan.success, plan.reason
    lifts = [r for r in plan.rejections if " on the lift: " in r.reason]
    assert lifts and all(r.reason.startswith("line_blocked") for r in lifts)
    assert all(r.candidate < plan.attempts - 1 for r in lifts)
    path = lift_path(plan.q_eef, LIFT_CHECK_M)  # the physics trial's IK line up: raises when it cannot follow
    assert len(path.q) > 2
