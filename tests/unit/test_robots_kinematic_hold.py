"""The kinematic held rule (robots/kinematic_hold.py) on the planner's own grasps: the broom's wrap at (0.30, 0.19)
and the medium can's top pinch are held by every finger; the same pinch with the can 3 cm beyond the closing
fingers is not, and says by how much; a can wider than the open fingers is not, a narrower one is; a can heavier
than the grip's friction capacity is not; and the signed distance of the catalog solids is right where it is
known."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from msgs.geometry import Pose
from planner.candidates import PINCH_DEPTH_M
from planner.grasp_planner import plan_grasp
from planner.grasp_requests import catalog_object, grasp_request
from robots.catalog import Part, default_catalog
from robots.geometry import quaternion_from_yaw, rotation_from_quaternion
from robots.gripper import FINGER_THICKNESS_M, FINGER_WIDTH_M, KNUCKLE_Z_M, finger_boxes, pinch_contact_beyond_tcp_m
from robots.ik_checker import InProcessIKChecker
from robots.kinematic_hold import catalog_solid, kinematic_hold, opening_m, solid_distance
from robots.physics.robotiq_hand import GRIP_FORCE_MAX_N


@pytest.fixture(scope="module")
def checker():
    return InProcessIKChecker()


def _grasp(checker, name, x, y, task=""):
    """(catalog entry, base-centre pose, TCP position, TCP rotation, mode) of the planner's grasp."""
    plan = plan_grasp(grasp_request(catalog_object(name, x, y), task=task), checker)
    assert plan.success, plan.reason
    return (default_catalog().get(name), Pose((x, y, 0.0), quaternion_from_yaw(0.0)), np.array(plan.eef.position),
            rotation_from_quaternion(plan.eef.orientation), plan.mode, plan.strategy)


@pytest.fixture(scope="module")
def can_pinch(checker):
    obj, pose, p, r, mode, strategy = _grasp(checker, "medium_can", 0.45, 0.1, task="place")
    assert (strategy, mode) == ("cylinder_top", "pinch")
    return obj, pose, p, r, mode


def test_the_broom_wrap_is_held_by_every_finger(checker):
    obj, pose, p, r, mode, strategy = _grasp(checker, "broom", 0.30, 0.19)
    assert (strategy, mode) == ("cylinder_side", "basic")
    verdict = kinematic_hold(obj, pose, p, r, mode)
    assert verdict.held, verdict.reason
    assert verdict.touching == ("a", "b", "c") and verdict.reason == ""


def test_the_medium_can_top_pinch_is_held_by_every_finger(can_pinch):
    verdict = kinematic_hold(*can_pinch)
    assert verdict.held, verdict.reason
    assert verdict.touching == ("a", "b", "c")
    assert verdict.weight_n == pytest.approx(0.41 * 9.81) and verdict.capacity_n > verdict.weight_n


def test_the_pinch_3_cm_beside_the_can_is_not_held_and_says_how_far(can_pinch):
    obj, pose, p, r, mode = can_pinch
    # the pinching pads reach |y| = spread + half their width along the TCP's y; the can's side 3 cm beyond that
    pad_edge = max(abs(b.center[1]) for b in finger_boxes("pinch")) + FINGER_WIDTH_M / 2
    beside = pad_edge + obj.radius + 0.03
    moved = np.array(pose.position) + beside * r[:, 1]
    verdict = kinematic_hold(obj, Pose((float(moved[0]), float(moved[1]), 0.0), pose.orientation), p, r, mode)
    assert not verdict.held and verdict.touching == ()
    # nearest approach of the pads' tip edges, from gripper.py's analytic tip path: at closure width w the inner tip
    # edges are w/2 from the axis, pinch_contact_beyond_tcp_m(w) beyond the TCP; the can's top is where the plan
    # put it, PINCH_DEPTH_M above the contact for its width; with nothing between them the tips meet (w = 0)
    top_beyond = pinch_contact_beyond_tcp_m(2 * obj.radius) - PINCH_DEPTH_M
    gaps = [math.hypot(max(math.hypot(beside - pad_edge, w / 2) - obj.radius, 0.0),
                       max(top_beyond - pinch_contact_beyond_tcp_m(w), 0.0)) for w in np.linspace(0.0, 0.155, 800)]
    assert 0.03 <= min(gaps) < 0.035
    assert verdict.gap_m == pytest.approx(min(gaps), abs=1e-3)
    assert verdict.reason == f"the fingers closed {verdict.gap_m * 100:.1f} cm beside medium_can"


