"""The public API of ``mano_core.synthetic`` for synthetic data: subjects, the reference
deformation and pose sampling. numpy only (runs under numpy 1.x and 2.x)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import mano_core as mc
from mano_core import synthetic as syn
from mano_core.synthetic import sdf

DEG = np.pi / 180.0


@pytest.fixture(scope="module")
def right() -> mc.HandModel:
    return mc.default_model("right")


@pytest.fixture(scope="module")
def template() -> syn.Template:
    return syn.make_template()


@pytest.fixture(scope="module")
def subjects(template):
    """Six random subjects: skeleton and rest meshes (6, V, 3)."""
    sk = syn.skeleton(syn.sample_params(np.random.default_rng(1), 6))
    return sk, syn.hand_vertices(sk, template)


@pytest.fixture(scope="module")
def axes(template) -> np.ndarray:
    return syn.joint_axes(template.joints, template.skeleton.tips[0])


def _angles(poses: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Degrees about the (orthonormal) joint axes: (n, 45) -> (n, 15, 3)."""
    return np.einsum("nkd,kcd->nkc", poses.reshape(-1, 15, 3), axes) / DEG


# ---------------------------------------------------------------------------- package
def test_imported_on_demand_only():
    code = ("import sys, mano_core; a = 'mano_core.synthetic' in sys.modules; "
            "import mano_core.synthetic; print(a, 'mano_core.synthetic' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "True"]


def test_template_is_the_bundled_model(template, right):
    np.testing.assert_allclose(template.vertices, right.v_template, rtol=0, atol=1e-12)
    np.testing.assert_allclose(template.weights, right.weights, rtol=0, atol=1e-12)
    assert np.array_equal(template.faces, right.faces)
    assert np.array_equal(template.tip_vertex_ids, right.tip_vertex_ids)
    np.testing.assert_allclose(right.rest_joints(), template.joints, atol=1e-6)


# ---------------------------------------------------------------------------- subjects
def test_sample_params():
    p = syn.sample_params(np.random.default_rng(0), 6)
    for name in ("scale", "palm_len", "palm_wid", "thick", "finger_wid"):
        x = getattr(p, name)
        assert x.shape == (6,)
        np.testing.assert_allclose(x.mean(), 1.0, atol=1e-15)  # antithetic pairs
        assert x.std() > 0.005
    assert p.finger_len.shape == (6, 5)
    assert np.all(np.abs(p.scale - 1) <= 2.5 * 0.05 + 1e-12)
    odd = syn.sample_params(np.random.default_rng(0), 5)
    assert odd.batch == 5 and odd.finger_len.shape == (5, 5)
    again = syn.sample_params(np.random.default_rng(0), 6)
    assert np.array_equal(again.finger_len, p.finger_len)
    other = syn.sample_params(np.random.default_rng(1), 6)
    assert not np.array_equal(other.scale, p.scale)
    with pytest.raises(ValueError):
        syn.sample_params(np.random.default_rng(0), -1)


def test_subject_meshes_have_the_template_topology(template, subjects, right):
    sk, verts = subjects
    assert verts.shape == (6,) + template.vertices.shape
    assert sk.joints.shape == (6, 16, 3)
    # different hands, each on its own implicit surface
    assert np.all(np.linalg.norm(verts - template.vertices, axis=-1).mean(1) > 0.002)
    assert np.abs(sdf.hand_sdf(verts, sk)).max() < 1e-9
    # the template's faces fit every subject: no triangle turns over
    f, t0 = template.faces, template.vertices
    n0 = np.cross(t0[f[:, 1]] - t0[f[:, 0]], t0[f[:, 2]] - t0[f[:, 0]])
    for v in verts:
        n1 = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        cos = np.einsum("ij,ij->i", n0, n1) / (np.linalg.norm(n0, axis=1)
                                               * np.linalg.norm(n1, axis=1))
        assert cos.min() > 0.8
    # correspondence: the bundled regressor, made on the template, finds each subject's joints
    found = np.einsum("jv,bvd->bjd", right.J_regressor, verts)
    assert np.linalg.norm(found - sk.joints, axis=-1).max() < 2.5e-3


# ---------------------------------------------------------------------------- reference
def test_reference_deform_at_the_zero_pose_is_the_rest_mesh(template, subjects, right):
    sk, verts = subjects
    out = syn.reference_deform(verts[2], sk.joints[2], np.zeros((3, 45)), template)
    assert out.shape == (3,) + verts[2].shape
    # round-off only: the chain sums joint offsets back to the joints (1.4e-17 m measured)
    np.testing.assert_allclose(out, np.broadcast_to(verts[2], out.shape), rtol=0, atol=1e-16)
    out = syn.reference_deform(right.v_template, right.rest_joints(), np.zeros((1, 45)), right)
    np.testing.assert_allclose(out[0], right.v_template, rtol=0, atol=1e-16)


def test_reference_deform_is_not_lbs(right, axes):
    """Bent poses: the reference is far from plain LBS, and the correctives close the gap."""
    poses = syn.sample_poses(np.random.default_rng(2), 200, axes, grasp=(0.6, 1.0))
    ref = syn.reference_deform(right.v_template, right.rest_joints(), poses, right)
    plain = right.replace(posedirs=np.zeros_like(right.posedirs))
    e_lbs = np.linalg.norm(plain.forward(None, poses).vertices - ref, axis=-1).mean()
    e_cor = np.linalg.norm(right.forward(None, poses).vertices - ref, axis=-1).mean()
    assert e_lbs > 5e-4  # metres, mean over vertices and poses
    assert e_lbs > 10 * e_cor
    # with the wrist unrotated, vertices skinned to the wrist alone stay where they are
    still = right.weights[:, 0] == 1.0
    assert still.sum() > 50
    np.testing.assert_allclose(ref[:, still], np.broadcast_to(right.v_template[still],
                                                              ref[:, still].shape), atol=1e-15)
    assert np.abs(ref[:, ~still] - right.v_template[~still]).max() > 0.05


def test_reference_deform_of_a_subject_moves_its_fingers(template, subjects):
    sk, verts = subjects
    a = syn.joint_axes(sk.joints[0], sk.tips[0])
    pose = np.zeros((1, 45))
    pose[0, 0:3] = 60 * DEG * a[0, 0]  # flex the index MCP
    out = syn.reference_deform(verts[0], sk.joints[0], pose, template)[0]
    tip = template.tip_vertex_ids[1]
    assert out[tip, 1] - verts[0, tip, 1] < -0.03  # toward the palm (-y)
    other = template.weights[:, 1:4].sum(1) == 0
    np.testing.assert_allclose(out[other], verts[0][other], atol=1e-15)


def test_reference_deform_checks_its_arguments(right):
    v, j = right.v_template, right.rest_joints()
    with pytest.raises(ValueError, match="poses"):
        syn.reference_deform(v, j, np.zeros(45), right)
    with pytest.raises(ValueError, match="joints"):
        syn.reference_deform(v, j[:15], np.zeros((1, 45)), right)
    with pytest.raises(ValueError, match="verts"):
        syn.reference_deform(v[:-1], j, np.zeros((1, 45)), right)
    with pytest.raises(ValueError, match="poses: contains NaN"):
        syn.reference_deform(v, j, np.full((1, 45), np.nan), right)


# ---------------------------------------------------------------------------- poses
def test_joint_axes_are_orthonormal(axes):
    assert axes.shape == (15, 3, 3)
    np.testing.assert_allclose(np.einsum("kcd,ked->kce", axes, axes),
                               np.broadcast_to(np.eye(3), (15, 3, 3)), atol=1e-12)
    assert np.all(np.linalg.det(axes) > 0)


def test_default_poses_are_the_bundled_distribution(right, axes):
    poses = syn.sample_poses(np.random.default_rng(3), 4000, axes)
    assert poses.shape == (4000, 45)
    assert np.abs(poses.mean(0) - right.hands_mean).max() < 0.05  # radians
    again = syn.sample_poses(np.random.default_rng(3), 4000, axes)
    assert np.array_equal(again, poses)


@pytest.mark.parametrize("kw", [{}, {"grasp": (0.6, 1.0)}, {"spread": 3.0},
                                {"offset": np.full((15, 3), 3.0)}])
def test_poses_stay_inside_the_joint_limits(axes, kw):
    ang = _angles(syn.sample_poses(np.random.default_rng(4), 2000, axes, **kw), axes)
    lo, hi = syn.joint_limits()
    assert np.all(ang >= lo - 1e-9) and np.all(ang <= hi + 1e-9)
    assert np.all(ang.max(0) - ang.min(0) > 5)  # every degree of freedom varies


def test_grasp_range_shifts_the_distribution(axes):
    n = 2000
    open_ = _angles(syn.sample_poses(np.random.default_rng(5), n, axes, grasp=(-0.1, 0.4)), axes)
    bent = _angles(syn.sample_poses(np.random.default_rng(6), n, axes, grasp=(0.5, 1.0)), axes)
    mcp_open, mcp_bent = open_[:, [0, 3, 6, 9], 0], bent[:, [0, 3, 6, 9], 0]
    assert mcp_bent.mean() - mcp_open.mean() > 30  # degrees
    # different, overlapping distributions
    assert np.percentile(mcp_open, 95) > np.percentile(mcp_bent, 5)


def test_offset_and_spread(axes):
    offset = np.zeros((15, 3))
    offset[0, 1] = 5.0  # index MCP abduction, degrees
    base = _angles(syn.sample_poses(np.random.default_rng(7), 2000, axes), axes)
    moved = _angles(syn.sample_poses(np.random.default_rng(7), 2000, axes, offset=offset), axes)
    shift = moved[:, 0, 1] - base[:, 0, 1]
    lo, hi = syn.joint_limits()
    inside = (base[:, 0, 1] > lo[0, 1]) & (moved[:, 0, 1] < hi[0, 1])  # not clipped
    assert inside.mean() > 0.95
    np.testing.assert_allclose(shift[inside], 5.0, atol=1e-9)
    assert 4.0 < shift.mean() <= 5.0
    others = np.ones((15, 3), bool)
    others[0, 1] = False
    np.testing.assert_allclose(moved[:, others], base[:, others], atol=1e-9)
    wide = _angles(syn.sample_poses(np.random.default_rng(8), 2000, axes, spread=2.0), axes)
    narrow = _angles(syn.sample_poses(np.random.default_rng(8), 2000, axes, spread=0.5), axes)
    assert wide[:, 0, 1].std() > 1.5 * narrow[:, 0, 1].std()
    with pytest.raises(ValueError, match="grasp"):
        syn.sample_poses(np.random.default_rng(0), 3, axes, grasp=(1.0, 0.0))
