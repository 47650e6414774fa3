"""`glovebox record` and `glovebox replay` as real processes on a real Zenoh router on loopback, each
test in its own namespace and port: recorded counts equal published counts, SIGINT and SIGTERM close
the file cleanly, SIGKILL leaves a file `salvage` recovers, replay puts the payloads back byte-exact."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from nodes.runtime.session import open_zenoh
from recordings.mcap_reader import has_summary, read_messages
from recordings.mcap_writer import McapRecordWriter
from recordings.salvage import salvage

pytestmark = pytest.mark.integration
PATIENCE_S = 120.0  # ceiling of a wait on a condition, for a loaded machine

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def router(tmp_path):
    """An embedded Zenoh router on a free loopback port, plus a pipeline file pointing at it."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    session = open_zenoh("router", listen=[endpoint])
    ns = f"rec{port}"
    config = tmp_path / "pipeline.toml"
    config.write_text(f'[pipeline]\nnamespace = "{ns}"\nrouter = "{endpoint}"\nlease_ms = 2000\n')
    yield session, endpoint, ns, config
    session.close()


def glovebox(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "nodes.cli.main", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def wait_alive(session, ns: str, name: str, proc: subprocess.Popen, timeout_s: float = PATIENCE_S) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if list(session.liveliness().get(f"{ns}/nodes/{name}", timeout=0.5)):
            return
        if proc.poll() is not None:
            raise AssertionError(f"{name} exited early: {proc.communicate()}")
        time.sleep(0.05)
    raise AssertionError(f"{name} never became alive")


def wait_recorded(session, ns: str, n: int, timeout_s: float = PATIENCE_S) -> None:
    """Until the recorder's status says it wrote ``n`` samples (its own statuses not among them: only
    for recordings whose --keys leave out ``status/*``)."""
    from msgs.codec import decode
    from msgs.keys import node_status
    from msgs.status import NodeStatus

    done = threading.Event()

    def on_status(sample) -> None:
        if decode(sample.payload.to_bytes(), NodeStatus).counters.get("received", 0) >= n:
            done.set()

    sub = session.declare_subscriber(node_status(ns, "record"), on_status)
    try:
        assert done.wait(timeout_s), f"the recorder did not report {n} samples within {timeout_s} s"
    finally:
        sub.undeclare()


def publish(session, ns: str, n: int, period_s: float = 0.005) -> list[tuple[str, bytes]]:
    rng = np.random.default_rng(3)
    pubs = {k: session.declare_publisher(f"{ns}/{k}") for k in ("camera/k/depth", "perception/objects", "odd/key")}
    sent = []
    for i in range(n):
        rel = ("camera/k/depth", "perception/objects", "odd/key")[i % 3]
        payload = rng.integers(0, 255, size=20000 if i % 3 == 0 else 50, dtype=np.uint8).tobytes()
        pubs[rel].put(payload)
        sent.append((f"{ns}/{rel}", payload))
        time.sleep(period_s)
    for p in pubs.values():
        p.undeclare()
    return sent


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_record_until_signal_writes_every_message_and_closes_cleanly(router, tmp_path, sig):
    session, endpoint, ns, config = router
    out = tmp_path / "run.mcap"
    proc = glovebox("record", str(out), "--config", str(config))
    try:
        wait_alive(session, ns, "record", proc)
        sent = publish(session, ns, 150)
        time.sleep(0.5)
        os.killpg(proc.pid, sig)
        stdout, stderr = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stderr
    assert has_summary(out)
    got = [(m.key, m.payload) for m in read_messages(out) if "/status/" not in m.key]
    assert sorted(got) == sorted(sent)  # zero lost, byte-exact
    for key in {k for k, _ in sent}:  # and in order on each key
        assert [p for k, p in got if k == key] == [p for k, p in sent if k == key]
    assert "recorded" in stdout


def test_overlapping_key_expressions_record_each_message_once(router, tmp_path):
    session, endpoint, ns, config = router
    out = tmp_path / "overlap.mcap"
    proc = glovebox("record", str(out), "--config", str(config), "--keys", "camera/**,camera/k/depth", "--no-foxglove")
    try:
        wait_alive(session, ns, "record", proc)
        sent = [m for m in publish(session, ns, 60) if "/camera/" in m[0]]
        wait_recorded(session, ns, len(sent))
        os.killpg(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stderr
    assert [(m.key, m.payload) for m in read_messages(out)] == sent


def test_record_that_cannot_connect_leaves_an_existing_file_alone(tmp_path):
    out = tmp_path / "precious.mcap"
    out.write_bytes(b"an earlier recording")
    proc = glovebox("record", str(out), "--connect", "127.0.0.1:7447")  # no protocol: refused at once
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 2 and "must look like PROTOCOL/ADDRESS" in stderr and "Traceback" not in stderr
    assert out.read_bytes() == b"an earlier recording"


def test_recorder_killed_hard_leaves_a_file_salvage_recovers(router, tmp_path):
    session, endpoint, ns, config = router
    out = tmp_path / "killed.mcap"
    proc = glovebox("record", str(out), "--config", str(config), "--keys", "camera/**")
    try:
        wait_alive(session, ns, "record", proc)
        sent = [m for m in publish(session, ns, 300) if "/camera/" in m[0]]
        wait_recorded(session, ns, len(sent))  # all received (--keys camera/**: no statuses among them)...
        time.sleep(1.5)  # ...and older than one second at the kill: the recorder's promise is that they are on disk
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert not has_summary(out)
    fixed = tmp_path / "fixed.mcap"
    report = salvage(out, fixed)
    got = [(m.key, m.payload) for m in read_messages(fixed)]
    assert got == sent and report.messages == len(sent)


def test_replay_puts_payloads_back_on_their_keys_in_another_namespace(router, tmp_path):
    session, endpoint, ns, config = router
    path = tmp_path / "rec.mcap"
    with McapRecordWriter(path, "glovebox") as w:
        for i in range(30):
            key = "glovebox/camera/k/depth" if i % 2 == 0 else "glovebox/perception/objects"
            w.write(key, b"payload-%d" % i, log_time_ns=10**18 + i * 20_000_000)  # 50 Hz over 0.58 s
    received: list[tuple[str, bytes, float]] = []
    lock = threading.Lock()

    def on_sample(sample):
        with lock:
            received.append((str(sample.key_expr), sample.payload.to_bytes(), time.monotonic()))

    sub = session.declare_subscriber(f"{ns}/camera/**", on_sample)
    try:
        proc = glovebox("replay", str(path), "--config", str(config), "--namespace", ns, "--keys", "camera/**",
                        "--rate", "0.5", "--no-progress")
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        sub.undeclare()
    assert proc.returncode == 0, stderr
    assert "15 messages" in stdout
    got = [(k, p) for k, p, _ in received]
    assert got == [(f"{ns}/camera/k/depth", b"payload-%d" % i) for i in range(0, 30, 2)]
    # at half speed the recorded 0.56 s between first and last camera frame takes about 1.12 s
    span = received[-1][2] - received[0][2]
    assert span >= 1.0


def test_replay_of_a_crashed_file_is_refused_with_the_fix(router, tmp_path):
    _, _, ns, config = router
    broken = tmp_path / "b.mcap"
    w = McapRecordWriter(broken, ns)
    w.write(f"{ns}/x", b"1", 1)
    w.flush()
    proc = glovebox("replay", str(broken), "--config", str(config), "--no-progress")
    _, stderr = proc.communicate(timeout=30)
    w.close()
    assert proc.returncode == 2
    assert "salvage" in stderr and "Traceback" not in stderr


def test_replay_loops_until_interrupted(router, tmp_path):
    session, endpoint, ns, config = router
    path = tmp_path / "loop.mcap"
    with McapRecordWriter(path, ns) as w:
        for i in range(5):
            w.write(f"{ns}/camera/k/depth", bytes([i]), log_time_ns=10**18 + i * 20_000_000)  # 0.08 s a loop
    received: list[bytes] = []
    sub = session.declare_subscriber(f"{ns}/camera/**", lambda s: received.append(s.payload.to_bytes()))
    proc = glovebox("replay", str(path), "--config", str(config), "--loop", "--no-progress")
    try:
        deadline = time.monotonic() + PATIENCE_S
        while len(received) < 15 and time.monotonic() < deadline:
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=10)
    finally:
        sub.undeclare()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stderr
    assert "replay stopped" in stdout
    assert len(received) >= 15
    assert received[:15] == [bytes([i % 5]) for i in range(15)]  # whole loops, in order
