"""The batch IK check the planner calls: approach → grasp seeding, the line check, stop_at_first,
obstacles and the target, bad input, determinism."""

import math

import msgspec
import numpy as np
import pinocchio as pin
import pytest

from msgs.geometry import Pose
from msgs.header import Header
from msgs.ik import REASONS, IKBatchRequest, IKCandidate
from msgs.objects import Obstacle
from robots.ik_checker import InProcessIKChecker
from robots.robot_model import TCP_FRAME, URDF_PATH, fk_frame


def _quat(rotation) -> tuple[float, float, float, float]:
    return tuple(float(v) for v in pin.Quaternion(rotation).coeffs())


SIDE = _quat(pin.utils.rotate("x", math.pi / 2))  # approach +x, fingers close along y (A at +y)
DOWN = pin.utils.rotate("y", math.pi / 2)  # approach −z, fingers close along x (A at −x)
CAN = Obstacle(name="small_can", shape="cylinder", position=(0.55, 0.0, 0.0), radius=0.03, height=0.12)
SIDE_GRASP = IKCandidate(approach=Pose((0.45, 0.0, 0.08), SIDE), grasp=Pose((0.55, 0.0, 0.08), SIDE))
FAR = IKCandidate(approach=Pose((1.6, 0.0, 0.08), SIDE), grasp=Pose((1.7, 0.0, 0.08), SIDE))


def _request(candidates, **kw) -> IKBatchRequest:
    kw.setdefault("time_budget_ms", 200.0)  # correctness is tested here, not speed: load must not cut a search
    return IKBatchRequest(header=Header(sender="test", seq=7), candidates=candidates, **kw)


@pytest.fixture(scope="module")
def checker():
    return InProcessIKChecker()


def test_free_side_grasp_is_ok_and_the_grasp_is_seeded_from_the_approach(checker):
    result = checker.check(_request([SIDE_GRASP], target=CAN))
    assert result.urdf == URDF_PATH and result.tcp_frame == TCP_FRAME and result.error == ""
    assert result.header.parent == "test:7"
    (c,) = result.results
    assert c.ok and c.reason == "ok", c
    for pose, r in ((SIDE_GRASP.approach, c.approach), (SIDE_GRASP.grasp, c.grasp)):
        placement = fk_frame(np.array(r.q))
        assert np.linalg.norm(placement.translation - np.array(pose.position)) <= 1e-4
    # without the line check the grasp is what IK finds from the approach's joints, one short move away
    seeded = checker.solver.solve(SIDE_GRASP.grasp.position, SIDE_GRASP.grasp.orientation, c.approach.q, "basic",
                                  checker.scene("basic", [], CAN), 200.0)
    no_line = msgspec.structs.replace(SIDE_GRASP, check_line=False)
    assert checker.check(_request([no_line], target=CAN)).results[0].grasp.q == seeded.q
    assert np.max(np.abs(np.array(seeded.q) - np.array(c.approach.q))) < 1.0
    # with it, the joints the arm arrives with along the line: the same branch
    assert np.max(np.abs(np.array(c.grasp.q) - np.array(seeded.q))) < 0.05  # apart only along the self-motion


def test_an_obstacle_makes_the_free_candidate_collide(checker):
    # a cube in finger A's lane (+y side), beyond the can: the fingers reach it only at the grasp
    cube = Obstacle(name="neighbour", shape="box", position=(0.61, 0.09, 0.0), dimensions=(0.02, 0.02, 0.12))
    result = checker.check(_request([SIDE_GRASP], obstacles=[cube], target=CAN))
    (c,) = result.results
    assert not c.ok and c.reason == "collision"
    assert c.approach.ok and not c.grasp.ok
    assert "neighbour" in c.detail and c.detail.startswith("grasp:")


def test_the_can_as_an_obstacle_instead_of_the_target_blocks_a_wide_grasp_only_by_its_size(checker):
    fat = Obstacle(name="fat_can", shape="cylinder", position=(0.61, 0.0, 0.0), radius=0.085, height=0.12)
    assert checker.check(_request([SIDE_GRASP], target=fat)).results[0].ok  # fingers may surround the target
    blocked = checker.check(_request([SIDE_GRASP], obstacles=[fat])).results[0]
    assert not blocked.ok and blocked.reason == "collision"


