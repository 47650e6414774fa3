"""The camera that feeds a perception node, read from the pipeline file, as the view perception warms up on.

The producer of an input is the node whose output maps to the same key (the file says who talks to whom; the
perception node does not name its camera). Its ``params`` say what its frames look like: the simulated Kinect
renders its scene (``scene``/``seed`` or its ``sim`` table), so the warm-up renders that same scene; a file
camera gives its ``intrinsics`` and ``pose``; a RealSense reads its intrinsics from the device, so only its
``pose`` is known here. What cannot be told from the file (no producer, a camera table the camera itself will
refuse) gives the default Kinect's view and says why. Values set with ``launch --set camera.…`` reach the
camera's command line only, not this reading of the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from msgs.errors import GloveboxError
from nodes.runtime.config import NodeConfig
from nodes.runtime.pipeline_file import PipelineSpec
from perception.warm_up_view import WarmUpView

PORTS = ("depth", "points")
"""The perception node's input ports, each warmed up with the frames of its own kind."""


def producers(pipeline: PipelineSpec, key: str) -> list[str]:
    """The enabled nodes of ``pipeline`` with an output mapped to ``key`` (relative to the namespace)."""
    return [name for name, spec in pipeline.nodes.items() if spec.enabled and key in spec.outputs.values()]


def warm_up_views(pipeline: PipelineSpec | None, cfg: NodeConfig) -> tuple[list[WarmUpView], list[str]]:
    """(one view per mapped input port whose frames the pipeline file can describe, notes on what it could not).
    Without any mapped port that has a producer, the default Kinect's depth view."""
    views: list[WarmUpView] = []
    notes: list[str] = []
    for port in PORTS:
        if not cfg.has_input(port):
            continue
        key = cfg.inputs[port]
        names = producers(pipeline, key) if pipeline is not None else []
        if not names:
            continue
        try:
            views.append(camera_view(port, names[0], pipeline.nodes[names[0]].params, cfg.pipeline_dir))
        except (GloveboxError, TypeError, ValueError) as exc:
            notes.append(f"node {names[0]}'s frames on {key}: {exc}")
    if not views:
        notes.append("no node of the pipeline file sends its inputs a frame it can describe")
        views.append(WarmUpView(kind="depth"))
    return views, notes


def camera_view(kind: str, name: str, params: dict[str, Any], pipeline_dir: Path | None) -> WarmUpView:
    """The view of camera node ``name`` with ``params`` (its ``[nodes.<name>.params]``); frames of ``kind``."""
    from perception.camera_sources.extrinsics import pose_from_params
    from perception.camera_sources.intrinsics_file import intrinsics_from_mapping, load_intrinsics_file

    source = params.get("source", "sim")
    table = params.get(source)
    if source == "sim":
        table = table if table is not None else {k: params[k] for k in ("scene", "seed") if k in params}
        scene = str(table.get("scene", ""))
        return WarmUpView(kind=kind, scene_path=_resolve(scene, pipeline_dir), seed=int(table.get("seed", 0)),
                          source=f"camera node {name!r} (sim)")
    table = dict(table or {})
    pose = pose_from_params(table.get("pose"), f"node {name} pose")
    intrinsics = None
    spec = table.get("intrinsics")
    if isinstance(spec, dict):
        intrinsics, _ = intrinsics_from_mapping(spec, f"node {name} intrinsics")
    elif isinstance(spec, str) and spec:
        intrinsics = load_intrinsics_file(_resolve(spec, pipeline_dir)).intrinsics
    return WarmUpView(kind=kind, intrinsics=intrinsics, camera_pose=pose, source=f"camera node {name!r} ({source})")


def _resolve(path: str, base: Path | None) -> str:
    if path and base is not None and not Path(path).expanduser().is_absolute():
        return str(base / path)
    return path
