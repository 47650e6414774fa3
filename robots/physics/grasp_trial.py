"""One grasp in isolation in the physics world, for testing the world, the hand and the materials (friction, mass,
the stall pattern of a wrong size) without the motion planner: the arm starts at ``q_approach``, not at home. No
pick number comes from it: ``glovebox bench pick`` and ``glovebox pick --local --physics`` run the product's pick
(planner/motion/pick_run.py: the whole planned trajectory on robots/physics/physics_arm.PhysicsArm, judge_pick).

Sequence (simulated seconds): the objects settle (``SETTLE_S``) with the arm at ``q_approach``, hand open; the arm
follows the timed joint waypoints to the grasp (default: the TCP's straight line to ``q_eef``, IK-tracked); the hand
closes in the world's mode until every closing finger stalls or closes fully (robots/physics/hand_control.py); the
stall pattern is checked against the one predicted for the planned object (robots/physics/stall_pattern.py) and a
mismatch aborts (the hand opens, the arm backs off); otherwise the arm lifts ``lift_m`` straight up and holds
still ``hold_s``. ``held`` when the object rose at least ``LIFTED_FRACTION`` of the lift, is touched by two fingers
after the hold and slipped at most ``SLIP_HELD_M`` in the hand during it; else ``reason`` says what happened, with
the grip's friction capacity μ·ΣN against the weight m·g when it did not rise.
"""

from __future__ import annotations

import math
import time

import msgspec
import mujoco
import numpy as np

from msgs.errors import GloveboxError
from msgs.grasp import GraspPlan
from robots.physics.hand_control import CLOSE_TIMEOUT_S, FingerState
from robots.physics.joint_path import JointWaypoints, approach_path, lift_path, smooth_move
from robots.physics.mjcf_world import PhysicsWorld
from robots.physics.physics_robot import SETTLE_S, PhysicsRobot
from robots.physics.robotiq_hand import ROBOTIQ_POSITION_MAX
from robots.physics.stall_pattern import StallCheck, StallPattern, check_stall_pattern

LIFTED_FRACTION = 0.8
SLIP_HELD_M = 0.02
ABORT_OPEN_S = 1.0


class ContactReport(msgspec.Struct, frozen=True, kw_only=True):
    """A contact of the target at the end of the trial: the other body and the normal force (N)."""

    body: str
    normal_force_n: float


class GraspTrialSpec(msgspec.Struct, frozen=True, kw_only=True):
    """What to try: grasp ``target`` (a body of the world) with the arm at ``q_approach`` → ``q_eef`` (rad) and
    the world's gripper mode. ``to_grasp``/``lift``: timed waypoints (default: the TCP's straight lines, IK-tracked);
    ``expected``: the stall pattern predicted for the planned object (None: no abort check)."""

    target: str
    q_approach: list[float]
    q_eef: list[float]
    to_grasp: JointWaypoints | None = None
    lift: JointWaypoints | None = None
    lift_m: float = 0.10
    hold_s: float = 2.0
    expected: StallPattern | None = None


class GraspOutcome(msgspec.Struct, frozen=True, kw_only=True):
    """The trial's result. Lengths in metres, forces in newtons, times in seconds.

    - ``lift_height_m``: how far the object's centre of mass rose; ``slip_m``: how far it moved in the hand's
      frame during the hold;
    - ``fingers``: per finger what the Robotiq reports; ``grip_normal_force_n``: Σ of the finger contacts'
      normal forces on the object after closing, ``friction_capacity_n`` = μ · that, ``weight_n`` = m · g;
    - ``neighbours_displaced_m``: the largest displacement of any other object;
    - ``aborted``: the stall-pattern check stopped the pick (``stall_check`` says why);
    - ``object_position_m``: the object's base centre at the end; ``real_time_factor``: simulated / wall time.
    """

    held: bool
    reason: str
    aborted: bool = False
    lift_height_m: float = 0.0
    slip_m: float = 0.0
    fingers: list[FingerState] = []
    grip_normal_force_n: float = 0.0
    friction_capacity_n: float = 0.0
    weight_n: float = 0.0
    neighbours_displaced_m: float = 0.0
    contacts: list[ContactReport] = []
    stall_check: StallCheck | None = None
    object_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    real_time_factor: float = 0.0


