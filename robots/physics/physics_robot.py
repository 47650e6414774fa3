"""The simulated SIA5D + Robotiq 3F in the physics world, as a robot: it follows a timed joint path with its
position servos, opens and closes the gripper like the Robotiq's controller, and reports what a robot driver
reports (joint states, per-finger position and object detection) plus what only a simulator knows (object
poses, contacts). Plain library code; robots/physics/physics_arm.py puts it behind the robot contract
(docs/robots.md), and the robot node steps that ``step_s`` at a time against the wall clock."""

from __future__ import annotations

import mujoco
import numpy as np

from robots.physics.hand_control import FingerState, HandCloser
from robots.physics.joint_path import JointWaypoints
from robots.physics.mjcf_world import PhysicsWorld
from robots.robot_model import ARM_JOINTS

SETTLE_S = 0.3
"""Seconds the objects settle on the floor, hand open, before a trial or a stall prediction moves anything."""


class PhysicsRobot:
    """Drives ``world``'s arm and hand. ``follow(path)`` starts a path (the servos track its interpolation from
    the next step on; after its end they hold its last point); ``close_gripper``/``open_gripper`` start the
    hand; ``run`` steps the physics."""

    def __init__(self, world: PhysicsWorld):
        self.world = world
        self.hand = HandCloser(world)
        self.dt = float(world.model.opt.timestep)
        self.path: JointWaypoints | None = None
        self.path_t = 0.0

    def follow(self, path: JointWaypoints | None) -> None:
        if path is not None:
            path.validate("trajectory")
        self.path, self.path_t = path, 0.0

    def path_done(self) -> bool:
        return self.path is None or self.path_t >= self.path.duration_s

    def close_gripper(self) -> None:
        self.hand.close()

    def open_gripper(self) -> None:
        self.hand.open()

    def run(self, duration_s: float, until=None) -> float:
        """Step ``duration_s`` of simulated time (or until ``until()`` is true); returns the time stepped (s)."""
        n = int(round(duration_s / self.dt))
        w = self.world
        for k in range(n):
            if self.path is not None:
                self.path_t += self.dt
                w.data.ctrl[w.arm_act] = self.path.at(self.path_t)
            self.hand.step(self.dt)
            mujoco.mj_step(w.model, w.data)
            if until is not None and until():
                return (k + 1) * self.dt
        return n * self.dt

    @property
    def time_s(self) -> float:
        return float(self.world.data.time)

    def joint_state(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """(joint names s…t, positions rad, velocities rad/s)."""
        d = self.world.data
        return ARM_JOINTS, d.qpos[self.world.arm_qpos].copy(), d.qvel[self.world.arm_dof].copy()

    def gripper_state(self) -> list[FingerState]:
        """Per finger: position 0–255, tendon length, stalled, object detected (the Robotiq's status)."""
        return self.hand.states()

    def object_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Every object's (base-centre position m, orientation quaternion x y z w) in the base frame."""
        d = self.world.data
        out = {}
        for name, b in self.world.object_body.items():
            w, x, y, z = d.xquat[b]
            out[name] = (d.xpos[b].copy(), np.array([x, y, z, w]))
        return out
