"""The whole pipeline as real processes under ``glovebox launch`` on a real Zenoh router (free loopback
port, own namespace): a full run and its recording, the IK validator killed mid-run, garbage on every
input key, Ctrl-C, and two pipelines side by side."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys

import pytest
from helpers.launch import REPO, Launch, wait_until

from msgs import keys
from msgs.codec import decode, encode
from msgs.grasp import GraspPlan, GraspRequest
from msgs.header import Header
from msgs.ik import IKBatchRequest, IKBatchResult
from msgs.objects import DetectedObject, ObjectList
from msgs.status import NodeStatus
from nodes.runtime import rpc
from nodes.runtime.session import open_zenoh

pytestmark = pytest.mark.integration
PATIENCE_S = 300.0
"""Ceiling of a wait on a condition (s), for a loaded machine; a wait ends as soon as its condition holds."""
SMALL_CAN = DetectedObject(label="small_can", primitive="cylinder", confidence=1.0, position=(0.45, 0.10, 0.0))


def _gone(pid: int) -> bool:
    try:
        os.killpg(pid, 0)  # each node leads its own process group
    except ProcessLookupError:
        return True
    return False


def _ask(session, ns: str, request: GraspRequest, timeout_s: float = 120.0) -> GraspPlan:
    return rpc.call(session, keys.planner_grasp(ns), request, GraspPlan, timeout_s)


def test_full_pipeline_ends_by_itself_with_a_complete_recording(tmp_path, model_path):
    from recordings.mcap_reader import read_messages

    out = tmp_path / "run.mcap"
    launch = Launch("--frames", "20", "--record", str(out), model=model_path)
    code = launch.finish(PATIENCE_S)
    text = "\n".join(launch.lines)
    assert code == 0, text[-3000:]
    ns = launch.namespace
    messages = list(read_messages(out))
    by_key: dict[str, list] = {}
    for m in messages:
        by_key.setdefault(m.key, []).append(m)
    assert all(k.startswith(ns + "/") for k in by_key)
    assert len(by_key[keys.camera_depth(ns, "kinect")]) == 20  # every published frame recorded
    objects = [decode(m.payload, ObjectList) for m in by_key[keys.objects(ns)]]
    assert objects and any(o.objects for o in objects)
    depth_ids = {f"camera:{i}" for i in range(1, 200)}
    assert all(o.header.parent in depth_ids for o in objects)  # objects trace back to a depth frame

    # Every planner and IK request has its reply, paired by call id, and every plan was published.
    for service, req_type, rep_type in (
        (keys.planner_grasp(ns), GraspRequest, GraspPlan),
        (keys.ik_check(ns), IKBatchRequest, IKBatchResult),
    ):
        requests = [decode(m.payload, req_type) for m in by_key.get(keys.rpc_request(ns, service), [])]
        replies = [decode(m.payload, rep_type) for m in by_key.get(keys.rpc_reply(ns, service), [])]
        assert requests, f"no requests recorded on {service}"
        assert sorted(r.header.id for r in requests) == sorted(r.header.parent for r in replies)
    asked = by_key[keys.rpc_request(ns, keys.planner_grasp(ns))]
    plans = [decode(m.payload, GraspPlan) for m in by_key[keys.planner_plans(ns)]]
    assert len(plans) == len(asked)
    # The operator printed one answer per object it asked about.
    answers = [line for line in launch.lines if line.startswith("[operator] ") and " at (" in line]
    assert len(answers) == len(asked)


def test_ik_killed_mid_run_planner_says_unavailable_then_recovers(model_path):
    launch = Launch("--set", "camera.rate_hz=2.0", "--set", "planner.ik_timeout_s=1.5", model=model_path)
    try:
        launch.wait_for(r"launch: all nodes running", PATIENCE_S)
        session = open_zenoh("client", [launch.router])
        try:
            ns = launch.namespace
            first = _ask(session, ns, GraspRequest(header=Header(sender="t", seq=1), object=SMALL_CAN))
            assert first.success, first.reason
            mark = len(launch.lines)
            ik_pid = launch.pids()["ik"]
            os.kill(ik_pid, signal.SIGKILL)
            down = _ask(session, ns, GraspRequest(header=Header(sender="t", seq=2), object=SMALL_CAN))
            # the planner's own answer, by its ik_timeout_s (the call's ceiling is far longer: no hang)
            assert not down.success
            assert "IK validator unavailable" in down.reason
            launch.wait_for(r"launch: ik backoff", PATIENCE_S, start=mark)
            launch.wait_for(r"launch: ik running", PATIENCE_S, start=mark)
            assert launch.pids()["ik"] != ik_pid
            again = _ask(session, ns, GraspRequest(header=Header(sender="t", seq=3), object=SMALL_CAN))
            assert again.success, again.reason
            assert again.q_eef == first.q_eef  # deterministic IK: same answer after the restart
        finally:
            session.close()
    finally:
        assert launch.stop() == 130


def test_garbage_on_every_input_key_is_rejected_counted_and_nodes_keep_serving(model_path):
    launch = Launch("--set", "camera.rate_hz=2.0", model=model_path)
    rng = random.Random(5)
    try:
        launch.wait_for(r"launch: all nodes running", PATIENCE_S)
        ns = launch.namespace
        session = open_zenoh("client", [launch.router])
        statuses: dict[str, NodeStatus] = {}

        def on_status(sample) -> None:
            statuses[str(sample.key_expr)] = decode(sample.payload.to_bytes(), NodeStatus)

        session.declare_subscriber(keys.node_status(ns, "*"), on_status)
        try:
            wrong = encode(NodeStatus(header=Header(), name="intruder", state="running"))
            valid = encode(GraspRequest(header=Header(sender="t", seq=5), object=SMALL_CAN))
            truncated = valid[: len(valid) // 2]  # a real message cut short
            garbage = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(5)]
            garbage += [wrong, truncated, b""]
            for payload in garbage:
                session.put(keys.camera_depth(ns, "kinect"), payload)
                session.put(keys.camera_points(ns, "kinect"), payload)
                session.put(keys.objects(ns), payload)
                plan = decode(rpc.call_raw(session, keys.planner_grasp(ns), payload, PATIENCE_S), GraspPlan)
                assert not plan.success and plan.reason.startswith("bad request")
                result = decode(rpc.call_raw(session, keys.ik_check(ns), payload, PATIENCE_S), IKBatchResult)
                assert result.error.startswith("bad request") and result.results == []
            n = len(garbage)

            def rejected(node: str) -> int:
                status = statuses.get(keys.node_status(ns, node))
                return status.counters.get("rejected", 0) if status else 0

            want = {"perception": 2 * n, "planner": 2 * n, "operator": n, "ik": n}
            wait_until(lambda: all(rejected(k) >= v for k, v in want.items()), PATIENCE_S)
            assert {k: rejected(k) for k in want} == want
            # Still serving: a real request is planned, and perception still turns frames into objects.
            plan = _ask(session, ns, GraspRequest(header=Header(sender="t", seq=9), object=SMALL_CAN))
            assert plan.success, plan.reason
            got: list[ObjectList] = []
            session.declare_subscriber(keys.objects(ns), lambda s: got.append(decode(s.payload.to_bytes(), ObjectList)))
            wait_until(lambda: bool(got), PATIENCE_S)
            assert got and got[-1].objects
        finally:
            session.close()
    finally:
        assert launch.stop() == 130


def test_ctrl_c_on_launch_stops_every_node_without_killing_one_and_leaves_no_process(model_path):
    launch = Launch("--set", "camera.rate_hz=10.0", model=model_path)
    launch.wait_for(r"launch: all nodes running", PATIENCE_S)
    pids = launch.pids()
    assert set(pids) == {"ik", "planner", "perception", "robot", "executor", "operator", "camera"}
    launch.proc.send_signal(signal.SIGINT)
    code = launch.finish(PATIENCE_S)
    # the supervisor returns once every node has exited: none is left behind, none had to be killed (each
    # stopped within its own stop_timeout_s, the supervisor's measure of "in time")
    assert wait_until(lambda: all(_gone(p) for p in pids.values()), PATIENCE_S), {k: _gone(p) for k, p in pids.items()}
    assert code == 130
    assert "nodes that had to be killed" not in "\n".join(launch.lines)


def test_two_pipelines_in_two_namespaces_do_not_hear_each_other(tmp_path, model_path):
    from recordings.mcap_reader import read_messages

    a = Launch("--frames", "8", "--record", str(tmp_path / "a.mcap"), "--set", "camera.rate_hz=10.0", model=model_path)
    b = Launch("--frames", "8", "--record", str(tmp_path / "b.mcap"), "--set", "camera.rate_hz=10.0", model=model_path)
    assert a.router != b.router and a.namespace != b.namespace
    assert a.finish(PATIENCE_S) == 0, "\n".join(a.lines[-40:])
    assert b.finish(PATIENCE_S) == 0, "\n".join(b.lines[-40:])
    for launch, name in ((a, "a.mcap"), (b, "b.mcap")):
        topics = [m.key for m in read_messages(tmp_path / name)]
        assert topics and all(t.startswith(launch.namespace + "/") for t in topics)
        assert topics.count(keys.camera_depth(launch.namespace, "kinect")) == 8


def test_replayed_recording_feeds_a_live_perception_node_that_gives_the_same_objects(tmp_path, model_path):
    from recordings.mcap_reader import read_messages

    first = tmp_path / "first.mcap"
    run = Launch("--frames", "8", "--record", str(first), "--set", "perception.drop_stale=false",
                 "--set", "camera.rate_hz=10.0", model=model_path)
    assert run.finish(PATIENCE_S) == 0, "\n".join(run.lines[-40:])

    live = Launch("--only", "perception", "--set", "perception.drop_stale=false", model=model_path)
    again: dict[str, list] = {}
    try:
        live.wait_for(r"launch: all nodes running", 90)
        session = open_zenoh("client", [live.router])
        try:
            def on_objects(sample) -> None:
                objects = decode(sample.payload.to_bytes(), ObjectList)
                again[objects.header.parent] = objects.objects

            session.declare_subscriber(keys.objects(live.namespace), on_objects)
            depth_seen = []
            session.declare_subscriber(keys.camera_depth(live.namespace, "kinect"), lambda s: depth_seen.append(1))
            replay = subprocess.run(
                [sys.executable, "-m", "nodes.cli.main", "replay", str(first), "--keys", "camera/**", "--no-progress",
                 "--connect", live.router, "--namespace", live.namespace],
                cwd=REPO, capture_output=True, text=True, timeout=PATIENCE_S,
            )
            assert replay.returncode == 0, replay.stdout + replay.stderr
            wait_until(lambda: len(again) >= 8, PATIENCE_S)
        finally:
            session.close()
    finally:
        assert live.stop() == 130
    recorded = {
        o.header.parent: o.objects
        for o in (decode(m.payload, ObjectList) for m in read_messages(first, [keys.objects(run.namespace)]))
    }
    assert len(recorded) == 8 and any(recorded.values())
    assert len(depth_seen) == 8  # the replay delivered every frame
    # the same frames in give the same objects out
    assert again == recorded, f"test saw {len(depth_seen)} depth frames; " + "\n".join(live.lines[-60:])
