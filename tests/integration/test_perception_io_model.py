"""Cloud files (own PCD reader incl. LZF, checked against open3d's writer), the committed model, a
small training run, and the perception commands end to end."""

import json
import subprocess
import sys

import numpy as np
import open3d as o3d
import pytest

from msgs.errors import GloveboxError
from perception.classifier import DEFAULT_MODEL_PATH, ObjectModels
from perception.cloud_io import lzf_decompress, read_cloud, read_pcd_fields
from perception.distractors import calibration_distractor_names, distractor_names
from perception.features import cluster_features
from perception.kinect_simulator import KinectSimulator
from perception.pipeline import Perception
from perception.scene import Scene, SceneObject, default_scene_path
from perception.training import train_models, training_views
from robots.catalog import Catalog, default_catalog


def _cloud(n=5000, seed=0):
    rng = np.random.default_rng(seed)
    # a smooth surface compresses, so LZF back-references get exercised
    x, y = np.meshgrid(np.linspace(-1, 1, 100), np.linspace(-1, 1, n // 100))
    return np.column_stack([x.ravel(), y.ravel(), np.round(0.1 * x.ravel() ** 2 + rng.normal(0, 1e-3, x.size), 3)])


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_reader_matches_open3d_writer(tmp_path, mode):
    pts = _cloud()
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    path = tmp_path / f"c_{mode}.pcd"
    o3d.io.write_point_cloud(str(path), pc, write_ascii=mode == "ascii", compressed=mode == "binary_compressed")
    assert mode.encode() in path.read_bytes()[:400]
    fields = read_pcd_fields(path)
    got = np.column_stack([fields["x"], fields["y"], fields["z"]])
    assert np.allclose(got, pts, atol=1e-6 if mode != "ascii" else 1e-5)
    assert np.allclose(read_cloud(path), got)


def test_pcd_extra_fields_are_kept(tmp_path):
    """A hand-written binary_compressed PCD with a label field (what open3d drops)."""
    n = 64
    label = np.repeat(np.array([1, 20, 30, 31], np.uint32), n // 4)
    xyz = _cloud(6400)[:n].astype(np.float32)
    body = label.tobytes() + xyz[:, 0].tobytes() + xyz[:, 1].tobytes() + xyz[:, 2].tobytes()
    # LZF with literal runs only (each run: length-1 byte, then up to 32 bytes) is valid LZF
    comp = b"".join(bytes([len(body[i:i + 32]) - 1]) + body[i:i + 32] for i in range(0, len(body), 32))
    header = (f"VERSION 0.7\nFIELDS label x y z\nSIZE 4 4 4 4\nTYPE U F F F\nCOUNT 1 1 1 1\nWIDTH {n}\n"
              f"HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary_compressed\n").encode()
    path = tmp_path / "labels.pcd"
    path.write_bytes(header + np.array([len(comp), len(body)], "<u4").tobytes() + comp)
    f = read_pcd_fields(path)
    assert np.array_equal(f["label"], label) and np.allclose(f["z"], xyz[:, 2])


def test_lzf_back_reference_and_errors():
    # literal "ab", then a back-reference of length 4 at distance 2: "ababab"
    data = bytes([1]) + b"ab" + bytes([(2 << 5) | 0, 1])
    assert lzf_decompress(data, 6) == b"ababab"
    with pytest.raises(GloveboxError):
        lzf_decompress(data, 7)
    with pytest.raises(GloveboxError):
        lzf_decompress(bytes([(2 << 5), 9]), 4)


def test_bad_cloud_files(tmp_path):
    with pytest.raises(GloveboxError):
        read_cloud(tmp_path / "none.pcd")
    bad = tmp_path / "bad.pcd"
    bad.write_bytes(b"VERSION 0.7\nFIELDS x y z\n")
    with pytest.raises(GloveboxError):
        read_cloud(bad)
    txt = tmp_path / "c.xyz"
    txt.write_text("0 0 0\n")
    with pytest.raises(GloveboxError):
        read_cloud(txt)


@pytest.mark.parametrize(("header_line", "data", "needle"), [
    ("DATA binary_compressed", np.array([33, 32], "<u4").tobytes() + bytes([31]) + bytes(32), "need 120"),
    ("DATA", b"", "bad PCD header"),
    ("DATA ascii", b"1 2 3 4\n5 6 7 8\n", "4 values"),
])
def test_pcd_data_that_disagrees_with_its_header(tmp_path, header_line, data, needle):
    # 10 points of x y z float32 = 120 bytes; each file here holds something else
    path = tmp_path / "short.pcd"
    path.write_bytes(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 10\nHEIGHT 1\n"
                     b"POINTS 10\n" + header_line.encode() + b"\n" + data)
    with pytest.raises(GloveboxError, match=needle):
        read_pcd_fields(path)


def test_committed_model_is_small_and_loads():
    assert DEFAULT_MODEL_PATH.stat().st_size < 1_000_000
    models = ObjectModels.load()
    # the catalog's objects, then any negative classes (distractors, answered as unknown)
    assert models.labels == default_catalog().names + list(models.negative)
    assert set(models.negative) <= set(distractor_names())
    with pytest.raises(GloveboxError):
        ObjectModels.load(DEFAULT_MODEL_PATH.with_name("missing.npz"))


def test_a_truncated_model_file_is_a_clear_error(tmp_path):
    cut = tmp_path / "cut.npz"
    cut.write_bytes(DEFAULT_MODEL_PATH.read_bytes()[:5000])
    with pytest.raises(GloveboxError, match="glovebox train"):
        ObjectModels.load(cut)


def test_a_model_trained_on_objects_the_catalog_lacks_is_refused_at_start():
    catalog = default_catalog()
    smaller = Catalog([o for o in catalog if o.name != "large_bowl"])
    with pytest.raises(GloveboxError, match="large_bowl"):
        Perception(catalog=smaller)
    models = Perception(catalog=catalog).models
    assert models.labels == catalog.names + list(models.negative)


def test_training_a_small_model(tmp_path):
    views = training_views(6, seed=2000)
    assert len(views) >= 18 and all(-np.pi <= rel <= np.pi for _, _, rel in views)
    assert {label for label, _, _ in views} <= set(default_catalog().names)  # by default the catalog only
    out = tmp_path / "m.npz"
    models = train_models(n_scenes=25, seed=2000, out_path=out, distractors=True)
    loaded = ObjectModels.load(out)
    assert loaded.labels == models.labels and np.allclose(loaded.mean, models.mean)
    # even a small model tells a can from a bowl
    scene = Scene(objects=[SceneObject("large_can", (0.45, 0.15)), SceneObject("large_bowl", (0.5, -0.15))])
    sim = KinectSimulator(scene, seed=1)
    res = Perception(out).from_depth(sim.render(0), sim.intrinsics, sim.camera_pose)
    assert sorted(o.label for o in res.objects) == ["large_bowl", "large_can"]
    # the distractors are trained as negative classes: each, alone in view, is nearest its own class, yet
    # the classifier never gives that as a label, and perception reports it unknown
    assert loaded.labels == default_catalog().names + distractor_names()
    assert loaded.negative == tuple(distractor_names())
    perception = Perception(out)
    for i, name in enumerate(distractor_names()):
        sim = KinectSimulator(Scene(objects=[SceneObject(name, (0.5, 0.0), yaw_deg=30.0 * i)]), seed=i)
        clusters, _, _ = perception.depth_clusters(sim.render(0), sim.intrinsics, sim.camera_pose)
        view_xy = np.asarray(sim.camera_pose.position, dtype=float)[:2]
        assert len(clusters) == 1, name
        ident = loaded.identify(cluster_features(clusters[0].xy, clusters[0].h, view_xy))
        assert ident.label == "unknown" and max(ident.scores, key=ident.scores.get) == name, (name, ident.scores)
        assert 0.0 <= ident.confidence <= 1.0
        (obj,) = perception.identify(clusters, view_xy)
        assert obj.label == "unknown", (name, obj)


def _glovebox(*args):
    return subprocess.run([sys.executable, "-m", "nodes.cli.main", *args], capture_output=True, text=True, timeout=120)


@pytest.mark.integration
def test_perceive_command_on_scene_and_file(tmp_path):
    r = _glovebox("perceive", "--scene", str(default_scene_path()), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    truth = {o.name for o in Scene.load(default_scene_path()).objects}
    assert {o["label"] for o in out["objects"]} == truth
    for o in out["objects"]:
        assert set(o) >= {"label", "primitive", "confidence", "position", "yaw_deg", "radius", "height",
                          "dimensions", "points"}
    assert "features" in out["timing_ms"]
    # the same frame as a .ply cloud in the camera frame
    sim = KinectSimulator(Scene.load(default_scene_path()), seed=0)
    d = sim.render(0)
    k = sim.intrinsics
    v, u = np.nonzero(d)
    z = d[v, u] * 1e-3
    pts = np.column_stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z])
    ply = tmp_path / "frame.ply"
    o3d.io.write_point_cloud(str(ply), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))
    r = _glovebox("perceive", str(ply), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    # no glovebox crop for a file: the walls come out as "unknown" clusters besides the objects
    assert {o["label"] for o in out["objects"]} - {"unknown"} == truth
    assert all(len(o["axis"]) == 3 for o in out["objects"])


@pytest.mark.integration
def test_perceive_command_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[objects]]\nname = "teapot"\nposition = [0.4, 0.0]\n')
    r = _glovebox("perceive", "--scene", str(bad))
    assert r.returncode == 2 and "teapot" in r.stderr and "Traceback" not in r.stderr
    r = _glovebox("perceive", str(tmp_path / "none.pcd"))
    assert r.returncode == 2 and "no such cloud file" in r.stderr


@pytest.mark.integration
def test_bench_perception_command_runs():
    r = _glovebox("bench", "perception", "--scenes", "2", "--frames", "1", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["objects"] >= 2 and 0.0 <= out["identification_accuracy"] <= 1.0
    assert out["frame_ms"]["median"] > 0 and out["simulator_fps_median"] > 0


def test_glovebox_train_writes_the_models_calibration_beside_it(tmp_path, capsys):
    from nodes.cli.main import main
    from perception.confidence import ConfidenceCalibration, calibration_path_for

    out = tmp_path / "m.npz"
    assert main(["train", "--scenes", "25", "--seed", "2000", "--out", str(out), "--calibration-scenes", "10"]) == 0
    cal_path = calibration_path_for(out)
    assert cal_path == tmp_path / "m_calibration.json" and cal_path.is_file()
    cal = ConfidenceCalibration.load(cal_path)
    assert cal.samples > 0 and 0.0 < cal.pass_rate_right <= 1.0 and 0.0 < cal.pass_rate_wrong <= 1.0
    # a Perception on that model uses that calibration; a retrain rewrites both
    assert Perception(out).calibration == cal
    assert "m_calibration.json" in capsys.readouterr().out
    assert main(["train", "--scenes", "25", "--out", str(out), "--calibration-scenes", "5"]) == 2


def test_calibration_only_distractors_are_never_trained_on_and_come_out_unknown():
    # the committed model is trained on the training distractors; the calibration-only ones (so that the
    # calibration scenes hold wrong labels, docs/design.md §8) are no class of it and no training view
    models = ObjectModels.load()
    held_out = calibration_distractor_names()
    assert held_out and not set(held_out) & set(distractor_names() + default_catalog().names)
    assert not set(held_out) & set(models.labels)
    assert {label for label, _, _ in training_views(6, seed=2000, distractors=True)} <= set(models.labels)
    perception = Perception()
    for i, name in enumerate(held_out):
        sim = KinectSimulator(Scene(objects=[SceneObject(name, (0.5, 0.0), yaw_deg=30.0 * i)]), seed=i)
        res = perception.from_depth(sim.render(0), sim.intrinsics, sim.camera_pose)
        assert len(res.objects) == 1 and res.objects[0].label == "unknown", (name, res.objects)
