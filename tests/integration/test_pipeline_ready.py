"""Ready means ready: ``glovebox launch`` (real processes, a free loopback port, its own namespace) with a short camera
run; perception warmed up on the camera's own view before it said ready, and the camera started after that. The
node runs with ``drop_stale = false`` so it perceives every frame whatever the machine's speed, and the test checks
each frame got its object list, in order, with the scene's four objects. How many frames a busy machine skips with
``drop_stale`` is a measurement (docs/pipeline.md), not a test: it depends on the machine's speed."""

from __future__ import annotations

import re

import pytest
from helpers.launch import Launch

from msgs.camera import DepthImage
from msgs.codec import decode
from msgs.objects import ObjectList
from recordings.mcap_reader import read_messages

pytestmark = pytest.mark.integration

FRAMES = 15
RATE_HZ = 5.0
PATIENCE_S = 600.0  # ceiling of the whole run on a stalled machine


def test_a_launched_perception_warms_up_before_ready_and_perceives_every_frame(model_path, tmp_path):
    record = tmp_path / "run.mcap"
    launch = Launch("--frames", str(FRAMES), "--set", f"camera.rate_hz={RATE_HZ}", "--set",
                    "perception.drop_stale=false", "--record", str(record), model=model_path)
    assert launch.finish(PATIENCE_S) == 0, launch.text[-3000:]
    lines = launch.lines
    warmed = next(i for i, line in enumerate(lines) if "glovebox.perception INFO warmed up on" in line)
    ready = next(i for i, line in enumerate(lines) if "glovebox.perception INFO ready" in line)
    camera = next(i for i, line in enumerate(lines) if line.startswith("launch: camera starting"))
    assert warmed < ready < camera, "\n".join(lines[:80])
    assert "camera node 'camera' (sim)" in lines[warmed]

    row = [line for line in lines if re.match(r"perception\s+stopped", line)][-1]
    assert "warm_ups=1" in row, row

    ns = launch.namespace
    frames = [decode(m.payload, DepthImage) for m in read_messages(record, [f"{ns}/camera/kinect/depth"])]
    objects = [decode(m.payload, ObjectList) for m in read_messages(record, [f"{ns}/perception/objects"])]
    assert len(frames) == FRAMES
    assert [o.header.parent for o in objects] == [f.header.id for f in frames]  # each frame, in order
    assert all(len(o.objects) == 4 and not o.reason for o in objects), [o.reason for o in objects]
