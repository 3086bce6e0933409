"""Mesh structure shared by every generated hand: one Catmull-Clark step of the cage as a
fixed linear map, the fine quads, their neighbourhoods and the open wrist boundary.

Fine vertex order: coarse (cage) vertex points, edge points, face points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .anatomy import mean_params, skeleton
from .cage import build_cage


def orient_faces(faces: np.ndarray) -> np.ndarray:
    """Make polygon windings consistent across shared edges (a flood fill from face 0).

    faces : (F, n) int -> (F, n) int. Raises if the surface is not orientable or an edge has
    more than two faces.
    """
    faces = faces.copy()
    n = faces.shape[1]
    owners: dict[tuple[int, int], list[int]] = {}
    for fi, f in enumerate(faces):
        for i in range(n):
            e = tuple(sorted((f[i], f[(i + 1) % n])))
            owners.setdefault(e, []).append(fi)
    if max(len(v) for v in owners.values()) > 2:
        raise ValueError("non-manifold edge in the cage")
    done = np.zeros(len(faces), bool)
    for start in range(len(faces)):
        if done[start]:
            continue
        done[start] = True
        queue = [start]
        while queue:
            fi = queue.pop()
            f = faces[fi]
            for i in range(n):
                a, b = f[i], f[(i + 1) % n]
                for g in owners[tuple(sorted((a, b)))]:
                    if g == fi:
                        continue
                    gf = list(faces[g])
                    same = any(gf[k] == a and gf[(k + 1) % n] == b for k in range(n))
                    if done[g]:
                        if same:
                            raise ValueError("the cage is not orientable")
                        continue
                    if same:
                        faces[g] = faces[g][::-1]
                    done[g] = True
                    queue.append(g)
    return faces


def catmull_clark(faces: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray, dict]:
    """One Catmull-Clark step of a quad mesh (with boundary) as a linear map.

    faces : (F, 4) int over ``nv`` vertices. Returns ``S (nv + E + F, nv)`` float with fine
    positions ``S @ coarse``, the fine quads (4F, 4) int (winding kept), and ``edges``, a
    dict mapping each sorted coarse edge to the id of its fine edge point.
    Fine vertex order: coarse vertex points, edge points, face points.
    """
    edges: dict[tuple[int, int], int] = {}
    edge_faces: list[list[int]] = []
    for fi, f in enumerate(faces):
        for i in range(4):
            e = tuple(sorted((int(f[i]), int(f[(i + 1) % 4]))))
            if e not in edges:
                edges[e] = len(edges)
                edge_faces.append([])
            edge_faces[edges[e]].append(fi)
    ne, nf = len(edges), len(faces)
    s = np.zeros((nv + ne + nf, nv))
    fp = np.zeros((nf, nv))
    for fi, f in enumerate(faces):
        fp[fi, f] += 0.25
    s[nv + ne:] = fp
    vert_edges: list[list[int]] = [[] for _ in range(nv)]
    vert_faces: list[list[int]] = [[] for _ in range(nv)]
    boundary_nb: list[list[int]] = [[] for _ in range(nv)]
    for (a, b), ei in edges.items():
        vert_edges[a].append(ei)
        vert_edges[b].append(ei)
        row = s[nv + ei]
        if len(edge_faces[ei]) == 2:
            row[a] += 0.25
            row[b] += 0.25
            row += 0.25 * (fp[edge_faces[ei][0]] + fp[edge_faces[ei][1]])
        else:
            row[a] += 0.5
            row[b] += 0.5
            boundary_nb[a].append(b)
            boundary_nb[b].append(a)
    for fi, f in enumerate(faces):
        for v in f:
            vert_faces[v].append(fi)
    elist = list(edges)
    for v in range(nv):
        if boundary_nb[v]:
            s[v, v] += 0.75
            for u in boundary_nb[v]:
                s[v, u] += 0.125
            continue
        n = len(vert_edges[v])
        favg = fp[vert_faces[v]].mean(0)
        ravg = np.zeros(nv)
        for ei in vert_edges[v]:
            a, b = elist[ei]
            ravg[a] += 0.5 / n
            ravg[b] += 0.5 / n
        s[v] = favg / n + 2.0 * ravg / n
        s[v, v] += (n - 3.0) / n
    quads = []
    for fi, f in enumerate(faces):
        ep = [nv + edges[tuple(sorted((int(f[i]), int(f[(i + 1) % 4]))))] for i in range(4)]
        for i in range(4):
            quads.append((int(f[i]), ep[i], nv + ne + fi, ep[i - 1]))
    return s, np.asarray(quads), edges


@dataclass(frozen=True)
class Topology:
    """Fixed mesh structure shared by every generated hand (V fine, Vc cage vertices).

    S : (V, Vc) float, subdivision map: fine positions ``S @ cage``
    quads : (Q, 4) int, fine quads, outward winding
    adjacency : (V, V) float, row-normalised neighbour averaging
    boundary : (V,) bool, the open wrist ring
    cage_weights : (Vc, 16) float, joint weights of the cage vertices
    """

    S: np.ndarray
    quads: np.ndarray
    adjacency: np.ndarray
    boundary: np.ndarray
    cage_weights: np.ndarray


def build_topology() -> Topology:
    """The topology of the mean hand's cage, wound outward (the same for every hand)."""
    sk = skeleton(mean_params())
    cage = build_cage(sk)
    faces = orient_faces(np.asarray(cage.faces))
    pos = np.stack(cage.pos, 1)[0]
    if _signed_volume(pos, faces, cage.wrist) < 0:
        faces = faces[:, ::-1]
    nv = len(cage.pos)
    s, quads, edges = catmull_clark(faces, nv)
    nf = s.shape[0]
    adj = np.zeros((nf, nf))
    for q in quads:
        for i in range(4):
            a, b = q[i], q[(i + 1) % 4]
            adj[a, b] = adj[b, a] = 1.0
    adj /= adj.sum(1, keepdims=True)
    boundary = np.zeros(nf, bool)
    wr = cage.wrist
    boundary[wr] = True
    for i in range(len(wr)):
        boundary[nv + edges[tuple(sorted((wr[i], wr[(i + 1) % len(wr)])))]] = True
    return Topology(S=s, quads=quads, adjacency=adj, boundary=boundary,
                    cage_weights=np.asarray(cage.w))


def _signed_volume(pos: np.ndarray, polys: np.ndarray, hole: list[int]) -> float:
    """Signed volume of polygons (n, k) over ``pos`` (V, 3), positive for outward winding.

    The open ``hole`` is left open: its cap (a flat, small wrist section) would change the
    value but not its sign, so this is only used to choose the orientation.
    """
    tris = np.asarray([(p[0], p[i], p[i + 1]) for p in polys for i in range(1, len(p) - 1)])
    t = pos[tris]
    return float(np.sum(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))) / 6.0)


def triangulate(quads: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Triangles of quads split along the shorter diagonal (with a 2 % bias toward 0-2).

    quads : (Q, 4) int; verts : (V, 3) float -> (2Q, 3) int, windings kept: the first
    triangle of every quad, then the second.
    """
    p = verts[quads]
    ac = np.linalg.norm(p[:, 0] - p[:, 2], axis=1)
    bd = np.linalg.norm(p[:, 1] - p[:, 3], axis=1)
    use_ac = ac <= 1.02 * bd
    q = quads
    t1 = np.where(use_ac[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where(use_ac[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return np.concatenate([t1, t2])
