"""Scan files: meshes or point clouds from ``.ply`` (ASCII and binary), ``.obj``, ``.stl``,
``.npy`` and ``.xyz``, read into one :class:`Scan` in metres and written back atomically.

PLY goes through ``plyfile`` (every element and property kept, so a mirrored file keeps its
colours and encoding), OBJ and STL through ``trimesh`` (``process=False, maintain_order=True``:
vertices keep their order), ``.npy`` through numpy without pickles, ``.xyz`` as three numbers
a line. Every failure of a file is one :class:`ScanFormatError` naming the file; a missing path
is a ``FileNotFoundError``; a file larger than ``MAX_SCAN_BYTES`` is refused before it is read.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ModelFormatError
from ..fileio import atomic_write
from ..formats.arrays import read_file_bytes
from ..validate import float_array

__all__ = ["MAX_POINTS", "MAX_SCAN_BYTES", "SCAN_FORMATS", "Scan", "ScanFormatError", "UNITS",
           "read_scan", "unit_scale", "write_scan"]

#: Length units of scan files, in metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
SCAN_FORMATS = (".ply", ".obj", ".stl", ".npy", ".xyz")
#: Largest scan file read (about 20 million binary PLY points).
MAX_SCAN_BYTES = 512 << 20
MAX_POINTS = 20_000_000


class ScanFormatError(ValueError):
    """A scan file or scan array is unreadable, malformed or not made of finite 3-D points."""


@dataclass(frozen=True, eq=False)
class Scan:
    """A scan: points, and triangles when it is a mesh.

    points : (N, 3) float, metres; faces : (F, 3) int or None (a point cloud). Polygons of a
    mesh file are split into triangle fans.
    """

    points: np.ndarray
    faces: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = check_points(self.points)
        object.__setattr__(self, "points", pts)
        if self.faces is not None:
            object.__setattr__(self, "faces", check_faces(self.faces, len(pts)))

    @property
    def num_points(self) -> int:
        return int(self.points.shape[0])


def check_points(points, name: str = "points", min_points: int = 1) -> np.ndarray:
    """``points`` as a (N, 3) float64 array of finite values with ``min_points <= N``."""
    pts = float_array(name, points, (None, 3), np.float64)
    if len(pts) < min_points:
        raise ScanFormatError(f"{name}: {len(pts)} points; at least {min_points} needed")
    if len(pts) > MAX_POINTS:
        raise ScanFormatError(f"{name}: {len(pts)} points, more than the limit of {MAX_POINTS}")
    return pts


def check_faces(faces, num_points: int, name: str = "faces") -> np.ndarray:
    """``faces`` as (F, 3) int64 indices into ``num_points`` points."""
    f = np.asarray(faces)
    if f.dtype.kind not in "iu" or f.ndim != 2 or f.shape[1] != 3:
        raise ScanFormatError(f"{name}: expected (F, 3) integers, got {f.dtype} {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= num_points):
        raise ScanFormatError(f"{name}: vertex index out of range 0..{num_points - 1}")
    return f.astype(np.int64)


def unit_scale(units: str) -> float:
    """Metres per file unit: ``'m'`` 1, ``'cm'`` 0.01, ``'mm'`` 0.001; ValueError otherwise."""
    try:
        return UNITS[units]
    except (KeyError, TypeError):
        raise ValueError(f"units: expected one of {', '.join(UNITS)}, got {units!r}") from None


def scan_format(path: str | os.PathLike) -> str:
    """The format of a scan file from its suffix; ScanFormatError for any other suffix."""
    ext = Path(path).suffix.lower()
    if ext not in SCAN_FORMATS:
        raise ScanFormatError(f"{path}: unknown scan format {ext or '(no suffix)'!r} "
                              f"(use {', '.join(SCAN_FORMATS)})")
    return ext


def read_scan(path: str | os.PathLike, units: str = "m", *,
              max_bytes: int = MAX_SCAN_BYTES) -> Scan:
    """Read a scan file; points are converted from ``units`` to metres.

    Raises ``FileNotFoundError`` for a missing path, ``ValueError`` for unknown units and
    :class:`ScanFormatError` for anything wrong with the file (unknown suffix, too large,
    empty, corrupt, no points, NaN or infinite coordinates, faces out of range).
    """
    scale = unit_scale(units)
    ext = scan_format(path)
    try:
        data = read_file_bytes(path, what="scan", max_bytes=max_bytes)
    except ModelFormatError as e:
        raise ScanFormatError(str(e)) from None
    reader = {".ply": _read_ply, ".obj": _read_mesh, ".stl": _read_mesh,
              ".npy": _read_npy, ".xyz": _read_xyz}[ext]
    try:
        points, faces = reader(data, ext)
    except ScanFormatError as e:
        raise ScanFormatError(f"{path}: {e}") from None
    # third-party parsers raise many kinds of errors on corrupt input: all mean "unreadable"
    except Exception as e:  # noqa: BLE001
        raise ScanFormatError(f"{path}: not a readable {ext[1:].upper()} file "
                              f"({type(e).__name__}: {e})") from None
    try:
        return Scan(np.asarray(points, dtype=np.float64) * scale, faces)
    except ValueError as e:
        raise ScanFormatError(f"{path}: {e}") from None


def write_scan(path: str | os.PathLike, scan: Scan, units: str = "m", *,
               binary: bool = True) -> Path:
    """Write a scan atomically in the format of ``path``'s suffix, coordinates in ``units``.

    binary : binary PLY and STL (else ASCII). A point cloud cannot be written as STL.
    """
    scale = unit_scale(units)
    ext = scan_format(path)
    pts = scan.points / scale
    if ext == ".ply":
        data = ply_bytes(pts, scan.faces, binary=binary)
    elif ext in (".obj", ".stl"):
        data = _mesh_bytes(pts, scan.faces, ext, binary)
    elif ext == ".npy":
        buf = io.BytesIO()
        np.save(buf, pts, allow_pickle=False)
        data = buf.getvalue()
    else:
        buf = io.StringIO()
        np.savetxt(buf, pts, fmt="%.9g")
        data = buf.getvalue().encode()
    p = Path(path)
    atomic_write(p, data)
    return p


# ---------------------------------------------------------------------------- readers
_PLY_SIZES = {"char": 1, "int8": 1, "uchar": 1, "uint8": 1, "short": 2, "int16": 2,
              "ushort": 2, "uint16": 2, "int": 4, "int32": 4, "uint": 4, "uint32": 4,
              "float": 4, "float32": 4, "double": 8, "float64": 8}


def check_ply_header(data: bytes) -> None:
    """Refuse a PLY whose header declares more rows than the file can hold.

    plyfile allocates every element's rows before reading them, so a 200-byte file declaring a
    billion faces would take gigabytes and minutes. Each row needs at least its scalar
    properties and list counts (binary) or two characters a property (ASCII).
    """
    end = data.find(b"end_header", 0, 1 << 16)
    if end < 0:
        raise ScanFormatError("no PLY header (no end_header in the first 64 KiB)")
    lines = data[:end].decode("ascii", "replace").splitlines()
    binary = any(ln.split()[:2] in (["format", "binary_little_endian"],
                                     ["format", "binary_big_endian"]) for ln in lines)
    need, rows, row = 0, 0, 0
    for ln in lines + ["element end 0"]:
        words = ln.split()
        if words[:1] == ["element"] and len(words) == 3:
            need += rows * max(row, 1)
            rows, row = (int(words[2]) if words[2].isdigit() else 0), 0
        elif words[:1] == ["property"] and len(words) >= 3:
            kind = words[2] if words[1] == "list" else words[1]
            row += _PLY_SIZES.get(kind, 1) if binary else 2
    if need > len(data) - end:
        raise ScanFormatError(f"the header declares rows needing at least {need} bytes; "
                              f"the file has {len(data) - end} after it")


def _read_ply(data: bytes, ext: str):
    from plyfile import PlyData

    check_ply_header(data)
    ply = PlyData.read(io.BytesIO(data))
    names = [e.name for e in ply.elements]
    if "vertex" not in names:
        raise ScanFormatError(f"no 'vertex' element (has {names})")
    v = ply["vertex"].data
    missing = [c for c in "xyz" if c not in v.dtype.names]
    if missing:
        raise ScanFormatError(f"vertex element lacks {missing}")
    points = np.stack([v[c] for c in "xyz"], 1)
    faces = None
    if "face" in names and ply["face"].count:
        faces = _triangles(ply_face_lists(ply["face"].data))
    return points, faces


def ply_face_lists(face_data) -> np.ndarray:
    """The vertex-index lists of a PLY face element (object array of 1-D arrays)."""
    for key in ("vertex_indices", "vertex_index"):
        if key in face_data.dtype.names:
            return face_data[key]
    raise ScanFormatError(f"face element has no vertex_indices (has {face_data.dtype.names})")


def _triangles(polys) -> np.ndarray:
    """Triangle fans of polygons (a sequence of index arrays) -> (F, 3) int64."""
    sizes = np.fromiter((len(p) for p in polys), dtype=np.int64, count=len(polys))
    if sizes.size and sizes.min() < 3:
        raise ScanFormatError(f"a face has {sizes.min()} vertices; at least 3 needed")
    if sizes.size and np.all(sizes == 3):
        return np.stack(polys).astype(np.int64)
    tris = [np.stack([np.full(len(p) - 2, p[0]), p[1:-1], p[2:]], 1) for p in polys]
    return np.concatenate(tris).astype(np.int64)


def _read_mesh(data: bytes, ext: str):
    import trimesh

    kw = dict(process=False)
    if ext == ".obj":
        kw.update(maintain_order=True, skip_materials=True, group_material=False)
    geom = trimesh.load(io.BytesIO(data), file_type=ext[1:], **kw)
    if isinstance(geom, trimesh.Scene):
        parts = list(geom.geometry.values())
        if len(parts) != 1:
            raise ScanFormatError(f"holds {len(parts)} separate objects; expected one")
        geom = parts[0]
    points = np.asarray(geom.vertices)
    faces = np.asarray(geom.faces) if isinstance(geom, trimesh.Trimesh) else None
    if faces is not None and faces.size == 0:
        faces = None
    return points, faces


def _read_npy(data: bytes, ext: str):
    f = io.BytesIO(data)
    version = np.lib.format.read_magic(f)
    read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                   else np.lib.format.read_array_header_2_0)
    shape, _, dtype = read_header(f)
    if dtype.hasobject:
        raise ScanFormatError("object arrays are refused (they need pickles)")
    need = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if need != len(data) - f.tell():  # checked before numpy allocates the declared shape
        raise ScanFormatError(f"the header declares shape {shape} ({need} bytes); the file "
                              f"holds {len(data) - f.tell()}")
    a = np.load(io.BytesIO(data), allow_pickle=False)
    if a.dtype.kind not in "iuf" or a.ndim != 2 or a.shape[1] != 3:
        raise ScanFormatError(f"expected an (N, 3) array of numbers, got {a.dtype} {a.shape}")
    return a, None


def _read_xyz(data: bytes, ext: str):
    text = data.decode("utf-8")
    a = np.loadtxt(io.StringIO(text), dtype=np.float64, ndmin=2, comments="#")
    if a.shape[1] != 3:
        raise ScanFormatError(f"expected 3 numbers a line (x y z), got {a.shape[1]}")
    return a, None


# ---------------------------------------------------------------------------- writers
def ply_bytes(points: np.ndarray, faces: np.ndarray | None, *, binary: bool = True) -> bytes:
    """A PLY file of points (N, 3) and optional triangles (F, 3): float32 x, y, z."""
    from plyfile import PlyData, PlyElement

    vert = np.empty(len(points), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    for i, c in enumerate("xyz"):
        vert[c] = points[:, i]
    elements = [PlyElement.describe(vert, "vertex")]
    if faces is not None:
        fa = np.empty(len(faces), dtype=[("vertex_indices", "i4", (3,))])
        fa["vertex_indices"] = faces
        elements.append(PlyElement.describe(fa, "face"))
    buf = io.BytesIO()
    PlyData(elements, text=not binary).write(buf)
    return buf.getvalue()


def _mesh_bytes(points: np.ndarray, faces: np.ndarray | None, ext: str, binary: bool) -> bytes:
    import trimesh

    if faces is None:
        if ext == ".stl":
            raise ScanFormatError("a point cloud cannot be written as STL (it has no faces)")
        buf = io.StringIO()
        np.savetxt(buf, points, fmt="v %.9g %.9g %.9g")
        return buf.getvalue().encode()
    mesh = trimesh.Trimesh(points, faces, process=False)
    if ext == ".obj":
        return trimesh.exchange.obj.export_obj(mesh, include_normals=False,
                                               include_texture=False, digits=9).encode()
    if binary:
        return trimesh.exchange.stl.export_stl(mesh)
    return trimesh.exchange.stl.export_stl_ascii(mesh).encode()
