"""The object catalog (``robots/objects.toml``): names, primitives, sizes, grasp offsets and the solids
the simulator renders. Planner and perception both read it, so neither imports the other."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import msgspec

from msgs.errors import GloveboxError
from msgs.toml_file import decode_toml_file

CATALOG_PATH = Path(__file__).with_name("objects.toml")

CATEGORIES = ("cylinder", "bowl", "box", "unique")
PRIMITIVES = ("cylinder", "bowl", "box")
PART_SHAPES = ("cylinder", "tube", "bowl", "box", "hcylinder")


class Part(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """One solid of an object's shape, in the object frame (metres); which fields matter depends on
    ``shape`` (see the header of objects.toml)."""

    shape: str
    radius: float = 0.0
    inner_radius: float = 0.0
    base_radius: float = 0.0
    height: float = 0.0
    thickness: float = 0.0
    length: float = 0.0
    z0: float = 0.0
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)


MAX_FRICTION = 5.0
"""Above this a "friction coefficient" is a typo, not a material."""


class CatalogObject(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True):
    """A catalog entry; see objects.toml for the meaning of each field (``mass_kg`` kg > 0, ``friction`` the
    static Coulomb coefficient of the fingertips on its surface, 0 … MAX_FRICTION)."""

    name: str
    category: str
    primitive: str
    height: float
    grasp_offset: tuple[float, float, float]
    symmetric: bool
    parts: list[Part]
    mass_kg: float
    friction: float
    radius: float = 0.0
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def footprint_radius(self) -> float:
        """Radius (m) of the smallest vertical cylinder about z that holds every part."""
        r = 0.0
        for p in self.parts:
            if p.shape in ("cylinder", "tube", "bowl"):
                r = max(r, p.radius)
            elif p.shape == "box":
                r = max(r, math.hypot(abs(p.center[0]) + p.size[0] / 2, abs(p.center[1]) + p.size[1] / 2))
            elif p.shape == "hcylinder":  # axis along object x: ends at |cx| + L/2, sides at |cy| + radius
                r = max(r, math.hypot(abs(p.center[0]) + p.length / 2, abs(p.center[1]) + p.radius))
        return r


class _CatalogFile(msgspec.Struct, forbid_unknown_fields=True):
    objects: list[CatalogObject]


class UnknownObjectError(GloveboxError):
    """``name`` is not in the catalog; ``known`` lists the names it has."""

    def __init__(self, name: str, known: list[str]):
        super().__init__(f"unknown object {name!r}; the catalog has: {', '.join(known)}")
        self.name = name
        self.known = known


class Catalog:
    """The objects by name, validated on load."""

    def __init__(self, objects: list[CatalogObject]):
        self._by_name: dict[str, CatalogObject] = {}
        for obj in objects:
            _validate(obj)
            if obj.name in self._by_name:
                raise GloveboxError(f"catalog: object {obj.name!r} is listed twice")
            self._by_name[obj.name] = obj

    @classmethod
    def load(cls, path: Path | str = CATALOG_PATH) -> Catalog:
        """Read ``path`` strictly (``msgs.toml_file``: unknown keys and mistyped values are refused naming the
        ``[[objects]]`` entry and the key) and validate every entry."""
        data = decode_toml_file(path, _CatalogFile, what="catalog")
        return cls(data.objects)

    @property
    def names(self) -> list[str]:
        return list(self._by_name)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __iter__(self):
        return iter(self._by_name.values())

    def __len__(self) -> int:
        return len(self._by_name)

    def get(self, name: str) -> CatalogObject:
        try:
            return self._by_name[name]
        except KeyError:
            raise UnknownObjectError(name, list(self._by_name)) from None

    def of_instance(self, name: str) -> CatalogObject | None:
        """The entry an object called ``name`` is: the name itself, or the name without a ``_<n>`` / ``#<n>``
        instance suffix (``small_can_2`` → ``small_can``); None when the catalog has neither."""
        if name in self:
            return self.get(name)
        for sep in ("#", "_"):
            base, _, tail = name.rpartition(sep)
            if base and tail.isdigit() and base in self:
                return self.get(base)
        return None


@functools.cache
def default_catalog() -> Catalog:
    """The shipped catalog, loaded once per process."""
    return Catalog.load()


_PART_SIZES = {"cylinder": ("radius", "height"), "tube": ("radius", "inner_radius", "height"),
               "bowl": ("radius", "base_radius", "height", "thickness"), "hcylinder": ("radius", "length")}
"""The sizes each part shape needs > 0 (a box needs every ``size`` > 0)."""


def _validate(obj: CatalogObject) -> None:
    where = f"catalog object {obj.name!r}"
    # TOML has nan and inf, and a NaN passes every comparison below: refuse them first
    numbers = [obj.height, obj.radius, *obj.size, *obj.grasp_offset, obj.mass_kg, obj.friction]
    for part in obj.parts:
        numbers += [part.radius, part.inner_radius, part.base_radius, part.height, part.thickness, part.length,
                    part.z0, *part.size, *part.center]
    if not all(math.isfinite(v) for v in numbers):
        raise GloveboxError(f"{where}: every number must be finite (no nan or inf)")
    if obj.category not in CATEGORIES:
        raise GloveboxError(f"{where}: category {obj.category!r} is not one of {CATEGORIES}")
    if obj.primitive not in PRIMITIVES:
        raise GloveboxError(f"{where}: primitive {obj.primitive!r} is not one of {PRIMITIVES}")
    if obj.height <= 0 or obj.radius < 0 or min(obj.size) < 0:
        raise GloveboxError(f"{where}: sizes must be positive")
    if obj.mass_kg <= 0:
        raise GloveboxError(f"{where}: mass_kg must be > 0 kg, got {obj.mass_kg}")
    if not 0 <= obj.friction <= MAX_FRICTION:
        raise GloveboxError(f"{where}: friction must be in [0, {MAX_FRICTION}], got {obj.friction}")
    if obj.primitive in ("cylinder", "bowl") and obj.radius <= 0:
        raise GloveboxError(f"{where}: a {obj.primitive} needs a radius > 0")
    if obj.primitive == "box" and min(obj.size) <= 0:
        raise GloveboxError(f"{where}: a box needs size [dx, dy, dz] > 0")
    if not obj.parts:
        raise GloveboxError(f"{where}: needs at least one part to render")
    for part in obj.parts:
        if part.shape not in PART_SHAPES:
            raise GloveboxError(f"{where}: part shape {part.shape!r} is not one of {PART_SHAPES}")
        if part.shape == "box":
            if min(part.size) <= 0:
                raise GloveboxError(f"{where}: a box part needs size [dx, dy, dz] > 0, got {list(part.size)}")
        else:
            zero = [k for k in _PART_SIZES[part.shape] if getattr(part, k) <= 0]
            if zero:
                raise GloveboxError(f"{where}: a {part.shape} part needs {', '.join(zero)} > 0 (metres)")
        if part.shape == "tube" and part.inner_radius >= part.radius:
            raise GloveboxError(f"{where}: a tube part needs inner_radius < radius")
        if part.shape == "bowl" and part.thickness >= min(part.radius, part.height):
            raise GloveboxError(f"{where}: a bowl part's thickness must be below its radius and height")
