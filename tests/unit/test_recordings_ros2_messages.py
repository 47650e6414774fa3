"""recordings.ros2_messages and recordings.ros2_markers: glovebox structs as ROS 2 messages, each taken through
CDR and back with rosbags (what a ROS 2 node would receive), and the type hashes a ROS 2 Jazzy system reports."""

from __future__ import annotations

import math

import numpy as np
import pytest

from msgs import CameraIntrinsics, DepthImage, DetectedObject, GraspPlan, Header, NDArray, ObjectList, Pose
from msgs.camera import PointCloud
from msgs.robot import GripperState, JointState, JointTrajectory, TrajectoryPoint
from recordings import ros2_markers, ros2_messages
from recordings.ros2_messages import typestore
from robots.geometry import quaternion_from_yaw, rotation_from_quaternion
from robots.robot_model import ARM_JOINTS

STAMP_NS = 1_797_944_839_606_221_550
LOOKING_DOWN = (1.0, 0.0, 0.0, 0.0)

# RIHS01 type hashes as `ros2 topic info -v` prints them on ROS 2 Jazzy (rosidl's hash of each type description)
JAZZY_HASHES = {
    "sensor_msgs/msg/JointState": "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    "tf2_msgs/msg/TFMessage": "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    "std_msgs/msg/String": "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    "sensor_msgs/msg/Image": "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
    "sensor_msgs/msg/CameraInfo": "RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275",
    "sensor_msgs/msg/PointCloud2": "RIHS01_9198cabf7da3796ae6fe19c4cb3bdd3525492988c70522628af5daa124bae2b5",
    "visualization_msgs/msg/MarkerArray": "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
    "trajectory_msgs/msg/JointTrajectory": "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e",
}


def through_cdr(message):
    """The message as a ROS 2 subscriber gets it: CDR bytes deserialised."""
    name = message.__msgtype__
    return typestore().deserialize_cdr(typestore().serialize_cdr(message, name), name)


def header(frame_id: str = "base_link", stamp_ns: int = STAMP_NS) -> Header:
    return Header(sender="t", seq=1, stamp_ns=stamp_ns, frame_id=frame_id)


def depth_frame(depth: np.ndarray, k: CameraIntrinsics, scale: float = 0.001) -> DepthImage:
    return DepthImage(header=header("kinect_optical"), camera_id="kinect", intrinsics=k,
                      camera_pose=Pose((0.4, 0.0, 1.0), LOOKING_DOWN), depth=NDArray.from_numpy(depth),
                      depth_scale_m=scale)


def cloud_points(message) -> np.ndarray:
    """(height, width, n_fields) float32 of a PointCloud2 whose fields are all float32."""
    n = message.point_step // 4
    return np.frombuffer(message.data.tobytes(), dtype="<f4").reshape(message.height, message.width, n)


@pytest.mark.parametrize("name", sorted(JAZZY_HASHES))
def test_type_hashes_are_the_ros2_jazzy_ones(name):
    assert typestore().hash_rihs01(name) == JAZZY_HASHES[name]


def test_joint_state_round_trip():
    q = [0.3, -0.5, 0.2, -1.0, 0.4, 0.6, -0.2]
    state = JointState(header=header(), names=list(ARM_JOINTS), position=q, velocity=[0.1] * 7)
    back = through_cdr(ros2_messages.joint_state_message(state))
    assert list(back.name) == list(ARM_JOINTS)
    assert back.position.tolist() == q and back.velocity.tolist() == [0.1] * 7 and back.effort.size == 0
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == divmod(STAMP_NS, 10**9)
    assert back.header.frame_id == "base_link"


