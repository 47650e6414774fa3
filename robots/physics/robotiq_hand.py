"""The Robotiq 3-Finger Adaptive Gripper as the underactuated hand it is, in MJCF.

Each finger (A, B, C) has three phalanges on three hinges (proximal j1, medial j2, distal j3) and ONE drive: a
fixed tendon whose length is ``L = j1 + C2·j2 + C3·j3`` (radians), pulled by a force-limited position servo.
The medial and distal hinges carry preloaded springs that hold them straight, so in free motion the finger
closes as one piece about j1; when the proximal phalanx is blocked the tendon tension rises past the spring
preload and j2, j3 flex: the distal phalanges wrap the object (the Robotiq's passive linkage, modelled as a
tendon as in underactuated-hand practice; public models such as robosuite's ``robotiq_gripper_s.xml`` couple
the phalanges rigidly with equality constraints instead, which cannot wrap). The servo's force limit is the
Robotiq's current limit: when a finger cannot progress at that force it stops, and stopping before full
closure is its "object detected" (the Robotiq manual's gFLT/gDTx status).

The scissor axis of B and C sets the mode (gripper.py's placements): basic, wide, pinch spread B and C along
the palm's y; scissor turns B and C to close across y towards each other with A left open. The Robotiq opens
its fingers to change mode, so a world is built for one mode (a mode change is a new world).

Frames (``gripper_palm``, as robots/README.md): +x approach (along the open fingers), +z from A towards B and
C, +y = z × x. Open fingers are straight and fill gripper.py's finger boxes (0.12 × 0.03 × 0.025 m from the
palm's front face at x = 0.0525 m), so the physics hand is where the planner's collision model says it is.

Numbers from the Robotiq datasheet and manual are in docs/robotiq_3f.md.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from robots.gripper import (
    FINGER_LENGTH_M,
    FINGER_THICKNESS_M,
    FINGER_WIDTH_M,
    GRIPPER_MODES,
    PALM_FACE_X_M,
    finger_boxes,
)

FINGERS = ("a", "b", "c")

GRIP_FORCE_MAX_N = 60.0
"""Robotiq 3F force setting at 0xFF (manual, register rFRA: 15 N minimum, 60 N maximum)."""
GRIP_FORCE_MIN_N = 15.0
CLOSING_SPEED_MAX_M_S = 0.110
"""Datasheet closing speed range 22–110 mm/s (fingertip)."""
CLOSING_SPEED_MIN_M_S = 0.022

PHALANX_LENGTHS_M = (0.050, 0.035, 0.035)
"""Proximal, medial, distal: together FINGER_LENGTH_M, so the open finger fills its collision box."""
assert abs(sum(PHALANX_LENGTHS_M) - FINGER_LENGTH_M) < 1e-12
JOINT_RANGES_RAD = ((0.0, 1.22), (0.0, 1.57), (0.0, 1.05))
"""Proximal 0–70°, medial 0–90°, distal 0–60° of flexion."""
WRAP_TENDON_COEF = (1.0, 0.6, 0.4)
"""Tendon length L = Σ c_i · j_i in basic, wide and scissor mode: the drive's torque on j2 and j3 relative to j1
(the linkage's transmission). A blocked proximal phalanx lets the medial and distal ones wrap the object."""
PINCH_TENDON_COEF = (1.0, 0.45, 0.25)
"""The transmission in pinch mode, the fingertip grip (thesis §5.1.1: pinch mode "pinches the fingertips of all
fingers together in a precision grasp type"). A load F on the fingertip, 0.12 m from the knuckle, 0.07 m from the
medial hinge and 0.035 m from the distal one, balances the drive's tension T at the knuckle: T = 0.12 F. The medial
hinge then gets c₂ · 0.12 F of drive against 0.07 F of load, and the distal one c₃ · 0.12 F against 0.035 F. With
c₂ < 7/12 and c₃ < 3.5/12 the load wins, so a fingertip contact presses both phalanges against their straight
stops and the tip stays where it touched. With the wrap coefficients (0.6 > 7/12, 0.4 > 3.5/12) the distal phalanx
curls under the load and the tip slides: over a bowl's lip, or off a box's edge (docs/robotiq_3f.md)."""


def tendon_coef(mode: str) -> tuple[float, float, float]:
    """The drive tendon's coefficients (c₁, c₂, c₃) of the fingers in gripper ``mode``."""
    return PINCH_TENDON_COEF if mode == "pinch" else WRAP_TENDON_COEF


def tendon_full_rad(mode: str) -> float:
    """Tendon length at full closure in ``mode``: every phalanx at its flexion stop (rad)."""
    return sum(c * hi for c, (_, hi) in zip(tendon_coef(mode), JOINT_RANGES_RAD, strict=True))


SPRING_STIFFNESS_NM_RAD = 0.3
SPRING_PRELOAD_RAD = 0.8
"""The medial/distal springs' rest angle is −0.8 rad behind their 0 stop: a preload of 0.24 N·m holds them
straight until the proximal phalanx is blocked."""
GRIP_LEVER_M = 0.06
"""Distance from the knuckle at which the drive's torque limit equals the grip force (mid-finger contact):
torque limit = GRIP_FORCE_MAX_N × GRIP_LEVER_M."""
DRIVE_TORQUE_MAX_NM = GRIP_FORCE_MAX_N * GRIP_LEVER_M
DRIVE_KP = DRIVE_TORQUE_MAX_NM / 0.05
"""The servo saturates at 0.05 rad of tendon lag: a blocked finger pushes with the full force at once."""
BRAKE_TORQUE_MAX_NM = 2.0 * DRIVE_TORQUE_MAX_NM
"""The Robotiq's fingers are driven through worm gears, which the object cannot backdrive: a finger that has closed
resists being pushed open with its drive's torque plus this much (the gear's holding strength; not in the
datasheet, an assumption: twice the drive, so the two fingers B and C of a pinch cannot push A open)."""
BRAKE_KP = 10 * DRIVE_KP


def closing_rate_rad_s(mode: str) -> float:
    """Tendon target rate in ``mode`` (rad/s): the fingertip moves at the maximum closing speed while the finger
    turns as one piece."""
    return CLOSING_SPEED_MAX_M_S / FINGER_LENGTH_M * (tendon_full_rad(mode) / JOINT_RANGES_RAD[0][1])


FINGER_MASS_KG = (0.09, 0.05, 0.03)
ROBOTIQ_POSITION_MAX = 255
"""The Robotiq reports finger positions as 0 (open) … 255 (closed)."""


def finger_layout(mode: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per finger: (knuckle position (3,) in the palm frame, closing direction (3,) unit) in ``mode``; from
    robots/gripper.py's finger boxes so both models agree. Scissor leaves A open (closing direction 0)."""
    boxes = {b.name[-1]: b for b in finger_boxes(mode)}
    out = {}
    for f in FINGERS:
        cx, cy, cz = boxes[f].center
        knuckle = np.array([PALM_FACE_X_M, cy, cz])
        if mode == "scissor" and f in "bc":
            closing = np.array([0.0, -math.copysign(1.0, cy), 0.0])  # B and C towards each other across y
        elif mode == "scissor":
            closing = np.zeros(3)
        else:
            closing = np.array([0.0, 0.0, -math.copysign(1.0, cz)])  # A towards +z, B and C towards −z
        out[f] = (knuckle, closing)
    return out


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def add_hand(palm: ET.Element, tendon: ET.Element, actuator: ET.Element, mode: str, geom_class: str) -> None:
    """Add the three fingers under the ``palm`` body (MJCF element), their drive tendons under ``tendon`` and
    the drives under ``actuator``. Names: ``finger_<f>_<1|2|3>`` bodies and joints, ``finger_<f>_drive``
    tendon and actuator. Geoms use default class ``geom_class``."""
    if mode not in GRIPPER_MODES:
        raise ValueError(f"unknown gripper mode {mode!r}; expected one of {', '.join(GRIPPER_MODES)}")
    x_axis = np.array([1.0, 0.0, 0.0])
    for f, (knuckle, closing) in finger_layout(mode).items():
        active = bool(np.any(closing))
        # hinge axis a = x × closing: a positive angle turns the finger's +x towards its closing direction
        axis = np.cross(x_axis, closing) if active else np.array([0.0, 1.0, 0.0])
        # box half sizes: along the finger, across it (the hinge axis), and in the closing direction
        across, depth = FINGER_WIDTH_M / 2, FINGER_THICKNESS_M / 2
        half = [0.0, across, depth] if abs(axis[1]) > 0.5 else [0.0, depth, across]
        parent, pos = palm, knuckle
        for i, (length, (lo, hi), mass) in enumerate(zip(PHALANX_LENGTHS_M, JOINT_RANGES_RAD, FINGER_MASS_KG,
                                                         strict=True), start=1):
            body = ET.SubElement(parent, "body", name=f"finger_{f}_{i}", pos=_fmt(pos), gravcomp="1")
            j = ET.SubElement(body, "joint", name=f"finger_{f}_{i}", type="hinge", axis=_fmt(axis),
                              range=f"{lo} {hi}", damping="0.02", armature="0.001")
            if i > 1:
                j.set("stiffness", str(SPRING_STIFFNESS_NM_RAD))
                j.set("springref", str(-SPRING_PRELOAD_RAD))
            half[0] = length / 2
            ET.SubElement(body, "geom", name=f"finger_{f}_{i}", type="box", size=_fmt(half),
                          pos=_fmt([length / 2, 0, 0]), mass=str(mass), **{"class": geom_class})
            parent, pos = body, np.array([length, 0.0, 0.0])
        t = ET.SubElement(tendon, "fixed", name=f"finger_{f}_drive")
        for i, c in enumerate(tendon_coef(mode), start=1):
            ET.SubElement(t, "joint", joint=f"finger_{f}_{i}", coef=str(c))
        ET.SubElement(actuator, "position", name=f"finger_{f}_drive", tendon=f"finger_{f}_drive",
                      kp=f"{DRIVE_KP:.6g}", kv="0.05", ctrlrange=f"0 {tendon_full_rad(mode):.6g}",
                      forcerange=f"{-DRIVE_TORQUE_MAX_NM:.6g} {DRIVE_TORQUE_MAX_NM:.6g}")
        # the worm gear: pushes only in the closing direction, only when the finger is pushed back open past the
        # ratchet target hand_control.py sets (its length while closing), up to BRAKE_TORQUE_MAX_NM
        ET.SubElement(actuator, "position", name=f"finger_{f}_brake", tendon=f"finger_{f}_drive",
                      kp=f"{BRAKE_KP:.6g}", kv="0.05", ctrlrange=f"0 {tendon_full_rad(mode):.6g}",
                      forcerange=f"0 {BRAKE_TORQUE_MAX_NM:.6g}")


def active_fingers(mode: str) -> tuple[str, ...]:
    """The fingers that close in ``mode`` (A stays open in scissor)."""
    return ("b", "c") if mode == "scissor" else FINGERS


def robotiq_position(tendon_rad: float, mode: str) -> int:
    """The Robotiq's 0–255 finger position of a drive tendon length (radians) in ``mode``."""
    return int(round(ROBOTIQ_POSITION_MAX * min(max(tendon_rad / tendon_full_rad(mode), 0.0), 1.0)))
