"""One pinch geometry for planner, collision model and physics hand (robots/gripper.py): the point where the
planner puts a pinch's contact is where the physics hand's fingertips touch an object of that width, and at
width 0 where they meet."""

import mujoco
import numpy as np
import pytest

from planner import candidates as C
from planner.grasp_object import resolve_object
from planner.grasp_requests import catalog_object
from robots.catalog import default_catalog
from robots.gripper import (
    FINGER_LENGTH_M,
    PINCH_CLOSURE_BEYOND_TCP_M,
    TCP_X_M,
    finger_boxes,
    pinch_closure_angle_rad,
    pinch_contact_beyond_tcp_m,
)
from robots.physics.mjcf_world import build_world
from robots.physics.robotiq_hand import FINGERS


def _inner_tip_edges(world, theta: float) -> dict[str, np.ndarray]:
    """Each finger turned ``theta`` about its knuckle, straight (medial and distal at 0): the midpoint of the
    distal box's tip edge that faces the closing direction, in the TCP frame."""
    m, d = world.model, world.data
    for f in FINGERS:
        d.qpos[m.jnt_qposadr[m.joint(f"finger_{f}_1").id]] = theta
    mujoco.mj_forward(m, d)
    p_tcp, r_tcp = world.tcp_pose()
    out = {}
    for f in FINGERS:
        g = m.geom(f"finger_{f}_3").id
        half, centre, rot = m.geom_size[g], d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
        corners = np.array([centre + rot @ (half * np.array(s)) for s in
                            [(1, sy, sz) for sy in (-1, 1) for sz in (-1, 1)]])  # the four tip corners
        local = (corners - p_tcp) @ r_tcp  # TCP frame: x approach, z from A towards B and C
        toward_axis = local[:, 2] * (1 if f == "a" else -1)  # A's inner side faces +z, B's and C's −z
        inner = local[np.argsort(toward_axis)[-2:]]
        out[f] = inner.mean(axis=0)
    return out


@pytest.fixture(scope="module")
def pinch_hand():
    return build_world([], mode="pinch", hand_at=(np.array([0.5, 0.0, 0.5]), np.eye(3)))


def test_the_open_finger_boxes_end_where_the_contact_function_starts():
    tip = finger_boxes("pinch")[0]
    assert tip.center[0] + tip.size[0] / 2 - TCP_X_M == pytest.approx(pinch_contact_beyond_tcp_m(0.2))
    assert pinch_contact_beyond_tcp_m(0.2) == pytest.approx(FINGER_LENGTH_M - C.TCP_TO_PALM_M)


@pytest.mark.parametrize("width", [0.0, 0.003, 0.004, 0.05, 0.10, 0.11])
def test_the_physics_fingertips_touch_a_pinched_width_where_gripper_py_says(pinch_hand, width):
    tips = _inner_tip_edges(pinch_hand, pinch_closure_angle_rad(width))
    for p in tips.values():
        assert p[0] == pytest.approx(pinch_contact_beyond_tcp_m(width), abs=1e-9)
        assert abs(p[2]) == pytest.approx(width / 2, abs=1e-9)
    assert tips["b"][2] - tips["a"][2] == pytest.approx(width, abs=1e-9)


def test_at_width_zero_the_fingertips_meet_at_the_closure_point(pinch_hand):
    tips = _inner_tip_edges(pinch_hand, pinch_closure_angle_rad(0.0))
    assert tips["a"][[0, 2]] == pytest.approx(tips["b"][[0, 2]], abs=1e-9)
    assert tips["a"][0] == pytest.approx(PINCH_CLOSURE_BEYOND_TCP_M)
    assert 0.04 < PINCH_CLOSURE_BEYOND_TCP_M < 0.05  # not the 0.065 m the planner used before


@pytest.mark.parametrize(("name", "strategy", "width_of"), [
    ("small_bowl", "bowl_lip", lambda o: o.wall_m),
    ("large_bowl", "bowl_lip", lambda o: o.wall_m),
    ("sealing_tape", "cylinder_top", lambda o: 2 * o.radius),
    ("scale", "box_top", lambda o: min(C.top_part_size(o))),  # its base, under the narrower platform
])
def test_the_planners_pinch_contact_is_where_the_physics_fingertips_touch(name, strategy, width_of):
    obj = resolve_object(catalog_object(name, 0.5, 0.1))
    c = next(c for c in C.generate_candidates(obj) if c.strategy == strategy)
    width = width_of(obj)
    world = build_world([], mode="pinch", hand_at=(c.position, c.rotation))
    tips = _inner_tip_edges(world, pinch_closure_angle_rad(width))
    top = obj.position[2] + (obj.height if strategy != "box_top" else C.pinched_part(obj)[2])
    depth = C.PINCH_DEPTH_M
    if strategy == "bowl_lip":  # the sloped wall's mid-thickness LIP_DEPTH_M down along it, the hand set in from it
        bowl = next(p for p in default_catalog().get(name).parts if p.shape == "bowl")
        slope = np.arctan2(bowl.radius - bowl.base_radius, bowl.height)
        depth = C.LIP_DEPTH_M * np.cos(slope)
        r_mid = bowl.radius - bowl.thickness / 2 - C.LIP_DEPTH_M * np.sin(slope)
        assert np.linalg.norm(c.position[:2] - np.array([0.5, 0.1])) == pytest.approx(r_mid - C.LIP_HAND_INSET_M,
                                                                                     abs=1e-9)
    for p in tips.values():  # TCP frame: x down here, so the contact's height is the TCP's minus x
        assert c.position[2] - p[0] == pytest.approx(top - depth, abs=1e-9)
    assert tips["b"][2] - tips["a"][2] == pytest.approx(width, abs=1e-9)
