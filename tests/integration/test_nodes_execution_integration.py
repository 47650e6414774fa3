"""Execution end to end as separate processes under ``glovebox launch`` (real Zenoh on a free loopback port, own
namespace): the default pipeline with execution on picks an object, the recording holds the trajectory, the joint
states, the result and the moving arm's view, and ``glovebox check`` re-plans the recorded motion identically; the
robot node SIGKILLed mid-trajectory gives ``robot_unavailable`` at once, the supervisor restarts it and the next
pick (``glovebox pick`` asking the pipeline) works."""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest
from helpers.launch import REPO, Launch, wait_until

from msgs import keys
from msgs.codec import decode
from msgs.execution import ExecutionReport
from msgs.robot import ExecutionResult, JointState, JointTrajectory
from nodes.robot_node import MAX_STEP_S
from nodes.runtime.session import open_zenoh

pytestmark = pytest.mark.integration
PATIENCE_S = 600.0  # ceiling of a wait on a condition, for a loaded machine


def test_launch_with_execution_picks_records_and_checks(tmp_path, model_path):
    from recordings.mcap_reader import read_messages

    out = tmp_path / "run.mcap"
    launch = Launch("--frames", "60", "--execute", "--record", str(out), model=model_path)
    code = launch.finish(PATIENCE_S)
    text = launch.text
    assert code == 0, text[-3000:]
    picked = re.findall(r"\[operator\] (\w+): picked, ([\d.]+) s", text)
    assert picked, text[-3000:]
    ns = launch.namespace
    by_key: dict[str, list] = {}
    for m in read_messages(out):
        by_key.setdefault(m.key, []).append(m)
    trajectories = [decode(m.payload, JointTrajectory) for m in by_key[keys.robot_trajectory(ns)]]
    results = [decode(m.payload, ExecutionResult) for m in by_key[keys.robot_result(ns)]]
    reports = [decode(m.payload, ExecutionReport) for m in by_key[keys.executor_results(ns)]]
    states = [decode(m.payload, JointState) for m in by_key[keys.robot_joint_states(ns)]]
    assert any(r.success and r.held == picked[0][0] for r in results)
    ok = [r for r in reports if r.success]
    assert ok and ok[0].trajectory_id in {t.id for t in trajectories} and ok[0].object == picked[0][0]
    moving = [s for s in states if s.trajectory_id == ok[0].trajectory_id]
    # a state every tick, and a tick advances the motion by at most MAX_STEP_S (a starved robot slows the motion
    # rather than skip through it): so about duration / MAX_STEP_S states at least (the last tick's state says
    # the trajectory ended), however loaded the machine
    assert len(moving) >= ok[0].trajectory.points[-1].t / MAX_STEP_S - 1
    assert max(np.diff([s.t for s in moving])) <= MAX_STEP_S + 1e-9
    assert moving[-1].position != moving[0].position
    # the Foxglove view has the moving arm and the TCP path
    from mcap.reader import make_reader

    with open(out, "rb") as f:
        topics = {c.topic: c for c in make_reader(f).get_summary().channels.values()}
    assert f"{ns}/view/tf" in topics and f"{ns}/view/trajectories" in topics
    check = subprocess.run([sys.executable, "-m", "nodes.cli.main", "check", str(out)], cwd=REPO, capture_output=True,
                           text=True, timeout=120)
    assert check.returncode == 0, check.stdout[-3000:] + check.stderr[-2000:]
    assert re.search(r"ok\s+executor/motion", check.stdout), check.stdout


def _pick(launch: Launch) -> dict:
    from nodes.clients.executor_client import ask_pipeline_to_pick
    from planner.grasp_requests import catalog_object, grasp_request

    args = argparse.Namespace(connect=[launch.router], namespace=launch.namespace, config=None, timeout=60.0)
    return ask_pipeline_to_pick(grasp_request(catalog_object("small_can", 0.45, 0.10), sender=""), args)


def test_robot_killed_mid_trajectory_gives_robot_unavailable_and_the_next_pick_works():
    launch = Launch("--only", "ik,planner,robot,executor", "--duration", "300")
    try:
        launch.wait_for(r"all nodes running", 90)
        session = open_zenoh("client", [launch.router])
        moving = threading.Event()

        def on_state(sample) -> None:
            state = decode(sample.payload.to_bytes(), JointState)
            if state.trajectory_id and state.t > 0.5:
                moving.set()

        sub = session.declare_subscriber(keys.robot_joint_states(launch.namespace), on_state)
        out: dict = {}
        asker = threading.Thread(target=lambda: out.update(first=_pick(launch)))
        asker.start()
        assert moving.wait(PATIENCE_S), launch.text[-3000:]
        old_pid = launch.pids()["robot"]
        os.killpg(old_pid, signal.SIGKILL)
        asker.join(PATIENCE_S)
        first = out["first"]
        assert (first["success"], first["reason"]) == (False, "robot_unavailable"), first["outcome"]
        # the executor gave up because the joint states stopped, not at the trajectory's deadline ("no result …")
        assert "no joint states" in first["outcome"]["detail"]
        assert wait_until(lambda: launch.pids().get("robot") not in (None, old_pid), 60), launch.text[-3000:]
        launch.wait_for(rf"launch: robot running \(pid (?!{old_pid}\))", 60)
        cli = subprocess.run([sys.executable, "-m", "nodes.cli.main", "pick", "--object", "small_can", "--at", "0.45",
                              "0.1", "--connect", launch.router, "--namespace", launch.namespace, "--json"], cwd=REPO,
                             capture_output=True, text=True, timeout=90)
        assert cli.returncode == 0, cli.stdout[-2000:] + cli.stderr[-2000:]
        second = json.loads(cli.stdout)
        assert second["success"], second["outcome"]
        assert second["outcome"]["held"] == "small_can" and second["trajectory"]["segments"][0]["name"] == "transit"
        sub.undeclare()
        session.close()
    finally:
        launch.stop()
