"""A node runs alone (``glovebox node NAME`` / ``python -m nodes.<module>``) against any router: it
declares its liveliness when serving, answers, and stops cleanly with exit 0 on SIGINT."""

from __future__ import annotations

import itertools
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest
import zenoh

from msgs import keys
from msgs.grasp import GraspPlan, GraspRequest
from msgs.header import Header
from msgs.ik import IKBatchRequest, IKBatchResult
from msgs.objects import DetectedObject
from nodes.runtime import rpc

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]


def _start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _alive(session, ns: str, name: str, timeout_s: float = 60.0) -> bool:
    seen = threading.Event()

    def on_token(sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            seen.set()

    sub = session.liveliness().declare_subscriber(keys.node_liveliness(ns, name), on_token, history=True)
    try:
        return seen.wait(timeout_s)
    finally:
        sub.undeclare()


def test_glovebox_node_ik_serves_and_stops_on_sigint(router):
    endpoint, session = router
    ns = f"t{uuid.uuid4().hex[:8]}"
    proc = _start([sys.executable, "-m", "nodes.cli.main", "node", "ik", "--connect", endpoint, "--namespace", ns])
    try:
        assert _alive(session, ns, "ik"), proc.stdout.read() if proc.poll() is not None else "not alive"
        result = rpc.call(session, keys.ik_check(ns), IKBatchRequest(header=Header(sender="t", seq=1), candidates=[]),
                          IKBatchResult, 5.0)
        assert result.results == [] and result.header.parent == "t:1" and result.header.sender == "ik"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


def test_planner_and_ik_as_python_m_modules_plan_by_label_from_perceived_objects(router):
    from msgs.codec import encode
    from msgs.objects import ObjectList

    endpoint, session = router
    ns = f"t{uuid.uuid4().hex[:8]}"
    common = ["--connect", endpoint, "--namespace", ns]
    ik = _start([sys.executable, "-m", "nodes.ik_node", *common])
    planner = _start([sys.executable, "-m", "nodes.planner_node", *common])
    try:
        assert _alive(session, ns, "ik") and _alive(session, ns, "planner")
        unseen = rpc.call(session, keys.planner_grasp(ns), GraspRequest(header=Header(sender="t", seq=1),
                          label="small_can"), GraspPlan, 10.0)
        assert not unseen.success and "no perceived object labelled 'small_can'" in unseen.reason
        can = DetectedObject(label="small_can", primitive="cylinder", confidence=0.9, position=(0.30, 0.0, 0.0))
        session.put(keys.objects(ns), encode(ObjectList(header=Header(sender="p", seq=1), objects=[can])))
        # The objects and the query reach the planner on different worker threads: ask until it has them.
        deadline = time.monotonic() + 120.0  # a ceiling for a loaded machine; it ends once the planner has them
        for seq in itertools.count(2):
            plan = rpc.call(session, keys.planner_grasp(ns), GraspRequest(header=Header(sender="t", seq=seq),
                            label="small_can"), GraspPlan, 10.0)
            if "no perceived object" not in plan.reason or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        assert plan.success, plan.reason
        assert plan.detected == can  # the perceived object was used
    finally:
        for proc in (planner, ik):
            proc.send_signal(signal.SIGINT)
        for proc in (planner, ik):
            try:
                assert proc.wait(timeout=10) == 0
            finally:
                if proc.poll() is None:
                    proc.kill()


@pytest.mark.parametrize("module", ["camera_node", "perception_node", "planner_node", "ik_node", "operator_node",
                                    "recorder_node"])
def test_every_node_module_runs_as_python_m(module):
    done = subprocess.run([sys.executable, "-m", f"nodes.{module}", "--help"], cwd=REPO, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "--connect" in done.stdout and "--namespace" in done.stdout and "--param" in done.stdout


def test_a_recorder_without_a_path_refuses_to_start_with_the_reason(router):
    endpoint, _ = router
    done = subprocess.run([sys.executable, "-m", "nodes.cli.main", "node", "recorder", "--connect", endpoint],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "the recorder needs a path" in done.stderr
    assert "Traceback" not in done.stderr
