"""Cloud files (the PCD reader on open3d: every field in file order, checked against open3d's writer and
hand-written files; data that disagrees with its header refused), the committed model, a small training
run, and the perception commands end to end."""

import json
import subprocess
import sys

import numpy as np
import open3d as o3d
import pytest

from msgs.errors import GloveboxError
from perception.classifier import DEFAULT_MODEL_PATH, ObjectModels
from perception.cloud_io import read_cloud, read_pcd_fields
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


PCD_HEADER = ("VERSION 0.7\nFIELDS {fields}\nSIZE {sizes}\nTYPE {types}\nCOUNT {counts}\nWIDTH {n}\nHEIGHT 1\n"
              "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {mode}\n")


def _literal_lzf(body: bytes) -> bytes:
    """LZF of literal runs only (each run: its length - 1 in one byte, then up to 32 bytes): valid LZF."""
    return b"".join(bytes([len(body[i:i + 32]) - 1]) + body[i:i + 32] for i in range(0, len(body), 32))


def _labelled_pcd(path, mode: str, n: int = 64) -> dict[str, np.ndarray]:
    """A PCD with a label (uint32), x y z (float32), an intensity (float64) and a ring (uint16) field,
    written by hand in DATA ``mode``; returns the arrays written."""
    rng = np.random.default_rng(7)
    cols = {"label": np.repeat(np.array([1, 20, 30, 31], np.uint32), n // 4),
            **{k: _cloud(6400)[:n, i].astype(np.float32) for i, k in enumerate("xyz")},
            "intensity": rng.uniform(0, 100, n), "ring": rng.integers(0, 64, n).astype(np.uint16)}
    cols["x"][5] = np.nan  # a missing reading stays a NaN point in its place
    header = PCD_HEADER.format(fields=" ".join(cols), sizes="4 4 4 4 8 2", types="U F F F F U",
                               counts="1 1 1 1 1 1", n=n, mode=mode).encode()
    if mode == "ascii":
        rows = zip(*(c.tolist() for c in cols.values()), strict=True)
        body = "".join(" ".join(repr(v) for v in row) + "\n" for row in rows).encode()
    elif mode == "binary":
        rec = np.dtype([(k, c.dtype) for k, c in cols.items()])
        table = np.empty(n, rec)
        for k, c in cols.items():
            table[k] = c
        body = table.tobytes()
    else:  # binary_compressed: field-major (all labels, then all x, ...), LZF-compressed
        raw = b"".join(c.tobytes() for c in cols.values())
        comp = _literal_lzf(raw)
        body = np.array([len(comp), len(raw)], "<u4").tobytes() + comp
    path.write_bytes(header + body)
    return cols


@pytest.mark.parametrize("mode", ["ascii", "binary", "binary_compressed"])
def test_pcd_extra_fields_are_kept_in_file_order_with_their_types(tmp_path, mode):
    path = tmp_path / f"labels_{mode}.pcd"
    written = _labelled_pcd(path, mode)
    got = read_pcd_fields(path)
    assert list(got) == list(written)
    for name, values in written.items():
        assert got[name].dtype == values.dtype, name
        assert np.array_equal(got[name], values, equal_nan=True), name
    xyz = read_cloud(path)
    assert xyz.dtype == np.float64 and np.isnan(xyz[5, 0])
    assert np.array_equal(xyz, np.column_stack([written[k] for k in "xyz"]).astype(np.float64), equal_nan=True)


def test_pcd_colours_come_unpacked_and_nan_points_are_kept(tmp_path):
    n = 20
    xyz = np.full((n, 3), np.nan, np.float32)
    xyz[3] = (0.1, 0.2, 0.3)
    rgba = np.full(n, 0xFF204080, np.uint32)  # alpha 255, red 0x20, green 0x40, blue 0x80
    table = np.empty(n, [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgba", "<u4")])
    for i, k in enumerate("xyz"):
        table[k] = xyz[:, i]
    table["rgba"] = rgba
    path = tmp_path / "nan.pcd"
    path.write_bytes(PCD_HEADER.format(fields="x y z rgba", sizes="4 4 4 4", types="F F F U", counts="1 1 1 1", n=n,
                                       mode="binary").encode() + table.tobytes())
    got = read_pcd_fields(path)
    assert list(got) == ["x", "y", "z", "colors"]
    assert got["colors"].dtype == np.uint8 and np.all(got["colors"] == [0x20, 0x40, 0x80])
    pts = read_cloud(path)
    assert pts.shape == (n, 3) and np.isnan(pts).all(axis=1).sum() == n - 1  # perception drops them
    assert np.allclose(pts[3], (0.1, 0.2, 0.3))


def test_bad_cloud_files(tmp_path):
    with pytest.raises(GloveboxError):
        read_cloud(tmp_path / "none.pcd")
    bad = tmp_path / "bad.pcd"
    bad.write_bytes(b"VERSION 0.7\nFIELDS x y z\n")
    with pytest.raises(GloveboxError, match="no DATA line"):
        read_cloud(bad)
    empty = tmp_path / "empty.pcd"
    empty.write_bytes(b"")
    with pytest.raises(GloveboxError, match="no DATA line"):
        read_cloud(empty)
    txt = tmp_path / "c.xyz"
    txt.write_text("0 0 0\n")
    with pytest.raises(GloveboxError):
        read_cloud(txt)


XYZ_HEADER = PCD_HEADER.format(fields="x y z", sizes="4 4 4", types="F F F", counts="1 1 1", n=10, mode="{mode}")
"""10 points of x y z float32 = 120 bytes of binary data, 10 rows of 3 values in ascii."""


BAD_PCDS = [
    (XYZ_HEADER.format(mode="binary_compressed"), np.array([33, 32], "<u4").tobytes() + bytes([31]) + bytes(32),
     "need 120"),
    (XYZ_HEADER.format(mode="binary_compressed"), np.array([200, 120], "<u4").tobytes() + bytes(40),
     "truncated"),
    # the sizes agree, the compressed bytes are no LZF (a back-reference before the start)
    (XYZ_HEADER.format(mode="binary_compressed"), np.array([4, 120], "<u4").tobytes() + bytes([0xE0, 5, 0, 0]),
     "could not read"),
    (XYZ_HEADER.format(mode="binary"), bytes(60), "truncated"),
    (XYZ_HEADER.replace("DATA {mode}", "DATA"), b"", "bad PCD header"),
    (XYZ_HEADER.format(mode="lzma"), bytes(120), "unknown PCD DATA mode"),
    (XYZ_HEADER.format(mode="ascii"), b"1 2 3 4\n5 6 7 8\n", "4 values"),
    (XYZ_HEADER.format(mode="ascii"), b"1 2 3\n5 6 7\n", "2 rows"),
    (XYZ_HEADER.format(mode="ascii"), b"1 2 x\n" * 10, "not only numbers"),
    (XYZ_HEADER.replace("FIELDS x y z", "FIELDS x y q").format(mode="binary"), bytes(120), "no x y z"),
    (XYZ_HEADER.replace("COUNT 1 1 1", "COUNT 1 1 3").format(mode="binary"), bytes(200), "COUNT > 1"),
    (XYZ_HEADER.replace("POINTS 10", "POINTS 0").format(mode="binary"), b"", "no points"),
]
"""(header, data, what the error says) of files whose data does not hold what their header announces."""


@pytest.mark.parametrize(("header", "data", "needle"), BAD_PCDS, ids=[needle for _, _, needle in BAD_PCDS])
def test_pcd_data_that_disagrees_with_its_header(tmp_path, header, data, needle):
    # open3d alone reads most of these as a cloud of zeros or uninitialised values, without an error
    path = tmp_path / "short.pcd"
    path.write_bytes(header.encode() + data)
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
