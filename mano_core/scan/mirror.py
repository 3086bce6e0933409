"""Scan mirroring, Sec. 1 of the MANO supplementary: ``p' = p M`` with ``M = diag(-1, 1, 1)``.

Left-hand scans mirrored this way look like right-hand scans, so one right model is trained
from both hands. A mesh's triangles are re-wound too, since the reflection turns its outward
normals inward. Mirroring twice gives the scan back exactly (a sign flip is exact).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..fileio import atomic_write
from ..formats.arrays import read_file_bytes
from ..mirror import mirror_faces, mirror_points
from .io import MAX_SCAN_BYTES, Scan, ScanFormatError, read_scan, scan_format, write_scan

__all__ = ["mirror_scan", "mirror_scan_file"]


def mirror_scan(scan: Scan) -> Scan:
    """The mirror image of a scan: points ``p M`` (x negated), faces re-wound."""
    faces = None if scan.faces is None else mirror_faces(scan.faces)
    return Scan(mirror_points(scan.points), faces)


def mirror_scan_file(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Mirror a scan file into ``dst``, in the same format and units, vertex order kept.

    PLY files keep every element and property and their encoding (x and a normal's nx are
    negated, every face's vertex list is re-wound); OBJ and STL keep vertices and faces
    (binary or ASCII STL as the input); ``.npy`` keeps its dtype. ``dst`` must have the same
    suffix as ``src``; it is written atomically.
    """
    ext = scan_format(src)
    if scan_format(dst) != ext:
        raise ScanFormatError(f"{dst}: mirror-scan writes the input's format ({ext}); "
                              f"give an output ending in {ext}")
    if ext == ".ply":
        return _mirror_ply(src, dst)
    if ext == ".npy":
        read_scan(src)  # validates; the raw array keeps its dtype below
        raw = np.load(io.BytesIO(read_file_bytes(src, what="scan", max_bytes=MAX_SCAN_BYTES)),
                      allow_pickle=False)
        if raw.dtype.kind == "u":
            raise ScanFormatError(f"{src}: unsigned coordinates cannot be mirrored")
        out = raw.copy()
        out[:, 0] *= -1
        buf = io.BytesIO()
        np.save(buf, out, allow_pickle=False)
        atomic_write(dst, buf.getvalue())
        return Path(dst)
    binary = ext == ".stl" and not _is_ascii_stl(src)
    return write_scan(dst, mirror_scan(read_scan(src)), binary=binary)


def _is_ascii_stl(path) -> bool:
    """Binary STL: an 80-byte header, a count n and exactly 50 n more bytes."""
    size = Path(path).stat().st_size
    with open(path, "rb") as f:
        head = f.read(84)
    if len(head) == 84 and 84 + 50 * int(np.frombuffer(head[80:], "<u4")[0]) == size:
        return False
    return head.lstrip().lower().startswith(b"solid")


def _mirror_ply(src, dst) -> Path:
    from plyfile import PlyData

    read_scan(src)  # one validation path: errors as for any other scan
    data = read_file_bytes(src, what="scan", max_bytes=MAX_SCAN_BYTES)
    ply = PlyData.read(io.BytesIO(data))
    vert = ply["vertex"].data
    for name in ("x", "nx"):
        if name in vert.dtype.names:
            vert[name] = -vert[name]
    if "face" in [e.name for e in ply.elements]:
        face = ply["face"].data
        key = "vertex_indices" if "vertex_indices" in face.dtype.names else "vertex_index"
        # keep each polygon's first vertex, reverse the rest: (a, b, c) -> (a, c, b)
        face[key] = np.array([np.concatenate([p[:1], p[:0:-1]]) for p in face[key]] + [None],
                             dtype=object)[:-1]
    buf = io.BytesIO()
    ply.write(buf)
    p = Path(dst)
    atomic_write(p, buf.getvalue())
    return p
