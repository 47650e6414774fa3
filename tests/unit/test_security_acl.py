"""The access policy generated from a pipeline file: what each identity is granted, rule by rule.
(tests/integration/test_security_acl_zenoh.py proves the same policy on a real router.)"""

from __future__ import annotations

import json

import pytest

from nodes.runtime.pipeline_file import default_pipeline_path
from nodes.security.acl import AclError, policy_for_pipeline, policy_json


def _grants(policy: dict, identity: str) -> set[tuple[str, str, str]]:
    """(flow, message, key) triples the policy allows ``identity``."""
    rules = {r["id"]: r for r in policy["rules"]}
    subjects = {s["id"]: s for s in policy["subjects"]}
    out = set()
    for p in policy["policies"]:
        if any(identity in subjects[s]["cert_common_names"] for s in p["subjects"]):
            for rid in p["rules"]:
                r = rules[rid]
                assert r["permission"] == "allow"
                out |= {(f, m, k) for f in r["flows"] for m in r["messages"] for k in r["key_exprs"]}
    return out


def test_default_pipeline_policy():
    policy = policy_for_pipeline(default_pipeline_path())
    assert policy["enabled"] is True and policy["default_permission"] == "deny"
    assert len({r["id"] for r in policy["rules"]}) == len(policy["rules"])
    camera = _grants(policy, "camera")
    assert camera == {
        ("ingress", "put", "glovebox/camera/kinect/depth"), ("ingress", "put", "glovebox/sim/truth"),
        ("ingress", "put", "glovebox/status/camera"), ("ingress", "liveliness_token", "glovebox/nodes/camera"),
        ("egress", "declare_subscriber", "glovebox/**"),  # a declared publisher must hear of subscribers
        # its `sim_truth` input: the simulated Kinect renders the scene as the robot's simulator has it
        ("ingress", "declare_subscriber", "glovebox/robot/sim_truth"),
        ("egress", "put", "glovebox/robot/sim_truth"),
    }
    planner = _grants(policy, "planner")
    assert ("ingress", "declare_queryable", "glovebox/planner/grasp") in planner
    assert ("egress", "query", "glovebox/planner/grasp") in planner
    assert ("ingress", "put", "glovebox/rpc/reply/planner/grasp") in planner
    assert ("ingress", "query", "glovebox/ik/check") in planner
    assert ("ingress", "declare_subscriber", "glovebox/perception/objects") in planner
    assert ("ingress", "put", "glovebox/perception/objects") not in planner
    assert _grants(policy, "recorder") >= {("ingress", "declare_subscriber", "glovebox/**"),
                                           ("egress", "put", "glovebox/**")}
    operator = _grants(policy, "operator")
    assert {("ingress", "query", "glovebox/planner/grasp"), ("ingress", "put", "glovebox/operator/approvals"),
            ("ingress", "put", "glovebox/robot/stop"),
            ("ingress", "put", "glovebox/operator/rejections"), ("ingress", "query", "glovebox/executor/pick"),
            ("ingress", "query", "glovebox/operator/proposals/list")} <= operator
    perception = _grants(policy, "perception")
    assert not any(k.startswith("glovebox/operator/") or k == "glovebox/planner/grasp" for _, _, k in perception)
    assert _grants(policy, "router") == set()
    assert json.loads(policy_json(policy)) == policy


def test_policy_is_deterministic_and_operator_exists_without_an_operator_node(tmp_path):
    pipeline = tmp_path / "p.toml"
    pipeline.write_text('[pipeline]\nnamespace = "lab"\n[nodes.planner]\nmodule = "x"\n'
                        'serves = { grasp = "planner/grasp" }\n')
    a, b = policy_for_pipeline(pipeline), policy_for_pipeline(pipeline)
    assert a == b
    assert ("ingress", "query", "lab/planner/grasp") in _grants(a, "operator")


def test_bad_pipeline_is_a_clear_error(tmp_path):
    with pytest.raises(AclError, match="does not exist"):
        policy_for_pipeline(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text('[nodes.x]\nmodule = "m"\ninputs = { a = 3 }\n')
    with pytest.raises(AclError, match="inputs"):
        policy_for_pipeline(bad)


def test_acl_show_prints_the_policy(capsys):
    from nodes.cli.main import main as glovebox

    assert glovebox(["acl", "show"]) == 0
    assert json.loads(capsys.readouterr().out) == policy_for_pipeline(default_pipeline_path())
    assert glovebox(["acl", "show", str(default_pipeline_path()), "--summary"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("default: deny") and "camera:" in out
