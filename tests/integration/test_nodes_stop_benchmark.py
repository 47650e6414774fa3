"""``nodes.benchmarks.stop`` (``glovebox bench stop``) on real processes: stops sent mid-transit halt the robot node's
arm — the halting joint state no longer names the trajectory, no joint moves after it, the result says stopped —
for the kinematic and the physics arm; the report round-trips through JSON. Latencies are the benchmark's to
report, not asserted here."""

import msgspec
import pytest

from msgs.errors import GloveboxError
from nodes.benchmarks.stop import MAX_DRIFT_RAD, StopBenchOptions, StopBenchReport, run


@pytest.mark.integration
@pytest.mark.parametrize("source", ["kinematic", "physics"])
def test_stops_mid_transit_halt_the_arm_and_it_stays_halted(source):
    report = run(StopBenchOptions(trials=2, load=False, source=source), progress=False)
    assert report.failures == [] and report.exit_code == 0 and report.ok, report.table()
    assert len(report.halt_stamp_ms) == len(report.rest_stamp_ms) == len(report.result_seen_ms) == 2
    assert all(v > 0.5 for v in report.speed_at_stop_rad_s)  # stopped while moving, not at the end
    assert all(rest >= halt for rest, halt in zip(report.rest_stamp_ms, report.halt_stamp_ms, strict=True))
    if source == "kinematic":
        assert report.drift_rad == [0.0, 0.0]  # the kinematic arm holds exactly where the stop found it
    else:
        assert all(0.0 < d <= MAX_DRIFT_RAD for d in report.drift_rad)  # the servos brake it from its speed
    assert msgspec.json.decode(msgspec.json.encode(report), type=StopBenchReport) == report
    assert f"stop latency, 2 stops mid-transit ({source} robot, robot alone" in report.table()


def test_bad_options_are_refused_before_anything_starts():
    with pytest.raises(GloveboxError, match="positive"):
        run(StopBenchOptions(trials=0), progress=False)
