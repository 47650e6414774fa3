"""Closing the Robotiq hand in the physics world the way its controller does, and reading what it reports.

The Robotiq closes each finger at the set speed until the motor current passes the force setting; a finger
that stops that way before its full-closure stop reports "object detected" (manual, gDTx status) and keeps
its grip force. Here: each active finger's drive target runs from its present tendon length towards full
closure at the mode's closing rate (robotiq_hand.py ``closing_rate_rad_s``); a finger is *stalled* once its tendon
has stayed within one position count for ``STALL_TIME_S`` while its drive pushes with at least
``STALL_FORCE_FRACTION`` of its limit. Stalled before full closure less ``FULL_MARGIN_RAD``: object detected. The
target keeps running, so the saturated drive keeps squeezing with the grip force, as the real gripper does.

The Robotiq's fingers are driven through worm gears, which an object cannot backdrive: a finger that has closed
stays closed against a push (two fingers B and C squeezing against A do not open A). Modelled as a second,
one-way actuator per finger (robotiq_hand.py's ``finger_<f>_brake``): while closing, its target follows the
tendon length (``RATCHET_SLACK_RAD`` behind), and it pushes back, up to BRAKE_TORQUE_MAX_NM, only when the finger
is pushed open past it; opening the hand releases it.
"""

from __future__ import annotations

import msgspec
import numpy as np

from robots.physics.mjcf_world import PhysicsWorld
from robots.physics.robotiq_hand import (
    DRIVE_TORQUE_MAX_NM,
    FINGERS,
    ROBOTIQ_POSITION_MAX,
    active_fingers,
    closing_rate_rad_s,
    robotiq_position,
    tendon_full_rad,
)


def stall_band_rad(mode: str) -> float:
    """A stalled finger's tendon stays within this of where it was STALL_TIME_S ago: one Robotiq position count
    (≈ 0.01 rad), what the gripper itself can see. (An instantaneous-speed rule, |dL/dt| < 0.02 rad/s, missed
    fingers that stood still to within a tenth of a count but chattered at ±0.05 rad/s against the worm-gear brake:
    B and C on the sealing tape's top pinch, stopped exactly where predicted and aborted as "did not detect".)"""
    return tendon_full_rad(mode) / ROBOTIQ_POSITION_MAX


STALL_TIME_S = 0.10
STALL_FORCE_FRACTION = 0.9
FULL_MARGIN_RAD = 0.05
CLOSE_TIMEOUT_S = 4.0
RATCHET_SLACK_RAD = 0.005


class FingerState(msgspec.Struct, frozen=True, kw_only=True):
    """What the gripper reports of one finger: ``position`` 0 (open) … 255 (closed), the drive's tendon length
    (rad), whether it stalled and whether that was before full closure (``object_detected``)."""

    finger: str
    position: int
    tendon_rad: float
    stalled: bool
    object_detected: bool


class HandCloser:
    """Drives the fingers of ``world`` closed (``close``) or open (``open``); call ``step`` once per physics
    step before ``mj_step``."""

    def __init__(self, world: PhysicsWorld):
        self.world = world
        self.fingers = active_fingers(world.mode)
        self.full_rad = tendon_full_rad(world.mode)
        self.rate_rad_s = closing_rate_rad_s(world.mode)
        self.band_rad = stall_band_rad(world.mode)
        self.closing = False
        self._still_s = dict.fromkeys(FINGERS, 0.0)
        self._anchor = dict.fromkeys(FINGERS, 0.0)
        self._stalled = dict.fromkeys(FINGERS, False)
        self._brake = {f: world.model.actuator(f"finger_{f}_brake").id for f in FINGERS}

    def _length(self, f: str) -> float:
        return float(self.world.data.ten_length[self.world.finger_tendon[f]])

    def close(self) -> None:
        self.closing = True
        for f in self.fingers:
            self.world.data.ctrl[self.world.finger_act[f]] = self._length(f)
            self._still_s[f], self._stalled[f], self._anchor[f] = 0.0, False, self._length(f)

    def open(self) -> None:
        self.closing = False
        for f in FINGERS:
            self.world.data.ctrl[self._brake[f]] = 0.0
            self.world.data.ctrl[self.world.finger_act[f]] = 0.0
            self._still_s[f], self._stalled[f] = 0.0, False

    def step(self, dt: float) -> None:
        if not self.closing:
            return
        d = self.world.data
        for f in self.fingers:
            a = self.world.finger_act[f]
            d.ctrl[a] = min(d.ctrl[a] + self.rate_rad_s * dt, self.full_rad)
            b = self._brake[f]
            d.ctrl[b] = max(d.ctrl[b], float(d.ten_length[self.world.finger_tendon[f]]) - RATCHET_SLACK_RAD)
            length = float(d.ten_length[self.world.finger_tendon[f]])
            pushing = abs(float(d.actuator_force[a])) >= STALL_FORCE_FRACTION * DRIVE_TORQUE_MAX_NM
            if pushing and abs(length - self._anchor[f]) < self.band_rad:
                self._still_s[f] += dt
            else:  # moving (or not pushing): the window starts again here
                self._still_s[f], self._anchor[f] = 0.0, length
            if self._still_s[f] >= STALL_TIME_S:
                self._stalled[f] = True

    def settled(self) -> bool:
        """Every closing finger has stalled or reached full closure."""
        return all(self._stalled[f] or self._length(f) >= self.full_rad - FULL_MARGIN_RAD / 5
                   for f in self.fingers)

    def states(self) -> list[FingerState]:
        out = []
        for f in FINGERS:
            length = self._length(f)
            stalled = self._stalled[f]
            out.append(FingerState(finger=f, position=robotiq_position(length, self.world.mode), tendon_rad=length,
                                   stalled=stalled,
                                   object_detected=stalled and length < self.full_rad - FULL_MARGIN_RAD))
        return out


def finger_lengths(world: PhysicsWorld) -> np.ndarray:
    return np.array([world.data.ten_length[world.finger_tendon[f]] for f in FINGERS])
