"""Holding a trajectory at the start of a named segment, for a person (or a test) who wants the arm to wait there:
a robot source is stepped only up to that time, then not at all (its clock stands still, the arm stays where the
segment starts) until the hold is released or the trajectory stopped. Plain bookkeeping around any source."""

from __future__ import annotations

from msgs.robot import SEGMENT_NAMES, JointTrajectory


class TrajectoryHold:
    """The hold of one robot: ``segment`` is the name (of ``msgs.robot.SEGMENT_NAMES``) whose start each trajectory
    waits at. ``elapsed_s`` counts the seconds the source was let advance into the running trajectory."""

    def __init__(self, segment: str) -> None:
        if segment not in SEGMENT_NAMES:
            raise ValueError(f"hold at {segment!r}: not a segment; segments are {', '.join(SEGMENT_NAMES)}")
        self.segment = segment
        self.trajectory_id = ""
        self.at_s: float | None = None
        """Seconds into the running trajectory where its ``segment`` starts (None: none running, or no such one)."""
        self.elapsed_s = 0.0
        self.released = False

    def begin(self, trajectory: JointTrajectory) -> None:
        """A trajectory starts: it will wait at t = points[s.start].t of its first segment s named ``segment``."""
        self.trajectory_id = trajectory.id
        starts = [trajectory.points[s.start].t for s in trajectory.segments if s.name == self.segment]
        self.at_s = float(starts[0]) if starts else None
        self.elapsed_s = 0.0
        self.released = False

    def end(self) -> None:
        """The trajectory ended (ran out, stopped): nothing is held."""
        self.trajectory_id, self.at_s, self.released = "", None, False

    def release(self) -> bool:
        """Let the running trajectory through its hold (also before it got there); False when nothing runs."""
        if not self.trajectory_id:
            return False
        self.released = True
        return True

    def advance(self, dt_s: float) -> float:
        """The seconds of ``dt_s`` the source may advance now: all of them, or what is left before the hold."""
        step = dt_s if self.at_s is None or self.released else max(0.0, min(dt_s, self.at_s - self.elapsed_s))
        self.elapsed_s += step
        return step

    @property
    def holding(self) -> bool:
        """Whether the running trajectory is waiting at its hold now."""
        return self.at_s is not None and not self.released and self.elapsed_s >= self.at_s - 1e-12
