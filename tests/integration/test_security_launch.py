"""The secure pipeline with real processes: ``glovebox launch --secure DIR`` (router on TLS, client
certificates required, the access policy generated from the pipeline file), its nodes each with their
own certificate, and the people's commands as ``--identity NAME``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from nodes.runtime.pipeline_file import parse_pipeline
from nodes.security import certs
from nodes.security.secure_mode import resolve_cert_dir, router_entries, secure_endpoint
from tests.helpers.launch import REPO, Launch, kill_leftovers

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def cert_dir(tmp_path_factory):
    directory = tmp_path_factory.mktemp("certs")
    from nodes.runtime.pipeline_file import default_pipeline_path

    certs.init(directory, certs.pipeline_identities(default_pipeline_path()))
    return directory


@pytest.fixture(autouse=True)
def _no_leftovers():
    yield
    kill_leftovers()


def glovebox(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "nodes.cli.main", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout_s)


def test_secure_endpoints_and_router_entries(cert_dir):
    assert secure_endpoint("tcp/127.0.0.1:7447") == "tls/127.0.0.1:7447"
    assert secure_endpoint("tls/10.0.0.1:7447") == "tls/10.0.0.1:7447"
    with pytest.raises(certs.CertificateError, match="TLS only"):
        secure_endpoint("udp/127.0.0.1:7447")
    from nodes.runtime.pipeline_file import default_pipeline_path

    entries = router_entries(cert_dir, default_pipeline_path(), "other")
    assert entries["transport/link/tls/enable_mtls"] is True
    assert entries["access_control"]["default_permission"] == "deny"
    keys = {k for r in entries["access_control"]["rules"] for k in r["key_exprs"]}
    assert "other/perception/objects" in keys and not any(k.startswith("glovebox/") for k in keys)
    spec = parse_pipeline({"pipeline": {"secure": "certs"}}, REPO / "x" / "p.toml")
    assert resolve_cert_dir(spec.secure, spec.path) == str((REPO / "x" / "certs").resolve())


def test_secure_default_pipeline_runs_records_signed_and_verifies(cert_dir, tmp_path):
    out = tmp_path / "run.mcap"
    launch = Launch("--secure", str(cert_dir), "--frames", "30", "--record", str(out))
    assert launch.finish(timeout_s=150) == 0, launch.text[-4000:]
    assert "mutual TLS" in launch.text
    assert launch.router.startswith("tcp/")  # given as tcp/, served as tls/
    assert f"router on tls/{launch.router.split('/', 1)[1]}" in launch.text
    plans = [line for line in launch.lines if line.startswith("[operator]") and " grasp, mode " in line]
    assert plans, launch.text[-3000:]
    assert "signed as recorder" in launch.text
    assert "access denied" not in launch.text, "the generated policy must allow everything the pipeline does"
    verify = glovebox("verify", str(out), "--ca", str(cert_dir / "ca.pem"))
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert "authentic" in verify.stdout and "'recorder'" in verify.stdout


def test_operator_plans_and_camera_is_denied_with_a_clear_error(cert_dir):
    launch = Launch("--secure", str(cert_dir), "--only", "ik,planner", "--duration", "120")
    try:
        launch.wait_for(r"all nodes running", timeout_s=90)
        where = ["--namespace", launch.namespace, "--connect", launch.router, "--secure", str(cert_dir)]
        ok = glovebox("plan", "--object", "small_can", "--at", "0.45", "0.1", *where)
        assert ok.returncode == 0, ok.stdout + ok.stderr
        assert "PLAN" in ok.stdout
        denied = glovebox("plan", "--object", "small_can", "--at", "0.45", "0.1", *where, "--identity", "camera")
        assert denied.returncode == 2, denied.stdout + denied.stderr
        assert "as identity 'camera'" in denied.stderr and "access policy denies" in denied.stderr
        # a denied query is answered at once as "no service" (under half the call's timeout, nodes.runtime.rpc),
        # not by the client's timeout ("no reply within …"): a denial does not hang
        assert "no service is declared" in denied.stderr, denied.stderr
        launch.wait_for(rf"access denied: camera may not Query \(ingress\) on {launch.namespace}/planner/grasp",
                        timeout_s=120)
        plain = glovebox("plan", "--object", "small_can", "--at", "0.45", "0.1", "--namespace", launch.namespace,
                         "--connect", launch.router)
        assert plain.returncode == 2 and "cannot open" in plain.stderr  # plain TCP never gets a link

        # rotation in the running system: a new planner certificate, the planner killed, restarted with it
        old = (cert_dir / "planner.pem").read_bytes()
        certs.issue(cert_dir, "planner")
        assert (cert_dir / "planner.pem").read_bytes() != old
        mark = len(launch.lines)
        os.kill(launch.pids()["planner"], signal.SIGKILL)
        launch.wait_for(r"planner running", timeout_s=60, start=mark)
        again = glovebox("plan", "--object", "small_can", "--at", "0.45", "0.1", *where)
        assert again.returncode == 0, again.stdout + again.stderr
    finally:
        assert launch.stop() == 130, launch.text[-3000:]