def test_only_one_side_reaching_the_object_is_not_held(can_pinch):
    obj, pose, p, r, mode = can_pinch
    # the can moved along the closing direction until finger A, closing from −z, no longer reaches it
    moved = np.array(pose.position) + 0.09 * r[:, 2]
    verdict = kinematic_hold(obj, Pose((float(moved[0]), float(moved[1]), 0.0), pose.orientation), p, r, mode)
    assert not verdict.held and set(verdict.touching) == {"b", "c"}
    assert verdict.reason.startswith("only fingers B and C reach medium_can: it is not between the fingers")


def _can(radius_m: float, name: str):
    base = default_catalog().get("medium_can")
    return msgspec.structs.replace(base, name=name, radius=radius_m,
                                   parts=[Part(shape="cylinder", radius=radius_m, height=base.height)])


def test_a_can_wider_than_the_open_fingers_is_not_held_and_a_narrower_one_is(can_pinch):
    _, pose, p, r, mode = can_pinch
    opening = 2 * (KNUCKLE_Z_M - FINGER_THICKNESS_M / 2)  # the open fingers' inner faces
    assert opening_m(mode) == pytest.approx(opening)
    wide = kinematic_hold(_can(opening / 2 + 0.01, "wide_can"), pose, p, r, mode)
    assert not wide.held
    assert wide.reason == (f"wide_can is wider than the pinch opening: the open fingers A, B and C land on it "
                           f"({opening * 100:.1f} cm between their inner faces)")
    narrower = kinematic_hold(_can(opening / 2 - 0.01, "narrower_can"), pose, p, r, mode)
    assert narrower.held, narrower.reason


def test_a_can_heavier_than_the_grip_s_friction_capacity_is_not_held(can_pinch):
    obj, pose, p, r, mode = can_pinch
    heavy = kinematic_hold(msgspec.structs.replace(obj, mass_kg=30.0), pose, p, r, mode)
    # one finger (A) against two (B, C): the two sides squeeze with one finger's force each
    capacity = obj.friction * 2 * GRIP_FORCE_MAX_N
    assert not heavy.held and heavy.capacity_n == pytest.approx(capacity)
    assert heavy.weight_n == pytest.approx(30.0 * 9.81)
    assert heavy.reason == (f"medium_can's weight {30.0 * 9.81:.0f} N is beyond the grip's friction capacity "
                            f"{capacity:.0f} N (μ 0.5 × 2 × {GRIP_FORCE_MAX_N:.0f} N)")
    assert kinematic_hold(msgspec.structs.replace(obj, mass_kg=5.0), pose, p, r, mode).held


def test_signed_distance_of_the_catalog_solids():
    can = default_catalog().get("medium_can")
    pts = np.array([[0.055, 0.0, 0.07], [0.0, 0.0, 0.07], [0.0, 0.0, 0.15], [0.055, 0.0, 0.15]])
    assert solid_distance(can, pts) == pytest.approx([0.01, -0.045, 0.01, math.hypot(0.01, 0.01)])
    bowl = default_catalog().get("large_bowl")
    part = bowl.parts[0]
    slope = math.atan2(part.radius - part.base_radius, part.height)
    # 1 cm outside the rim's outer edge along the outward normal of the wall; half a wall inside it; the empty middle
    normal = np.array([math.cos(slope), 0.0, -math.sin(slope)])
    rim_outer = np.array([part.radius, 0.0, part.height])
    below_rim = rim_outer - 0.03 * np.array([math.sin(slope), 0.0, math.cos(slope)])
    d = solid_distance(bowl, np.array([below_rim + 0.01 * normal, below_rim - part.thickness / 2 * normal,
                                       [0.0, 0.0, 0.04]]))
    assert d == pytest.approx([0.01, -part.thickness / 2, 0.04 - part.thickness], abs=1e-9)
    scale = default_catalog().get("scale")  # the platform box on the base box
    assert solid_distance(scale, np.array([[0.0, 0.0, 0.08], [0.0, 0.0, 0.01]])) == pytest.approx([0.01, -0.01])


def test_instances_resolve_to_their_catalog_entry_and_unknown_names_to_none():
    assert catalog_solid("small_can_2").name == "small_can" and catalog_solid("broom#1").name == "broom"
    assert catalog_solid("custom_cylinder") is None and catalog_solid("mug") is None
