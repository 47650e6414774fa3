"""Perception node: depth frames (port ``depth``) or point clouds (port ``points``), whichever the pipeline
file maps, in; identified objects (port ``objects``) out, via ``perception.pipeline.Perception``.

A cloud with a ``camera_pose`` is moved into the base frame first (p_base = R p + t, the sensor at t); one
without is perceived in its own frame (sensor at its origin) and its objects carry the cloud's ``frame_id``.
Before saying ready the node warms up: the whole pipeline once per mapped input on a simulated frame like the
camera's (``nodes.perception_warm_up``), so the first real frames find kernels and caches warm (``warm_ups``).

Each ``ObjectList`` has the frame's id as ``header.parent`` and perception's per-stage ``timing_ms``; an empty
list carries the ``reason``. A frame perception cannot process gets an empty list with the reason, and the
node keeps going. Parameters: ``PerceptionParams``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Annotated, Any

import msgspec

from msgs.camera import DepthImage, PointCloud
from msgs.errors import GloveboxError
from msgs.header import ROBOT_FRAME
from msgs.objects import ObjectList
from nodes.runtime.config import PortError
from nodes.runtime.node import Node, exit_process, run_node
from nodes.runtime.params import NodeParams


class PerceptionParams(NodeParams):
    """The perception node's ``[nodes.<name>.params]``."""

    camera_id: str = "kinect"
    """The camera whose frames this node perceives (for the pipeline file's reader; the keys are its ports)."""
    model_path: str = ""
    """Object model file ("" = perception's default, the committed perception/model.npz)."""
    drop_stale: bool = True
    """When frames arrive faster than perception runs, work on the newest and count the others as
    ``skipped``, so latency stays one frame instead of growing without bound."""
    min_confidence: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.0
    """A catalog label whose calibrated confidence (probability that the label is right) is below this becomes
    ``unknown`` (it keeps its measured primitive and sizes)."""
    calibration_path: str = ""
    """Confidence calibration file ("" = the committed perception/confidence_calibration.json; with a custom
    ``model_path`` and no calibration, confidence is the classifier's raw score)."""


PARAMS = PerceptionParams


def main_loop(node: Node, params: PerceptionParams) -> None:
    from perception.pipeline import Perception
    from perception.sensor_input import depth_in_millimetres, points_in_base_frame

    cfg = node.cfg
    if not (cfg.has_input("depth") or cfg.has_input("points")):
        raise PortError(node.name, "inputs", "depth", cfg.inputs)  # one of depth / points is needed
    objects_key = cfg.output_key("objects")
    perception = Perception(model_path=params.model_path or None, min_confidence=params.min_confidence,
                            calibration_path=params.calibration_path or None)
    lock = threading.Lock()  # one Perception, two input ports
    warm_up(node, perception)

    def publish_objects(parent: str, perceive: Callable[[], tuple[str, Any]]) -> None:
        """Publish the objects ``perceive()`` found as (frame id, perception result), parent ``parent``;
        a frame it cannot process gives an empty list with the reason, never silence."""
        try:
            frame_id, result = perceive()
            objects = ObjectList(
                header=node.header(frame_id=frame_id, parent=parent),
                objects=list(result.objects),
                timing_ms=dict(result.timing_ms),
                reason=result.reason,
            )
        except GloveboxError as exc:
            node.count("failed_frames")
            objects = ObjectList(header=node.header(parent=parent), objects=[], reason=str(exc))
        except Exception as exc:  # a perception bug on one frame: counted, logged and said downstream
            node.count("errors")
            node.log.exception("perception failed on frame %s", parent)
            reason = f"internal error: {type(exc).__name__}: {exc}"
            objects = ObjectList(header=node.header(parent=parent), objects=[], reason=reason)
        node.publish(objects_key, objects)

    def on_depth(frame: DepthImage) -> None:
        def perceive() -> tuple[str, Any]:
            depth = depth_in_millimetres(frame.depth.to_numpy(), frame.depth_scale_m)
            with lock:
                return ROBOT_FRAME, perception.from_depth(depth, frame.intrinsics, frame.camera_pose)

        publish_objects(frame.header.id, perceive)

    def on_points(cloud: PointCloud) -> None:
        def perceive() -> tuple[str, Any]:
            points, sensor_origin, in_base = points_in_base_frame(cloud.points.to_numpy(), cloud.camera_pose)
            frame_id = ROBOT_FRAME if in_base else cloud.header.frame_id
            with lock:
                return frame_id, perception.from_points(points, sensor_origin_m=sensor_origin)

        publish_objects(cloud.header.id, perceive)

    if cfg.has_input("depth"):
        node.subscribe(cfg.input_key("depth"), DepthImage, on_depth, latest_only=params.drop_stale)
    if cfg.has_input("points"):
        node.subscribe(cfg.input_key("points"), PointCloud, on_points, latest_only=params.drop_stale)
    node.ready()
    node.wait()


def warm_up(node: Node, perception: Any) -> None:
    """``perception.warm_up`` on the view of each camera feeding the node (``nodes.perception_warm_up``), logged
    with what it cost; a warm-up that fails is logged and the node starts cold rather than not at all."""
    import time

    from nodes.perception_warm_up import warm_up_views

    views, notes = warm_up_views(node.pipeline, node.cfg)
    for note in notes:
        node.log.info("warm-up: %s; warming up on the default Kinect's frame", note)
    for view in views:
        started = time.perf_counter()
        try:
            result = perception.warm_up(view)
        except Exception as exc:  # a warm-up is an optimisation: its failure must not keep perception down
            node.count("errors")
            node.log.exception("warm-up on %s failed: %s", view.source, exc)
            continue
        node.count("warm_ups")
        node.log.info("warmed up on a simulated %s frame of %s in %.0f ms (%d objects; first frame's stages: %s)",
                      view.kind, view.source, (time.perf_counter() - started) * 1e3, len(result.objects),
                      " ".join(f"{k}={v:.0f}" for k, v in result.timing_ms.items()))


def main(argv: list[str] | None = None) -> int:
    return run_node("perception", main_loop, PerceptionParams, argv, describe=__doc__.splitlines()[0])


if __name__ == "__main__":
    exit_process(main())
