"""What only a simulated robot knows, as the robot node publishes it on port ``sim_truth`` (msgs.robot.SimTruth,
docs/robots.md): every object's base-centre pose, and for the held object its contacts and its slip in the hand.

A source is simulated when it has ``objects`` (name → Pose: robots/simulated_arm.SimulatedArm,
robots/physics/physics_arm.PhysicsArm); contacts and slip come from sources that have ``contacts(name)`` and
``slip_m()`` (the physics arm); a kinematic arm carries its object rigidly (no slip, no contacts to report).
"""

from __future__ import annotations

from msgs.header import Header
from msgs.pick_outcome import PickContact
from msgs.robot import ObjectPose, SimTruth


def has_truth(source) -> bool:
    """Whether ``source`` (a robots.robot_source.RobotSource) is a simulator that knows the objects' poses."""
    return hasattr(source, "objects")


def sim_truth(source, header: Header | None = None) -> SimTruth:
    """The ``SimTruth`` of ``source`` now (objects sorted by name, so the same world gives the same message)."""
    objects = source.objects
    held = getattr(source, "held", "") or ""
    contacts: list[PickContact] = []
    slip = 0.0
    if held and held in objects:
        if hasattr(source, "contacts"):
            contacts = [PickContact(body=c.body, normal_force_n=float(c.normal_force_n)) for c in source.contacts(held)]
        if hasattr(source, "slip_m"):
            slip = float(source.slip_m())
    return SimTruth(header=header or Header(), objects=[ObjectPose(name=n, pose=objects[n]) for n in sorted(objects)],
                    held=held, contacts=contacts, slip_m=slip)


FLOOR_REST_M = 0.01
"""An object rests on the floor when its base centre is at most this high (metres)..."""
UPRIGHT_DEG = 10.0
"""...and its axis is at most this far from vertical (degrees)."""


def floor_placements(truth: SimTruth) -> dict[str, tuple[float, float, float] | None]:
    """Per object of ``truth``: where it stands on the floor, (x m, y m, yaw deg), or None when it does not stand
    there (held, in the air, tipped over) — what a camera that renders objects standing on the floor can show
    (perception/camera_sources/sim_camera.py). Yaw about z from the rotation: atan2(R[1,0], R[0,0]); tilt:
    acos(R[2,2])."""
    import math

    from robots.geometry import rotation_from_quaternion

    out: dict[str, tuple[float, float, float] | None] = {}
    for o in truth.objects:
        rot = rotation_from_quaternion(o.pose.orientation)
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(rot[2, 2])))))
        resting = o.name != truth.held and abs(float(o.pose.position[2])) <= FLOOR_REST_M and tilt <= UPRIGHT_DEG
        out[o.name] = ((float(o.pose.position[0]), float(o.pose.position[1]),
                        math.degrees(math.atan2(float(rot[1, 0]), float(rot[0, 0])))) if resting else None)
    return out
