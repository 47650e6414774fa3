"""The way back out of an aborted pick: from where the arm stopped, back to the grasp pose and then back along the
pick's own approach line to the approach pose, with the hand open (the thesis's check that aborts a grasp whose
force pattern is not the anticipated one, §6.2.1; docs/execution.md).

The approach segment of the pick's trajectory, run backwards in time (point i at t_end − t_i), is a path the motion
planner already checked against the scene and the joint limits; before it, a straight joint-space blend over
``blend_s`` from the joints the arm stopped at to the grasp pose (the arm stopped at most a few ticks into the lift,
a few millimetres), sampled at the trajectory's period.
"""

from __future__ import annotations

import numpy as np

from msgs.errors import GloveboxError
from msgs.header import Header
from msgs.robot import JointTrajectory, TrajectoryPoint, TrajectorySegment

BLEND_S = 0.3
"""Seconds of the blend from where the arm stopped to the grasp pose."""


def back_off_trajectory(trajectory: JointTrajectory, q_now: list[float], header: Header | None = None,
                        blend_s: float = BLEND_S) -> JointTrajectory:
    """The back-off for pick ``trajectory`` from joints ``q_now`` (rad): blend to the grasp pose, then the approach
    segment reversed; one ``retreat`` segment, id ``back-off@<trajectory id>``, no object. GloveboxError when the
    trajectory has no approach segment."""
    approach = next((s for s in trajectory.segments if s.name == "approach"), None)
    if approach is None or approach.end <= approach.start:
        raise GloveboxError(f"trajectory {trajectory.id} has no approach segment to back off along")
    dt = trajectory.sample_period_s
    q_eef = np.asarray(trajectory.points[approach.end].q, dtype=float)
    n = max(2, int(round(blend_s / dt)) + 1)
    blend = [np.asarray(q_now, dtype=float) + (k / (n - 1)) * (q_eef - np.asarray(q_now, dtype=float))
             for k in range(n)]
    back = trajectory.points[approach.start:approach.end + 1][::-1]
    t_end = back[0].t
    points = [TrajectoryPoint(t=k * dt, q=[float(v) for v in q]) for k, q in enumerate(blend)]
    t0 = points[-1].t
    points += [TrajectoryPoint(t=t0 + (t_end - p.t), q=list(p.q)) for p in back[1:]]
    return JointTrajectory(header=header or Header(), id=f"back-off@{trajectory.id}",
                           joint_names=list(trajectory.joint_names), points=points,
                           segments=[TrajectorySegment("retreat", 0, len(points) - 1)], sample_period_s=dt,
                           gripper_mode=trajectory.gripper_mode, plan_id=trajectory.plan_id)