def test_line_check_catches_an_obstacle_swept_through_only_between_approach_and_grasp(checker):
    # same TCP position, the gripper turned 1.2 rad about its (vertical) approach axis: finger A sweeps an arc;
    # a short post at the middle of that arc is clear of both end poses but not of the motion
    position = (0.45, 0.0, 0.10)
    start, end = DOWN, pin.utils.rotate("z", 1.2) @ DOWN
    candidate = IKCandidate(approach=Pose(position, _quat(start)), grasp=Pose(position, _quat(end)), mode="pinch")
    assert checker.check(_request([candidate])).results[0].ok
    mid = math.pi + 0.6
    post = Obstacle(name="post", shape="box", position=(0.45 + 0.09 * math.cos(mid), 0.09 * math.sin(mid), 0.0),
                    dimensions=(0.02, 0.02, 0.10), yaw_rad=mid)
    c = checker.check(_request([candidate], obstacles=[post])).results[0]
    assert c.approach.ok and c.grasp.ok
    assert not c.ok and c.reason == "line_blocked" and "post" in c.detail
    assert "other arm postures tried" in c.detail  # the post is in the way whatever the arm's posture
    unchecked = msgspec.structs.replace(candidate, check_line=False)
    assert checker.check(_request([unchecked], obstacles=[post])).results[0].ok


def test_stop_at_first_stops_after_the_first_feasible_candidate(checker):
    candidates = [FAR, SIDE_GRASP, SIDE_GRASP]
    all_results = checker.check(_request(candidates, target=CAN)).results
    assert [r.reason for r in all_results] == ["unreachable", "ok", "ok"]
    assert "out of reach" in all_results[0].detail
    first = checker.check(_request(candidates, target=CAN, stop_at_first=True)).results
    assert [r.reason for r in first] == ["unreachable", "ok"]


def _without_timing(result) -> dict:
    def strip(obj):
        if isinstance(obj, dict):
            return {k: strip(v) for k, v in obj.items() if k != "elapsed_ms"}
        if isinstance(obj, list):
            return [strip(v) for v in obj]
        return obj

    return strip(msgspec.to_builtins(result))


def test_same_request_same_result(checker):
    rng = np.random.default_rng(3)
    candidates = []
    for _ in range(6):
        x, y, yaw = rng.uniform(0.35, 0.6), rng.uniform(-0.3, 0.3), rng.uniform(-1, 1)
        q = _quat(pin.utils.rotate("z", yaw) @ pin.utils.rotate("x", math.pi / 2))
        d = np.array([math.cos(yaw), math.sin(yaw)]) * 0.1
        candidates.append(IKCandidate(approach=Pose((x - d[0], y - d[1], 0.1), q), grasp=Pose((x, y, 0.1), q)))
    request = _request(candidates, obstacles=[CAN])
    a = checker.check(request)
    b = InProcessIKChecker().check(request)
    assert _without_timing(a) == _without_timing(b)
    assert all(r.reason in REASONS for r in a.results)


def test_bad_input_gives_invalid_results_not_exceptions(checker):
    bad_seed = checker.check(_request([SIDE_GRASP], seed=[0.0] * 5))
    assert [r.reason for r in bad_seed.results] == ["invalid"] and "seed" in bad_seed.error
    bad_obstacle = Obstacle(name="blob", shape="sphere", position=(0.5, 0, 0), radius=0.1)
    result = checker.check(_request([SIDE_GRASP], obstacles=[bad_obstacle]))
    assert result.results[0].reason == "invalid" and "sphere" in result.error
    nan_pose = IKCandidate(approach=Pose((math.nan, 0.0, 0.1), SIDE), grasp=SIDE_GRASP.grasp)
    zero_quat = IKCandidate(approach=SIDE_GRASP.approach, grasp=Pose((0.55, 0.0, 0.08), (0.0, 0.0, 0.0, 0.0)))
    claw = msgspec.structs.replace(SIDE_GRASP, mode="claw")
    results = checker.check(_request([nan_pose, zero_quat, claw, SIDE_GRASP], target=CAN)).results
    assert [r.reason for r in results] == ["invalid", "invalid", "invalid", "ok"]
    assert "NaN" in results[0].detail and "unit norm" in results[1].detail and "claw" in results[2].detail


