"""A glovebox recording as a ROS 2 bag (rosbag2 directory: ``metadata.yaml`` and an MCAP with profile ``ros2``,
CDR messages and ``ros2msg`` schemas), written by rosbags' writer; the recording itself is only read.

Messages are read with ``recordings.mcap_reader`` in log-time order, converted by ``recordings.ros2_messages``
and ``recordings.ros2_markers``, and written at their log time. Topics (``ROS2_TOPICS``): ``/joint_states``
and ``/tf`` (one each per recorded joint state), ``/tf_static`` (the URDF's fixed joints at the start, and
again with every camera frame when a camera's pose first appears or changes), ``/robot_description``
(once), the camera's image, camera info and cloud (``/camera/depth/…`` for one camera,
``/camera/<id>/depth/…`` for several), ``/glovebox/objects``, ``/glovebox/grasps`` and
``/glovebox/trajectory``. A message that cannot be converted is skipped, counted per key and logged; the
export goes on.
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import msgspec
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from msgs.camera import DepthImage, PointCloud
from msgs.codec import decode
from msgs.errors import GloveboxError
from msgs.grasp import GraspPlan
from msgs.objects import ObjectList
from msgs.robot import GripperState, JointState, JointTrajectory
from recordings import ros2_markers, ros2_messages
from recordings.key_filter import any_key_matches
from recordings.mcap_reader import RecordedMessage, read_messages, recording_info
from recordings.mcap_writer import MESSAGE_ENCODING
from robots.robot_model import URDF_FILE
from robots.urdf_frames import FrameTransform, fixed_transforms, moving_transforms, read_urdf_joints

log = logging.getLogger("glovebox.recordings.ros2_export")

ROS2_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/robot_description": "std_msgs/msg/String",
    "/camera/depth/image_raw": "sensor_msgs/msg/Image",
    "/camera/depth/camera_info": "sensor_msgs/msg/CameraInfo",
    "/camera/depth/points": "sensor_msgs/msg/PointCloud2",
    "/glovebox/objects": "visualization_msgs/msg/MarkerArray",
    "/glovebox/grasps": "visualization_msgs/msg/MarkerArray",
    "/glovebox/trajectory": "trajectory_msgs/msg/JointTrajectory",
}
"""Every topic of an export (camera topics named for one camera) and its ROS 2 message type."""

LATCHED_TOPICS = ("/tf_static", "/robot_description")
"""Topics offered transient-local (latched), so a late subscriber (rviz) still gets them on playback."""

DEFAULT_CLOUD_STRIDE_PX = 2
"""Every 2nd pixel in u and v of a depth frame goes into its cloud: 77k points (0.9 MB) from a VGA frame,
a quarter of the full 3.7 MB."""

# the keys read, relative to the namespace ("*": one key chunk)
_SOURCE_KEYS = ("robot/joint_states", "robot/gripper_state", "camera/*/depth", "camera/*/points",
                "perception/objects", "planner/plans", "robot/trajectory")

_INFINITE = QosTime(sec=9223372036, nsec=854775807)  # rmw's "no limit", as `ros2 bag record` writes it


class Ros2ExportError(GloveboxError):
    """An export that cannot start: no or unreadable recording, an output that exists and is not empty."""


class Ros2ExportReport(msgspec.Struct, frozen=True):
    """What an export wrote: the bag directory ``bag``, ``messages`` per ROS 2 topic, the recording's ``source``
    messages per glovebox key (relative to the namespace) and the ``skipped`` ones per key with the first
    ``reason``; ``distro`` the ROS 2 distribution of the message definitions."""

    bag: str
    distro: str
    messages: dict[str, int]
    source: dict[str, int]
    skipped: dict[str, int]
    reasons: dict[str, str]


def _qos(latched: bool) -> Qos:
    return Qos(history=QosHistory.KEEP_LAST, depth=1 if latched else 10, reliability=QosReliability.RELIABLE,
               durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               deadline=_INFINITE, lifespan=_INFINITE, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=_INFINITE, avoid_ros_namespace_conventions=False)


def camera_topic_prefix(camera_id: str, camera_ids: list[str]) -> str:
    """``/camera`` when the recording has one camera, ``/camera/<camera_id>`` when it has several."""
    return "/camera" if len(camera_ids) <= 1 else f"/camera/{camera_id}"


def _check_paths(recording: Path, out: Path) -> None:
    if not recording.is_file():
        raise Ros2ExportError(f"no recording at {recording}")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise Ros2ExportError(f"{out} exists and is not an empty directory; give a new one")


class _BagWriter:
    """The rosbags writer with one connection per topic, declared at its first message."""

    def __init__(self, writer: Writer) -> None:
        self.writer = writer
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def write(self, topic: str, message, log_time_ns: int) -> None:
        typename = message.__msgtype__
        connection = self.connections.get(topic)
        if connection is None:
            connection = self.writer.add_connection(topic, typename, typestore=ros2_messages.typestore(),
                                                    offered_qos_profiles=[_qos(topic in LATCHED_TOPICS)])
            self.connections[topic] = connection
            self.counts[topic] = 0
        self.writer.write(connection, log_time_ns, ros2_messages.typestore().serialize_cdr(message, typename))
        self.counts[topic] += 1


class _Converter:
    """Turns one recorded message at a time into bag messages; keeps the latest gripper state and camera poses."""

    def __init__(self, bag: _BagWriter, namespace: str, camera_ids: list[str], cloud_stride_px: int) -> None:
        self.bag = bag
        self.namespace = namespace
        self.camera_ids = camera_ids
        self.cloud_stride_px = cloud_stride_px
        self.joints = read_urdf_joints(URDF_FILE.read_text(encoding="utf-8"))
        self.gripper: GripperState | None = None
        self.camera_poses: dict[str, FrameTransform] = {}

    def start(self, log_time_ns: int) -> None:
        """The robot description and the URDF's fixed frames, once, at the recording's first log time."""
        self.bag.write("/robot_description",
                       ros2_messages.robot_description_message(URDF_FILE.read_text(encoding="utf-8")), log_time_ns)
        self.bag.write("/tf_static", ros2_messages.tf_message(self._static(), log_time_ns), log_time_ns)

    def convert(self, relative: str, m: RecordedMessage) -> None:
        kind, *rest = relative.split("/")
        if relative == "robot/joint_states":
            state = decode(m.payload, JointState)
            self.bag.write("/joint_states", ros2_messages.joint_state_message(state, self.gripper), m.log_time_ns)
            positions = dict(zip(state.names, state.position, strict=True))
            self.bag.write("/tf", ros2_messages.tf_message(moving_transforms(self.joints, positions),
                                                           state.header.stamp_ns), m.log_time_ns)
        elif relative == "robot/gripper_state":
            self.gripper = decode(m.payload, GripperState)
        elif kind == "camera" and rest[-1] == "depth":
            depth = decode(m.payload, DepthImage)
            prefix = camera_topic_prefix(depth.camera_id, self.camera_ids)
            self._camera_frame(depth, m.log_time_ns)
            self.bag.write(f"{prefix}/depth/image_raw", ros2_messages.depth_image_message(depth), m.log_time_ns)
            self.bag.write(f"{prefix}/depth/camera_info", ros2_messages.camera_info_message(depth), m.log_time_ns)
            self.bag.write(f"{prefix}/depth/points", ros2_messages.depth_cloud_message(depth, self.cloud_stride_px),
                           m.log_time_ns)
        elif kind == "camera" and rest[-1] == "points":
            cloud = decode(m.payload, PointCloud)
            self._camera_frame(cloud, m.log_time_ns)
            self.bag.write(f"{camera_topic_prefix(cloud.camera_id, self.camera_ids)}/depth/points",
                           ros2_messages.point_cloud_message(cloud), m.log_time_ns)
        elif relative == "perception/objects":
            self.bag.write("/glovebox/objects", ros2_markers.objects_markers(decode(m.payload, ObjectList)),
                           m.log_time_ns)
        elif relative == "planner/plans":
            self.bag.write("/glovebox/grasps", ros2_markers.grasp_markers(decode(m.payload, GraspPlan)),
                           m.log_time_ns)
        elif relative == "robot/trajectory":
            self.bag.write("/glovebox/trajectory",
                           ros2_messages.joint_trajectory_message(decode(m.payload, JointTrajectory)), m.log_time_ns)

    def _camera_frame(self, frame: DepthImage | PointCloud, log_time_ns: int) -> None:
        """/tf_static again when a camera's pose first appears or changes. Each message holds every static
        frame (as tf2's static broadcaster sends them): a latched topic keeps only its last message."""
        transform = ros2_messages.camera_transform(frame)
        if transform is None or self.camera_poses.get(transform.child) == transform:
            return
        self.camera_poses[transform.child] = transform
        self.bag.write("/tf_static", ros2_messages.tf_message(self._static(), frame.header.stamp_ns), log_time_ns)

    def _static(self) -> list[FrameTransform]:
        return [*fixed_transforms(self.joints), *self.camera_poses.values()]


def _relative(namespace: str, key: str) -> str:
    return key[len(namespace) + 1:] if key.startswith(namespace + "/") else key


def _source_key(relative: str) -> str:
    """The source-key pattern a relative key counts under (camera ids folded into ``*``)."""
    parts = relative.split("/")
    return f"camera/*/{parts[2]}" if len(parts) == 3 and parts[0] == "camera" else relative


def export_ros2(recording: str | Path, out: str | Path, *, cloud_stride_px: int = DEFAULT_CLOUD_STRIDE_PX,
                compress: bool = True, progress: bool = False) -> Ros2ExportReport:
    """Write the ROS 2 bag of ``recording`` (a cleanly closed glovebox MCAP) into the new directory ``out``
    (absent or empty). ``cloud_stride_px``: pixel stride of the clouds from depth frames. ``compress``: zstd
    chunks in the MCAP (what rosbag2's MCAP storage and Foxglove read as they are). ``progress``: a tqdm bar on
    stderr (when it is a terminal). Raises Ros2ExportError (or RecordingError) before writing anything
    when the recording is missing, unreadable or not closed, or ``out`` is not new; on any other failure the
    partial bag is removed."""
    from tqdm import tqdm

    recording, out = Path(recording), Path(out)
    _check_paths(recording, out)
    if cloud_stride_px < 1:
        raise Ros2ExportError(f"cloud stride must be ≥ 1 pixel, got {cloud_stride_px}")
    info = recording_info(recording)
    if not info.complete:
        raise Ros2ExportError(f"{recording} is not a closed recording ({info.damage or 'no footer'}); recover it "
                              f"with `glovebox salvage {recording} FIXED.mcap` first")
    namespace = info.namespace or (info.channels[0].key.split("/")[0] if info.channels else "")
    patterns = [f"{namespace}/{k}" for k in _SOURCE_KEYS]
    wanted = [c for c in info.channels if c.message_encoding == MESSAGE_ENCODING and any_key_matches(patterns, c.key)]
    camera_ids = sorted({_relative(namespace, c.key).split("/")[1] for c in wanted
                         if _relative(namespace, c.key).startswith("camera/")})
    if out.exists():
        out.rmdir()  # empty (checked): rosbags' writer creates the directory itself
    source: dict[str, int] = {}
    skipped: dict[str, int] = {}
    reasons: dict[str, str] = {}
    writer = Writer(out, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
    if compress:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.set_custom_data("glovebox.recording", recording.name)
    writer.set_custom_data("glovebox.namespace", namespace)
    bag = _BagWriter(writer)
    try:
        writer.open()
        converter = _Converter(bag, namespace, camera_ids, cloud_stride_px)
        converter.start(info.start_ns)
        with tqdm(total=sum(c.messages for c in wanted), unit="msg", desc=f"export {recording.name}",
                  disable=None if progress else True, leave=False) as bar:
            for m in read_messages(recording, keys=patterns):
                relative = _relative(namespace, m.key)
                key = _source_key(relative)
                source[key] = source.get(key, 0) + 1
                try:
                    converter.convert(relative, m)
                except (GloveboxError, ValueError, KeyError, IndexError) as exc:
                    skipped[key] = skipped.get(key, 0) + 1
                    reasons.setdefault(key, str(exc))
                    if skipped[key] <= 3:
                        log.warning("skipped a message on %s at %d ns: %s", m.key, m.log_time_ns, exc)
                bar.update()
        writer.close()
    except BaseException:
        writer.abort()
        shutil.rmtree(out, ignore_errors=True)
        raise
    return Ros2ExportReport(bag=str(out), distro=ros2_messages.ROS_DISTRO, messages=dict(bag.counts), source=source,
                            skipped=skipped, reasons=reasons)
