"""Exact point-to-mesh distance: the scan-to-mesh (s2m) error of the MANO evaluation.

The distance of a point to a triangle mesh is the Euclidean distance to the nearest point of
any triangle (face interior, edge or vertex), not to the nearest vertex. Queries go through
libigl's AABB tree (``igl.AABB``, exact point-triangle distance); the query points are visited
in a spatially sorted order (one ``argsort`` of a voxel key), which keeps the tree walk in
cache and makes a 100k-point query about a quarter faster than in random order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..validate import float_array
from .io import ScanFormatError, check_faces

__all__ = ["Closest", "MeshDistance", "barycentric", "closest_points", "distance_stats",
           "scan_to_mesh"]

_SORT_MIN = 4096  # fewer points are queried in their own order
_CELLS = 64  # voxels per bounding-box side for the spatial sort


class Closest(NamedTuple):
    """Nearest mesh points of N query points.

    distances : (N,) float, unsigned Euclidean distances; points : (N, 3) float, the closest
    points on the mesh; face_ids : (N,) int, the triangle each lies on.
    """

    distances: np.ndarray
    points: np.ndarray
    face_ids: np.ndarray


class MeshDistance:
    """An AABB tree of one triangle mesh, built once and queried many times.

    vertices : (V, 3) float; faces : (F, 3) int, at least one triangle.
    """

    def __init__(self, vertices, faces) -> None:
        import igl

        v = float_array("vertices", vertices, (None, 3), np.float64)
        f = check_faces(faces, len(v))
        if len(f) == 0:
            raise ScanFormatError("faces: the mesh has no triangles")
        self.vertices = np.ascontiguousarray(v)
        self.faces = np.ascontiguousarray(f)
        self._tree = igl.AABB()
        self._tree.init(self.vertices, self.faces)

    def query(self, points) -> Closest:
        """Distances, closest points and triangle ids of points (N, 3) float."""
        p = float_array("points", points, (None, 3), np.float64)
        if len(p) == 0:
            return Closest(np.zeros(0), np.zeros((0, 3)), np.zeros(0, np.int64))
        order = _spatial_order(p)
        q = np.ascontiguousarray(p if order is None else p[order])
        sqd, fid, cp = self._tree.squared_distance(self.vertices, self.faces, q)
        d = np.sqrt(np.maximum(sqd, 0.0))
        if order is not None:
            inv = np.empty_like(order)
            inv[order] = np.arange(len(order))
            d, fid, cp = d[inv], fid[inv], cp[inv]
        return Closest(d, cp, np.asarray(fid, dtype=np.int64))


def closest_points(points, vertices, faces) -> Closest:
    """Nearest points on a triangle mesh: see :class:`Closest`.

    points : (N, 3) float; vertices : (V, 3) float; faces : (F, 3) int.
    """
    return MeshDistance(vertices, faces).query(points)


def scan_to_mesh(points, vertices, faces) -> np.ndarray:
    """Exact unsigned distance of each point to a triangle mesh (the s2m error).

    points : (N, 3) float; vertices : (V, 3) float; faces : (F, 3) int -> (N,) float, in the
    units of the inputs. Raises ``ValueError`` naming a bad argument (shape, NaN, indices).
    """
    return closest_points(points, vertices, faces).distances


def barycentric(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Barycentric coordinates of points in their triangles' planes.

    points : (N, 3) float; corners : (N, 3, 3) float, each triangle's vertices -> (N, 3)
    float, summing to 1. For a point on its triangle (a closest point) all lie in [0, 1].
    Degenerate triangles give the coordinates of the nearest corner.
    """
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    e0, e1, ep = b - a, c - a, points - a
    d00 = np.einsum("ij,ij->i", e0, e0)
    d01 = np.einsum("ij,ij->i", e0, e1)
    d11 = np.einsum("ij,ij->i", e1, e1)
    d20 = np.einsum("ij,ij->i", ep, e0)
    d21 = np.einsum("ij,ij->i", ep, e1)
    den = d00 * d11 - d01 * d01
    ok = den > 1e-30 * np.maximum(d00 * d11, 1e-300)
    den = np.where(ok, den, 1.0)
    v = np.where(ok, (d11 * d20 - d01 * d21) / den, 0.0)
    w = np.where(ok, (d00 * d21 - d01 * d20) / den, 0.0)
    out = np.stack([1.0 - v - w, v, w], 1)
    if not ok.all():
        near = np.argmin(np.linalg.norm(corners[~ok] - points[~ok, None], axis=2), 1)
        out[~ok] = np.eye(3)[near]
    return out


def distance_stats(distances) -> dict[str, float]:
    """Mean, median, 90th percentile and max of distances (N,), N >= 1, in their units."""
    d = np.asarray(distances, dtype=np.float64)
    if d.size == 0:
        raise ValueError("distances: empty")
    return {"mean": float(d.mean()), "median": float(np.median(d)),
            "p90": float(np.percentile(d, 90)), "max": float(d.max())}


def _spatial_order(p: np.ndarray) -> np.ndarray | None:
    """A visiting order of points (N, 3) by voxel (lexicographic), or None for few points."""
    if len(p) < _SORT_MIN:
        return None
    lo = p.min(0)
    size = np.maximum(p.max(0) - lo, 1e-12) / (_CELLS - 1)
    g = ((p - lo) / size).astype(np.int64)
    key = (g[:, 0] * _CELLS + g[:, 1]) * _CELLS + g[:, 2]
    return np.argsort(key, kind="stable")
