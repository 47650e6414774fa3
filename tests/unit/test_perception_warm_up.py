"""Perception's warm-up: ``Perception.warm_up`` runs the whole pipeline on a simulated frame of the camera's view, so
the camera's first frame (decoded from the wire) finds every compiled kernel it needs; the view is read from the
pipeline file (the producer of the node's input); and the perception node warms up before it says ready."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.fake_node import NodeHarness

from msgs.camera import CameraIntrinsics, DepthImage
from msgs.codec import decode, encode
from msgs.geometry import Pose
from msgs.header import Header
from nodes import perception_node
from nodes.perception_warm_up import warm_up_views
from nodes.runtime.config import NodeConfig
from nodes.runtime.pipeline_file import load_pipeline
from perception import cloud_kernels, fit_kernels
from perception.pipeline import Perception
from perception.scene import Scene, default_scene_path
from perception.warm_up_view import WarmUpView, simulated_frame

STAGES = {"backproject", "floor", "cluster", "refill", "features", "identify", "pose"}
REPO_PIPELINES = "nodes/pipelines"


def _signatures() -> dict[str, list]:
    """Every compiled signature of perception's numba kernels."""
    out = {}
    for module in (fit_kernels, cloud_kernels):
        for name in dir(module):
            kernel = getattr(module, name)
            if hasattr(kernel, "signatures"):
                out[f"{module.__name__}.{name}"] = list(kernel.signatures)
    return out


@pytest.fixture(scope="module")
def perception() -> Perception:
    return Perception()


def test_the_warm_up_runs_every_stage_and_the_cameras_first_frame_compiles_nothing_more(perception):
    result = perception.warm_up(WarmUpView())
    assert perception.warm_ups >= 1
    assert STAGES <= set(result.timing_ms), result.timing_ms
    scene = Scene.load(default_scene_path())
    assert sorted(o.label for o in result.objects) == sorted(o.name for o in scene.objects)
    compiled = _signatures()
    # the camera's frame 0 as the perception node gets it: a DepthImage decoded from its bytes (read-only arrays)
    from perception.camera_sources import open_source_from_node_params
    from perception.camera_sources.messages import frame_to_message

    frame = next(open_source_from_node_params({}).frames())
    message = decode(encode(frame_to_message(frame, "kinect", Header())), DepthImage)
    first = perception.from_depth(message.depth.to_numpy(), message.intrinsics, message.camera_pose)
    assert len(first.objects) == len(scene.objects)
    new = {k: [s for s in v if s not in compiled.get(k, [])] for k, v in _signatures().items()}
    assert not any(new.values()), f"compiled in the first frame, not in the warm-up: {new}"


def test_a_points_view_warms_up_the_cloud_path(perception):
    result = perception.warm_up(WarmUpView(kind="points"))
    assert result.objects and {"floor", "cluster", "identify"} <= set(result.timing_ms), result


def test_a_views_intrinsics_and_pose_make_the_simulated_frame():
    pose = Scene.load(default_scene_path()).camera_pose()
    moved = Pose(position=(pose.position[0] + 0.05, pose.position[1], pose.position[2]), orientation=pose.orientation)
    small = CameraIntrinsics(width=320, height=240, fx=262.5, fy=262.5, cx=159.5, cy=119.5)
    frame = simulated_frame(WarmUpView(intrinsics=small, camera_pose=moved))
    assert frame.depth_mm.shape == (240, 320) and frame.depth_mm.dtype == np.uint16
    assert not frame.depth_mm.flags.writeable  # as a decoded message's array
    assert np.allclose(frame.camera_pose.position, moved.position)
    # the same rotation (a quaternion and its negative are one rotation)
    assert abs(abs(float(np.dot(frame.camera_pose.orientation, moved.orientation))) - 1.0) < 1e-9


def _config(pipeline, name: str) -> NodeConfig:
    spec = pipeline.nodes[name]
    return NodeConfig(name=name, inputs=dict(spec.inputs), pipeline_dir=pipeline.path.parent)


def test_the_view_is_the_producer_of_the_nodes_input_in_the_pipeline_file():
    default = load_pipeline(None)
    views, notes = warm_up_views(default, _config(default, "perception"))
    assert notes == [] and [(v.kind, v.source) for v in views] == [("depth", "camera node 'camera' (sim)")]
    mug = load_pipeline(f"{REPO_PIPELINES}/mug_file_camera.toml")
    views, notes = warm_up_views(mug, _config(mug, "perception"))
    pose = mug.nodes["camera"].params["file"]["pose"]
    assert notes == [] and [v.kind for v in views] == ["points"]
    assert np.allclose(views[0].camera_pose.position, pose["position"])
    # nobody sends the input: the default Kinect's view, and the note says so
    lonely = NodeConfig(name="perception", inputs={"depth": "camera/elsewhere/depth"})
    views, notes = warm_up_views(default, lonely)
    assert views == [WarmUpView()] and "no node" in notes[0]


def test_the_perception_node_warms_up_before_it_says_ready():
    harness = NodeHarness("perception", namespace="harness")
    harness.node.pipeline = load_pipeline(None)
    at_ready: list[dict] = []
    ready = harness.node.ready

    def record_then_ready() -> None:
        at_ready.append(harness.node.counters)
        ready()

    harness.node.ready = record_then_ready
    harness.start(perception_node.main_loop, perception_node.PARAMS, timeout_s=600.0)
    try:
        assert at_ready and at_ready[0].get("warm_ups") == 1, at_ready
    finally:
        harness.stop()