def test_joint_state_carries_the_gripper_after_the_arm():
    state = JointState(header=header(), names=list(ARM_JOINTS), position=[0.0] * 7, velocity=[0.0] * 7)
    gripper = GripperState(header=header(), mode="pinch", opening=0.25, finger_positions=[255, 0, 51])
    back = through_cdr(ros2_messages.joint_state_message(state, gripper))
    assert list(back.name) == [*ARM_JOINTS, "gripper_opening", "gripper_finger_a", "gripper_finger_b",
                               "gripper_finger_c"]
    np.testing.assert_allclose(back.position[7:], [0.25, 1.0, 0.0, 0.2])
    assert len(back.velocity) == len(back.name) and np.isnan(back.velocity[7:]).all()
    bare = through_cdr(ros2_messages.joint_state_message(
        JointState(header=header(), names=list(ARM_JOINTS), position=[0.0] * 7),
        GripperState(header=header(), mode="basic", opening=1.0)))
    assert list(bare.name)[7:] == ["gripper_opening"] and bare.velocity.size == 0


def test_joint_state_with_mismatched_lengths_is_refused():
    with pytest.raises(ValueError, match="7 names, 6 positions"):
        ros2_messages.joint_state_message(JointState(header=header(), names=list(ARM_JOINTS), position=[0.0] * 6))


