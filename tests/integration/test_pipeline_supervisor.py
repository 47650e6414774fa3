"""Supervisor policies with real node processes on a free port: a required node out of restarts
stops the pipeline; a node that refuses to start is not restarted; --duration ends a run with 0."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from nodes.runtime.session import free_tcp_endpoint

REPO = Path(__file__).resolve().parents[2]

PIPELINE = """
[pipeline]
namespace = "unused"
status_period_s = 0.2

[nodes.ik]
module = "nodes.ik_node"
required = true
restart = "on-failure"
max_restarts = 1
backoff_s = 0.2
serves = {{ check = "ik/check" }}

[nodes.operator]
module = "nodes.operator_node"
required = {operator_required}
restart = "never"
{operator_ports}
[nodes.operator.params]
timeout_s = {timeout}
"""


OPERATOR_PORTS = """inputs = { objects = "perception/objects" }
calls = { grasp = "planner/grasp" }"""


def _launch(tmp_path: Path, *extra: str, operator_required: str = "false", timeout: str = "1.0",
            operator_ports: str = OPERATOR_PORTS):
    path = tmp_path / "pipeline.toml"
    path.write_text(PIPELINE.format(operator_required=operator_required, timeout=timeout,
                                    operator_ports=operator_ports))
    cmd = [sys.executable, "-m", "nodes.cli.main", "launch", str(path), "--router", free_tcp_endpoint()]
    cmd += ["--namespace", f"t{uuid.uuid4().hex[:8]}", *extra]
    return subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _read_until(proc: subprocess.Popen, pattern: str, lines: list[str], timeout_s: float = 60.0) -> re.Match:
    regex = re.compile(pattern)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip())
        match = regex.search(line)
        if match:
            return match
    raise AssertionError(f"no {pattern!r} in:\n" + "\n".join(lines[-40:]))


def _finish(proc: subprocess.Popen, timeout_s: float) -> str:
    """The whole output of ``proc``; killed (its nodes follow it) if it does not end in time."""
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return out


@pytest.mark.integration
def test_required_node_out_of_restarts_stops_the_pipeline(tmp_path):
    proc = _launch(tmp_path)
    lines: list[str] = []
    try:
        pid = int(_read_until(proc, r"launch: ik running \(pid (\d+)\)", lines).group(1))
        os.kill(pid, signal.SIGKILL)
        pid2 = int(_read_until(proc, r"launch: ik running \(pid (\d+)\)", lines).group(1))
        assert pid2 != pid
        os.kill(pid2, signal.SIGKILL)
        _read_until(proc, r"launch: ik dead: killed by SIGKILL; no restarts left", lines)
        rest, _ = proc.communicate(timeout=30)
        lines += rest.splitlines()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1
    assert any("required node ik is dead" in line for line in lines)
    assert any(re.search(r"operator\s+stopped", line) for line in lines)  # the rest was stopped


@pytest.mark.integration
def test_a_node_that_refuses_to_start_is_not_restarted(tmp_path):
    proc = _launch(tmp_path, operator_required="true", operator_ports="")  # its ports are not in the file
    out = _finish(proc, 60)
    assert proc.returncode == 1
    assert "operator dead: refused to start" in out
    assert "node operator: the pipeline file maps no called port 'grasp'" in out  # its own reason reaches us
    assert "operator backoff" not in out


@pytest.mark.integration
def test_a_bad_parameter_in_the_file_is_refused_before_any_node_starts(tmp_path):
    proc = _launch(tmp_path, operator_required="true", timeout='"soon"')
    out = _finish(proc, 60)
    assert proc.returncode == 2
    lines = out.strip().splitlines()
    assert len(lines) == 1, out
    assert "operator" in lines[0] and "'timeout_s'" in lines[0] and "float" in lines[0]
    assert "allowed keys: approval, ask_unknown, execute, execute_timeout_s, same_place_m, task, timeout_s" in lines[0]
    assert "router on" not in out and "starting" not in out


@pytest.mark.integration
def test_duration_ends_the_run_with_exit_0(tmp_path):
    start = time.monotonic()
    proc = _launch(tmp_path, "--duration", "3")
    out = _finish(proc, 60)
    assert proc.returncode == 0, out
    assert "duration 3 s reached" in out
    assert time.monotonic() - start >= 3.0
    assert re.search(r"ik\s+stopped", out)


@pytest.mark.integration
def test_hung_node_is_found_by_its_lease_killed_and_restarted(tmp_path):
    proc = _launch(tmp_path)
    lines: list[str] = []
    try:
        pid = int(_read_until(proc, r"launch: ik running \(pid (\d+)\)", lines).group(1))
        os.kill(pid, signal.SIGSTOP)  # hung: the process exists, its Zenoh session goes silent
        _read_until(proc, r"launch: ik unresponsive", lines, timeout_s=120)
        _read_until(proc, r"launch: ik unresponsive for .* killing it", lines, timeout_s=120)
        pid2 = int(_read_until(proc, r"launch: ik running \(pid (\d+)\)", lines, timeout_s=120).group(1))
        assert pid2 != pid
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130


def test_statuses_stamped_before_a_node_started_are_not_its_own(tmp_path):
    """A recording replayed into a live pipeline puts old statuses on the status keys: the supervisor
    must not show their counters nor count them towards "the pipeline went quiet"."""
    from msgs.header import Header
    from msgs.status import NodeStatus
    from nodes.runtime.pipeline_file import parse_pipeline
    from nodes.runtime.supervisor import Supervisor

    supervisor = Supervisor(parse_pipeline({"nodes": {"ik": {"module": "nodes.ik_node"}}}), tmp_path / "p.toml")
    node = supervisor.nodes["ik"]
    node.started_ns = time.time_ns()

    def status(stamp_ns: int) -> NodeStatus:
        return NodeStatus(header=Header(sender="ik", seq=1, stamp_ns=stamp_ns), name="ik", state="running",
                          counters={"pending": 0, "published": 7})

    supervisor.take_status(status(node.started_ns - 10**9))  # recorded a second before this process began
    assert node.status is None and node.quiet_streak == 0
    live = status(node.started_ns + 1)
    supervisor.take_status(live)
    assert node.status == live and node.quiet_streak == 1
