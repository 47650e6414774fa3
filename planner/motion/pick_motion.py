"""A pick's whole motion, from the robot's state and a grasp plan: transit → approach → close → lift → retreat,
timed, sampled and re-checked — or a refusal with its reason.

Reasons (``PICK_REASONS``): ``no_path`` (the detail says what blocks: a colliding start or approach
configuration, the search's budget spent with the straight line blocked by a named pair, a Cartesian line that
hits something or leaves its branch; the retreat alone is cut short where it cannot go on, since the object is
already up and clear, and ``detail`` says so), ``trajectory_limits`` (cannot be timed within the limits, or the re-check
found a limit broken), ``invalid`` (the plan is not a successful one, a bad state or scene), ``holding`` (the
gripper already holds something).

The scene: ``pick_scene`` turns a plan's detected object (catalog resolved, as the grasp planner did) and the
scene's other objects into the motion's obstacles and target. Deterministic: same state, plan, scene and options,
same trajectory (``elapsed`` timings aside).
"""

from __future__ import annotations

import time

import msgspec
import numpy as np

from msgs.errors import GloveboxError
from msgs.grasp import GraspPlan
from msgs.header import Header
from msgs.objects import Obstacle
from msgs.robot import JointTrajectory
from planner.motion.cartesian import ARRIVAL_TOLERANCE_RAD, CartesianLineError, follow_line, sample_segment
from planner.motion.collision import MotionScene
from planner.motion.time_parameterisation import (
    MotionLimits,
    TrajectoryLimitsError,
    load_limits,
    sample_hold,
    sample_line,
)
from planner.motion.trajectory import build_trajectory
from planner.motion.trajectory_check import check_trajectory
from planner.motion.transit import TransitOptions, TransitPath, plan_transit
from robots.catalog import Catalog
from robots.collision_model import CollisionWorld, InvalidObstacleError
from robots.gripper import GRIPPER_MODES
from robots.ik_solver import IKSolver
from robots.robot_model import fk_frame
from robots.robot_state import RobotState

PICK_REASONS = ("ok", "no_path", "trajectory_limits", "invalid", "holding")
SENDER = "motion"


class PickOptions(msgspec.Struct, frozen=True, kw_only=True):
    """``lift_m``: how far the TCP rises straight up after closing (metres); ``retreat_m``: how far it then backs
    along the approach line (None: the approach's own length); ``transit``: the transit planner's options."""

    lift_m: float = 0.10
    retreat_m: float | None = None
    transit: TransitOptions = TransitOptions()


class PickMotion(msgspec.Struct, kw_only=True):
    """``ok`` with ``trajectory``, or ``reason`` (one of PICK_REASONS) and ``detail``. ``transit``: the transit
    planner's answer; ``timing_ms``: transit, cartesian, time_parameterisation, check, total."""

    ok: bool
    reason: str = "ok"
    detail: str = ""
    trajectory: JointTrajectory | None = None
    transit: TransitPath | None = None
    timing_ms: dict[str, float] = {}


def pick_scene(plan: GraspPlan, obstacles: list[Obstacle] | tuple[Obstacle, ...] = (),
               catalog: Catalog | None = None) -> tuple[list[Obstacle], Obstacle | None, list[Obstacle]]:
    """(obstacles, target, target_parts) of the motion for ``plan``: the scene's other objects, the grasped object
    as a collision primitive (resolved as the grasp planner does; None when the plan carries no detected object) and
    its own other parts (carried with it once grasped). Raises GloveboxError when the object cannot be resolved."""
    from planner.grasp_object import ObjectRefused, resolve_object  # the planner's own resolution of the object

    if plan.detected is None:
        return list(obstacles), None, []
    try:
        obj = resolve_object(plan.detected, catalog)
    except ObjectRefused as exc:
        raise GloveboxError(f"the plan's object cannot be resolved: {exc}") from exc
    return list(obstacles), obj.obstacle(), list(obj.other_parts)


