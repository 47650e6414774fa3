"""Pinhole intrinsics from a TOML or JSON file, for depth images that do not carry their own.

Accepted layouts (pixels; the optional ``depth_scale_m`` is the metres per depth unit, 0.001 = mm):

- ours, TOML or JSON: ``width, height, fx, fy, cx, cy`` (the fields of ``msgs.CameraIntrinsics``)
  and optionally ``depth_scale_m``;
- open3d's ``PinholeCameraIntrinsic`` JSON (``o3d.io.write_pinhole_camera_intrinsic``): ``width``,
  ``height`` and ``intrinsic_matrix``, the 3x3 K in column-major order
  [fx, 0, 0, 0, fy, 0, cx, cy, 1].
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from msgs.camera import CameraIntrinsics
from msgs.toml_file import decode_toml_file
from perception.camera_sources.errors import CameraFileError

_OURS = ("width", "height", "fx", "fy", "cx", "cy")


@dataclass(frozen=True)
class IntrinsicsFile:
    intrinsics: CameraIntrinsics
    depth_scale_m: float | None
    path: Path


def intrinsics_from_mapping(data: dict[str, Any], where: str) -> tuple[CameraIntrinsics, float | None]:
    """Intrinsics (and the depth scale if given) from a parsed table; raises CameraFileError with the reason."""
    try:
        if "intrinsic_matrix" in data:
            k = [float(v) for v in data["intrinsic_matrix"]]
            if len(k) != 9:
                raise CameraFileError(f"{where}: intrinsic_matrix must have 9 numbers (3x3, column-major)")
            fx, fy, cx, cy = k[0], k[4], k[6], k[7]
        else:
            missing = [key for key in _OURS if key not in data]
            if missing:
                raise CameraFileError(f"{where}: missing {missing}; an intrinsics file needs {list(_OURS)} "
                                      "(pixels) or open3d's width/height/intrinsic_matrix")
            fx, fy, cx, cy = (float(data[key]) for key in ("fx", "fy", "cx", "cy"))
        width, height = int(data["width"]), int(data["height"])
        scale = data.get("depth_scale_m")
        scale = None if scale is None else float(scale)
    except (KeyError, TypeError, ValueError) as exc:
        raise CameraFileError(f"{where}: bad intrinsics ({exc!r})") from None
    if width <= 0 or height <= 0 or not (fx > 0 and fy > 0) or not all(map(math.isfinite, (fx, fy, cx, cy))):
        raise CameraFileError(f"{where}: intrinsics need positive width, height, fx, fy and finite cx, cy")
    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise CameraFileError(f"{where}: depth_scale_m must be a positive number of metres, got {scale}")
    return CameraIntrinsics(width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy), scale


class _IntrinsicsToml(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    """Our TOML layout, decoded strictly: pixels, and metres per depth unit."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale_m: float | None = None


def load_intrinsics_file(path: str | Path) -> IntrinsicsFile:
    """Read an intrinsics file (``.toml``: our layout, decoded strictly by ``msgs.toml_file``, so an unknown
    or mistyped key is refused naming it; ``.json``: ours or open3d's)."""
    path = Path(path)
    where = f"intrinsics file {path}"
    if not path.is_file():
        raise CameraFileError(f"{where} does not exist")
    if path.suffix.lower() == ".toml":
        table = decode_toml_file(path, _IntrinsicsToml, what="intrinsics file", error=CameraFileError)
        data: Any = msgspec.structs.asdict(table)
    elif path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise CameraFileError(f"{where}: cannot parse ({exc})") from None
    else:
        raise CameraFileError(f"{where}: use a .toml or .json file")
    if not isinstance(data, dict):
        raise CameraFileError(f"{where}: expected a table of width, height, fx, fy, cx, cy")
    intrinsics, scale = intrinsics_from_mapping(data, where)
    return IntrinsicsFile(intrinsics=intrinsics, depth_scale_m=scale, path=path)
