"""scan_to_mesh / closest_points against a brute-force point-triangle reference."""

import numpy as np
import pytest

import mano_core as mc
from mano_core.scan import closest_points, distance_stats, scan_to_mesh
from mano_core.scan.distance import barycentric


def _segment_dist(p, a, b):
    """Distance of points (N, 3) to the segment a-b (3,)."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def brute_force(points, verts, faces):
    """Distance to each triangle = to its plane if the projection falls inside, else to the
    nearest of its three edges; the minimum over all triangles."""
    best = np.full(len(points), np.inf)
    for f in faces:
        a, b, c = verts[f]
        n = np.cross(b - a, c - a)
        n = n / np.linalg.norm(n)
        h = (points - a) @ n
        q = points - h[:, None] * n
        inside = np.ones(len(points), bool)
        for u, v in ((a, b), (b, c), (c, a)):  # same side of every edge as the normal
            inside &= np.cross(v - u, q - u) @ n >= 0
        d = np.where(inside, np.abs(h), np.inf)
        for u, v in ((a, b), (b, c), (c, a)):
            d = np.minimum(d, _segment_dist(points, u, v))
        best = np.minimum(best, d)
    return best


@pytest.fixture
def mesh():
    rng = np.random.default_rng(5)
    m = mc.default_model()
    keep = rng.choice(len(m.faces), 150, replace=False)
    return m.v_template, m.faces[keep]


def test_matches_brute_force(mesh):
    verts, faces = mesh
    rng = np.random.default_rng(0)
    # points near faces, edges and vertices, and far away
    pts = np.concatenate([verts[faces[:, 0]][:100] + rng.normal(scale=0.002, size=(100, 3)),
                          verts[rng.integers(0, len(verts), 100)],
                          rng.normal(scale=0.1, size=(100, 3))])
    ref = brute_force(pts, verts, faces)
    got = scan_to_mesh(pts, verts, faces)
    assert np.abs(got - ref).max() < 1e-12
    cl = closest_points(pts, verts, faces)
    assert np.allclose(np.linalg.norm(pts - cl.points, axis=1), ref, atol=1e-12)
    # the closest point lies on the reported triangle
    bary = barycentric(cl.points, verts[faces[cl.face_ids]])
    assert np.all(bary > -1e-9) and np.allclose(bary.sum(1), 1)
    assert np.allclose(np.einsum("nk,nkc->nc", bary, verts[faces[cl.face_ids]]), cl.points,
                       atol=1e-12)


def test_large_query_spatial_order_kept(mesh):
    """Above 4096 points the query runs in voxel order; results come back in input order."""
    verts, faces = mesh
    rng = np.random.default_rng(1)
    pts = verts[rng.integers(0, len(verts), 6000)] + rng.normal(scale=0.004, size=(6000, 3))
    got = scan_to_mesh(pts, verts, faces)
    idx = rng.choice(6000, 150, replace=False)
    assert np.abs(got[idx] - brute_force(pts[idx], verts, faces)).max() < 1e-12


def test_distance_to_surface_not_to_vertices():
    verts = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    faces = np.array([[0, 1, 2]])
    p = np.array([[0.25, 0.25, 0.1], [2.0, 0.0, 0.0], [0.5, -1.0, 0.0]])
    assert np.allclose(scan_to_mesh(p, verts, faces), [0.1, 1.0, 1.0])


def test_stats():
    st = distance_stats(np.arange(11.0))
    assert st == {"mean": 5.0, "median": 5.0, "p90": 9.0, "max": 10.0}


@pytest.mark.parametrize("points, faces, match", [
    (np.full((3, 3), np.nan), [[0, 1, 2]], "points"),
    (np.zeros((3, 2)), [[0, 1, 2]], "points"),
    (np.zeros((3, 3)), [[0, 1, 5]], "faces"),
    (np.zeros((3, 3)), np.zeros((0, 3), int), "no triangles"),
    (np.zeros((3, 3)), [[0.0, 1, 2]], "faces"),
])
def test_bad_input(points, faces, match):
    verts = np.eye(3)
    with pytest.raises(ValueError, match=match):
        scan_to_mesh(points, verts, np.asarray(faces))
