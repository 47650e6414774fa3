"""robots.urdf_frames: the URDF's frame tree read from the text, checked against pinocchio's forward kinematics of
the same file (an independent parser and kinematics), and its refusals."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from robots.geometry import rotation_from_quaternion
from robots.robot_model import ARM_JOINTS, URDF_FILE, fk_frame
from robots.urdf_frames import (
    UrdfFrameError,
    fixed_transforms,
    joint_transform,
    moving_transforms,
    read_urdf_joints,
    rotation_from_rpy,
)


def _matrix(transform) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rotation_from_quaternion(transform.pose.orientation)
    m[:3, 3] = transform.pose.position
    return m


def _chain(transforms, frame: str) -> tuple[np.ndarray, str]:
    """base ← … ← frame, multiplying parent → child transforms as tf2 does; returns (T, root frame)."""
    by_child = {t.child: t for t in transforms}
    total = np.eye(4)
    while frame in by_child:
        t = by_child[frame]
        total = _matrix(t) @ total
        frame = t.parent
    return total, frame


@pytest.mark.parametrize("q", [np.zeros(7), np.array([0.3, -0.5, 0.2, -1.0, 0.4, 0.6, -0.2]),
                               np.array([-2.0, 1.2, -2.5, 1.8, -1.1, -1.5, 1.4])])
@pytest.mark.parametrize("frame", ["tool0", "gripper_tcp", "finger_b"])
def test_the_chained_tree_equals_pinocchio_forward_kinematics(q, frame):
    joints = read_urdf_joints(URDF_FILE.read_text())
    tree = fixed_transforms(joints) + moving_transforms(joints, dict(zip(ARM_JOINTS, q, strict=True)))
    total, root = _chain(tree, frame)
    reference = fk_frame(q, frame)
    assert root == "base_link"
    np.testing.assert_allclose(total[:3, 3], reference.translation, atol=1e-12)
    np.testing.assert_allclose(total[:3, :3], reference.rotation, atol=1e-12)


def _tilted_arm(rng) -> str:
    """A 4-joint URDF whose revolute joints have tilted origins and oblique axes (the SIA5D's have neither)."""
    links = "".join(f'<link name="l{i}"/>' for i in range(6))
    joints = []
    for i in range(5):
        xyz = " ".join(f"{v:.6f}" for v in rng.uniform(-0.3, 0.3, 3))
        rpy = " ".join(f"{v:.6f}" for v in rng.uniform(-np.pi, np.pi, 3))
        axis = " ".join(f"{v:.6f}" for v in rng.normal(size=3))
        kind = "fixed" if i == 2 else ("prismatic" if i == 4 else "revolute")
        limit = '<limit lower="-3" upper="3" effort="1" velocity="1"/>' if kind != "fixed" else ""
        joints.append(f'<joint name="j{i}" type="{kind}"><parent link="l{i}"/><child link="l{i + 1}"/>'
                      f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>')
    return f'<robot name="tilted">{links}{"".join(joints)}</robot>'


def test_tilted_origins_and_oblique_axes_agree_with_pinocchio():
    rng = np.random.default_rng(11)
    for _ in range(5):
        text = _tilted_arm(rng)
        model = pin.buildModelFromXML(text)
        data = model.createData()
        q = rng.uniform(-2.0, 2.0, model.nq)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        joints = read_urdf_joints(text)
        tree = fixed_transforms(joints) + moving_transforms(joints, {n: q[model.idx_qs[model.getJointId(n)]]
                                                                     for n in ("j0", "j1", "j3", "j4")})
        total, root = _chain(tree, "l5")
        reference = data.oMf[model.getFrameId("l5")]
        assert root == "l0"
        np.testing.assert_allclose(total[:3, :3], reference.rotation, atol=1e-9)
        np.testing.assert_allclose(total[:3, 3], reference.translation, atol=1e-9)


def test_tool0_at_home_is_where_the_design_says():
    joints = read_urdf_joints(URDF_FILE.read_text())
    total, _ = _chain(fixed_transforms(joints) + moving_transforms(joints, dict.fromkeys(ARM_JOINTS, 0.0)), "tool0")
    np.testing.assert_allclose(total[:3, 3], (0.5, 0.0, 0.64), atol=1e-9)


def test_the_tree_has_every_link_once_and_moving_joints_in_arm_order():
    joints = read_urdf_joints(URDF_FILE.read_text())
    assert [j.name for j in joints if j.moving] == list(ARM_JOINTS)
    children = [j.child for j in joints]
    assert len(children) == len(set(children))
    assert "base_link" not in children and {j.parent for j in joints} <= {*children, "base_link"}
    assert {t.child for t in fixed_transforms(joints)} == {"tool0", "gripper_palm", "gripper_tcp", "finger_a",
                                                            "finger_b", "finger_c"}


def test_rpy_is_the_urdf_convention():
    for rpy in [(0.3, -0.2, 1.1), (-math.pi / 2, -math.pi / 2, -math.pi / 2), (2.0, 0.4, -3.0)]:
        np.testing.assert_allclose(rotation_from_rpy(*rpy), pin.rpy.rpyToMatrix(*rpy), atol=1e-12)


_SMALL = """<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/><axis xyz="2 0 0"/></joint>
  <joint name="follow" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
    <mimic joint="slide" multiplier="2" offset="0.1"/></joint>
</robot>"""


def test_prismatic_moves_along_its_axis_in_the_child_frame_and_a_mimic_follows_its_leader():
    joints = read_urdf_joints(_SMALL)
    slide, follow = moving_transforms(joints, {"slide": 0.25})
    # the axis (normalised to x) turned by the origin's yaw of 90° points along the parent's y
    np.testing.assert_allclose(slide.pose.position, (1.0, 0.25, 0.0), atol=1e-12)
    np.testing.assert_allclose(_matrix(follow)[:3, :3], rotation_from_rpy(0.0, 0.0, 2 * 0.25 + 0.1), atol=1e-12)


def test_missing_or_bad_joint_values_are_refused_by_name():
    joints = read_urdf_joints(URDF_FILE.read_text())
    with pytest.raises(UrdfFrameError, match="joint_t"):
        moving_transforms(joints, dict.fromkeys(ARM_JOINTS[:6], 0.0))
    with pytest.raises(UrdfFrameError, match="joint_e"):
        moving_transforms(joints, {**dict.fromkeys(ARM_JOINTS, 0.0), "joint_e": math.nan})
    assert joint_transform(joints[0], 0.0).parent == "base_link"


@pytest.mark.parametrize(("text", "match"), [
    ("not xml <", "not XML"),
    ("<sdf/>", "not <robot>"),
    ('<robot><joint name="j" type="floating"><parent link="a"/><child link="b"/></joint></robot>', "floating"),
    ('<robot><joint name="j" type="fixed"><parent link="a"/></joint></robot>', "child"),
    ('<robot><joint name="j" type="fixed"><parent link="a"/><child link="b"/><origin xyz="1 2"/></joint></robot>',
     "three"),
    ('<robot><joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/></joint></robot>',
     "zero length"),
])
def test_a_bad_urdf_is_refused_with_the_reason(text, match):
    with pytest.raises(UrdfFrameError, match=match):
        read_urdf_joints(text)
