"""``planner.benchmarks.motion`` runs and reports in its documented shape (transit: ours first, then the peer; whole
picks by object, with failures by reason and each Cartesian segment's deviation from its line); and a pick
trajectory is the same bytes in another process (what lets ``glovebox check`` re-run motion planning)."""

import hashlib
import os
import subprocess
import sys

import msgspec

from planner.benchmarks.motion import (
    MotionBenchOptions,
    MotionBenchReport,
    PickBenchOptions,
    pick_placements,
    run,
    run_picks,
)
from planner.motion.trajectory_check import LINE_TOLERANCE_M

_PICK = """
import hashlib, msgspec
from planner.grasp_planner import plan_grasp
from planner.grasp_requests import catalog_object, grasp_request
from planner.motion.pick_motion import PickMotionPlanner, PickOptions, pick_scene
from planner.motion.transit import TransitOptions
from robots.ik_checker import InProcessIKChecker
from robots.robot_state import load_home
checker = InProcessIKChecker()
request = grasp_request(catalog_object("small_can", 0.45, 0.1))
plan = msgspec.structs.replace(plan_grasp(request, checker), header=request.header)  # a fixed stamp
search = PickOptions(transit=TransitOptions(try_direct=False))  # through OMPL's search, not the straight line
motion = PickMotionPlanner(world=checker.world, solver=checker.solver).plan(
    load_home(), plan, *pick_scene(plan, request.obstacles), options=search)
assert motion.ok and not motion.transit.direct and motion.transit.raw_vertices > 2
print(hashlib.sha256(msgspec.msgpack.encode(motion.trajectory)).hexdigest())
"""


def test_bench_motion_small_run():
    report = run(MotionBenchOptions(n=4, seed=3), progress=False)
    assert isinstance(report, MotionBenchReport) and report.placements_planned == 4
    decoded = msgspec.json.decode(msgspec.json.encode(report))
    assert [p["name"] for p in decoded["planners"]] == ["rrt_connect", "rrt"]
    for p in decoded["planners"]:
        assert {"name", "n", "success", "median_ms", "p95_ms", "path_length_rad", "duration_s"} <= set(p)
        assert p["n"] == 4 and 0.0 <= p["success"] <= 1.0
    assert "rrt_connect" in report.table()


def test_bench_motion_picks_small_run():
    names = ["small_can", "medium_can"]
    report = run_picks(PickBenchOptions(n=4, seed=11), progress=False, names=names)
    assert [o.name for o in report.objects] == names and report.total.placements == 4
    for o in [*report.objects, report.total]:
        assert o.executed <= o.plans <= o.placements
        assert sum(o.failures.values()) == o.placements - o.executed
        assert o.failures.get("no_plan", 0) == o.placements - o.plans
        assert all(0.0 <= d <= LINE_TOLERANCE_M * 1e3 for d in o.deviation_mm.values()), o.deviation_mm
    assert report.total.executed >= 1 and set(report.total.deviation_mm) == {"approach", "lift", "retreat"}
    assert report.executed_of_plans == report.total.executed / report.total.plans
    decoded = msgspec.json.decode(msgspec.json.encode(MotionBenchReport(planners=[], placements_drawn=0,
                                                                        placements_planned=0, picks=report)))
    assert decoded["picks"]["total"]["placements"] == 4
    table = report.table()
    assert all(name in table for name in names) and "| all | 4 |" in table


def test_pick_placements_are_seeded_and_spread_over_the_objects():
    names = ["small_can", "scale", "broom"]

    def objects(seed):
        return [r.object for r in pick_placements(6, seed=seed, names=names)]

    a = objects(3)
    assert [o.label for o in a] == ["small_can"] * 2 + ["scale"] * 2 + ["broom"] * 2
    assert a == objects(3) and a != objects(4)
    assert len({o.yaw_deg for o in a}) == 6


def test_bench_motion_cli_refuses_nothing_to_run():
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    done = subprocess.run([sys.executable, "-m", "nodes.cli.main", "bench", "motion", "--n", "0", "--picks", "0"],
                          capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 2 and "--picks" in done.stderr


def test_same_pick_same_trajectory_in_another_process():
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    digests = {subprocess.run([sys.executable, "-c", _PICK], capture_output=True, text=True, env=env, check=True,
                              timeout=120).stdout.strip() for _ in range(2)}
    exec_globals: dict = {}
    # and in this process, after whatever ran before
    import contextlib
    import io
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(_PICK, exec_globals)
    digests.add(out.getvalue().strip())
    assert len(digests) == 1 and len(next(iter(digests))) == len(hashlib.sha256().hexdigest())
