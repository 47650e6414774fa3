"""The robot's current state, which every motion starts from: the 7 arm joint angles (radians, in
``ARM_JOINTS`` order), the gripper's mode and opening (fraction of full opening: 1 open, 0 closed) and the
object it holds ("" when none). ``load_home()`` reads the home (ready) configuration from ``robots/home.toml``.
"""

from __future__ import annotations

import math
from pathlib import Path

import msgspec

from msgs.errors import GloveboxError
from msgs.toml_file import decode_toml_file
from robots.gripper import GRIPPER_MODES
from robots.robot_model import ARM_JOINTS, N_JOINTS, joint_limits

HOME_PATH = Path(__file__).with_name("home.toml")


class InvalidRobotState(GloveboxError):
    """A robot state that cannot be: wrong joint count, NaN, outside the joint limits, unknown mode."""


class RobotState(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True):
    """Joint angles ``q`` (7, radians), gripper ``gripper_mode`` and ``gripper_opening`` (0 closed … 1 open),
    and ``held``, the name of the object in the gripper ("" when empty)."""

    q: tuple[float, ...]
    gripper_mode: str = "basic"
    gripper_opening: float = 1.0
    held: str = ""

    def __post_init__(self) -> None:
        validate_state(self)


def validate_state(state: RobotState) -> None:
    """Raise InvalidRobotState unless ``state`` has 7 finite joint angles within the URDF's limits (1e-9 rad
    slack), a known gripper mode and an opening in [0, 1]."""
    if len(state.q) != N_JOINTS:
        raise InvalidRobotState(f"robot state needs {N_JOINTS} joint angles ({', '.join(ARM_JOINTS)}), "
                                f"got {len(state.q)}")
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in state.q):
        raise InvalidRobotState(f"robot state joint angles must be finite numbers, got {list(state.q)}")
    lower, upper = joint_limits()
    outside = [f"{ARM_JOINTS[j]} = {state.q[j]:.4f} not in [{lower[j]:.4f}, {upper[j]:.4f}]"
               for j in range(N_JOINTS) if not lower[j] - 1e-9 <= state.q[j] <= upper[j] + 1e-9]
    if outside:
        raise InvalidRobotState("robot state outside the joint limits: " + "; ".join(outside))
    if state.gripper_mode not in GRIPPER_MODES:
        raise InvalidRobotState(f"unknown gripper mode {state.gripper_mode!r}; expected one of "
                                f"{', '.join(GRIPPER_MODES)}")
    if not (math.isfinite(state.gripper_opening) and 0.0 <= state.gripper_opening <= 1.0):
        raise InvalidRobotState(f"gripper opening must be in [0, 1], got {state.gripper_opening}")


class _HomeFile(msgspec.Struct, forbid_unknown_fields=True):
    joint_names: list[str]
    q: list[float]
    gripper_mode: str = "basic"
    gripper_opening: float = 1.0


def load_home(path: Path | str | None = None) -> RobotState:
    """The home configuration (``robots/home.toml`` unless ``path``), gripper open, nothing held; raises
    GloveboxError for an unreadable file, joint names that are not the URDF's arm joints, or a bad state."""
    path = Path(path) if path else HOME_PATH
    home = decode_toml_file(path, _HomeFile, what="home configuration")
    if tuple(home.joint_names) != ARM_JOINTS:
        raise GloveboxError(f"home configuration {path}: joint_names {home.joint_names}, expected {list(ARM_JOINTS)}")
    try:
        return RobotState(q=tuple(float(v) for v in home.q), gripper_mode=home.gripper_mode,
                          gripper_opening=home.gripper_opening)
    except InvalidRobotState as exc:
        raise GloveboxError(f"home configuration {path}: {exc}") from exc
