"""One pick with physics end to end under ``glovebox launch`` (separate processes, real Zenoh on a free loopback
port, own namespace): the robot node runs the MuJoCo source (``robot.source = "physics"``), the default pipeline
with execution on and auto approval picks the one small can of the scene, the executor holds it 2 s and judges it;
the recording holds its ``PickOutcome`` (held, lifted, the fingers' report matching the predicted stall pattern,
perception no longer seeing it at its old place), the robot's ``SimTruth``, and the Foxglove outcome channel;
``glovebox check`` re-plans the recorded exchanges (grasp, IK, motion) identically and ``glovebox plot`` names the
outcome; the robot node logs its real-time factor, at least real time. The same pick with the can's friction
overridden to 0.02 (``robot.physics``) is reported not held, with the reason — the physics decides, not a replay.
A medium can seen where the robot's world has a small can shows in the stall pattern and the pick is aborted (stop,
open, back off)."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from helpers.launch import REPO, Launch

from msgs import keys
from msgs.codec import decode
from msgs.execution import ExecutionReport
from msgs.pick_outcome import PickOutcome
from msgs.robot import SimTruth

pytestmark = pytest.mark.integration

ONE_CAN = """# one small can alone in the glovebox
[camera]
position = [-0.30, 0.45, 0.65]
look_at  = [0.45, 0.00, 0.00]

