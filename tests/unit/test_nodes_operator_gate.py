"""The executor's operator gate (nodes/approval/operator_gate.py) on a real Node, in-process: fed from its ports
(proposals, approvals, rejections, objects), ``check(request)`` says "" once for an approved plan and the reason
otherwise. The node here is the console's table of the packaged pipeline, which maps those four ports."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

from helpers.fake_node import NodeHarness

from msgs.grasp import GraspPlan
from msgs.header import Header
from msgs.objects import ObjectList
from msgs.operator import Approval, PlanRejection
from nodes.approval.operator_gate import OperatorApproval
from nodes.console_node import ConsoleParams
from planner.approval import make_proposal
from planner.grasp_requests import catalog_object


def test_operator_gate_on_a_node_lets_an_approved_plan_through_once():
    gates: list[OperatorApproval] = []

    def main_loop(node, _params) -> None:
        gates.append(OperatorApproval(node))
        node.ready()
        node.wait()

    can = catalog_object("small_can", 0.45, 0.1)
    now = time.time_ns()
    plans = [GraspPlan(header=Header(sender="planner", seq=seq, stamp_ns=now), success=True, reason="",
                       object="small_can", strategy="side", mode="basic", detected=can) for seq in (1, 2, 3)]
    proposals = [make_proposal(p, can, Header(sender="operator", seq=p.header.seq, stamp_ns=now)) for p in plans]
    with NodeHarness("console").start(main_loop, ConsoleParams) as harness:
        gate = gates[0]
        first, second = (SimpleNamespace(plan=p) for p in plans[:2])
        assert gate.check(first) == f"unknown plan id {proposals[0].id}"
        for p in proposals[:2]:
            harness.feed("proposals", p)
        harness.feed("objects", ObjectList(header=Header(sender="perception", seq=1), objects=[can]))
        harness.settle()
        assert gate.check(first) == "no approval"
        harness.feed("approvals", Approval(header=Header(sender="cli", seq=1, stamp_ns=time.time_ns()),
                                           plan_id=proposals[0].id, by="operator:ann"))
        harness.feed("rejections", PlanRejection(header=Header(sender="cli", seq=2), plan_id=proposals[1].id,
                                                 by="operator:ann", why="not this one"))
        harness.settle()
        assert gate.check(first) == ""
        assert gate.check(first) == "already executed"
        assert gate.check(second) == "rejected by operator:ann: not this one"

        # asked just before its own copies of the proposal and the approval arrive: it waits for them
        answer: list[str] = []
        asking = threading.Thread(target=lambda: answer.append(gate.check(SimpleNamespace(plan=plans[2]))))
        asking.start()
        time.sleep(0.2)
        harness.feed("proposals", proposals[2])
        harness.feed("approvals", Approval(header=Header(sender="cli", seq=3, stamp_ns=time.time_ns()),
                                           plan_id=proposals[2].id, by="operator:ann"))
        asking.join(timeout=5)
        assert answer == [""]