def spec_from_plan(plan: GraspPlan, target: str, expected: StallPattern | None = None, **kw) -> GraspTrialSpec:
    """A trial of the planner's answer ``plan`` on the world body ``target``."""
    if not plan.success or plan.q_eef is None or plan.q_approach is None:
        raise GloveboxError(f"no grasp to try: the plan failed ({plan.reason})")
    return GraspTrialSpec(target=target, q_approach=list(plan.q_approach), q_eef=list(plan.q_eef),
                          expected=expected, **kw)


def _body_name(model, b: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or str(b)


def _target_contacts(world: PhysicsWorld, body: int) -> tuple[list[ContactReport], float]:
    """The target's contacts (other body, normal force) and Σ normal force of those with finger bodies."""
    m, d = world.model, world.data
    force = np.zeros(6)
    per_body: dict[int, float] = {}
    for i in range(d.ncon):
        c = d.contact[i]
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        if body not in (b1, b2):
            continue
        other = b2 if b1 == body else b1
        mujoco.mj_contactForce(m, d, i, force)
        per_body[other] = per_body.get(other, 0.0) + abs(float(force[0]))
    reports = [ContactReport(body=_body_name(m, b), normal_force_n=round(f, 6)) for b, f in sorted(per_body.items())]
    finger_n = sum(f for b, f in per_body.items() if b in world.finger_bodies)
    return reports, finger_n


def _fingers_touching(world: PhysicsWorld, body: int) -> set[str]:
    m, d = world.model, world.data
    out = set()
    for i in range(d.ncon):
        c = d.contact[i]
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        if body in (b1, b2):
            other = b2 if b1 == body else b1
            if other in world.finger_bodies:
                out.add(world.finger_bodies[other])
    return out


def run_grasp_trial(world: PhysicsWorld, spec: GraspTrialSpec) -> GraspOutcome:
    """Run ``spec`` in ``world`` from its initial state (the world is reset first) and report the outcome."""
    if spec.target not in world.object_body:
        raise GloveboxError(f"grasp trial: no object {spec.target!r} in the world; it has {list(world.object_body)}")
    if not (math.isfinite(spec.lift_m) and 0 <= spec.lift_m <= 0.3 and math.isfinite(spec.hold_s)
            and 0 <= spec.hold_s <= 30):
        raise GloveboxError("grasp trial: lift_m must be in [0, 0.3] m and hold_s in [0, 30] s")
    q_app, q_eef = np.asarray(spec.q_approach, dtype=float), np.asarray(spec.q_eef, dtype=float)
    JointWaypoints(t_s=[0.0, 1.0], q=[q_app.tolist(), q_eef.tolist()]).validate("grasp trial q_approach/q_eef")
    wall0 = time.perf_counter()
    try:  # both lines first: a pick whose lift the arm cannot follow is refused before anything moves
        to_grasp = spec.to_grasp or approach_path(q_app, q_eef)
        lift = spec.lift or lift_path(q_eef, spec.lift_m)
    except GloveboxError as exc:
        return GraspOutcome(held=False, reason=f"no path: {exc}")
    to_grasp.validate("grasp trial to_grasp")
    lift.validate("grasp trial lift")
    m, d = world.model, world.data
    mujoco.mj_resetData(m, d)
    world.set_arm(q_app)
    body = world.object_body[spec.target]
    r = PhysicsRobot(world)
    sim = r.run(SETTLE_S)
    start_positions = {name: world.object_position(name) for name in world.object_body}
    z0 = float(d.xipos[body][2])  # centre of mass: a hanging, tilted object rises as it does

    r.follow(to_grasp)
    sim += r.run(to_grasp.duration_s + 0.2)

    r.close_gripper()
    sim += r.run(CLOSE_TIMEOUT_S, until=r.hand.settled)
    sim += r.run(0.2)  # let the grip force build up on every finger
    fingers = r.gripper_state()
    contacts, grip_n = _target_contacts(world, body)
    mu = float(m.geom_friction[m.body_geomadr[body]][0])
    weight = float(m.body_mass[body]) * float(-m.opt.gravity[2])
    capacity = mu * grip_n

    def finish(held: bool, reason: str, **kw) -> GraspOutcome:
        end_contacts, _ = _target_contacts(world, body)
        displaced = [float(np.linalg.norm(world.object_position(n) - p)) for n, p in start_positions.items()
                     if n != spec.target]
        wall = time.perf_counter() - wall0
        return GraspOutcome(held=held, reason=reason, fingers=fingers, grip_normal_force_n=round(grip_n, 6),
                            friction_capacity_n=round(capacity, 6), weight_n=round(weight, 6),
                            neighbours_displaced_m=max(displaced, default=0.0), contacts=end_contacts,
                            object_position_m=tuple(world.object_position(spec.target).tolist()),
                            sim_time_s=sim, wall_time_s=wall, real_time_factor=sim / wall if wall > 0 else 0.0, **kw)

    check = check_stall_pattern(spec.expected, fingers) if spec.expected is not None else None
    if check is not None and not check.ok:
        r.open_gripper()
        sim += r.run(ABORT_OPEN_S)
        r.follow(smooth_move(world.arm_q(), q_app, to_grasp.duration_s))
        sim += r.run(to_grasp.duration_s + 0.2)
        return finish(False, f"aborted: the stall pattern does not match the planned object: {check.detail}; "
                             "the hand opened and backed off", aborted=True, stall_check=check)

    r.follow(lift)
    sim += r.run(lift.duration_s + 0.2)
    rise = float(d.xipos[body][2]) - z0
    p_tcp, rot = world.tcp_pose()
    in_hand0 = rot.T @ (d.xipos[body] - p_tcp)
    sim += r.run(spec.hold_s)
    p_tcp, rot = world.tcp_pose()
    in_hand1 = rot.T @ (d.xipos[body] - p_tcp)
    slip = float(np.linalg.norm(in_hand1 - in_hand0))
    rise_end = float(d.xipos[body][2]) - z0
    touching = _fingers_touching(world, body)
    kw = dict(lift_height_m=rise_end, slip_m=slip, stall_check=check)
    detected = [f.finger.upper() for f in fingers if f.object_detected]
    if not detected:
        where = ", ".join(f"{f.finger.upper()} {f.position}" for f in fingers)
        if all(f.position >= ROBOTIQ_POSITION_MAX - 3 for f in fingers if f.finger in r.hand.fingers):
            return finish(False, f"no object detected: every finger closed fully, the hand missed the object "
                                 f"({where})", **kw)
        return finish(False, f"no object detected: no finger stalled on the object within {CLOSE_TIMEOUT_S:.0f} s "
                             f"({where})", **kw)
    if rise < LIFTED_FRACTION * spec.lift_m:
        return finish(False, f"not lifted: the object rose {rise:.3f} m of {spec.lift_m:.3f} m; the grip's friction "
                             f"capacity μ·ΣN = {mu:.2f} × {grip_n:.1f} N = {capacity:.1f} N against its weight "
                             f"m·g = {weight:.1f} N", **kw)
    if rise_end < LIFTED_FRACTION * spec.lift_m or len(touching) < 2:
        return finish(False, f"dropped during the {spec.hold_s:.1f} s hold: the object is {rise_end:.3f} m above "
                             f"its start, touched by {len(touching)} finger(s)", **kw)
    if slip > SLIP_HELD_M:
        return finish(False, f"slipped {slip * 1000:.0f} mm in the hand during the {spec.hold_s:.1f} s hold "
                             f"(more than {SLIP_HELD_M * 1000:.0f} mm)", **kw)
    return finish(True, f"held: lifted {rise_end:.3f} m, slip {slip * 1000:.1f} mm in {spec.hold_s:.1f} s, "
                        f"object detected on {', '.join(detected)}", **kw)
