"""Reading point-cloud files: xyz from .pcd/.ply and every field of a .pcd, both read by open3d.

``read_pcd_fields`` reads a PCD v0.7 file (DATA ascii, binary or binary_compressed) with open3d's tensor
reader, which keeps the fields beyond x y z, such as the per-point ``label`` of the mOSD segmentation
database. Points come in file order (an organised cloud row by row), NaN points kept.

The header is still parsed here, only to check the data against it before open3d reads it: for a
truncated or inconsistent file (short compressed data, a DATA line without its mode, ascii rows of the
wrong length) open3d returns a cloud of uninitialised or zero values without an error. A file whose data
cannot hold POINTS records of the header's fields is refused with the reason, and so is COUNT > 1 (open3d
keeps the first value of such a field only).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msgs.errors import GloveboxError

_PCD_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("U", 1): "u1", ("U", 2): "<u2", ("U", 4): "<u4",
              ("I", 1): "i1", ("I", 2): "<i2", ("I", 4): "<i4", ("U", 8): "<u8", ("I", 8): "<i8"}
_ASCII_NUMBERS = re.compile(rb"[0-9eE+\-.nNaAiIfFtTyY\s]*")
"""The characters of ascii PCD data (decimal numbers, nan, inf): open3d reads anything else as 0."""
_VECTOR_FIELDS = {"positions": ("x", "y", "z"), "normals": ("normal_x", "normal_y", "normal_z")}
"""open3d's names for the fields it groups into (N, 3) attributes, and the file's names of their columns."""


@dataclass(frozen=True)
class PcdHeader:
    """The parts of a PCD header that say how much data follows: field names, value types (numpy
    dtypes), the number of points, the DATA mode and where the data starts (byte offset)."""

    fields: list[str]
    dtypes: list[np.dtype]
    points: int
    mode: str
    data_offset: int

    @property
    def record_bytes(self) -> int:
        """Bytes of one point (one value of every field)."""
        return sum(dt.itemsize for dt in self.dtypes)


def read_pcd_header(raw: bytes, path: Path) -> PcdHeader:
    """The header of the PCD file content ``raw``; GloveboxError naming ``path`` when it is incomplete."""
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise GloveboxError(f"{path}: PCD header has no DATA line")
        line = raw[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        header[key.upper()] = vals
        if key.upper() == "DATA":
            break
    try:
        fields = header["FIELDS"]
        sizes = [int(v) for v in header["SIZE"]]
        types = header["TYPE"]
        counts = [int(v) for v in header.get("COUNT", ["1"] * len(fields))]
        n = int(header["POINTS"][0]) if "POINTS" in header else int(header["WIDTH"][0]) * int(header["HEIGHT"][0])
        dtypes = [np.dtype(_PCD_TYPES[(t, s)]) for t, s in zip(types, sizes, strict=True)]
        mode = header["DATA"][0].lower()
        if len(counts) != len(fields):
            raise ValueError(f"{len(fields)} FIELDS, {len(counts)} COUNT values")
    except (KeyError, ValueError, IndexError) as exc:
        raise GloveboxError(f"{path}: bad PCD header ({exc})") from exc
    wide = [f for f, c in zip(fields, counts, strict=True) if c != 1]
    if wide:
        raise GloveboxError(f"{path}: PCD fields {wide} have COUNT > 1, which open3d does not read")
    if not all(k in fields for k in "xyz"):
        raise GloveboxError(f"{path}: PCD has no x y z fields")
    if mode not in ("ascii", "binary", "binary_compressed"):
        raise GloveboxError(f"{path}: unknown PCD DATA mode {mode!r}")
    if n <= 0:
        raise GloveboxError(f"{path}: PCD has no points (POINTS {n})")
    return PcdHeader(fields, dtypes, n, mode, pos)


def check_pcd_data(header: PcdHeader, body: bytes, path: Path) -> None:
    """GloveboxError unless ``body`` (what follows the DATA line) holds the header's POINTS records."""
    n = header.points
    if header.mode == "ascii":
        if not _ASCII_NUMBERS.fullmatch(body):
            raise GloveboxError(f"{path}: bad ascii PCD data (not only numbers)")
        widths = [len(row.split()) for row in body.splitlines() if row.strip()]
        bad = next((w for w in widths if w != len(header.fields)), None)
        if bad is not None:
            raise GloveboxError(f"{path}: ascii PCD rows have {bad} values, the header's fields {len(header.fields)}")
        if len(widths) != n:
            raise GloveboxError(f"{path}: ascii PCD data has {len(widths)} rows, POINTS says {n}")
    elif header.mode == "binary":
        if len(body) < n * header.record_bytes:
            raise GloveboxError(f"{path}: binary PCD data is truncated")
    else:  # binary_compressed: uint32 compressed size, uint32 uncompressed size, then the LZF data
        if len(body) < 8:
            raise GloveboxError(f"{path}: binary_compressed PCD data is truncated")
        csize, usize = (int(v) for v in np.frombuffer(body[:8], dtype="<u4"))
        if len(body) < 8 + csize:
            raise GloveboxError(f"{path}: binary_compressed PCD data is truncated ({len(body) - 8} of {csize} "
                                f"compressed bytes)")
        need = n * header.record_bytes
        if usize < need:
            raise GloveboxError(f"{path}: binary_compressed PCD data holds {usize} bytes, {n} points of these "
                                f"fields need {need}")


def read_pcd_fields(path: Path | str) -> dict[str, np.ndarray]:
    """Every field of a PCD file as a (POINTS,) array of its type, in file order, except rgb / rgba:
    open3d unpacks those into ``colors``, (POINTS, 3) uint8 red, green, blue (the alpha byte is dropped)."""
    import open3d as o3d

    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise GloveboxError(f"cannot read {path}: {exc}") from exc
    header = read_pcd_header(raw, path)
    check_pcd_data(header, raw[header.data_offset:], path)
    # open3d's own warnings would only repeat what the checks above and the error below say
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        cloud = o3d.t.io.read_point_cloud(str(path))
    attributes = {name: cloud.point[name].numpy() for name in cloud.point}
    positions = attributes.get("positions")
    if positions is None or len(positions) != header.points:
        raise GloveboxError(f"{path}: open3d could not read the PCD data (corrupt compressed data?)")
    columns: dict[str, np.ndarray] = {}
    for name, values in attributes.items():
        if name in _VECTOR_FIELDS:
            for i, column in enumerate(_VECTOR_FIELDS[name]):
                columns[column] = np.ascontiguousarray(values[:, i])
        else:
            columns[name] = values[:, 0] if values.ndim == 2 and values.shape[1] == 1 else values
    order = ["colors" if f in ("rgb", "rgba") else f for f in header.fields]
    return {name: columns[name] for name in order if name in columns}


def read_cloud(path: Path | str) -> np.ndarray:
    """xyz (N, 3) float64 metres of a .pcd or .ply file; NaN points kept (perception drops them)."""
    path = Path(path)
    if not path.is_file():
        raise GloveboxError(f"no such cloud file: {path}")
    if path.suffix.lower() == ".pcd":
        f = read_pcd_fields(path)
        return np.column_stack([f["x"], f["y"], f["z"]]).astype(np.float64)
    if path.suffix.lower() == ".ply":
        import open3d as o3d

        pc = o3d.io.read_point_cloud(str(path), remove_nan_points=False)
        pts = np.asarray(pc.points, dtype=np.float64)
        if len(pts) == 0:
            raise GloveboxError(f"{path}: no points read")
        return pts
    raise GloveboxError(f"{path}: unsupported cloud format (use .pcd or .ply)")
