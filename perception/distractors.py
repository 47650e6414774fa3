"""Distractors: shapes the simulator can render that are not catalog objects, in two sets:

- training distractors (``scenes/distractors.toml``: a bottle with a neck as thin as the broom's handle,
  a jug with a handle, a 19 x 19 x 8 cm box), trained as the models' negative classes;
- calibration-only distractors (``scenes/calibration_distractors.toml``: a mug, a tall box and size
  variants of catalog shapes), never trained on, so the held-out calibration scenes hold shapes the
  classifier has never seen and gives wrong labels to (docs/design.md §8).

``scene_vocabulary()`` is what a scene may hold: the catalog plus both sets, one ``Catalog`` so the
scene, the meshes and the simulator treat all alike. Perception never sees these lists: it knows only
the catalog (and the trained negatives, answered ``unknown``), and every distractor must come out ``unknown``.
"""

from __future__ import annotations

import functools
from pathlib import Path

from msgs.errors import GloveboxError
from robots.catalog import Catalog, default_catalog

DISTRACTORS_PATH = Path(__file__).with_name("scenes") / "distractors.toml"
CALIBRATION_DISTRACTORS_PATH = Path(__file__).with_name("scenes") / "calibration_distractors.toml"


@functools.cache
def distractors() -> Catalog:
    """The training distractors (negative classes), validated like catalog entries."""
    return Catalog.load(DISTRACTORS_PATH)


@functools.cache
def calibration_distractors() -> Catalog:
    """The calibration-only distractors (never trained on), validated like catalog entries."""
    return Catalog.load(CALIBRATION_DISTRACTORS_PATH)


def scene_vocabulary(catalog: Catalog | None = None) -> Catalog:
    """``catalog`` (default: the shipped one) plus both distractor sets; raises GloveboxError if a name
    is in two of them."""
    catalog = catalog or default_catalog()
    names = list(catalog.names)
    for extra, path in ((distractors(), DISTRACTORS_PATH), (calibration_distractors(), CALIBRATION_DISTRACTORS_PATH)):
        both = [n for n in extra.names if n in names]
        if both:
            raise GloveboxError(f"distractors {both} in {path} are also catalog objects or other distractors; "
                                f"rename them")
        names += extra.names
    return Catalog(list(catalog) + list(distractors()) + list(calibration_distractors()))


def training_vocabulary(catalog: Catalog | None = None) -> Catalog:
    """``catalog`` plus the training distractors only (what ``glovebox train`` renders and learns)."""
    full = scene_vocabulary(catalog)
    return Catalog([full.get(n) for n in (catalog or default_catalog()).names + distractor_names()])


def distractor_names() -> list[str]:
    """Names of the training distractors (the models' negative classes)."""
    return distractors().names


def calibration_distractor_names() -> list[str]:
    """Names of the calibration-only distractors."""
    return calibration_distractors().names
