"""How a pick ended, as the executor publishes it after the lift and the hold: did the object come up
with the hand and stay there, what the gripper reported, and what only a physics source can tell (contacts, how
far the neighbours were pushed). Lengths in metres, forces in newtons, times in seconds, frame ``base_link``."""

from __future__ import annotations

import msgspec

from msgs.header import Header


class PickContact(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """A contact of the picked object at the end of the hold: the other ``body`` and the normal force (N)."""

    body: str
    normal_force_n: float


class PickOutcome(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """The outcome of picking ``object`` (plan ``plan_id``, trajectory ``trajectory_id``).

    - ``lifted``: the object rose with the hand; ``held``: lifted, still in the hand after the hold, with the
      gripper's object detection on the fingers the mode predicts; ``aborted``: the stall-pattern check stopped
      the pick (set down, hand opened);
    - ``lift_height_m``: how far the object rose; ``slip_m``: how far it moved in the hand during the hold of
      ``hold_s``;
    - ``object_detected`` and ``finger_positions`` (0–255) per finger A, B, C, as the Robotiq reports them;
    - ``neighbours_displaced_m``: the largest displacement of any other object (0 when the source cannot tell);
    - ``contacts``: the object's contacts at the end (empty when the source cannot tell);
    - ``stall_check``: the fingers' stall pattern against the one predicted for the planned object ("ok", the
      mismatch, or "" when not checked: robots/physics/stall_pattern.py);
    - ``perception``: what perception's next frame after the hold shows at the object's old place: "gone",
      "still_there", "no_frame" (none came in time) or "" (not checked);
    - ``reason``: why not held ("" when held), or the held summary; ``source``: which robot ran it
      (``kinematic``, ``physics``, ``real``)."""

    header: Header
    object: str
    held: bool
    lifted: bool = False
    aborted: bool = False
    lift_height_m: float = 0.0
    slip_m: float = 0.0
    hold_s: float = 0.0
    object_detected: list[bool] = []
    finger_positions: list[int] = []
    neighbours_displaced_m: float = 0.0
    contacts: list[PickContact] = []
    stall_check: str = ""
    perception: str = ""
    reason: str = ""
    plan_id: str = ""
    trajectory_id: str = ""
    source: str = ""

    def summary(self) -> str:
        """One line for people: "held small_can: lifted 100 mm, slipped 0.4 mm in 2 s" or "small_can not held:
        <reason>"."""
        if not self.held:
            return f"{self.object} not held: {self.reason}"
        return (f"held {self.object}: lifted {self.lift_height_m * 1e3:.0f} mm, slipped {self.slip_m * 1e3:.1f} mm in "
                f"{self.hold_s:g} s")
