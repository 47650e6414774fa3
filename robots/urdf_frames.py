"""The URDF's own frame tree: each joint's parent link → child link transform at given joint values.

What ROS's robot_state_publisher computes, from the URDF text alone (no pinocchio: the tests use pinocchio's
forward kinematics as the referee). A joint's transform is its origin followed by its motion:

    T_parent_child(q) = T(xyz, R_rpy) · M(q),   R_rpy = Rz(yaw) Ry(pitch) Rx(roll)  (URDF fixed-axis rpy),

with M(q) the rotation by q radians about the unit ``axis`` (revolute, continuous), the translation q·axis
metres (prismatic) or the identity (fixed). A mimic joint moves by multiplier·q_other + offset.
Transforms are ``msgs.geometry.Pose`` (metres, quaternion x y z w with w ≥ 0), parent → child.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from msgs.errors import GloveboxError
from msgs.geometry import Pose
from robots.geometry import quaternion_from_rotation

MOVING_TYPES = ("revolute", "continuous", "prismatic")
"""URDF joint types whose transform depends on a joint value."""


class UrdfFrameError(GloveboxError):
    """A URDF whose joints cannot be read, or joint values that do not cover the moving joints."""


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint: ``kind`` (revolute, continuous, prismatic, fixed), the ``parent`` and ``child`` links,
    the origin (``xyz`` metres, ``rpy`` radians), the unit ``axis`` in the child frame, and the joint it
    mimics (``mimic`` "" for none) with ``multiplier`` and ``offset``."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    mimic: str = ""
    multiplier: float = 1.0
    offset: float = 0.0

    @property
    def moving(self) -> bool:
        """True when its transform depends on a joint value."""
        return self.kind in MOVING_TYPES


@dataclass(frozen=True)
class FrameTransform:
    """Frame ``child`` in frame ``parent``: p_parent = R p_child + t with ``pose`` = (t, R as a quaternion)."""

    parent: str
    child: str
    pose: Pose


def _floats(text: str | None, default: tuple[float, float, float], what: str) -> tuple[float, float, float]:
    if text is None:
        return default
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError as exc:
        raise UrdfFrameError(f"{what}: {text!r} is not three numbers") from exc
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise UrdfFrameError(f"{what}: {text!r} is not three finite numbers")
    return values[0], values[1], values[2]


def read_urdf_joints(urdf_text: str) -> list[UrdfJoint]:
    """The joints of a URDF document in file order. Raises UrdfFrameError for text that is not a URDF
    ``<robot>``, a joint without parent or child, a bad origin or axis, or an unknown joint type."""
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise UrdfFrameError(f"the URDF is not XML: {exc}") from exc
    if root.tag != "robot":
        raise UrdfFrameError(f"the URDF's root element is <{root.tag}>, not <robot>")
    joints = []
    for element in root.findall("joint"):
        name = element.get("name", "")
        kind = element.get("type", "")
        if kind not in (*MOVING_TYPES, "fixed"):
            raise UrdfFrameError(f"joint {name!r}: type {kind!r} is not revolute, continuous, prismatic or fixed")
        parent, child = element.find("parent"), element.find("child")
        if parent is None or child is None or not parent.get("link") or not child.get("link"):
            raise UrdfFrameError(f"joint {name!r} needs <parent link=…> and <child link=…>")
        origin = element.find("origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0), f"joint {name!r} origin xyz")
        rpy = _floats(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0), f"joint {name!r} origin rpy")
        axis_element = element.find("axis")
        axis = _floats(axis_element.get("xyz") if axis_element is not None else None, (1.0, 0.0, 0.0),
                       f"joint {name!r} axis")
        norm = math.sqrt(sum(a * a for a in axis))
        if kind in MOVING_TYPES and norm < 1e-9:
            raise UrdfFrameError(f"joint {name!r}: axis {axis} has zero length")
        if norm > 0:
            axis = (axis[0] / norm, axis[1] / norm, axis[2] / norm)
        mimic = element.find("mimic")
        joints.append(UrdfJoint(
            name=name, kind=kind, parent=parent.get("link", ""), child=child.get("link", ""), xyz=xyz, rpy=rpy,
            axis=axis, mimic=mimic.get("joint", "") if mimic is not None else "",
            multiplier=float(mimic.get("multiplier", 1.0)) if mimic is not None else 1.0,
            offset=float(mimic.get("offset", 0.0)) if mimic is not None else 0.0))
    return joints


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) · Ry(pitch) · Rx(roll), the URDF convention (rotations about the fixed parent axes)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw),
                              math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def rotation_about_axis(axis: tuple[float, float, float], angle_rad: float) -> np.ndarray:
    """Rodrigues: R = I + sin θ K + (1 − cos θ) K², K the cross-product matrix of the unit ``axis``."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1.0 - math.cos(angle_rad)) * (k @ k)


def joint_transform(joint: UrdfJoint, value: float = 0.0) -> FrameTransform:
    """The child link in the parent link with the joint at ``value`` (radians or metres; ignored if fixed)."""
    rotation = rotation_from_rpy(*joint.rpy)
    translation = np.asarray(joint.xyz, dtype=float)
    if joint.kind in ("revolute", "continuous"):
        rotation = rotation @ rotation_about_axis(joint.axis, value)
    elif joint.kind == "prismatic":
        translation = translation + rotation @ (np.asarray(joint.axis) * value)
    t = (float(translation[0]), float(translation[1]), float(translation[2]))
    return FrameTransform(parent=joint.parent, child=joint.child,
                          pose=Pose(position=t, orientation=quaternion_from_rotation(rotation)))


def fixed_transforms(joints: list[UrdfJoint]) -> list[FrameTransform]:
    """The transforms of the fixed joints (what ``/tf_static`` carries), in file order."""
    return [joint_transform(j) for j in joints if not j.moving]


def moving_transforms(joints: list[UrdfJoint], positions: Mapping[str, float]) -> list[FrameTransform]:
    """The transforms of the moving joints at ``positions`` (joint name → value), in file order (what ``/tf``
    carries). A mimic joint follows its leader. Raises UrdfFrameError naming the moving joints without a
    value, or a value that is not finite."""
    by_name = {j.name: j for j in joints}
    values: dict[str, float] = {}
    missing = []
    for j in joints:
        if not j.moving:
            continue
        if j.mimic:
            leader = by_name.get(j.mimic)
            if leader is None or leader.name not in positions:
                missing.append(j.mimic)
                continue
            values[j.name] = j.multiplier * float(positions[leader.name]) + j.offset
        elif j.name in positions:
            values[j.name] = float(positions[j.name])
        else:
            missing.append(j.name)
    if missing:
        raise UrdfFrameError(f"no value for the moving joints {sorted(set(missing))}")
    bad = [n for n, v in values.items() if not math.isfinite(v)]
    if bad:
        raise UrdfFrameError(f"joint values of {bad} are not finite")
    return [joint_transform(j, values[j.name]) for j in joints if j.moving]
