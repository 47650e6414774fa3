"""Operator node: the thesis's grasp-planner client. For each newly identified object (port
``objects``) it asks the planner (port ``grasp``) for a grasp, with the frame's other objects as
obstacles, and prints the answer, one line per object.

"Newly identified": a label other than "unknown" at a place (``same_place_m`` grid, default 5 cm)
not asked about before in this run, so a static scene seen at 30 Hz is asked about once per object.

With ``execute`` on (the pipeline file's switch; ``glovebox launch --execute``) each successful plan is handed to
the executor (port ``execute``, an ``ExecuteRequest`` with the same obstacles) and the outcome printed on a second
line: "small_can: picked, 12.3 s" or "small_can: no path to the approach pose: …". A label once picked is not
asked about again in the run (the carried object would otherwise be new at every place it passes).

Approval (``approval`` parameter, from the pipeline's policy; docs/operator.md): with ``operator`` each
successful plan is published as a Proposal that waits for a person (``nodes.approval.proposal_desk``), and an approval
that passes the gate is what asks for its execution; an approval refused because the object moved plans it
again where it is now (a new proposal); a ``PlanCommand`` (port ``plan``) plans an object again.

Parameters: ``OperatorParams``.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from msgs.errors import GloveboxError
from msgs.execution import ExecuteRequest, ExecutionReport
from msgs.grasp import GraspPlan, GraspRequest
from msgs.objects import DetectedObject, ObjectList
from msgs.operator import PlanCommand, ProposalList, ProposalListRequest
from nodes.runtime.node import Node, exit_process, run_node
from nodes.runtime.params import NodeParams
from planner.world_model import obstacles_around


class OperatorParams(NodeParams):
    """The operator node's ``[nodes.<name>.params]``."""

    timeout_s: Annotated[float, msgspec.Meta(gt=0)] = 10.0
    """Seconds to wait for the planner's answer to one grasp request."""
    same_place_m: Annotated[float, msgspec.Meta(gt=0)] = 0.05
    """Grid (metres) on the floor: an object of the same label in the same cell is asked about once."""
    task: Literal["", "pour", "place"] = ""
    """The task sent with each request ("" none; pour prefers side grasps, place top)."""
    ask_unknown: bool = False
    """Also ask for "unknown" objects of a plannable primitive (e.g. a mug not in the catalog): the planner
    then plans for the fitted primitive or says why not."""
    approval: Literal["auto", "operator"] = "auto"
    """The pipeline's approval policy (set by the supervisor from ``[pipeline] approval`` / ``launch
    --approval``): ``operator`` publishes each plan as a Proposal instead of asking for its execution."""
    execute: bool = False
    """Hand each successful plan to the executor (port ``execute``) and print how the pick went."""
    execute_timeout_s: Annotated[float, msgspec.Meta(gt=0)] = 90.0
    """Seconds to wait for the executor's report of one pick (planning and the whole motion)."""


PARAMS = OperatorParams


def measured_shape(obj: DetectedObject) -> str:
    """The fitted primitive and its sizes in metres, e.g. "cylinder r 0.039 m, h 0.124 m"."""
    if obj.primitive == "box":
        return "box {:.3f} x {:.3f} x {:.3f} m".format(*obj.dimensions)
    return f"{obj.primitive} r {obj.radius:.3f} m, h {obj.height:.3f} m"


def describe_plan(obj: DetectedObject, plan: GraspPlan) -> str:
    """One line a person reads: the object, then the grasp (mode, strategy, poses) or why not. An
    unidentified object says that its grasp is for the measured primitive, not for a known object."""
    where = "({:.3f}, {:.3f}, {:.3f})".format(*obj.position)
    head = f"{obj.label} at {where} m"
    if obj.label == "unknown":
        head += f" (not in the catalog; planned as its fitted {measured_shape(obj)})"
    if not plan.success:
        return f"{head}: NO GRASP: {plan.reason}"
    eef = "({:.3f}, {:.3f}, {:.3f})".format(*plan.eef.position) if plan.eef else "?"
    approach = "({:.3f}, {:.3f}, {:.3f})".format(*plan.approach.position) if plan.approach else "?"
    return (
        f"{head}: {plan.strategy} grasp, mode {plan.mode}, approach {approach} -> grasp {eef} m, "
        f"{plan.attempts} candidate(s) tried, {plan.elapsed_ms:.1f} ms"
    )


def describe_execution(label: str, report: ExecutionReport) -> str:
    """One line: "small_can: picked, 12.3 s" or "small_can: no path to the approach pose: …" (the reason's detail)
    or "small_can: not picked (stopped): stop by console"."""
    if report.success:
        return f"{label}: picked, {report.timing_ms.get('total', 0.0) / 1e3:.1f} s"
    if report.reason == "no_path":
        return f"{label}: {report.detail}"
    return f"{label}: not picked ({report.reason}): {report.detail}"


