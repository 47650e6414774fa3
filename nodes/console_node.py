"""Operator console node: a web page (``nodes.console_page``, viser) with the live scene, the objects and their
plans, and plan / approve / reject / stop, for a person supervising the pipeline (docs/operator.md).

Inputs (each optional; the pipeline file maps them): ``depth`` (the cloud), ``objects``, ``plans``
(planner/plans), ``proposals`` / ``approvals`` / ``rejections`` (their arrival refreshes the list),
``joint_states`` (the arm, the progress), ``trajectory`` (a trajectory's duration, for the progress),
``robot_results`` (robot/result), ``results`` (the executor's reports, ``executor/results``: decoded
field by field, so the console needs no schema of the executor's) and ``outcomes`` (``pick/outcome``: held or not
after the lift and the hold, and why). Outputs: ``approvals``, ``rejections``,
``stop`` (robot/stop), ``plan`` (operator/plan). Calls: ``list`` (the proposals service; asked every
``list_period_s`` and after each message that changes it). The buttons act as identity ``by``
(default ``operator:console``). Parameters: ``ConsoleParams``.
"""

from __future__ import annotations

import threading
import time
from typing import Annotated

import msgspec

from nodes.runtime.node import Node, exit_process, run_node
from nodes.runtime.params import NodeParams

ADDRESS = "operator console on http://{host}:{port}/"
"""What ``glovebox launch`` prints when this node is enabled."""


class ConsoleParams(NodeParams):
    """The console node's ``[nodes.<name>.params]``."""

    host: str = "127.0.0.1"
    """Address the web server binds (loopback by default: the console is not exposed)."""
    port: Annotated[int, msgspec.Meta(ge=0, le=65535)] = 8080
    """TCP port of the page (0: any free one, said in the log)."""
    update_hz: Annotated[float, msgspec.Meta(gt=0, le=60)] = 10.0
    """How often the page is refreshed with what changed."""
    cloud_period_s: Annotated[float, msgspec.Meta(gt=0)] = 0.5
    """At most one depth cloud per this many seconds."""
    cloud_stride_px: Annotated[int, msgspec.Meta(ge=1)] = 8
    """Every n-th depth pixel in u and v goes into the cloud."""
    list_period_s: Annotated[float, msgspec.Meta(gt=0)] = 1.0
    """How often the proposals service is asked for the list."""
    by: str = "operator:console"
    """The identity the buttons act as."""
    approval: str = "auto"
    """The pipeline's approval policy (set by the supervisor), shown on the page."""


PARAMS = ConsoleParams


