"""The simulated Kinect renders the world as the robot's simulator has it (robots/world_truth.floor_placements →
SimulatedKinectSource.show_world): a held, airborne or tipped object not at all, an object that came to rest
elsewhere where it rests; small jitter does not re-render."""

from __future__ import annotations

import math

import numpy as np
import pytest

from msgs.geometry import Pose
from msgs.header import Header
from msgs.robot import ObjectPose, SimTruth
from robots.geometry import quaternion_from_yaw
from robots.world_truth import floor_placements


def _at(x, y, z=0.0, yaw_deg=0.0, orientation=None) -> Pose:
    q = orientation if orientation is not None else tuple(float(v) for v in quaternion_from_yaw(math.radians(yaw_deg)))
    return Pose((x, y, z), q)


def test_floor_placements_show_only_what_stands_on_the_floor():
    tipped = (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))  # 90° about x: lying on its side
    truth = SimTruth(header=Header(), held="small_can", objects=[
        ObjectPose("small_can", _at(0.45, 0.10, 0.0)), ObjectPose("medium_can", _at(0.40, -0.05, 0.0, 30.0)),
        ObjectPose("scale", _at(0.6, 0.15, 0.05)), ObjectPose("large_bowl", _at(0.55, -0.15, 0.0, orientation=tipped))])
    placed = floor_placements(truth)
    assert placed["small_can"] is None and placed["scale"] is None and placed["large_bowl"] is None
    assert placed["medium_can"] == pytest.approx((0.40, -0.05, 30.0))


def test_the_simulated_kinect_renders_objects_where_the_simulator_has_them():
    from perception.camera_sources.sim_camera import SimulatedKinectSource

    source = SimulatedKinectSource()
    before = next(source.frames()).depth.copy()
    assert source.show_world({"small_can": None, "not_in_the_scene": (0.3, 0.0, 0.0)}) is True
    labels = [o.label for o in source.truth()]
    assert "small_can" not in labels and len(labels) == 3
    gone = next(source.frames()).depth
    assert (np.abs(gone.astype(int) - before.astype(int)) > 20).sum() > 200  # its pixels see the floor
    assert source.show_world({"small_can": (0.45, 0.10, 0.0)}) is True  # back where it was
    assert [o.label for o in source.truth()].count("small_can") == 1
    assert source.show_world({"small_can": (0.453, 0.10, 0.5)}) is False  # jitter: no re-render
    assert source.show_world({"small_can": (0.47, 0.10, 0.0)}) is True  # pushed 2 cm
    can = next(o for o in source.truth() if o.label == "small_can")
    assert can.position[0] == pytest.approx(0.47)
