"""The operator policy end to end, as separate processes on real Zenoh: plans become proposals, `glovebox approve`
lists and approves them (refusing an unknown or already approved id with the reason), `glovebox reject` refuses
one, `glovebox stop` sends a StopCommand; every one of these is a message on its key."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import pytest
from helpers.launch import REPO, Launch, wait_until

from msgs import keys
from msgs.codec import decode, encode
from msgs.header import Header
from msgs.objects import DetectedObject, ObjectList
from msgs.operator import Approval, PlanRejection, Proposal
from msgs.robot import JointTrajectory, StopCommand
from nodes.runtime.session import open_zenoh

pytestmark = pytest.mark.integration
PATIENCE_S = 300.0  # ceiling of a wait on a condition, for a loaded machine


def glovebox(launch: Launch, *args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "nodes.cli.main", *args, "--namespace", launch.namespace, "--connect", launch.router,
           "--by", "tester"]
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=60)


class Heard:
    """Every message on the operator's and the stop keys, decoded."""

    def __init__(self, ns: str, router: str) -> None:
        self.session = open_zenoh("client", [router])
        self.messages: list = []
        self._lock = threading.Lock()
        self._subs = [self.session.declare_subscriber(key, self._take(kind)) for key, kind in (
            (keys.operator_proposals(ns), Proposal), (keys.operator_approvals(ns), Approval),
            (keys.operator_rejections(ns), PlanRejection), (keys.robot_stop(ns), StopCommand))]

    def _take(self, kind):
        def on_sample(sample) -> None:
            with self._lock:
                self.messages.append(decode(sample.payload.to_bytes(), kind))
        return on_sample

    def of(self, kind) -> list:
        with self._lock:
            return [m for m in self.messages if isinstance(m, kind)]

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self.session.close()


def test_operator_policy_proposals_approve_reject_stop(model_path):
    launch = Launch("--approval", "operator", "--set", "camera.rate_hz=5.0", "--table-every", "0", model=model_path)
    heard = None
    try:
        launch.wait_for(r"launch: approval operator \(--approval\)", 30)
        launch.wait_for(r"all nodes running", 90)
        heard = Heard(launch.namespace, launch.router)
        first = launch.wait_for(r"proposed as (\S+): waiting for an operator", 60).group(1)
        assert wait_until(lambda: len(json.loads(glovebox(launch, "approve", "--list", "--json").stdout)) >= 2, 30)
        listed = json.loads(glovebox(launch, "approve", "--list", "--json").stdout)
        assert {"id", "object", "strategy", "mode", "age_s"} <= set(listed[0])
        ids = [row["id"] for row in listed]
        assert first in ids
        second = next(i for i in ids if i != first)

        done = glovebox(launch, "approve", first)
        assert done.returncode == 0, done.stderr
        assert f"approved {first} as operator:tester" in done.stdout
        launch.wait_for(rf"\({first}\): approved by operator:tester", 20)
        assert wait_until(lambda: [a.plan_id for a in heard.of(Approval)] == [first], 10)

        again = glovebox(launch, "approve", first)
        assert again.returncode == 1 and f"refused: {first}: already approved by operator:tester" in again.stderr
        unknown = glovebox(launch, "approve", "ghost-000000")
        assert unknown.returncode == 1 and "refused: ghost-000000: unknown plan id (waiting:" in unknown.stderr
        assert [a.plan_id for a in heard.of(Approval)] == [first]  # refused ones publish nothing

        no = glovebox(launch, "reject", second, "--why", "too close to the wall")
        assert no.returncode == 0, no.stderr
        launch.wait_for(rf"{second}: rejected by operator:tester: too close to the wall", 20)
        late = glovebox(launch, "approve", second)
        assert late.returncode == 1 and "rejected by operator:tester: too close to the wall" in late.stderr
        remaining = {row["id"] for row in json.loads(glovebox(launch, "approve", "--list", "--json").stdout)}
        assert first not in remaining and second not in remaining

        halt = glovebox(launch, "stop", "--why", "test")
        assert halt.returncode == 0 and "stop sent as operator:tester" in halt.stdout
        assert wait_until(lambda: [(s.by, s.why) for s in heard.of(StopCommand)] == [("operator:tester", "test")], 10)
        assert [r.plan_id for r in heard.of(PlanRejection)] == [second]
    finally:
        if heard is not None:
            heard.close()
        launch.stop()


def test_an_approval_of_a_plan_whose_object_moved_is_refused_and_nothing_moves():
    """Perception here is the test: it publishes the frames (a small can), then the same can 2 cm away. The
    approval of the first plan is refused by the CLI (the proposals service says why) and, sent anyway on Zenoh,
    by the operator node, which plans the can again where it is now; the robot gets no trajectory until the new
    plan is approved."""
    launch = Launch("--approval", "operator", "--execute", "--only", "ik,planner,robot,executor,operator",
                    "--table-every", "0")
    session = None
    trajectories: list[str] = []
    try:
        launch.wait_for(r"all nodes running", 90)
        session = open_zenoh("client", [launch.router])
        sub = session.declare_subscriber(keys.robot_trajectory(launch.namespace),
                                         lambda s: trajectories.append(decode(s.payload.to_bytes(),
                                                                              JointTrajectory).id))
        seq = iter(range(1, 1_000_000))

        def frame(x: float) -> None:
            can = DetectedObject(label="small_can", primitive="cylinder", confidence=0.99, position=(x, 0.10, 0.0),
                                 radius=0.033, height=0.12)
            objects = ObjectList(header=Header(sender="perception", seq=next(seq), stamp_ns=time.time_ns(),
                                               frame_id="base_link"), objects=[can])
            session.put(keys.objects(launch.namespace), encode(objects))

        frame(0.45)
        first = launch.wait_for(r"small_can at \(0\.450, 0\.100, 0\.000\) m: .* proposed as ([\w-]+)", 60).group(1)
        for _ in range(3):  # the can has moved: several frames say so
            frame(0.47)
            time.sleep(0.2)
        refused = glovebox(launch, "approve", first)
        assert refused.returncode == 1 and f"refused: {first}: object moved 2.0 cm since planned" in refused.stderr
        session.put(keys.operator_approvals(launch.namespace),
                    encode(Approval(header=Header(sender="test", stamp_ns=time.time_ns()), plan_id=first,
                                    by="operator:tester")))
        launch.wait_for(rf"{first}: approval refused: object moved 2\.0 cm since planned; planning it again where it "
                        r"is now", 20)
        again = launch.wait_for(r"small_can at \(0\.470, 0\.100, 0\.000\) m: .* proposed as ([\w-]+)", 30).group(1)
        assert again != first

        done = glovebox(launch, "approve", again)
        assert done.returncode == 0, done.stderr
        launch.wait_for(r"\[operator\] small_can: ", PATIENCE_S)  # the pick's outcome, whatever it is
        # counted on the robot's key once the pick is over: one trajectory, the new plan's; nothing was sent for the
        # moved one (the executor handles one request at a time, so it would have come first)
        assert len(trajectories) == 1, (trajectories, launch.text[-2000:])
        sub.undeclare()
    finally:
        if session is not None:
            session.close()
        launch.stop()
