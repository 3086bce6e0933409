"""The bundled synthetic right hand, asserted on the committed file.

Covers the MANO layout and frame, the surface (one connected, manifold, outward-wound sheet
open only at the wrist), size, skinning weights, joint regressor, shape and pose spaces,
left = exact mirror, the generator reproducing the committed file, and the pose correctives
beating plain LBS on held-out poses. numpy only (runs under numpy 1.x and 2.x).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import mano_core as mc
from mano_core import synthetic
from mano_core.naming import JOINT_NAMES, PARENTS
from mano_core.synthetic import reference, rigging

# The committed file is float64; reruns can differ by BLAS round-off (SVD / eigh / solves),
# far below this (metres for positions, plain units elsewhere).
REPRO_ATOL = 1e-8


@pytest.fixture(scope="module")
def right() -> mc.HandModel:
    return mc.default_model("right")


@pytest.fixture(scope="module")
def rebuilt():
    """The model rebuilt by the generator now, with its printed figures (about 5 s)."""
    return synthetic.build()


def _edges(faces: np.ndarray) -> np.ndarray:
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


def _boundary_loops(faces: np.ndarray) -> list[list[int]]:
    und = Counter(map(tuple, np.sort(_edges(faces), axis=1)))
    nxt = {}
    for a, b in _edges(faces):  # boundary edges, in face direction
        if und[tuple(sorted((a, b)))] == 1:
            assert a not in nxt, "boundary vertex with two outgoing boundary edges"
            nxt[a] = b
    loops, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        assert v == start, "boundary does not close"
        loops.append(loop)
    return loops


# ---------------------------------------------------------------------------- layout & frame
def test_layout(right):
    v = right.num_verts
    assert 700 <= v <= 3000
    assert right.side == "right"
    assert right.v_template.dtype == np.float64
    assert right.shapedirs.shape == (v, 3, 10)
    assert right.posedirs.shape == (v, 3, 135)
    assert right.J_regressor.shape == (16, v)
    assert right.weights.shape == (v, 16)
    assert right.hands_components.shape == (45, 45) and right.hands_mean.shape == (45,)
    assert tuple(right.parents) == PARENTS
    assert right.tip_vertex_ids is not None and right.tip_vertex_ids.shape == (5,)
    assert len(set(right.tip_vertex_ids.tolist())) == 5
    assert "not MANO" in right.name
    assert mc.DEFAULT_RIGHT_PATH.stat().st_size <= 5_000_000


def test_mano_frame(right):
    """Fingers toward -x, thumb toward +z, palm facing -y, wrist near MANO's."""
    j = right.rest_joints()
    tips = right.v_template[right.tip_vertex_ids]  # thumb, index, middle, ring, pinky
    wrist = j[0]
    np.testing.assert_allclose(wrist, [0.096, 0.006, 0.006], atol=0.01)
    for k in (1, 4, 7, 10):  # finger chains run toward -x
        chain = np.vstack([j[k:k + 3], tips[[1, 2, 4, 3][(k - 1) // 3]]])
        assert np.all(np.diff(chain[:, 0]) < -0.005), JOINT_NAMES[k]
    assert np.all(tips[1:, 0] < wrist[0] - 0.12)
    # across the palm from pinky to index is +z, and the thumb lies further toward +z
    assert j[7, 2] < j[10, 2] < j[4, 2] < j[1, 2] < tips[0, 2]
    assert tips[0, 2] - wrist[2] > 0.04
    # palm normal: (index1 - wrist) x (pinky1 - wrist) points out of the palm, toward -y
    n = np.cross(j[1] - j[0], j[7] - j[0])
    assert n[1] / np.linalg.norm(n) < -0.95
    # the thumb base is on the palm side: clearly positive triple product (right hand)
    a, b, c = j[1] - j[0], j[7] - j[0], j[13] - j[0]
    rel = np.dot(np.cross(a, b), c) / (np.linalg.norm(a) * np.linalg.norm(b) * np.linalg.norm(c))
    assert rel > 0.05
    assert mc.side_from_skeleton(j) == "right"
    # the thumb sits in front of the palm: its joints and tip are on the palm side (-y)
    assert np.all(j[13:16, 1] < j[[1, 4, 7, 10], 1].min() - 0.005)
    assert tips[0, 1] < j[0, 1] - 0.015


def test_proportions(right):
    j = right.rest_joints()
    tips = right.v_template[right.tip_vertex_ids]
    length = np.linalg.norm(tips[2] - j[0])
    assert 0.17 <= length <= 0.20
    # palm breadth across the knuckles, and finger lengths ordered as in adults
    v = right.v_template
    not_thumb = right.weights[:, 13:].sum(1) < 0.5
    knuckles = (np.abs(v[:, 0] - j[[1, 4, 7, 10], 0].mean()) < 0.005) & not_thumb
    breadth = np.ptp(v[knuckles, 2])
    assert 0.07 <= breadth <= 0.10
    finger = {n: np.linalg.norm(tips[t] - j[k]) for n, t, k in
              (("index", 1, 1), ("middle", 2, 4), ("ring", 3, 10), ("pinky", 4, 7))}
    assert finger["middle"] > finger["ring"] > finger["pinky"]
    assert finger["middle"] > finger["index"] > finger["pinky"]
    assert 0.075 <= finger["middle"] <= 0.10


def test_tip_vertices_are_the_fingertips(right):
    v, j = right.v_template, right.rest_joints()
    for t, k in zip(right.tip_vertex_ids, (15, 3, 6, 12, 9)):  # thumb..pinky distal joints
        assert right.weights[t].argmax() == k
        bone = v[t] - j[k]
        along = (v[right.weights[:, k] > 0.5] - j[k]) @ (bone / np.linalg.norm(bone))
        assert np.linalg.norm(bone) >= along.max() - 1e-9  # the farthest out along the bone


# ---------------------------------------------------------------------------- surface
def test_surface_is_one_manifold_sheet_open_at_the_wrist(right):
    f, v = right.faces, right.v_template
    e = _edges(f)
    directed = Counter(map(tuple, e))
    assert max(directed.values()) == 1, "an edge is used twice in the same direction"
    und = Counter(map(tuple, np.sort(e, axis=1)))
    assert set(und.values()) <= {1, 2}, "non-manifold edge"
    assert len(np.unique(f)) == right.num_verts, "unused vertices"
    areas = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    assert areas.min() > 1e-9
    # connected (union-find over edges)
    parent = np.arange(right.num_verts)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in und:
        parent[find(a)] = find(b)
    assert len({find(a) for a in range(right.num_verts)}) == 1
    # a disc: Euler characteristic 1 with one boundary loop, and that loop is at the wrist
    assert right.num_verts - len(und) + len(f) == 1
    loops = _boundary_loops(f)
    assert len(loops) == 1
    wrist = right.rest_joints()[0]
    ring = v[loops[0]]
    assert np.all(ring[:, 0] > wrist[0] - 0.005), "the opening is not on the forearm side"
    assert np.linalg.norm(ring.mean(0) - wrist) < 0.03
    # vertex-manifold: the faces around every vertex form one fan
    for vid in range(0, right.num_verts, 7):
        ring_edges = [tuple(x for x in face if x != vid) for face in f[np.any(f == vid, axis=1)]]
        nodes = Counter(x for ed in ring_edges for x in ed)
        assert all(c <= 2 for c in nodes.values())


def test_winding_is_outward(right):
    f, v = right.faces, right.v_template
    loop = _boundary_loops(f)[0]
    cap = np.vstack([v, v[loop].mean(0)])
    c = len(v)
    # the boundary runs along the faces' winding; the cap closes it the opposite way
    cap_faces = np.array([(c, loop[(i + 1) % len(loop)], loop[i]) for i in range(len(loop))])
    allf = np.vstack([f, cap_faces])
    t = cap[allf]
    vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0
    assert 2e-4 < vol < 6e-4, vol  # cubic metres: 200-600 cm^3 for an adult hand
    # locally too: almost every face normal points away from the nearest bone
    j = right.rest_joints()
    tips = v[right.tip_vertex_ids]
    child_tip = {3: 1, 6: 2, 9: 4, 12: 3, 15: 0}
    segs = [(j[PARENTS[k]], j[k]) for k in range(1, 16)]
    segs += [(j[k], tips[t]) for k, t in child_tip.items()]
    a = np.array([s[0] for s in segs])
    b = np.array([s[1] for s in segs])
    cen = v[f].mean(1)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    ab = b - a
    tt = np.clip(np.einsum("fsc,sc->fs", cen[:, None] - a, ab) / (ab * ab).sum(1), 0, 1)
    near = a + tt[..., None] * ab
    d = np.linalg.norm(cen[:, None] - near, axis=-1)
    out = cen - near[np.arange(len(f)), d.argmin(1)]
    assert np.mean(np.einsum("fc,fc->f", out, n) > 0) > 0.97


# ---------------------------------------------------------------------------- rig
def test_weights(right):
    w = right.weights
    assert w.min() >= 0
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-12)
    assert (w > 0).sum(1).max() <= rigging.MAX_INFLUENCES
    assert w[w > 0].min() >= rigging.MIN_WEIGHT
    # every joint dominates some part of the hand
    assert set(w.argmax(1)) == set(range(16))
    assert np.all(w.max(0) > 0.85)
    # smooth: no step along an edge, and no joint's blend sharper than 0 -> 1 over ~7 mm
    v = right.v_template
    e = np.unique(np.sort(_edges(right.faces), axis=1), axis=0)
    jump = np.abs(w[e[:, 0]] - w[e[:, 1]]).max(1)
    length = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    assert jump.max() <= 0.35
    assert (jump / length).max() < 150.0  # per metre
    # blends span the joints: at each finger joint, vertices with mixed weights exist
    for k in range(2, 16):
        if k % 3 == 1:
            continue  # MCP / CMC joints blend with the palm: checked by the wrist row below
        mixed = (w[:, k] > 0.2) & (w[:, PARENTS[k]] > 0.2)
        assert mixed.sum() >= 6, JOINT_NAMES[k]
    assert np.sum((w[:, 0] > 0.2) & (w[:, 1:].max(1) > 0.2)) >= 30


def test_regressor(right):
    r, v = right.J_regressor, right.v_template
    np.testing.assert_allclose(r.sum(1), 1.0, atol=1e-12)
    assert r.min() > -1e-9  # non-negative, up to the exact final correction
    skel = synthetic.skeleton(synthetic.mean_params()).joints[0]
    np.testing.assert_allclose(r @ v, skel, atol=1e-6)
    for k in range(16):
        support = np.flatnonzero(r[k])
        assert 8 <= len(support) <= 64, JOINT_NAMES[k]
        assert np.linalg.norm(v[support] - skel[k], axis=1).max() < 0.03, JOINT_NAMES[k]


def test_shape_space(right):
    s = right.shapedirs
    var = (s ** 2).sum((0, 1))  # squared norm = eigenvalue (unit components)
    assert np.all(np.diff(var) < 0)
    assert var[-1] > 0
    # components are orthogonal directions
    flat = s.reshape(-1, 10)
    gram = flat.T @ flat
    np.testing.assert_allclose(gram - np.diag(np.diag(gram)), 0, atol=1e-12 * var.max())
    # betas ~ N(0, 1) give plausible hands of varied size
    betas = np.random.default_rng(0).standard_normal((200, 10))
    vs = right.shaped_vertices(betas)
    js = right.rest_joints(betas)
    lengths = np.linalg.norm(vs[:, right.tip_vertex_ids[2]] - js[:, 0], axis=1)
    assert 0.15 < lengths.min() and lengths.max() < 0.22
    assert lengths.std() > 0.005
    # along every component, up to 2.5 standard deviations, the mesh stays a well-formed
    # hand: no triangle turns over, edges stretch moderately, the skeleton stays right-handed
    f, t0 = right.faces, right.v_template
    n0 = np.cross(t0[f[:, 1]] - t0[f[:, 0]], t0[f[:, 2]] - t0[f[:, 0]])
    e = np.unique(np.sort(_edges(f), axis=1), axis=0)
    base = np.linalg.norm(t0[e[:, 0]] - t0[e[:, 1]], axis=1)
    for b in (-2.5, 2.5):
        for n in range(10):
            beta = np.zeros(10)
            beta[n] = b
            v = right.shaped_vertices(beta)
            n1 = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            cos = np.einsum("ij,ij->i", n0, n1) / (np.linalg.norm(n0, axis=1)
                                                   * np.linalg.norm(n1, axis=1))
            assert cos.min() > 0.5, (n, b)
            ratio = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1) / base
            lo, hi = np.percentile(ratio, [0.5, 99.5])
            assert 0.7 < lo and hi < 1.4, (n, b, lo, hi)
            assert mc.side_from_skeleton(right.rest_joints(beta)) == "right"


def test_pose_pca(right):
    c = right.hands_components
    np.testing.assert_allclose(c @ c.T, np.eye(45), atol=1e-10)
    mean = right.hands_mean.reshape(15, 3)
    assert np.all(np.linalg.norm(mean, axis=1) < 1.5)
    # ordered by variance on fresh poses from the same distribution
    sk = synthetic.skeleton(synthetic.mean_params())
    axes = synthetic.joint_axes(sk.joints[0], sk.tips[0])
    poses = synthetic.sample_poses(np.random.default_rng(5), 20000, axes)
    var = ((poses - right.hands_mean) @ c.T).var(0)
    assert np.all(var[1:] < 1.05 * var[:-1])  # sampling noise ~1 %; some gaps are small
    assert var[:6].sum() / var.sum() > 0.7  # flexion synergies dominate
    # the mean pose curls the fingers toward the palm (-y) a little
    out = right.forward(None, right.hands_mean)
    tips = out.vertices[right.tip_vertex_ids[1:]]
    rest = right.v_template[right.tip_vertex_ids[1:]]
    assert np.all(tips[:, 1] < rest[:, 1])


def test_forward_uses_the_weights_and_correctives(right):
    """A flexed index moves only the index (and a little of the palm around its base)."""
    pose = np.zeros(45)
    sk = synthetic.skeleton(synthetic.mean_params())
    axes = synthetic.joint_axes(sk.joints[0], sk.tips[0])
    pose[0:3] = np.radians(60) * axes[0, 0]
    out = right.forward(None, pose).vertices
    moved = np.linalg.norm(out - right.v_template, axis=1) > 1e-4
    index_region = right.weights[:, 1:4].sum(1) > 0
    assert np.all(index_region[moved])
    tip = out[right.tip_vertex_ids[1]] - right.v_template[right.tip_vertex_ids[1]]
    assert tip[1] < -0.03  # toward the palm


# ---------------------------------------------------------------------------- left, generator
def test_left_is_the_exact_mirror(right):
    left = mc.default_model("left")
    ref = mc.mirror(right)
    for f in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "parents",
              "faces", "hands_components", "hands_mean", "tip_vertex_ids"):
        assert np.array_equal(getattr(left, f), getattr(ref, f)), f
    assert left.side == "left"
    assert np.array_equal(left.v_template, right.v_template * np.array([-1.0, 1.0, 1.0]))
    assert mc.side_from_skeleton(left.rest_joints()) == "left"
    assert sorted(Path(mc.DEFAULT_RIGHT_PATH).parent.glob("*.npz")) == [mc.DEFAULT_RIGHT_PATH]


def test_generator_reproduces_the_committed_file(right, rebuilt):
    model, _ = rebuilt
    for f in ("parents", "faces", "tip_vertex_ids"):
        assert np.array_equal(getattr(model, f), getattr(right, f)), f
    for f in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights",
              "hands_components", "hands_mean"):
        np.testing.assert_allclose(getattr(model, f), getattr(right, f), rtol=0,
                                   atol=REPRO_ATOL, err_msg=f)
    assert model.side == right.side and model.name == right.name