def main_loop(node: Node, params: ConsoleParams) -> None:
    import numpy as np

    from msgs.camera import DepthImage
    from msgs.grasp import GraspPlan
    from msgs.header import Header
    from msgs.objects import ObjectList
    from msgs.operator import Approval, PlanCommand, PlanRejection, Proposal, ProposalList, ProposalListRequest
    from msgs.pick_outcome import PickOutcome
    from msgs.robot import ExecutionResult, JointState, JointTrajectory
    from nodes.clients.operator_client import OperatorClient, OperatorRefused
    from nodes.console_page import ConsolePage, ConsoleView
    from recordings.foxglove_view import ARM_LINKS, depth_to_base_points
    from robots.robot_state import load_home

    cfg = node.cfg
    view = ConsoleView(policy=params.approval)
    lock = threading.Lock()
    durations: dict[str, float] = {}
    reported: set[str] = set()  # trajectories the executor has reported on (its word is the last on them)
    last_frame = {"seq": 0, "stamp_ns": 0}
    last_cloud = [0.0]
    list_due = threading.Event()
    client = OperatorClient(node.ns, session=node.session, by=params.by, timeout_s=2.0)

    def bump(part: str) -> None:
        setattr(view, f"{part}_version", getattr(view, f"{part}_version") + 1)

    def on_objects(objects: ObjectList) -> None:
        with lock:
            view.objects = list(objects.objects)
            last_frame.update(seq=objects.header.seq, stamp_ns=objects.header.stamp_ns)
            bump("objects")

    def on_plan(plan: GraspPlan) -> None:
        label = plan.detected.label if plan.detected is not None else plan.object
        with lock:
            view.plans[label] = plan
            bump("objects")

    def on_depth(depth: DepthImage) -> None:
        now = time.monotonic()
        if now - last_cloud[0] < params.cloud_period_s:
            return
        last_cloud[0] = now
        points = depth_to_base_points(depth, params.cloud_stride_px)
        with lock:
            view.cloud = points
            bump("cloud")

    def arm_points(q) -> np.ndarray:
        """The base origin and each link origin of the arm at joints ``q`` (radians), base_link metres."""
        from robots.robot_model import fk_frame

        q = np.asarray(q, dtype=float)
        points = np.array([fk_frame(q, link).translation for link in ARM_LINKS], dtype=np.float32)
        return np.vstack([np.zeros((1, 3), np.float32), points])

    def on_joints(state: JointState) -> None:
        if len(state.position) != 7:
            return
        points = arm_points(state.position)
        with lock:
            view.arm_points = points
            view.arm_label = "arm"
            bump("arm")
            if state.trajectory_id:
                total = durations.get(state.trajectory_id, 0.0)
                view.progress_pct = min(100.0, 100.0 * state.t / total) if total > 0 else 0.0
                view.execution = f"running {state.trajectory_id}: {state.t:.1f} s" + (
                    f" of {total:.1f} s" if total > 0 else "")
                bump("execution")

    def on_trajectory(trajectory: JointTrajectory) -> None:
        with lock:
            durations[trajectory.id] = trajectory.points[-1].t if trajectory.points else 0.0
            view.execution = f"trajectory {trajectory.id} for {trajectory.object or '?'} sent"
            view.progress_pct = 0.0
            bump("execution")

    def on_robot_result(result: ExecutionResult) -> None:
        with lock:
            if result.trajectory_id in reported:  # the executor's report (which follows it) came first: it stays
                return
            view.execution = (f"robot: {result.trajectory_id} {result.reason}"
                              f"{': ' + result.detail if result.detail else ''} after {result.duration_s:.1f} s")
            view.progress_pct = 100.0 if result.success else view.progress_pct
            bump("execution")

    def on_report(_key: str, payload: bytes, _sample, _received_ns: int) -> None:
        try:
            report = msgspec.msgpack.decode(payload)
        except msgspec.DecodeError:
            node.count("rejected")
            return
        if not isinstance(report, dict):
            return
        what = "picked" if report.get("success") else str(report.get("reason", "?"))
        detail = report.get("detail") or ""
        total = (report.get("timing_ms") or {}).get("total")
        with lock:
            if report.get("trajectory_id"):
                reported.add(str(report["trajectory_id"]))
            view.execution = (f"{report.get('object') or '?'}: {what}{': ' + detail if detail else ''}"
                              + (f", {total / 1000:.1f} s" if isinstance(total, int | float) else ""))
            bump("execution")

    def on_outcome(outcome: PickOutcome) -> None:
        with lock:
            view.outcome = f"outcome: {outcome.summary()}"
            bump("execution")

    def refresh_list() -> None:
        try:
            answer = node.call(cfg.call_key("list"), ProposalListRequest(header=Header()), ProposalList, 2.0)
        except Exception as exc:  # no operator node (yet): the list stays as it was, the page keeps running
            node.log.debug("proposals service: %s", exc)
            return
        with lock:
            view.proposals = list(answer.proposals)
            view.policy = answer.policy
            bump("proposals")

    def say(text: str) -> str:
        print(f"console: {text}", flush=True)
        return text

    def plan_object(label: str) -> str:
        if not label:
            return say("choose an object to plan")
        node.publish(cfg.output_key("plan"), PlanCommand(header=node.header(), object=label, by=params.by))
        return say(f"asked to plan {label}")

    def approve(plan_id: str) -> str:
        if not plan_id:
            return say("no proposal chosen")
        try:
            e = client.entry(plan_id)
            if e.blocker:
                raise OperatorRefused(plan_id, e.blocker)
        except OperatorRefused as exc:
            return say(f"refused: {exc}")
        node.publish(cfg.output_key("approvals"), Approval(header=node.header(), plan_id=plan_id, by=params.by))
        list_due.set()
        return say(f"approved {plan_id} as {params.by}")

    def reject(plan_id: str) -> str:
        if not plan_id:
            return say("no proposal chosen")
        try:
            client.entry(plan_id)
        except OperatorRefused as exc:
            return say(f"refused: {exc}")
        node.publish(cfg.output_key("rejections"), PlanRejection(header=node.header(), plan_id=plan_id, by=params.by,
                                                                  why="rejected on the console"))
        list_due.set()
        return say(f"rejected {plan_id} as {params.by}")

    def stop() -> str:
        from msgs.robot import StopCommand

        node.publish(cfg.output_key("stop"), StopCommand(header=node.header(), by=params.by, why="console stop"))
        return say(f"stop sent as {params.by}")

    subscriptions = (("objects", ObjectList, on_objects, True), ("plans", GraspPlan, on_plan, False),
                     ("depth", DepthImage, on_depth, True), ("joint_states", JointState, on_joints, True),
                     ("trajectory", JointTrajectory, on_trajectory, False),
                     ("robot_results", ExecutionResult, on_robot_result, False),
                     ("outcomes", PickOutcome, on_outcome, False))
    for port, kind, handler, latest in subscriptions:
        if cfg.has_input(port):
            node.subscribe(cfg.input_key(port), kind, handler, latest_only=latest)
    for port, kind in (("proposals", Proposal), ("approvals", Approval), ("rejections", PlanRejection)):
        if cfg.has_input(port):
            node.subscribe(cfg.input_key(port), kind, lambda _m: list_due.set())
    if cfg.has_input("results"):
        node.subscribe_raw(cfg.input_key("results"), on_report)

    if view.arm_points is None:  # until a robot speaks: the home posture, said as such
        view.arm_points, view.arm_label = arm_points(load_home().q), "arm at home (no joint states yet)"
        bump("arm")
    page = ConsolePage(params.host, params.port, on_plan=plan_object, on_approve=approve, on_reject=reject,
                       on_stop=stop, title=f"glovebox {node.ns}")
    address = f"http://{params.host}:{page.port}/"
    node.log.info("operator console on %s", address)
    print(f"operator console on {address}", flush=True)

    def list_loop() -> None:
        while not node.stopping.is_set():
            refresh_list()
            list_due.wait(params.list_period_s)
            list_due.clear()
            time.sleep(0.05)  # let the operator node take the message before asking again

    threading.Thread(target=list_loop, name="proposals", daemon=True).start()
    node.ready()
    period = 1.0 / params.update_hz
    try:
        while not node.wait(period):
            with lock:
                age_ms = (time.time_ns() - last_frame["stamp_ns"]) / 1e6 if last_frame["stamp_ns"] else None
                view.frame = (f"perception frame #{last_frame['seq']}, {age_ms:.0f} ms ago" if age_ms is not None
                              else "waiting for the first perception frame")
                updated = page.render(view)
            node.count("page_updates", 1 if updated else 0)
            node.count("renders")
    finally:
        page.close()


def main(argv: list[str] | None = None) -> int:
    return run_node("console", main_loop, ConsoleParams, argv, describe=__doc__.splitlines()[0])


if __name__ == "__main__":
    exit_process(main())
