"""Identification: probabilistic object models trained on simulated views.

Per class c the model holds (a) a shape model over the scalar features (``features.SCALAR_NAMES``):
a mixture — one component for a symmetric class, one per 30° sector of relative yaw for an asymmetric
one, weighted by the sector's share of the views — of products of independent per-feature densities
with location μ and scale σ (the mean and standard deviation of the component's training views, σ
floored at ``SIGMA_FLOOR``). Height is Gaussian (an object's top is nearly always seen); the other
features are Student-t (ν = 3), heavy-tailed so one feature thrown off by an occlusion cannot veto
the rest. (b) the trained views' CPHs for k-nearest matching by χ² distance, each with the object's
yaw relative to the view azimuth.

Score of class c for a cluster with scalars f and histogram x, z_i = (f_i - μ_i)/σ_i per component:
    log p(c | f, x) ∝ log Σ_components w · Π_i density_i(z_i)/σ_i  -  χ²_c(x) / τ
with χ²_c the mean of the k smallest χ² distances to c's views and τ a temperature fitted in training
(the median within-class nearest-view χ²). Confidence = the softmax of those scores. The answer is
``unknown`` when the best class's rms z-score (of its best component) exceeds ``z_max`` or its χ²_c
exceeds ``chi2_max`` (twice the 99th percentile of the training views' nearest-view distances; a real
mug with a handle otherwise passes for a t-fitting): a cluster far from every
trained object is refused rather than forced onto the nearest label.

Negative classes (``negative``: the simulator's distractors, shapes that are not catalog objects) are
trained like the others but never given as a label: a cluster whose best class is a negative one is
``unknown``, with confidence the softmax mass of all negative classes (the probability that it is not a
catalog object). They teach the models what is *not* a broom: a bottle whose neck looks like the
broom's handle scores higher as ``bottle`` than as ``broom``.

The model file is an ``.npz`` (CPHs quantised to uint8 per view; well under 1 MB).
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msgs.errors import GloveboxError
from perception.features import SCALAR_NAMES, ClusterFeatures, chi2_distance
from perception.fit_kernels import chi2_nearest_many, row_totals

DEFAULT_MODEL_PATH = Path(__file__).with_name("model.npz")
SIGMA_FLOOR = np.array([0.004, 0.005, 0.005, 0.004, 0.002, 0.005, 0.03, 0.03, 0.03, 0.03, 0.03])
K_NEAREST = 3
YAW_BINS = 12  # shape components per asymmetric class (30° sectors of relative yaw)
NU = 3.0  # Student-t degrees of freedom of the per-feature shape model
PREFILTER = 20.0  # log-likelihood margin below the best class within which χ² is computed


@dataclass
class Identification:
    label: str
    confidence: float
    relative_yaw: float   # object yaw minus view azimuth (rad) of the best-matching view
    scores: dict[str, float]
    z_rms: float = 0.0       # rms z-score of the best class's best shape component
    chi2_ratio: float = 0.0  # the best class's χ²_c over chi2_max


class ObjectModels:
    """Trained per-class models; see the module docstring."""

    def __init__(self, labels: list[str], mean: np.ndarray, sigma: np.ndarray, view_cph: np.ndarray,
                 view_label: np.ndarray, view_yaw: np.ndarray, tau: float, chi2_max: float, z_max: float = 4.0,
                 comp_class: np.ndarray | None = None, comp_weight: np.ndarray | None = None,
                 negative: list[str] | tuple[str, ...] = ()):
        self.labels = list(labels)
        unknown = [n for n in negative if n not in self.labels]
        if unknown:
            raise GloveboxError(f"negative classes {unknown} are not among the model's labels {self.labels}")
        self.negative = tuple(negative)
        self._is_negative = np.array([lab in self.negative for lab in self.labels], dtype=bool)
        self.mean, self.sigma = mean, np.maximum(sigma, SIGMA_FLOOR)
        self.comp_class = np.arange(len(labels)) if comp_class is None else comp_class.astype(np.int64)
        self.comp_logw = np.log(np.ones(len(self.comp_class)) if comp_weight is None else comp_weight)
        self.view_cph = view_cph.astype(np.float32)
        self.view_label, self.view_yaw = view_label.astype(np.int64), view_yaw.astype(np.float64)
        self.tau, self.chi2_max, self.z_max = float(tau), float(chi2_max), float(z_max)
        self._views_of = [np.flatnonzero(self.view_label == c) for c in range(len(self.labels))]
        self._comps_of = [np.flatnonzero(self.comp_class == c) for c in range(len(self.labels))]
        self._log_sigma_sum = np.sum(np.log(self.sigma), axis=1)
        # the views grouped by class (rows starts[c]:starts[c + 1]) for ``fit_kernels.chi2_nearest``
        self._view_order = np.concatenate(self._views_of).astype(np.int64)
        self._view_starts = np.concatenate([[0], np.cumsum([len(v) for v in self._views_of])]).astype(np.int64)
        self._views_grouped = np.ascontiguousarray(self.view_cph[self._view_order])
        self._view_totals = row_totals(self._views_grouped)

    @classmethod
    def train(cls, labels: list[str], samples: list[tuple[int, ClusterFeatures, float]],
              symmetric: list[bool] | None = None, negative: list[str] | tuple[str, ...] = ()) -> ObjectModels:
        """Fit from (class index, features, relative yaw) samples of simulated views. An asymmetric
        class gets one shape component per ``YAW_BINS`` sector of relative yaw (its look changes with
        yaw: the t-fitting's branch shows or hides), weighted by the sector's share of the views.
        ``negative``: labels trained as classes but answered as ``unknown`` (module docstring)."""
        if not samples:
            raise GloveboxError("training: no samples")
        symmetric = symmetric or [True] * len(labels)
        lab = np.array([s[0] for s in samples])
        scal = np.array([s[1].scalars for s in samples])
        cph = np.array([s[1].cph for s in samples], dtype=np.float32)
        yaw = np.array([s[2] for s in samples])
        ybin = (np.floor((yaw + np.pi) / (2 * np.pi) * YAW_BINS).astype(np.int64)) % YAW_BINS
        means, sigmas, comp_class, weights = [], [], [], []
        for c in range(len(labels)):
            sel = lab == c
            if sel.sum() < 2:
                raise GloveboxError(f"training: class {labels[c]!r} has {sel.sum()} views; need >= 2")
            groups = [sel] if symmetric[c] else [sel & (ybin == b) for b in range(YAW_BINS)]
            if not any(g.sum() >= 3 for g in groups):
                groups = [sel]  # too few views to split by yaw: one component for the class
            for g in groups:
                if g.sum() < 3:
                    continue
                means.append(scal[g].mean(axis=0))
                sigmas.append(scal[g].std(axis=0))
                comp_class.append(c)
                weights.append(g.sum() / sel.sum())
        mean, sigma = np.array(means), np.array(sigmas)
        # nearest other view of the same class: the χ² scale of a correct match
        nearest = []
        for i in range(len(samples)):
            same = np.flatnonzero((lab == lab[i]) & (np.arange(len(lab)) != i))
            nearest.append(chi2_distance(cph[i], cph[same]).min())
        nearest = np.array(nearest)
        tau = float(max(np.median(nearest), 1e-3))
        return cls(labels, mean, sigma, cph, lab, yaw, tau=tau, chi2_max=float(2.0 * np.percentile(nearest, 99)),
                   comp_class=np.array(comp_class), comp_weight=np.array(weights), negative=negative)

    def save(self, path: Path | str) -> None:
        scale = np.maximum(self.view_cph.max(axis=1, keepdims=True), 1e-9)
        q = np.rint(self.view_cph / scale * 255).astype(np.uint8)
        np.savez_compressed(path, labels=np.array(self.labels), mean=self.mean, sigma=self.sigma,
                            view_cph=q, view_label=self.view_label.astype(np.int16),
                            view_yaw=self.view_yaw.astype(np.float32), tau=self.tau, chi2_max=self.chi2_max,
                            z_max=self.z_max, scalar_names=np.array(SCALAR_NAMES),
                            comp_class=self.comp_class.astype(np.int16), comp_logw=self.comp_logw,
                            negative=np.array(self.negative, dtype=str))

    @classmethod
    def load(cls, path: Path | str | None = None) -> ObjectModels:
        path = Path(path) if path else DEFAULT_MODEL_PATH
        try:
            z = np.load(path)
            if tuple(z["scalar_names"]) != SCALAR_NAMES:
                raise GloveboxError(f"model {path}: trained on other features; run `glovebox train`")
            cph = z["view_cph"].astype(np.float32)
            cph /= np.maximum(cph.sum(axis=1, keepdims=True), 1e-9)
            return cls([str(s) for s in z["labels"]], z["mean"], z["sigma"], cph, z["view_label"], z["view_yaw"],
                       float(z["tau"]), float(z["chi2_max"]), float(z["z_max"]), comp_class=z["comp_class"],
                       comp_weight=np.exp(z["comp_logw"]),
                       negative=[str(s) for s in z["negative"]] if "negative" in z.files else ())
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:  # BadZipFile: a truncated .npz
            raise GloveboxError(f"model {path}: cannot read ({exc}); run `glovebox train`") from exc

    def identify(self, f: ClusterFeatures) -> Identification:
        """The identification of one cluster's features (``identify_many`` of one)."""
        return self.identify_many([f])[0]

    def identify_many(self, features: list[ClusterFeatures]) -> list[Identification]:
        """The identification of each cluster's features (module docstring). The shape model is evaluated
        for all clusters at once (one (clusters, components, features) array) and the χ² nearest views of
        each cluster's contenders in one compiled call (``fit_kernels.chi2_nearest_many``): a frame's clusters
        cost a few array operations, not a few per cluster."""
        if not features:
            return []
        scal = np.array([f.scalars for f in features], dtype=np.float64)
        zc = (scal[:, None, :] - self.mean[None]) / self.sigma[None]
        # height is Gaussian: the top of an object is almost always seen, so it is not heavy-tailed
        comp = (-0.5 * (NU + 1) * np.sum(np.log1p(zc[:, :, 1:] ** 2 / NU), axis=2) - 0.5 * zc[:, :, 0] ** 2
                - self._log_sigma_sum + self.comp_logw)
        # per class: log Σ exp over its components (max-shifted)
        top = np.column_stack([comp[:, idx].max(axis=1) if len(idx) else np.full(len(comp), -np.inf)
                               for idx in self._comps_of])
        with np.errstate(divide="ignore", invalid="ignore"):  # a class without components scores -inf
            shape = top + np.log(np.column_stack([np.exp(comp[:, idx] - top[:, [c]]).sum(axis=1)
                                                  for c, idx in enumerate(self._comps_of)]))
        # χ² only for classes the shape model leaves in the running (saves most of the cost)
        contend = shape >= shape.max(axis=1, keepdims=True) - PREFILTER
        cphs = np.ascontiguousarray(np.array([f.cph for f in features], dtype=np.float32))
        chi, row = chi2_nearest_many(cphs, self._views_grouped, self._view_totals, self._view_starts, contend,
                                     K_NEAREST)
        score = shape - chi / self.tau
        best = np.argmax(score, axis=1)
        p = np.exp(score - score.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        # the best class's best shape component (the first of the largest) and its rms z-score
        own = np.where(self.comp_class[None, :] == best[:, None], comp, -np.inf)
        j = np.argmax(own, axis=1)
        clusters = np.arange(len(features))
        z_rms = np.sqrt(np.mean(zc[clusters, j] ** 2, axis=1))
        chi_best = chi[clusters, best]
        chi2_ratio = chi_best / self.chi2_max if self.chi2_max > 0 else np.zeros(len(features))
        out = []
        for m in range(len(features)):
            b = int(best[m])
            scores = dict(zip(self.labels, score[m].tolist(), strict=True))
            if self._is_negative[b]:  # nearest to a shape that is not a catalog object
                out.append(Identification("unknown", float(p[m, self._is_negative].sum()), 0.0, scores,
                                          float(z_rms[m]), float(chi2_ratio[m])))
            elif z_rms[m] > self.z_max or chi_best[m] > self.chi2_max:
                out.append(Identification("unknown", float(1.0 - p[m, b]), 0.0, scores, float(z_rms[m]),
                                          float(chi2_ratio[m])))
            else:
                out.append(Identification(self.labels[b], float(p[m, b]),
                                          float(self.view_yaw[self._view_order[row[m, b]]]), scores,
                                          float(z_rms[m]), float(chi2_ratio[m])))
        return out
