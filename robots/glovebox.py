"""The glovebox geometry (``robots/glovebox.toml``): floor, walls, ceiling, and the front wall with its
gloveport and window, as axis-aligned boxes in the robot base frame. Read by the collision model and
by the simulator, so both see the same box."""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np

from msgs.errors import GloveboxError
from msgs.toml_file import decode_toml_file

GLOVEBOX_PATH = Path(__file__).with_name("glovebox.toml")


class Opening(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    center_yz: tuple[float, float]
    half_width: float = 0.0
    half_size_yz: tuple[float, float] = (0.0, 0.0)

    @property
    def half_yz(self) -> tuple[float, float]:
        if self.half_width > 0:
            return (self.half_width, self.half_width)
        return self.half_size_yz


class Box(msgspec.Struct):
    """An axis-aligned box: ``center`` and full ``size`` in metres."""

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]

    def __post_init__(self) -> None:
        # plain floats, so boxes print, compare and serialise cleanly
        self.center = tuple(float(v) for v in self.center)
        self.size = tuple(float(v) for v in self.size)


class GloveboxConfig(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """The glovebox (see glovebox.toml). ``clearance_m``: the distance (metres) the collision model
    keeps between every pair of bodies it checks; 0 means touching is the limit."""

    floor_z: float
    interior_min: tuple[float, float, float]
    interior_max: tuple[float, float, float]
    wall_thickness: float
    gloveport: Opening
    window: Opening
    clearance_m: float = 0.0

    @classmethod
    def load(cls, path: Path | str | None = None) -> GloveboxConfig:
        path = Path(path) if path else GLOVEBOX_PATH
        cfg = decode_toml_file(path, cls, what="glovebox config")
        numbers = [cfg.floor_z, *cfg.interior_min, *cfg.interior_max, cfg.wall_thickness, cfg.clearance_m]
        for o in (cfg.gloveport, cfg.window):
            numbers += [*o.center_yz, o.half_width, *o.half_size_yz]
        if not all(np.isfinite(numbers)):  # TOML has nan and inf; a NaN passes every comparison below
            raise GloveboxError(f"glovebox config {path}: every number must be finite (no nan or inf)")
        lo, hi = np.array(cfg.interior_min), np.array(cfg.interior_max)
        if np.any(hi <= lo) or cfg.wall_thickness <= 0:
            raise GloveboxError(f"glovebox config {path}: interior_max must exceed interior_min, walls > 0")
        if not 0 <= cfg.clearance_m < 0.1:
            raise GloveboxError(f"glovebox config {path}: clearance_m must be in [0, 0.1) m, got {cfg.clearance_m}")
        return cfg

    def contains(self, point_m: np.ndarray, margin_m: float = 0.0) -> bool:
        """True when ``point_m`` lies inside the interior, at least ``margin_m`` from every face."""
        p = np.asarray(point_m, dtype=float)
        lo, hi = np.array(self.interior_min) + margin_m, np.array(self.interior_max) - margin_m
        return bool(np.all(p >= lo) and np.all(p <= hi))

    def boxes(self, include_front_wall: bool = True) -> list[Box]:
        """Floor, ceiling, back, side walls and (optionally) the front wall around its gloveport and
        window, each a slab ``wall_thickness`` thick just outside the interior."""
        lo, hi, t = np.array(self.interior_min), np.array(self.interior_max), self.wall_thickness
        c, s = (lo + hi) / 2, hi - lo
        out = [
            Box("floor", (c[0], c[1], lo[2] - t / 2), (s[0] + 2 * t, s[1] + 2 * t, t)),
            Box("ceiling", (c[0], c[1], hi[2] + t / 2), (s[0] + 2 * t, s[1] + 2 * t, t)),
            Box("back_wall", (hi[0] + t / 2, c[1], c[2]), (t, s[1] + 2 * t, s[2])),
            Box("right_wall", (c[0], lo[1] - t / 2, c[2]), (s[0], t, s[2])),
            Box("left_wall", (c[0], hi[1] + t / 2, c[2]), (s[0], t, s[2])),
        ]
        if include_front_wall:
            out += _wall_with_openings(lo[0] - t / 2, t, (lo[1], hi[1]), (lo[2], hi[2]), [self.gloveport, self.window])
        return out


def _wall_with_openings(x: float, t: float, y_range, z_range, openings: list[Opening]) -> list[Box]:
    """Tile the wall plane x = const into boxes that leave each rectangular opening free: split y and z
    at every opening edge, keep the grid cells no opening covers (a few boxes, exact edges)."""
    ys = sorted({y_range[0], y_range[1], *[o.center_yz[0] + d * o.half_yz[0] for o in openings for d in (-1, 1)]})
    zs = sorted({z_range[0], z_range[1], *[o.center_yz[1] + d * o.half_yz[1] for o in openings for d in (-1, 1)]})
    ys = [min(max(y, y_range[0]), y_range[1]) for y in ys]
    zs = [min(max(z, z_range[0]), z_range[1]) for z in zs]
    boxes = []
    for i in range(len(ys) - 1):
        for j in range(len(zs) - 1):
            y0, y1, z0, z1 = ys[i], ys[i + 1], zs[j], zs[j + 1]
            if y1 - y0 < 1e-9 or z1 - z0 < 1e-9:
                continue
            cy, cz = (y0 + y1) / 2, (z0 + z1) / 2
            if any(abs(cy - o.center_yz[0]) < o.half_yz[0] and abs(cz - o.center_yz[1]) < o.half_yz[1]
                   for o in openings):
                continue
            boxes.append(Box(f"front_wall_{len(boxes)}", (x, cy, cz), (t, y1 - y0, z1 - z0)))
    return boxes
