"""Scene files, the random-scene generator and the catalog meshes."""

import math

import numpy as np
import open3d as o3d
import pytest

from msgs.errors import GloveboxError
from perception.meshes import glovebox_meshes, object_mesh
from perception.scene import (
    MIN_GAP_M,
    REACH_ABS_Y_M,
    REACH_X_M,
    Scene,
    default_scene_path,
    random_scene,
)
from robots.catalog import default_catalog
from robots.geometry import quaternion_from_rotation, rotation_from_quaternion


def test_default_scene_is_in_reach():
    scene = Scene.load(default_scene_path())
    assert 3 <= len(scene.objects) <= 4
    for o in scene.objects:
        assert REACH_X_M[0] <= o.position[0] <= REACH_X_M[1] and abs(o.position[1]) <= REACH_ABS_Y_M


def test_scene_round_trip(tmp_path):
    scene = random_scene(4, 3)
    path = tmp_path / "s.toml"
    path.write_text(scene.dumps())
    assert Scene.load(path) == scene


@pytest.mark.parametrize("text, why", [
    ('[[objects]]\nname = "teapot"\nposition = [0.4, 0.0]\n', "unknown object"),
    ('[[objects]]\nname = "small_can"\n', "position"),
    ("[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 1]\n", "look_at"),
    ("[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 0]\n", "along its up"),
    ("[camera]\nposition = [0, nan, 1]\nlook_at = [1, 0, 0]\n", "finite"),
    ("[camera.intrinsics]\ncx = inf\n", "intrinsics"),
    ("not toml [", "scene"),
])
def test_bad_scene_files(tmp_path, text, why):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(GloveboxError, match=why):
        Scene.load(path)
    with pytest.raises(GloveboxError):
        Scene.load(tmp_path / "missing.toml")


def test_camera_frame_looks_at_target():
    scene = Scene.load(default_scene_path())
    R = scene.camera_rotation()
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
    forward = np.subtract(scene.camera.look_at, scene.camera.position)
    assert np.allclose(R[:, 2], forward / np.linalg.norm(forward))
    assert R[2, 1] < 0  # optical y (image down) points down in the world
    q = quaternion_from_rotation(R)
    assert np.allclose(rotation_from_quaternion(q), R, atol=1e-12)


def test_random_scenes_seeded_separated_in_reach():
    cat = default_catalog()
    assert random_scene(9, 5) == random_scene(9, 5)
    assert random_scene(9, 5) != random_scene(10, 5)
    for seed in range(10):
        scene = random_scene(seed, 6)
        assert len(scene.objects) == 6
        for i, a in enumerate(scene.objects):
            assert REACH_X_M[0] <= a.position[0] <= REACH_X_M[1] and abs(a.position[1]) <= REACH_ABS_Y_M
            for b in scene.objects[i + 1:]:
                radii = cat.get(a.name).footprint_radius + cat.get(b.name).footprint_radius
                gap = math.dist(a.position, b.position) - radii
                assert gap >= MIN_GAP_M - 1e-4


@pytest.mark.parametrize("name", default_catalog().names)
def test_object_meshes_match_catalog(name):
    obj = default_catalog().get(name)
    mesh = object_mesh(obj, (0.5, 0.1), math.radians(30))
    v = np.asarray(mesh.vertices)
    assert v[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    assert v[:, 2].max() == pytest.approx(obj.height, abs=1e-6)
    r = np.hypot(v[:, 0] - 0.5, v[:, 1] - 0.1).max()
    # footprint_radius ignores the branch's own radius for the t-fitting (2 mm short): 3 mm slack
    assert 0.9 * obj.footprint_radius <= r <= obj.footprint_radius + 0.003


def _ray_hits(mesh, origins, directions):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    rays = np.hstack([origins, directions]).astype(np.float32)
    return scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()


def test_bowl_is_open_and_tape_is_a_ring():
    cat = default_catalog()
    down = np.array([[0.0, 0.0, -1.0]])
    bowl = cat.get("small_bowl")
    t = _ray_hits(object_mesh(bowl), np.array([[0.0, 0.0, 1.0]]), down)
    # straight down into the bowl: the first hit is its inner bottom (thickness above the floor)
    assert 1.0 - t[0] == pytest.approx(bowl.parts[0].thickness, abs=1e-6)
    tape = cat.get("sealing_tape")
    t = _ray_hits(object_mesh(tape), np.array([[0.0, 0.0, 1.0], [0.043, 0.0, 1.0]]), np.repeat(down, 2, 0))
    assert np.isinf(t[0])  # through the hole
    assert 1.0 - t[1] == pytest.approx(tape.height, abs=1e-6)  # onto the ring


def test_glovebox_has_no_front_wall():
    meshes = glovebox_meshes()
    xs = [np.asarray(m.vertices)[:, 0].min() for m in meshes]
    assert min(xs) > -0.13 - 0.021  # nothing in front of the interior's front face (x = -0.12)
    assert len(meshes) == 5


@pytest.mark.parametrize("text, message", [
    ('[[objects]]\nname = "small_can"\nposition = [0.4, 0.0]\nyaw_dg = 30.0\n',
     "[[objects]] #1 (name = \"small_can\") has no key 'yaw_dg' (known: name, position, yaw_deg); "
     "did you mean 'yaw_deg'?"),
    ("[camera]\npositon = [0.0, 0.0, 1.0]\n",
     "[camera] has no key 'positon' (known: position, look_at, up, intrinsics); did you mean 'position'?"),
    ("[camera.intrinsics]\nfxx = 500.0\n",
     "[camera.intrinsics] has no key 'fxx' (known: width, height, fx, fy, cx, cy); did you mean 'fx'?"),
    ('[[objects]]\nname = "small_can"\nposition = [0.4, 0.0]\n[[objects]]\nname = "broom"\nposition = [0.5, "0.1"]\n',
     '[[objects]] #2 (name = "broom") position[1]: expected a number, got str "0.1"'),
    ('[[object]]\nname = "small_can"\n', "the top level has no key 'object' (known: camera, objects); "
                                         "did you mean 'objects'?"),
])
def test_a_scene_typo_is_refused_naming_the_table_and_the_key(tmp_path, text, message):
    path = tmp_path / "typo.toml"
    path.write_text(text)
    with pytest.raises(GloveboxError) as refused:
        Scene.load(path)
    assert str(refused.value) == f"scene {path}: {message}"


@pytest.mark.parametrize("path", sorted(default_scene_path().parent.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_scene_and_distractor_file_loads(path):
    from robots.catalog import Catalog

    loaded = Catalog.load(path) if "distractors" in path.name else Scene.load(path)
    assert len(loaded.objects if isinstance(loaded, Scene) else loaded.names) > 0
