"""Training the object models on simulated views (``glovebox train``).

Views come from seeded random scenes (``scene.random_scene``) of all catalog classes — and, with
``distractors``, of the training distractors too (``distractors.training_vocabulary``; they become the models' negative
classes, answered as ``unknown``: ``classifier`` module docstring) — rendered by the
Kinect simulator with its full noise model and segmented by the same ``Perception.segment`` used at
run time, so training sees exactly the clusters perception will see. Each cluster is matched to the
scene object whose base centre is nearest its bounding-box centre (within 8 cm; clusters matching
nothing are skipped) and yields (class, features, object yaw - view azimuth).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from perception.classifier import DEFAULT_MODEL_PATH, ObjectModels
from perception.distractors import calibration_distractor_names, distractor_names, training_vocabulary
from perception.features import ClusterFeatures, cluster_features
from perception.kinect_simulator import KinectSimulator
from perception.pipeline import Perception
from perception.scene import random_scene
from robots.catalog import Catalog, default_catalog


def training_views(n_scenes: int, seed: int = 1000, objects_per_scene: int = 4, catalog: Catalog | None = None,
                   progress: Callable[[int], None] | None = None,
                   distractors: bool = False) -> list[tuple[str, ClusterFeatures, float]]:
    """(label, features, relative yaw rad) for every object seen in ``n_scenes`` random scenes drawn from
    ``catalog`` (and, with ``distractors``, the training distractors alike: every shape equally often; the
    calibration-only distractors are never trained on)."""
    catalog = catalog or default_catalog()
    vocabulary = training_vocabulary(catalog) if distractors else catalog
    seg = Perception(models=_NoModels(), catalog=catalog)
    out = []
    for s in range(n_scenes):
        scene = random_scene(seed + s, objects_per_scene, catalog=vocabulary, names=vocabulary.names)
        sim = KinectSimulator(scene, seed=seed + s, catalog=vocabulary)
        clusters, _, _ = seg.depth_clusters(sim.render(0), sim.intrinsics, sim.camera_pose)
        view_xy = np.asarray(scene.camera.position[:2])
        for c in clusters:
            f = cluster_features(c.xy, c.h, view_xy)
            dists = [math.hypot(*(f.box_centre - np.asarray(o.position))) for o in scene.objects]
            i = int(np.argmin(dists))
            if dists[i] > 0.08:
                continue
            obj = scene.objects[i]
            rel = (math.radians(obj.yaw_deg) - f.view_azimuth + math.pi) % (2 * math.pi) - math.pi
            out.append((obj.name, f, rel))
        if progress:
            progress(1)
    return out


def train_models(n_scenes: int = 150, seed: int = 1000, out_path: Path | str = DEFAULT_MODEL_PATH,
                 catalog: Catalog | None = None, progress: Callable[[int], None] | None = None,
                 distractors: bool = False) -> ObjectModels:
    """Train on ``n_scenes`` random scenes and write the model file; returns the models. Classes: the
    catalog's objects, then, with ``distractors``, the training distractors as negative classes
    (``glovebox train`` does so by default, as the committed model was trained; docs/design.md §8)."""
    catalog = catalog or default_catalog()
    vocabulary = training_vocabulary(catalog) if distractors else catalog
    views = training_views(n_scenes, seed, catalog=catalog, progress=progress, distractors=distractors)
    labels = vocabulary.names
    models = ObjectModels.train(labels, [(labels.index(lab), f, rel) for lab, f, rel in views],
                                symmetric=[vocabulary.get(n).symmetric for n in labels],
                                negative=distractor_names() if distractors else [])
    models.save(out_path)
    return models


class _NoModels:
    """Stand-in so a Perception can segment before any model exists (training builds the model)."""

    def identify(self, f):  # pragma: no cover - never called by training
        raise RuntimeError("no models while training")

    def identify_many(self, features):  # pragma: no cover - never called by training
        raise RuntimeError("no models while training")


#: Scene seeds of the confidence calibration's fitting set and of its held-out evaluation set (the
#: identification benchmark uses 0.., training the models 1000..).
CALIBRATION_FIT_SEED = 20_000
CALIBRATION_EVAL_SEED = 30_000


def varied_scene(seed: int):
    """A held-out calibration scene (``perception.scene.clutter_scene``): 3-16 objects (heavy occlusion at
    the high end) drawn from the catalog and both distractor sets alike (8 of the 18 shapes are not catalog
    objects; the 5 calibration-only ones, ``distractors.calibration_distractors``, are never trained on, so
    even a distractor-trained model gives wrong labels here for the calibration to learn from), and a
    Kinect with varied noise (lateral σ 0.5-2.0 px, up to 2.5x the default; specular dropout 0-50 %),
    conditions the models were not trained on: hard cases with many wrong classifier labels. Returns
    (scene, KinectModel)."""
    from perception.kinect_simulator import KinectModel
    from perception.scene import clutter_scene

    rng = np.random.default_rng([int(seed), 5151])
    catalog = default_catalog()
    n = int(rng.integers(3, 17))
    model = KinectModel(lateral_sigma_px=float(rng.uniform(0.5, 2.0)), specular_dropout=float(rng.uniform(0.0, 0.5)))
    return clutter_scene(seed, n, names=catalog.names + distractor_names() + calibration_distractor_names()), model


class CalibrationSamples(NamedTuple):
    """The labels given on calibration scenes, at two stages (``perception.confidence``):

    - every catalog label the classifier gives (before the open-set check): ``x`` (N, len(FEATURES)) rows of
      ``confidence.feature_vector``, ``right`` (N,) whether the nearest truth object (within 8 cm of the
      cluster's box centre) is that object, ``passed`` (N,) whether the open-set check kept the label,
      ``classifier_confidence`` (N,) the calibration's ``probability`` (NaN without a calibration);
    - every label perception reports (after the check): ``label_right`` (M,) whether the nearest truth
      object within 6 cm of the reported base centre has that label, ``label_confidence`` (M,) its
      reported confidence."""

    x: np.ndarray
    right: np.ndarray
    passed: np.ndarray
    classifier_confidence: np.ndarray
    label_right: np.ndarray
    label_confidence: np.ndarray


def calibration_samples(seed: int, n_scenes: int, perception, progress: Callable[[int], None] | None = None
                        ) -> CalibrationSamples:
    """``CalibrationSamples`` of ``perception`` on ``n_scenes`` ``varied_scene``s from ``seed`` (a label on a
    distractor, or on nothing, is wrong). ``perception`` should run without ``min_confidence``."""
    from perception.confidence import FEATURES, feature_vector

    xs, right, passed, conf_c, label_right, label_conf = [], [], [], [], [], []
    for s in range(n_scenes):
        scene, model = varied_scene(seed + s)
        sim = KinectSimulator(scene, seed=seed + s, model=model)
        clusters, plane, _ = perception.depth_clusters(sim.render(0), sim.intrinsics, sim.camera_pose)
        view_xy = np.asarray(sim.camera_pose.position, dtype=float)[:2]
        objects = perception.identify(clusters, view_xy)
        truth = sim.truth()
        for c, o in zip(clusters, objects, strict=True):
            f = cluster_features(c.xy, c.h, view_xy)
            ident = perception.models.identify(f)
            if ident.label != "unknown":
                xs.append(feature_vector(ident.confidence, ident.z_rms, ident.chi2_ratio))
                d = [math.hypot(t.position[0] - f.box_centre[0], t.position[1] - f.box_centre[1]) for t in truth]
                i = int(np.argmin(d)) if d else -1
                right.append(bool(i >= 0 and d[i] <= 0.08 and truth[i].label == ident.label))
                passed.append(o.label == ident.label)
                cal = perception.calibration
                conf_c.append(cal.probability(ident.confidence, ident.z_rms, ident.chi2_ratio) if cal else math.nan)
            if o.label != "unknown":
                d = [math.hypot(t.position[0] - o.position[0], t.position[1] - o.position[1]) for t in truth]
                i = int(np.argmin(d)) if d else -1
                label_right.append(bool(i >= 0 and d[i] <= 0.06 and truth[i].label == o.label))
                label_conf.append(o.confidence)
        if progress:
            progress(1)
    return CalibrationSamples(np.array(xs).reshape(-1, len(FEATURES)), np.array(right, dtype=bool),
                              np.array(passed, dtype=bool), np.array(conf_c), np.array(label_right, dtype=bool),
                              np.array(label_conf))


def fit_confidence_calibration(n_scenes: int = 150, seed: int = CALIBRATION_FIT_SEED, out_path=None,
                               progress: Callable[[int], None] | None = None, model_path=None):
    """Fit ``perception.confidence.ConfidenceCalibration`` on the labels the models (``model_path``, default
    the committed ones) give on ``n_scenes`` varied scenes and write it (default:
    ``perception/confidence_calibration.json``); returns it."""
    from perception.confidence import DEFAULT_CALIBRATION_PATH, fit_calibration
    from perception.pipeline import Perception

    samples = calibration_samples(seed, n_scenes, Perception(model_path=model_path, calibration_path=None),
                                  progress)
    cal = fit_calibration(samples.x, samples.right, passed=samples.passed,
                          fitted_on=f"{n_scenes} varied_scene seeds {seed}..{seed + n_scenes - 1} (up to 16 "
                                    f"objects, trained and calibration-only distractors, Kinect noise up to 2.5x): "
                                    f"classifier labels before the open-set check")
    cal.save(out_path or DEFAULT_CALIBRATION_PATH)
    return cal


if __name__ == "__main__":  # python -m perception.training calibrate [N_SCENES]
    import sys

    if sys.argv[1:2] == ["calibrate"]:
        from tqdm import tqdm

        n = int(sys.argv[2]) if len(sys.argv) > 2 else 150
        with tqdm(total=n, desc="calibration scenes") as bar:
            print(fit_confidence_calibration(n, progress=bar.update))