def main_loop(node: Node, params: OperatorParams) -> None:
    cfg = node.cfg
    timeout_s, grid, task, ask_unknown = params.timeout_s, params.same_place_m, params.task, params.ask_unknown
    grasp_key = cfg.call_key("grasp")
    asked: set[tuple[str, int, int]] = set()
    picked: set[str] = set()
    latest: list[ObjectList] = []
    execute_key = cfg.call_key("execute") if params.execute else ""
    desk = None

    def execute(obj: DetectedObject, plan: GraspPlan, obstacles: list) -> None:
        ask = ExecuteRequest(header=node.header(parent=plan.header.id), plan=plan, obstacles=obstacles,
                             by=node.name)
        node.count("executions")
        try:
            report = node.call(execute_key, ask, ExecutionReport, params.execute_timeout_s)
        except GloveboxError as exc:
            node.count("unexecuted")
            print(f"{obj.label}: executor did not answer: {exc}", flush=True)
            return
        if report.success:
            picked.add(obj.label)
        node.count("picked" if report.success else "not_picked")
        print(describe_execution(obj.label, report), flush=True)

    if params.approval == "operator":
        from nodes.approval.proposal_desk import ProposalDesk

        def approved(proposal, decision) -> None:
            off = "" if execute_key else "; execution is off in this run, nothing moves (glovebox launch --execute)"
            print(f"{proposal.object} ({proposal.id}): {decision.reason}{off}", flush=True)
            if execute_key and proposal.plan.detected is not None:
                from planner.approval import obstacles_now

                frame = latest[-1].objects if latest else []
                execute(proposal.plan.detected, proposal.plan, obstacles_now(proposal, frame))

        def refused(plan_id: str, decision) -> None:
            proposal = desk.gate.proposal(plan_id) if desk is not None else None
            moved = decision.reason.startswith(("object moved", "object turned"))
            again = "; planning it again where it is now" if moved and proposal is not None else ""
            print(f"{plan_id}: approval refused: {decision.reason}{again}", flush=True)
            if again:  # the object is still there, elsewhere: a new plan, a new proposal to approve
                plan_again(PlanCommand(header=node.header(), object=proposal.object, by="operator-node"))

        def plan_again(command: PlanCommand) -> None:
            if not latest:
                print(f"{command.object}: no perception frame yet to plan from", flush=True)
                return
            frame = latest[-1]
            matches = [o for o in frame.objects if o.label == command.object]
            if not matches:
                print(f"{command.object}: not in the latest frame; nothing planned", flush=True)
            for obj in matches:
                plan_object(obj, frame)

        desk = ProposalDesk(node, on_approved=approved, on_refused=refused, on_plan=plan_again)
    elif "list" in cfg.serves:  # the auto policy has nothing waiting for a person; the list says so
        node.serve(cfg.serve_key("list"), ProposalListRequest, lambda _r: ProposalList(header=node.header()),
                   lambda _r, why: ProposalList(header=node.header(), reason=why))

    def plan_object(obj: DetectedObject, objects: ObjectList) -> None:
        request = GraspRequest(
            header=node.header(frame_id=objects.header.frame_id, parent=objects.header.id), object=obj,
            task=task, obstacles=obstacles_around(objects.objects, obj),
        )
        node.count("asked")
        try:
            plan = node.call(grasp_key, request, GraspPlan, timeout_s)
        except GloveboxError as exc:
            node.count("unanswered")
            print(f"{obj.label}: planner did not answer: {exc}", flush=True)
            return
        node.count("grasps" if plan.success else "no_grasp")
        line = describe_plan(obj, plan)
        if desk is not None and plan.success:
            proposal = desk.propose(plan, obj)
            line += f"; proposed as {proposal.id}: waiting for an operator (glovebox approve {proposal.id})"
        print(line, flush=True)
        if desk is None and execute_key and plan.success:
            execute(obj, plan, list(request.obstacles))

    def on_objects(objects: ObjectList) -> None:
        latest[:] = [objects]
        for obj in objects.objects:
            if not obj.label or (obj.label == "unknown" and not (ask_unknown and obj.primitive != "unique")):
                continue
            place = (obj.label, round(obj.position[0] / grid), round(obj.position[1] / grid))
            if place in asked or obj.label in picked:
                continue
            asked.add(place)
            plan_object(obj, objects)

    node.subscribe(cfg.input_key("objects"), ObjectList, on_objects)
    node.ready()
    node.wait()


def main(argv: list[str] | None = None) -> int:
    return run_node("operator", main_loop, OperatorParams, argv, describe=__doc__.splitlines()[0])


if __name__ == "__main__":
    exit_process(main())
