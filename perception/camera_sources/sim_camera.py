"""The simulated Kinect v1 (``perception.kinect_simulator.KinectSimulator``) as a camera source.

Parameters: ``scene`` (a scene TOML; "" = the default scene), ``seed`` (0), ``frames`` (0 = endless).
Frame i is ``simulator.render(i)``: uint16 millimetres, the scene's intrinsics and camera pose.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from typing import Any

from perception.camera_sources.frame import CameraFrame
from perception.camera_sources.params import check_known, get_int, get_str

_PARAMS = {"scene", "seed", "frames"}
KINECT_DEPTH_SCALE_M = 0.001
MOVED_M = 0.005
"""``show_world`` re-renders when an object moved more than this (metres)..."""
TURNED_DEG = 2.0
"""...or turned more than this (degrees), or appeared or vanished."""


class SimulatedKinectSource:
    def __init__(self, scene_path: str = "", seed: int = 0, frames: int = 0):
        from perception.kinect_simulator import KinectSimulator
        from perception.scene import Scene, default_scene_path

        path = scene_path or str(default_scene_path())
        self.seed = seed
        self.simulator = KinectSimulator(Scene.load(path), seed=seed)
        self.original = self.simulator.scene
        self.max_frames = int(frames)
        self.name = f"sim:{path} (seed {seed})"
        self._origin = f"sim:{path}"

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> SimulatedKinectSource:
        check_known(params, _PARAMS, "sim")
        return cls(get_str(params, "scene", "", "sim"), get_int(params, "seed", 0, "sim"),
                   get_int(params, "frames", 0, "sim"))

    def frames(self) -> Iterator[CameraFrame]:
        i = 0
        while self.max_frames <= 0 or i < self.max_frames:
            yield CameraFrame.of_depth(self.simulator.render(i), KINECT_DEPTH_SCALE_M, self.simulator.intrinsics,
                                       index=i, stamp_ns=time.time_ns(), camera_pose=self.simulator.camera_pose,
                                       origin=self._origin)
            i += 1

    def remove_object(self, name: str, near_xy: tuple[float, float] | None = None) -> bool:
        """Render from now on without object ``name`` (the one nearest ``near_xy``): the robot picked it up. True
        when the scene changed (the static raycast is redone, ~0.1 s)."""
        from perception.kinect_simulator import KinectSimulator

        scene = self.simulator.scene.without(name, near_xy)
        if scene is self.simulator.scene:
            return False
        self.simulator = KinectSimulator(scene, seed=self.seed, model=self.simulator.model,
                                         catalog=self.simulator.catalog, glovebox=self.simulator.glovebox)
        return True

    def show_world(self, placements: dict[str, tuple[float, float, float] | None]) -> bool:
        """Render the scene's objects where the robot's simulator has them: per name, standing at (x m, y m, yaw deg)
        or not at all (None: held, in the air, tipped over); objects of the scene the mapping does not name stay as
        the scene file has them, names the scene does not have are ignored. True when what is rendered changed by
        more than ``MOVED_M`` / ``TURNED_DEG`` (the static raycast is redone, ~0.1 s)."""
        import math

        import msgspec

        from perception.kinect_simulator import KinectSimulator
        from perception.scene import SceneObject

        objects = []
        for o in self.original.objects:
            if o.name not in placements:
                objects.append(o)
            elif placements[o.name] is not None:
                x, y, yaw = placements[o.name]
                objects.append(SceneObject(name=o.name, position=(x, y), yaw_deg=yaw))
        now = self.simulator.scene.objects
        same = len(now) == len(objects) and all(
            a.name == b.name and math.dist(a.position, b.position) <= MOVED_M
            and abs((a.yaw_deg - b.yaw_deg + 180.0) % 360.0 - 180.0) <= TURNED_DEG
            for a, b in zip(now, objects, strict=True))
        if same:
            return False
        scene = msgspec.structs.replace(self.simulator.scene, objects=objects)
        self.simulator = KinectSimulator(scene, seed=self.seed, model=self.simulator.model,
                                         catalog=self.simulator.catalog, glovebox=self.simulator.glovebox)
        return True

    def truth(self):
        """The ground truth (``msgs.DetectedObject`` list) of what the simulator renders."""
        return self.simulator.truth()

    def close(self) -> None:
        pass