def _bytes_without_timing(result) -> bytes:
    def strip(obj):
        if isinstance(obj, dict):
            return {k: 0.0 if k == "elapsed_ms" else strip(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [strip(v) for v in obj]
        return obj

    return msgspec.json.encode(strip(msgspec.to_builtins(result)))


def test_a_request_gets_the_same_bytes_alone_and_after_other_scenes():
    # the checker keeps one collision model per mode and scene layout and loads each request's objects into
    # it: what it held before must not show in the answer
    cube = Obstacle(name="neighbour", shape="box", position=(0.61, 0.09, 0.0), dimensions=(0.02, 0.02, 0.12))
    position = (0.45, 0.0, 0.10)
    turned = _quat(pin.utils.rotate("z", 1.2) @ DOWN)
    turn = IKCandidate(approach=Pose(position, _quat(DOWN)), grasp=Pose(position, turned), mode="pinch")
    request = _request([SIDE_GRASP, turn, FAR, msgspec.structs.replace(SIDE_GRASP, mode="wide")], obstacles=[cube],
                       target=CAN)
    alone = InProcessIKChecker().check(request)
    assert [r.reason for r in alone.results] == ["collision", "ok", "unreachable", "collision"]
    # others first: the same layout (a box obstacle, a cylinder target) with other sizes and places, which
    # changes the verdicts, then other layouts
    same_layout = _request(request.candidates, obstacles=[msgspec.structs.replace(cube, position=(0.45, 0.3, 0.0),
                                                                                 dimensions=(0.3, 0.05, 0.5))],
                           target=msgspec.structs.replace(CAN, position=(0.61, 0.0, 0.0), radius=0.085))
    bowl = Obstacle(name="bowl", shape="bowl", position=(0.5, 0.1, 0.0), radius=0.1, height=0.08)
    others = [same_layout, _request(request.candidates, obstacles=[bowl, cube]), _request(request.candidates)]
    checker = InProcessIKChecker()
    before = [checker.check(r) for r in others]
    assert [r.reason for r in before[0].results] != [r.reason for r in alone.results]
    after = checker.check(request)
    assert _bytes_without_timing(after) == _bytes_without_timing(alone)
    checker.check(same_layout)
    assert _bytes_without_timing(checker.check(request)) == _bytes_without_timing(alone)


def test_a_lift_the_arm_cannot_follow_refuses_the_candidate_a_followable_one_does_not(checker):
    """The pick's lift (IKCandidate.lift_m): a leaning rim wrap of a small bowl near the edge of the reach solves
    at its approach and grasp poses, but the TCP cannot rise 10 cm from there; the side grasp can."""
    from planner.candidates import generate_candidates
    from planner.grasp_object import resolve_object
    from planner.grasp_planner import ik_batch
    from planner.grasp_requests import catalog_object, grasp_request

    detected = catalog_object("small_bowl", 0.658, 0.286, 0.0)
    obj = resolve_object(detected)
    request = grasp_request(detected)
    refused = []
    for c in generate_candidates(obj):
        if c.strategy != "bowl_rim" or c.rejection:
            continue
        batch = ik_batch(request, obj, [c])
        assert batch.candidates[0].lift_m == pytest.approx(0.10)
        with_lift = checker.check(batch).results[0]
        no_lift = checker.check(msgspec.structs.replace(
            batch, candidates=[msgspec.structs.replace(batch.candidates[0], lift_m=0.0)])).results[0]
        if no_lift.ok and not with_lift.ok:
            assert with_lift.reason == "line_blocked" and with_lift.detail.startswith("lift: ")
            refused.append(c.index)
    assert refused, "no rim wrap there solves without its lift and fails with it"
    lifted = checker.check(_request([msgspec.structs.replace(SIDE_GRASP, lift_m=0.10)], target=CAN)).results[0]
    assert lifted.ok, lifted.detail


@pytest.mark.parametrize("lift_m", [-0.01, 0.6, math.nan])
def test_a_bad_lift_is_invalid(checker, lift_m):
    r = checker.check(_request([msgspec.structs.replace(SIDE_GRASP, lift_m=lift_m)], target=CAN)).results[0]
    assert not r.ok and r.reason == "invalid" and "lift_m" in r.detail
