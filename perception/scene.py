"""Scenes: where the Kinect is and which catalog objects stand where on the glovebox floor.

A scene is a TOML file (units: metres and degrees; frame: robot base)::

    [camera]                      # Kinect pose; intrinsics default to a Kinect v1 at 640x480
    position = [-0.30, 0.45, 0.65]
    look_at  = [0.45, 0.00, 0.00]
    [[objects]]
    name = "small_can"            # a name from robots/objects.toml
    position = [0.45, 0.10]       # x, y on the glovebox floor
    yaw_deg = 30.0

Optional keys: ``camera.up`` (world up used to build the optical frame, default +z) and
``[camera.intrinsics]`` (``msgs.CameraIntrinsics`` fields).

The optical frame follows the pinhole convention of ``msgs.CameraIntrinsics``: z forward (towards
``look_at``), x right, y down. With f = unit(look_at - position) and up u:
x = unit(f × u), y = f × x, and R = [x y z] maps optical to base coordinates
(``robots.geometry.look_at_rotation``).
"""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import numpy as np

from msgs.camera import CameraIntrinsics
from msgs.errors import GloveboxError
from msgs.geometry import Pose
from msgs.toml_file import decode_toml_file
from robots.catalog import Catalog, default_catalog
from robots.geometry import look_at_rotation, quaternion_from_rotation

SCENES_DIR = Path(__file__).with_name("scenes")

#: Region where the arm reaches and random scenes place objects (base frame, metres).
REACH_X_M = (0.35, 0.65)
REACH_ABS_Y_M = 0.30
#: Minimum free gap between two objects' footprints in a random scene (metres).
MIN_GAP_M = 0.03


class CameraSpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    position: tuple[float, float, float] = (-0.30, 0.45, 0.65)
    look_at: tuple[float, float, float] = (0.45, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    intrinsics: CameraIntrinsics = CameraIntrinsics()


class SceneObject(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    name: str
    position: tuple[float, float]
    yaw_deg: float = 0.0


class Scene(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """A camera and the objects standing on the floor (z = floor_z = 0)."""

    camera: CameraSpec = CameraSpec()
    objects: list[SceneObject] = []

    @classmethod
    def load(cls, path: Path | str, catalog: Catalog | None = None) -> Scene:
        """Read a scene file strictly (``msgs.toml_file``: an unknown or mistyped key is refused naming its
        table and key) and validate it; raises GloveboxError with the reason on bad input."""
        path = Path(path)
        scene = decode_toml_file(path, cls, what="scene")
        scene.validate(catalog, where=f"scene {path}")
        return scene

    def dumps(self) -> str:
        """The scene as TOML text (round-trips through ``Scene.load``). Written here because
        msgspec's TOML encoder needs ``tomli_w``, a dependency for a dozen lines."""
        c = self.camera

        def vec(v) -> str:
            return "[" + ", ".join(repr(float(x)) for x in v) + "]"

        k = c.intrinsics
        lines = ["# units: metres and degrees; frame: robot base", "[camera]",
                 f"position = {vec(c.position)}", f"look_at = {vec(c.look_at)}", f"up = {vec(c.up)}", "",
                 "[camera.intrinsics]", f"width = {k.width}", f"height = {k.height}", f"fx = {float(k.fx)!r}",
                 f"fy = {float(k.fy)!r}", f"cx = {float(k.cx)!r}", f"cy = {float(k.cy)!r}"]
        for o in self.objects:
            lines += ["", "[[objects]]", f"name = {msgspec.json.encode(o.name).decode()}",
                      f"position = {vec(o.position)}", f"yaw_deg = {float(o.yaw_deg)!r}"]
        return "\n".join(lines) + "\n"

    def validate(self, catalog: Catalog | None = None, where: str = "scene") -> None:
        """Raises GloveboxError with the reason; names come from ``catalog`` (default: the catalog plus the
        distractors, ``perception.distractors.scene_vocabulary``)."""
        catalog = catalog or _vocabulary()
        c = self.camera
        # TOML has nan and inf; a NaN camera would pass the checks below and render nothing, silently
        if not all(math.isfinite(v) for v in (*c.position, *c.look_at, *c.up)):
            raise GloveboxError(f"{where}: camera position, look_at and up must be finite")
        try:
            look_at_rotation(c.position, c.look_at, c.up)
        except GloveboxError as exc:
            raise GloveboxError(f"{where}: camera {exc}") from None
        k = c.intrinsics
        if k.width <= 0 or k.height <= 0 or not (k.fx > 0 and k.fy > 0 and math.isfinite(k.fx + k.fy + k.cx + k.cy)):
            raise GloveboxError(f"{where}: intrinsics need positive width, height, fx, fy and finite cx, cy")
        for obj in self.objects:
            if obj.name not in catalog:
                raise GloveboxError(f"{where}: unknown object {obj.name!r}; the catalog has {catalog.names}")
            if not all(math.isfinite(v) for v in (*obj.position, obj.yaw_deg)):
                raise GloveboxError(f"{where}: object {obj.name!r} has a non-finite position or yaw")

    def without(self, name: str, near_xy: tuple[float, float] | None = None) -> Scene:
        """This scene less one object called ``name`` (the one nearest ``near_xy`` when given, else the first):
        what the camera sees once the robot has picked it up. Unchanged when there is none of that name."""
        found = [i for i, o in enumerate(self.objects) if o.name == name]
        if not found:
            return self
        if near_xy is not None:
            found.sort(key=lambda i: math.dist(self.objects[i].position, near_xy))
        drop = found[0]
        return msgspec.structs.replace(self, objects=[o for i, o in enumerate(self.objects) if i != drop])

    def camera_rotation(self) -> np.ndarray:
        """3x3 rotation, columns = optical x (right), y (down), z (forward) in the base frame."""
        c = self.camera
        return look_at_rotation(c.position, c.look_at, c.up)

    def camera_pose(self) -> Pose:
        """The optical frame in the base frame as a msgs.Pose."""
        return Pose(position=tuple(float(v) for v in self.camera.position),
                    orientation=quaternion_from_rotation(self.camera_rotation()))


def default_scene_path() -> Path:
    """The scene shipped with the project (3 objects in the arm's reach)."""
    return SCENES_DIR / "default.toml"


def random_scene(seed: int, n_objects: int, catalog: Catalog | None = None,
                 camera: CameraSpec | None = None, names: list[str] | None = None,
                 x_range_m: tuple[float, float] = REACH_X_M, abs_y_m: float = REACH_ABS_Y_M,
                 min_visible: float = 0.8) -> Scene:
    """A seeded random scene of ``n_objects`` catalog objects with random positions and yaws.

    Objects stand in the reach region (x in REACH_X_M, |y| <= REACH_ABS_Y_M), their footprint
    circles at least MIN_GAP_M apart, every one in the camera's view and not hidden by another:
    each object's bounding cylinder is sampled (top rim and the camera-facing side) and at least 80 %
    of those sample rays to the camera must stay in the image and miss the other objects' bounding
    cylinders. Rejection sampling; raises GloveboxError if no placement is found.
    ``names``: the classes to draw from (default: all, cycling so every class appears equally often).
    ``x_range_m``, ``abs_y_m``, ``min_visible``: the region and visible fraction (clutter scenes use a
    wider region and 0.5, see ``clutter_scene``).
    """
    pool = names or (catalog or default_catalog()).names  # catalog objects only unless names say otherwise
    catalog = catalog or _vocabulary()
    camera = camera or CameraSpec()
    rng = np.random.default_rng([int(seed), 7411])
    for _attempt in range(200):
        picked = [pool[int(i)] for i in rng.integers(0, len(pool), size=n_objects)]
        placed: list[SceneObject] = []
        for name in picked:
            obj = catalog.get(name)
            for _try in range(200):
                x = rng.uniform(x_range_m[0] + 0.02, x_range_m[1] - 0.02)
                y = rng.uniform(-abs_y_m + 0.02, abs_y_m - 0.02)
                if all(math.hypot(x - o.position[0], y - o.position[1])
                       >= obj.footprint_radius + catalog.get(o.name).footprint_radius + MIN_GAP_M for o in placed):
                    placed.append(SceneObject(name, (round(x, 4), round(y, 4)), round(float(rng.uniform(0, 360)), 2)))
                    break
            else:
                break
        if len(placed) == n_objects:
            scene = Scene(camera=camera, objects=placed)
            if all(visible_fraction(scene, i, catalog) >= min_visible for i in range(n_objects)):
                return scene
    raise GloveboxError(f"random_scene(seed={seed}, n_objects={n_objects}): no visible placement found")


#: The floor region (base frame, metres) clutter scenes fill: the glovebox floor the Kinect sees.
CLUTTER_X_M = (0.20, 0.85)
CLUTTER_ABS_Y_M = 0.45


def clutter_scene(seed: int, n_objects: int, catalog: Catalog | None = None, names: list[str] | None = None) -> Scene:
    """A seeded random scene of up to 16 objects: ``random_scene`` over the floor the camera sees
    (``CLUTTER_X_M``, ``CLUTTER_ABS_Y_M``), footprints ``MIN_GAP_M`` apart, each object at least half
    visible by the bounding-cylinder test (others may hide parts of it)."""
    return random_scene(seed, n_objects, catalog=catalog, names=names, x_range_m=CLUTTER_X_M,
                        abs_y_m=CLUTTER_ABS_Y_M, min_visible=0.5)


def _vocabulary() -> Catalog:
    from perception.distractors import scene_vocabulary

    return scene_vocabulary()


def visible_fraction(scene: Scene, index: int, catalog: Catalog | None = None) -> float:
    """Fraction of sample points on object ``index``'s bounding cylinder (top rim + camera-facing side)
    that project into the image and whose ray to the camera misses every other bounding cylinder."""
    catalog = catalog or _vocabulary()
    cam = np.asarray(scene.camera.position, dtype=float)
    target = scene.objects[index]
    obj = catalog.get(target.name)
    r, h = obj.footprint_radius, obj.height
    cx, cy = target.position
    to_cam = np.array([cam[0] - cx, cam[1] - cy])
    a0 = math.atan2(to_cam[1], to_cam[0])
    angles = a0 + np.linspace(-np.pi / 2, np.pi / 2, 9)
    pts = [(cx + r * np.cos(a), cy + r * np.sin(a), z) for a in angles for z in (0.3 * h, 0.7 * h, h)]
    pts += [(cx + 0.5 * r * np.cos(a), cy + 0.5 * r * np.sin(a), h) for a in angles]
    pts = np.array(pts)
    R = scene.camera_rotation()
    k = scene.camera.intrinsics
    p_cam = (pts - cam) @ R
    ok = p_cam[:, 2] > 0.1
    u = k.fx * p_cam[:, 0] / np.maximum(p_cam[:, 2], 1e-6) + k.cx
    v = k.fy * p_cam[:, 1] / np.maximum(p_cam[:, 2], 1e-6) + k.cy
    ok &= (u > 10) & (u < k.width - 10) & (v > 10) & (v < k.height - 10)
    for j, other in enumerate(scene.objects):
        if j == index:
            continue
        o = catalog.get(other.name)
        ok &= ~_segment_hits_cylinder(pts, cam, np.array(other.position), o.footprint_radius + 0.005, o.height)
    return float(ok.mean())


def _segment_hits_cylinder(p0: np.ndarray, p1: np.ndarray, center_xy: np.ndarray, radius: float,
                           height: float) -> np.ndarray:
    """For each segment p0[i] -> p1, whether it passes through the vertical cylinder (sampled test)."""
    t = np.linspace(0.0, 1.0, 64)[None, :, None]
    seg = p0[:, None, :] + t * (p1 - p0)[:, None, :]
    d = np.hypot(seg[..., 0] - center_xy[0], seg[..., 1] - center_xy[1])
    return np.any((d < radius) & (seg[..., 2] < height) & (seg[..., 2] > -0.01), axis=1)
