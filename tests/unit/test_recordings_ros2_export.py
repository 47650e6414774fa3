"""recordings.ros2_export and ``glovebox export ros2`` on small recordings written here: what lands on which
topic, the latched static frames, a message that cannot be converted, several cameras, and the refusals
(exit 2) for a missing, unreadable or unclosed recording and an output that is not new."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from msgs import CameraIntrinsics, DepthImage, DetectedObject, GraspPlan, Header, NDArray, ObjectList, Pose, encode
from msgs.robot import GripperState, JointState, JointTrajectory, TrajectoryPoint
from nodes.cli.main import main as glovebox
from recordings.mcap_writer import McapRecordWriter
from recordings.ros2_export import export_ros2
from recordings.ros2_messages import typestore
from recordings.ros2_topics import ROS2_TOPICS, Ros2Translation
from robots.robot_model import ARM_JOINTS, URDF_FILE

NS = "ex"
T0 = 1_797_944_839_000_000_000
LOOKING_DOWN = (1.0, 0.0, 0.0, 0.0)


def _header(sender: str, seq: int, t_ns: int, frame_id: str = "base_link") -> Header:
    return Header(sender=sender, seq=seq, stamp_ns=t_ns, frame_id=frame_id)


def _depth(seq: int, t_ns: int, camera: str = "kinect", x: float = 0.4) -> DepthImage:
    k = CameraIntrinsics(width=16, height=12, fx=10.0, fy=10.0, cx=7.5, cy=5.5)
    return DepthImage(header=_header("camera", seq, t_ns, f"{camera}_optical"), camera_id=camera, intrinsics=k,
                      camera_pose=Pose((x, 0.0, 1.0), LOOKING_DOWN),
                      depth=NDArray.from_numpy(np.full((12, 16), 1000, dtype=np.uint16)))


def write_recording(path: Path, *, bad_state: bool = False, second_camera: bool = False,
                    moved_camera: bool = False) -> None:
    """3 depth frames, 5 joint and gripper states, one object list, one plan and one trajectory."""
    with McapRecordWriter(path, NS) as w:
        for i in range(3):
            t = T0 + i * 33_000_000
            moved = moved_camera and i == 2
            w.write(f"{NS}/camera/kinect/depth", encode(_depth(i, t, x=0.5 if moved else 0.4)), log_time_ns=t + 1000)
            if second_camera:
                w.write(f"{NS}/camera/side/depth", encode(_depth(i, t, camera="side")), log_time_ns=t + 2000)
        for i in range(5):
            t = T0 + 10_000_000 + i * 20_000_000
            q = [0.1 * i] * 7
            w.write(f"{NS}/robot/gripper_state", encode(GripperState(header=_header("robot", i, t), mode="basic",
                                                                     opening=1.0 - 0.2 * i)), log_time_ns=t)
            w.write(f"{NS}/robot/joint_states", encode(JointState(header=_header("robot", i, t), names=list(ARM_JOINTS),
                                                                  position=q[:6] if bad_state and i == 3 else q)),
                    log_time_ns=t + 10)
        objects = ObjectList(header=_header("perception", 1, T0 + 50_000_000), objects=[
            DetectedObject(label="small_can", primitive="cylinder", confidence=0.9, position=(0.45, 0.1, 0.0),
                           radius=0.03, height=0.1)])
        w.write(f"{NS}/perception/objects", encode(objects), log_time_ns=T0 + 60_000_000)
        eef = Pose((0.45, 0.1, 0.16), (0.0, 0.7071068, 0.0, 0.7071068))
        plan = GraspPlan(header=_header("planner", 1, T0 + 70_000_000), success=True, reason="", object="small_can",
                         strategy="cylinder_top", mode="pinch", eef=eef, approach=Pose((0.45, 0.1, 0.26),
                                                                                       eef.orientation))
        w.write(f"{NS}/planner/plans", encode(plan), log_time_ns=T0 + 71_000_000)
        trajectory = JointTrajectory(header=_header("executor", 1, T0 + 80_000_000), id="tr-1",
                                     joint_names=list(ARM_JOINTS),
                                     points=[TrajectoryPoint(t=0.01 * i, q=[0.01 * i] * 7) for i in range(4)])
        w.write(f"{NS}/robot/trajectory", encode(trajectory), log_time_ns=T0 + 81_000_000)


def read_bag(bag: Path) -> dict[str, list[tuple[int, object]]]:
    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([bag], default_typestore=typestore()) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, reader.deserialize(raw, connection.msgtype)))
    return out


def test_every_topic_with_one_message_per_source_message(tmp_path):
    run = tmp_path / "run.mcap"
    write_recording(run)
    before = hashlib.sha256(run.read_bytes()).hexdigest()
    report = export_ros2(run, tmp_path / "bag")
    topics = read_bag(tmp_path / "bag")
    assert set(topics) == set(ROS2_TOPICS) and not report.skipped
    assert {t: len(m) for t, m in topics.items()} == report.messages == {
        "/joint_states": 5, "/tf": 5, "/tf_static": 2, "/robot_description": 1, "/camera/depth/image_raw": 3,
        "/camera/depth/camera_info": 3, "/camera/depth/points": 3, "/glovebox/objects": 1, "/glovebox/grasps": 1,
        "/glovebox/trajectory": 1}
    assert hashlib.sha256(run.read_bytes()).hexdigest() == before  # the recording is only read
    # written at the recording's log times, stamped with the messages' own stamps
    t, state = topics["/joint_states"][0]
    assert t == T0 + 10_000_010 and state.header.stamp.sec * 10**9 + state.header.stamp.nanosec == T0 + 10_000_000
    # the gripper state just before each joint state rides along
    assert [float(s.position[7]) for _, s in topics["/joint_states"]] == pytest.approx([1.0, 0.8, 0.6, 0.4, 0.2])
    tf = topics["/tf"][4][1]
    assert [x.child_frame_id for x in tf.transforms] == ["link_s", "link_l", "link_e", "link_u", "link_r",
                                                         "link_b", "link_t"]
    assert topics["/robot_description"][0][1].data == URDF_FILE.read_text(encoding="utf-8")


def test_tf_static_holds_every_static_frame_each_time_a_camera_moves(tmp_path):
    run = tmp_path / "run.mcap"
    write_recording(run, moved_camera=True)
    export_ros2(run, tmp_path / "bag")
    statics = [m for _, m in read_bag(tmp_path / "bag")["/tf_static"]]
    # start (URDF), first kinect frame, the moved kinect frame; the last alone rebuilds the whole static tree
    assert len(statics) == 3
    last = {x.child_frame_id: x for x in statics[-1].transforms}
    assert {"tool0", "gripper_palm", "gripper_tcp", "finger_a", "kinect_optical"} <= set(last)
    assert last["kinect_optical"].transform.translation.x == pytest.approx(0.5)
    assert "kinect_optical" not in {x.child_frame_id for x in statics[0].transforms}


def test_several_cameras_get_a_topic_each(tmp_path):
    run = tmp_path / "run.mcap"
    write_recording(run, second_camera=True)
    export_ros2(run, tmp_path / "bag")
    topics = read_bag(tmp_path / "bag")
    for camera in ("kinect", "side"):
        images = topics[f"/camera/{camera}/depth/image_raw"]
        assert len(images) == 3 and {m.header.frame_id for _, m in images} == {f"{camera}_optical"}
    assert "/camera/depth/image_raw" not in topics


def test_a_message_that_cannot_be_converted_is_skipped_counted_and_the_exit_is_1(tmp_path, capsys):
    run = tmp_path / "run.mcap"
    write_recording(run, bad_state=True)
    assert glovebox(["export", "ros2", "--quiet", str(run), str(tmp_path / "bag")]) == 1
    err = capsys.readouterr().err
    assert "1 message(s) on robot/joint_states not converted" in err and "6 positions" in err
    topics = read_bag(tmp_path / "bag")
    assert len(topics["/joint_states"]) == 4 and len(topics["/camera/depth/image_raw"]) == 3


def test_refusals_exit_2_with_the_reason_and_write_nothing(tmp_path, capsys):
    run = tmp_path / "run.mcap"
    write_recording(run)
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file at all")
    unclosed = tmp_path / "unclosed.mcap"
    unclosed.write_bytes(run.read_bytes()[:-200])  # footer and summary cut off
    cases = [([str(tmp_path / "missing.mcap"), str(tmp_path / "b1")], "no recording at"),
             ([str(garbage), str(tmp_path / "b2")], "not an MCAP file"),
             ([str(unclosed), str(tmp_path / "b3")], "glovebox salvage"),
             ([str(run), str(full)], "exists and is not an empty directory"),
             ([str(run), str(full / "keep.txt")], "exists and is not an empty directory"),
             (["--cloud-stride", "0", str(run), str(tmp_path / "b4")], "stride")]
    for argv, reason in cases:
        assert glovebox(["export", "ros2", *argv]) == 2, argv
        assert reason in capsys.readouterr().err, argv
    assert not any((tmp_path / b).exists() for b in ("b1", "b2", "b3", "b4"))
    assert [p.name for p in full.iterdir()] == ["keep.txt"]


def test_an_empty_output_directory_is_used(tmp_path, capsys):
    run = tmp_path / "run.mcap"
    write_recording(run)
    (tmp_path / "bag").mkdir()
    assert glovebox(["export", "ros2", str(run), str(tmp_path / "bag")]) == 0
    out = capsys.readouterr().out
    assert "/glovebox/trajectory" in out and "jazzy" in out
    assert sorted(p.name for p in (tmp_path / "bag").iterdir()) == ["bag.mcap", "metadata.yaml"]


def test_the_translation_a_live_node_would_use_keeps_state_only_from_messages_it_converted():
    translation = Ros2Translation(URDF_FILE.read_text(encoding="utf-8"), ["kinect"])
    assert [topic for topic, _ in translation.start(T0)] == ["/robot_description", "/tf_static"]
    assert translation.translate("status/camera", b"\x80") == []  # a key it does not translate
    first = translation.translate("camera/kinect/depth", encode(_depth(0, T0)))
    assert [topic for topic, _ in first] == ["/tf_static", "/camera/depth/image_raw", "/camera/depth/camera_info",
                                            "/camera/depth/points"]
    broken = _depth(1, T0, x=0.9)
    broken = DepthImage(header=broken.header, camera_id="kinect", intrinsics=CameraIntrinsics(width=3, height=3),
                        camera_pose=broken.camera_pose, depth=broken.depth)  # 16 × 12 pixels, 3 × 3 intrinsics
    with pytest.raises(ValueError, match="intrinsics"):
        translation.translate("camera/kinect/depth", encode(broken))
    # the refused frame's new pose was not taken: the next frame at the old pose adds no /tf_static
    assert [topic for topic, _ in translation.translate("camera/kinect/depth", encode(_depth(2, T0)))][0] == \
        "/camera/depth/image_raw"