def test_depth_cloud_fields_and_points_reproject_to_their_pixels():
    k = CameraIntrinsics(width=8, height=6, fx=4.0, fy=5.0, cx=3.5, cy=2.5)
    rng = np.random.default_rng(7)
    depth = rng.integers(300, 3000, size=(6, 8)).astype(np.uint16)
    depth[1, 2] = 0
    for stride in (1, 2):
        cloud = through_cdr(ros2_messages.depth_cloud_message(depth_frame(depth, k), stride))
        assert [(f.name, f.offset, f.datatype, f.count) for f in cloud.fields] == [
            ("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)]  # 7: PointField.FLOAT32
        assert cloud.point_step == 12 and cloud.row_step == 12 * cloud.width and not cloud.is_bigendian
        assert (cloud.height, cloud.width) == depth[::stride, ::stride].shape
        assert len(cloud.data) == cloud.row_step * cloud.height
        assert cloud.header.frame_id == "kinect_optical"
        assert cloud.is_dense == bool(depth[::stride, ::stride].all())  # the unread pixel is in the stride-1 cloud
        points = cloud_points(cloud)
        for row, col in [(0, 0), (2, 3), (cloud.height - 1, cloud.width - 1)]:
            x, y, z = points[row, col].astype(np.float64)
            u, v = col * stride, row * stride
            assert z == pytest.approx(depth[v, u] / 1000, rel=1e-6)
            # the pinhole model taken back: the point projects onto the pixel it came from
            assert (k.fx * x / z + k.cx, k.fy * y / z + k.cy) == pytest.approx((u, v), abs=1e-4)
    full = cloud_points(through_cdr(ros2_messages.depth_cloud_message(depth_frame(depth, k), 1)))
    assert np.isnan(full[1, 2]).all() and np.isfinite(np.delete(full.reshape(-1, 3), 1 * 8 + 2, axis=0)).all()


def test_recorded_cloud_with_colours_packs_rgb():
    points = np.array([[0.1, 0.2, 0.3], [1.0, -1.0, 2.0]], dtype=np.float32)
    colors = np.array([[255, 0, 16], [1, 2, 3]], dtype=np.uint8)
    cloud = PointCloud(header=header("file"), camera_id="file", points=NDArray.from_numpy(points),
                       colors=NDArray.from_numpy(colors))
    back = through_cdr(ros2_messages.point_cloud_message(cloud))
    assert [f.name for f in back.fields] == ["x", "y", "z", "rgb"] and back.point_step == 16
    assert (back.height, back.width, back.header.frame_id, back.is_dense) == (1, 2, "file", True)
    data = cloud_points(back)[0]
    np.testing.assert_array_equal(data[:, :3], points)
    packed = data[:, 3].copy().view("<u4")
    assert [((p >> 16) & 255, (p >> 8) & 255, p & 255) for p in packed.tolist()] == [(255, 0, 16), (1, 2, 3)]


def test_depth_image_is_the_recorded_millimetres_and_metres_otherwise():
    k = CameraIntrinsics(width=4, height=3)
    depth = np.arange(12, dtype=np.uint16).reshape(3, 4) * 100
    image = through_cdr(ros2_messages.depth_image_message(depth_frame(depth, k)))
    assert (image.encoding, image.height, image.width, image.step, image.is_bigendian) == ("16UC1", 3, 4, 8, 0)
    assert image.data.tobytes() == depth.astype("<u2").tobytes()
    metres = through_cdr(ros2_messages.depth_image_message(depth_frame(depth, k, scale=0.0001)))
    values = np.frombuffer(metres.data.tobytes(), dtype="<f4").reshape(3, 4)
    assert metres.encoding == "32FC1" and metres.step == 16 and np.isnan(values[0, 0])
    np.testing.assert_allclose(values.reshape(-1)[1:], depth.reshape(-1)[1:] * 0.0001, rtol=1e-6)


def test_camera_info_is_the_pinhole_model():
    k = CameraIntrinsics(width=640, height=480, fx=525.0, fy=520.0, cx=319.5, cy=239.5)
    info = through_cdr(ros2_messages.camera_info_message(depth_frame(np.zeros((480, 640), np.uint16), k)))
    kk = info.k.reshape(3, 3)
    # K maps an optical-frame point to homogeneous pixel coordinates: (u, v, 1) ~ K (x, y, z)
    u, v, w = kk @ np.array([0.2, -0.1, 1.5])
    assert (u / w, v / w) == pytest.approx((525.0 * 0.2 / 1.5 + 319.5, 520.0 * -0.1 / 1.5 + 239.5))
    np.testing.assert_array_equal(info.p.reshape(3, 4)[:, :3], kk)
    assert (info.width, info.height, info.distortion_model) == (640, 480, "plumb_bob")
    assert not info.d.any() and (info.r.reshape(3, 3) == np.eye(3)).all()


def test_camera_frame_comes_from_the_header_and_the_pose():
    k = CameraIntrinsics(width=4, height=3)
    frame = depth_frame(np.zeros((3, 4), np.uint16), k)
    transform = ros2_messages.camera_transform(frame)
    assert (transform.parent, transform.child, transform.pose) == ("base_link", "kinect_optical", frame.camera_pose)
    tf = through_cdr(ros2_messages.tf_message([transform], STAMP_NS)).transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id, tf.transform.rotation.x) == ("base_link", "kinect_optical", 1.0)
    unnamed = PointCloud(header=header("base_link"), camera_id="lidar", points=NDArray.from_numpy(
        np.zeros((1, 3), np.float32)))
    assert ros2_messages.camera_frame_id(unnamed) == "lidar_optical"
    assert ros2_messages.camera_transform(unnamed) is None


def test_trajectory_points_keep_their_joints_and_times():
    trajectory = JointTrajectory(header=header(), id="traj-1", joint_names=list(ARM_JOINTS), points=[
        TrajectoryPoint(t=0.0, q=[0.0] * 7), TrajectoryPoint(t=1.25, q=[0.1 * i for i in range(7)]),
        TrajectoryPoint(t=2.000000001, q=[-0.2] * 7)])
    back = through_cdr(ros2_messages.joint_trajectory_message(trajectory))
    assert list(back.joint_names) == list(ARM_JOINTS)
    assert [(p.time_from_start.sec, p.time_from_start.nanosec) for p in back.points] == [(0, 0), (1, 250_000_000),
                                                                                          (2, 1)]
    assert back.points[1].positions.tolist() == [0.1 * i for i in range(7)]
    bad = JointTrajectory(header=header(), id="bad", joint_names=list(ARM_JOINTS), points=[
        TrajectoryPoint(t=0.0, q=[0.0] * 6)])
    with pytest.raises(ValueError, match="6 joints"):
        ros2_messages.joint_trajectory_message(bad)


def test_objects_are_their_primitives_with_labels():
    objects = ObjectList(header=header(), objects=[
        DetectedObject(label="small_can", primitive="cylinder", confidence=0.9, position=(0.45, 0.1, 0.0),
                       radius=0.03, height=0.1),
        DetectedObject(label="unknown", primitive="box", confidence=0.4, position=(0.5, -0.2, 0.0), yaw_deg=30.0,
                       dimensions=(0.2, 0.15, 0.05)),
    ])
    markers = through_cdr(ros2_markers.objects_markers(objects)).markers
    marker = typestore().types["visualization_msgs/msg/Marker"]
    assert markers[0].action == marker.DELETEALL  # replaces the previous frame's objects
    shapes = [m for m in markers if m.ns == "objects"]
    labels = [m for m in markers if m.ns == "object_labels"]
    assert [m.type for m in shapes] == [marker.CYLINDER, marker.CUBE] and len(labels) == 2
    can, box = shapes
    assert (can.scale.x, can.scale.y, can.scale.z) == pytest.approx((0.06, 0.06, 0.1))
    assert (can.pose.position.x, can.pose.position.z) == pytest.approx((0.45, 0.05))  # stands on its base point
    assert (box.pose.orientation.z, box.pose.orientation.w) == pytest.approx(quaternion_from_yaw(math.radians(30))[2:])
    assert box.color.r == 1.0 and can.color.r == pytest.approx(0.7)  # unknown objects orange
    assert [m.text for m in labels] == ["small_can (0.90)", "unknown (0.40)"]
    assert all(m.header.frame_id == "base_link" for m in markers)


def _plan(success: bool) -> GraspPlan:
    eef = Pose((0.45, 0.1, 0.16), (0.0, 0.7071068, 0.0, 0.7071068))  # +x pointing down
    approach = Pose((0.45, 0.1, 0.26), eef.orientation)
    detected = DetectedObject(label="small_can", primitive="cylinder", confidence=0.9, position=(0.45, 0.1, 0.0))
    if success:
        return GraspPlan(header=header(), success=True, reason="", object="small_can", strategy="cylinder_top",
                         mode="pinch", eef=eef, approach=approach, detected=detected)
    return GraspPlan(header=header(), success=False, reason="out of reach", object="small_can", detected=detected)


def test_grasp_arrows_end_at_the_poses_and_point_along_the_approach():
    plan = _plan(True)
    markers = through_cdr(ros2_markers.grasp_markers(plan)).markers
    marker = typestore().types["visualization_msgs/msg/Marker"]
    arrows = [m for m in markers if m.type == marker.ARROW]
    assert [m.id for m in arrows] == [0, 1] and {m.ns for m in markers} == {"grasp/small_can"}
    assert (arrows[0].color.b, arrows[1].color.r) == (1.0, 1.0)  # approach blue, grasp red
    for arrow, pose in zip(arrows, (plan.approach, plan.eef), strict=True):
        tail, tip = (np.array([p.x, p.y, p.z]) for p in arrow.points)
        np.testing.assert_allclose(tip, pose.position, atol=1e-12)
        direction = (tip - tail) / np.linalg.norm(tip - tail)
        np.testing.assert_allclose(direction, rotation_from_quaternion(pose.orientation)[:, 0], atol=1e-9)
        assert np.linalg.norm(tip - tail) == pytest.approx(ros2_markers.ARROW_LENGTH_M)
    assert markers[-1].text == "small_can: cylinder_top / pinch"


def test_a_failed_plan_removes_its_arrows_and_says_why():
    markers = through_cdr(ros2_markers.grasp_markers(_plan(False))).markers
    marker = typestore().types["visualization_msgs/msg/Marker"]
    assert [(m.id, m.action) for m in markers[:2]] == [(0, marker.DELETE), (1, marker.DELETE)]
    assert markers[2].text == "small_can: no grasp — out of reach"
    assert markers[2].pose.position.z == pytest.approx(0.12)