def test_correctives_reduce_the_held_out_error(right, rebuilt):
    """Against the dual-quaternion reference on poses the fit never saw."""
    _, figures = rebuilt
    assert figures["cor_mean"] < 0.3 * figures["lbs_mean"]
    sk = synthetic.skeleton(synthetic.mean_params())
    axes = synthetic.joint_axes(sk.joints[0], sk.tips[0])
    poses = synthetic.sample_poses(np.random.default_rng(12345), 60, axes)
    err = synthetic.corrective_errors(right, poses)
    assert err["lbs_mean"] > 1e-4  # the reference really differs from LBS
    assert err["cor_mean"] < 0.3 * err["lbs_mean"]
    assert err["cor_max"] < 0.5 * err["lbs_max"]


def test_reference_skinning_is_rigid_for_one_bone(right):
    """The dual-quaternion reference moves a vertex bound to one bone by that bone exactly."""
    rng = np.random.default_rng(3)
    poses = rng.normal(0, 0.6, (4, 45))
    _, a = reference.pose_transforms(right.rest_joints(), poses)  # (4, 16, 3, 4)
    pts = rng.normal(0, 0.05, (16, 3)) + right.rest_joints()
    onehot = np.eye(16)
    got = reference.dqs(onehot, a, pts)
    want = np.einsum("bjcd,jd->bjc", a[..., :3], pts) + a[..., 3]
    np.testing.assert_allclose(got, want, atol=1e-12)
    # and with two bones it stays rigid-like: distances to the joint are kept, unlike LBS
    w = np.zeros((1, 16))
    w[0, [1, 2]] = 0.5
    p = right.rest_joints()[2] + np.array([0.0, -0.01, 0.0])
    pose = np.zeros((1, 45))
    pose[0, 3:6] = [0.0, 0.0, 1.5]  # bend index2 hard
    _, a = reference.pose_transforms(right.rest_joints(), pose)
    moved = reference.dqs(w, a, p[None])[0, 0]
    blend = 0.5 * (a[0, 1] + a[0, 2])  # the LBS transform of that vertex, (3, 4)
    lbs_moved = blend[:, :3] @ p + blend[:, 3]
    j2 = right.rest_joints()[2]
    assert abs(np.linalg.norm(moved - j2) - 0.01) < 1e-9
    assert np.linalg.norm(lbs_moved - j2) < 0.0095