class PickMotionPlanner:
    """Plans pick motions; build once (IK kernel, collision models), call ``plan`` per pick. Not thread-safe (a node
    serialises calls)."""

    def __init__(self, world: CollisionWorld | None = None, solver: IKSolver | None = None,
                 limits: MotionLimits | None = None):
        self.world = world or CollisionWorld()
        self.solver = solver or IKSolver()
        self.limits = limits or load_limits()

    def scene(self, mode: str, obstacles, target, target_parts=()) -> MotionScene:
        return MotionScene(self.world, mode, obstacles, target, target_parts)

    def plan(self, state: RobotState, plan: GraspPlan, obstacles: list[Obstacle] | tuple[Obstacle, ...] = (),
             target: Obstacle | None = None, target_parts: list[Obstacle] | tuple[Obstacle, ...] = (),
             options: PickOptions = PickOptions()) -> PickMotion:
        """The pick trajectory from ``state`` for ``plan`` among ``obstacles``, grasping ``target`` with its other
        ``target_parts`` (see ``pick_scene``); never raises for bad input."""
        t0 = time.perf_counter()
        timing: dict[str, float] = {}

        def fail(reason: str, detail: str, **fields) -> PickMotion:
            timing["total"] = (time.perf_counter() - t0) * 1e3
            return PickMotion(ok=False, reason=reason, detail=detail, timing_ms=timing, **fields)

        if not plan.success or plan.q_approach is None or plan.q_eef is None or plan.eef is None:
            return fail("invalid", f"not a successful grasp plan: {plan.reason}")
        if plan.mode not in GRIPPER_MODES:
            return fail("invalid", f"unknown gripper mode {plan.mode!r}")
        if state.held:
            return fail("holding", f"the gripper already holds {state.held}")
        if not (np.isfinite(options.lift_m) and 0 <= options.lift_m <= 0.5):
            return fail("invalid", f"lift must be in [0, 0.5] m, got {options.lift_m}")
        try:
            scene = self.scene(plan.mode, obstacles, target, target_parts)
        except (InvalidObstacleError, ValueError) as exc:
            return fail("invalid", f"bad scene: {exc}")
        q_approach, q_eef = np.array(plan.q_approach, dtype=float), np.array(plan.q_eef, dtype=float)

        t = time.perf_counter()
        transit = plan_transit(scene, np.array(state.q), q_approach, options.transit, self.solver)
        timing["transit"] = (time.perf_counter() - t) * 1e3
        if not transit.ok:
            return fail(transit.reason, f"no path to the approach pose: {transit.detail}", transit=transit)

        t = time.perf_counter()
        p_approach = fk_frame(q_approach).translation
        approach_vector = np.asarray(plan.eef.position, dtype=float) - p_approach
        approach = follow_line(self.solver, scene, "approach", q_approach, approach_vector)
        if not approach.ok:
            return fail(approach.reason, approach.detail, transit=transit)
        q_line = np.array(approach.q)
        arrival = float(np.abs(q_line[-1] - q_eef).max())
        if arrival > ARRIVAL_TOLERANCE_RAD:
            return fail("no_path", f"the approach line arrives {arrival:.4f} rad from the plan's grasp joints (another "
                                   "branch)", transit=transit)
        q_line[-1] = q_eef
        scene.grasped_at(q_eef)
        if not scene.is_free(q_eef, "close"):
            return fail("no_path", f"close: {scene.first_collision(q_eef, 'close')}", transit=transit)
        lift = follow_line(self.solver, scene, "lift", q_eef, np.array([0.0, 0.0, options.lift_m]))
        if not lift.ok:
            return fail(lift.reason, lift.detail, transit=transit)
        length = float(np.linalg.norm(approach_vector))
        retreat_m = length if options.retreat_m is None else options.retreat_m
        back = -approach_vector / length * retreat_m if length > 0 else np.zeros(3)
        retreat = follow_line(self.solver, scene, "retreat", lift.q[-1], back)
        notes = ""
        if not retreat.ok:
            # the object is up and clear; the retreat goes as far as the arm can (a joint limit, the reach)
            done = float(np.linalg.norm(fk_frame(retreat.q[-1]).translation - fk_frame(retreat.q[0]).translation))
            notes = f"; retreat cut short at {done:.3f} m of {retreat_m:.3f} m ({retreat.detail})"
        timing["cartesian"] = (time.perf_counter() - t) * 1e3

        t = time.perf_counter()
        limits = self.limits
        path = np.array(transit.path)
        approach = msgspec.structs.replace(approach, q=q_line.tolist())
        try:
            parts = [("transit", sample_line(a, b, limits)) for a, b in zip(path[:-1], path[1:], strict=True)]
            parts += [("approach", sample_segment(self.solver, approach, limits)),
                      ("close", sample_hold(q_eef, limits.gripper_close_s, limits)),
                      ("lift", sample_segment(self.solver, lift, limits)),
                      ("retreat", sample_segment(self.solver, retreat, limits))]
        except TrajectoryLimitsError as exc:
            return fail("trajectory_limits", str(exc), transit=transit)
        except CartesianLineError as exc:
            return fail("no_path", str(exc), transit=transit)
        header = Header(sender=SENDER, seq=plan.header.seq, stamp_ns=plan.header.stamp_ns, parent=plan.header.id)
        trajectory = build_trajectory(header, f"pick:{plan.header.id}", parts, limits.sample_period_s,
                                      gripper_mode=plan.mode, object_name=plan.object, plan_id=plan.header.id)
        timing["time_parameterisation"] = (time.perf_counter() - t) * 1e3

        t = time.perf_counter()
        check = check_trajectory(trajectory, state.q, self.scene(plan.mode, obstacles, target, target_parts),
                                 q_approach, q_eef, limits)
        timing["check"] = (time.perf_counter() - t) * 1e3
        if not check.ok:
            kinds = {p.kind for p in check.problems}
            reason = "no_path" if kinds & {"collision", "line", "end", "start"} else "trajectory_limits"
            return fail(reason, f"the re-check refused the trajectory: {check.summary()}", transit=transit)
        timing["total"] = (time.perf_counter() - t0) * 1e3
        return PickMotion(ok=True, detail=f"{len(trajectory.points)} points, {trajectory.points[-1].t:.2f} s{notes}",
                          trajectory=trajectory, transit=transit, timing_ms=timing)