[[objects]]
name = "small_can"
position = [0.45, 0.10]
yaw_deg = 0.0
"""


def _physics_launch(tmp_path, model_path, frames: int, *extra: str, world: str = ONE_CAN,
                    seen: str | None = None) -> tuple[Launch, dict]:
    """Launch with the robot's scene ``world`` and the camera's ``seen`` (the same scene unless a test makes
    perception see another object than the one the robot's world holds)."""
    scene, camera_scene = tmp_path / "world.toml", tmp_path / "seen.toml"
    scene.write_text(world)
    camera_scene.write_text(world if seen is None else seen)
    out = tmp_path / "run.mcap"
    launch = Launch("--frames", str(frames), "--execute", "--record", str(out), "--set", 'robot.source="physics"',
                    "--set", f'robot.scene="{scene}"', "--set", f'camera.scene="{camera_scene}"',
                    "--set", "camera.rate_hz=5.0", *extra, model=model_path)
    code = launch.finish(240)
    assert code == 0, launch.text[-3000:]
    from recordings.mcap_reader import read_messages

    by_key: dict[str, list] = {}
    for m in read_messages(out):
        by_key.setdefault(m.key, []).append(m)
    return launch, by_key


def test_a_physics_pick_in_the_launched_pipeline_is_held_recorded_and_checked(tmp_path, model_path):
    launch, by_key = _physics_launch(tmp_path, model_path, 200)
    ns, out = launch.namespace, tmp_path / "run.mcap"
    outcomes = [decode(m.payload, PickOutcome) for m in by_key.get(keys.pick_outcome(ns), [])]
    assert len(outcomes) == 1, launch.text[-3000:]
    o = outcomes[0]
    assert (o.object, o.held, o.lifted, o.source, o.reason) == ("small_can", True, True, "physics", ""), o
    assert 0.08 <= o.lift_height_m <= 0.12 and o.slip_m < 0.005 and o.hold_s == 2.0
    assert any(o.object_detected) and o.stall_check == "ok" and o.perception == "gone"
    assert any(c.body.startswith("finger_") for c in o.contacts)
    reports = [decode(m.payload, ExecutionReport) for m in by_key[keys.executor_results(ns)]]
    assert [(r.success, r.reason, r.trajectory_id) for r in reports] == [(True, "ok", o.trajectory_id)]
    truths = [decode(m.payload, SimTruth) for m in by_key[keys.robot_sim_truth(ns)]]
    assert any(t.held == "small_can" for t in truths) and {p.name for p in truths[-1].objects} == {"small_can"}
    # the robot node kept at least real time while it ran the pick
    rtf = re.search(r"real-time factor ([\d.]+) \(([\d.]+) s simulated in ([\d.]+) s of stepping\), kept ([\d.]+)",
                    launch.text)
    assert rtf and float(rtf.group(1)) >= 1.0 and float(rtf.group(2)) > 5.0, launch.text[-3000:]
    from mcap.reader import make_reader

    with open(out, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert f"{ns}/view/outcomes" in topics
    check = subprocess.run([sys.executable, "-m", "nodes.cli.main", "check", str(out)], cwd=REPO,
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout[-3000:] + check.stderr[-2000:]
    assert re.search(r"ok\s+executor/motion", check.stdout), check.stdout
    plot = subprocess.run([sys.executable, "-m", "nodes.cli.main", "plot", str(out), "--out", str(tmp_path / "p.png")],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert plot.returncode == 0 and "pick held small_can: lifted" in plot.stdout, plot.stdout + plot.stderr


def test_the_same_pick_at_friction_0_02_is_reported_not_held_with_the_reason(tmp_path, model_path):
    launch, by_key = _physics_launch(tmp_path, model_path, 60, "--set", "robot.physics={small_can={friction=0.02}}")
    ns = launch.namespace
    outcomes = [decode(m.payload, PickOutcome) for m in by_key.get(keys.pick_outcome(ns), [])]
    assert outcomes, launch.text[-3000:]
    # the operator may try again where perception now sees the can: every try fails the same way
    assert all((o.object, o.held, o.lifted, o.source) == ("small_can", False, False, "physics") for o in outcomes)
    first = outcomes[0]
    assert first.reason and first.lift_height_m < 0.05, first
    # the can squeezes out of the fingers as they close: they close fully where the prediction has them stop on
    # it, so the stall check aborts the pick at the end of the close (or, had they stalled, the lift finds it)
    assert first.aborted or "no finger detected" in first.reason or "not lifted" in first.reason, first
    reports = {r.trajectory_id: r for r in (decode(m.payload, ExecutionReport)
                                             for m in by_key[keys.executor_results(ns)])}
    report = reports[first.trajectory_id]
    assert (report.success, report.reason) == (False, "aborted" if first.aborted else "not_held")
    assert report.detail.startswith(first.reason)


def test_a_misidentified_object_shows_in_the_stall_pattern_and_the_pick_is_aborted(tmp_path, model_path):
    # perception sees a medium can where the robot's world has the small can (the thesis's §6.2.1 case): the
    # fingers stop further closed than predicted for the medium can, the executor stops the arm at the end of the
    # close, opens the hand and backs off along the approach line
    world = ONE_CAN.replace("[0.45, 0.10]", "[0.40, -0.05]")  # where a medium can's side grasp plans
    launch, by_key = _physics_launch(tmp_path, model_path, 60, world=world,
                                     seen=world.replace("small_can", "medium_can"))
    ns = launch.namespace
    outcomes = [decode(m.payload, PickOutcome) for m in by_key.get(keys.pick_outcome(ns), [])]
    assert outcomes, launch.text[-3000:]
    o = outcomes[0]
    assert (o.object, o.held, o.aborted, o.lifted) == ("medium_can", False, True, False), o
    assert o.reason.startswith("aborted: the stall pattern does not match the planned object: finger")
    assert o.stall_check and o.stall_check != "ok" and o.finger_positions and max(o.finger_positions) < 255
    assert o.neighbours_displaced_m < 0.01  # the small can picked at under the medium can's label is no neighbour
    reports = [decode(m.payload, ExecutionReport) for m in by_key[keys.executor_results(ns)]]
    assert (reports[0].success, reports[0].reason) == (False, "aborted")
    assert reports[0].result is not None and reports[0].result.reason == "stopped"
    assert len(by_key[keys.robot_trajectory(ns)]) >= 2  # the pick, then the back-off
    assert "back-off@" + o.trajectory_id in launch.text and "stall pattern mismatch" in launch.text
