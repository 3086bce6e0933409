"""The seed's mirroring: properties over random models and poses."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import mano_core as mc
from mano_core.mirror import pose_feature_signs
from synth import make_model

M = np.diag([-1.0, 1.0, 1.0])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), scale=st.floats(0.0, 3.0), batch=st.integers(1, 4),
       dtype=st.sampled_from([np.float32, np.float64]))
def test_left_reproduces_mirrored_right(seed, scale, batch, dtype):
    right = make_model(seed % 7, dtype=dtype)
    left = mc.mirror(right)
    rng = np.random.default_rng(seed)
    betas = rng.normal(size=(batch, 10))
    pose = rng.normal(scale=scale, size=(batch, 45))
    orient = rng.normal(scale=scale, size=(batch, 3))
    transl = rng.normal(scale=0.2, size=(batch, 3))
    r = right.forward(betas, pose, orient, transl)
    l = left.forward(betas, mc.mirror_pose(pose), mc.mirror_pose(orient), transl * [-1, 1, 1])
    assert l.vertices.dtype == dtype and np.isfinite(l.vertices).all()
    tol = 1e-14 if dtype == np.float64 else 1e-6
    np.testing.assert_allclose(l.vertices, r.vertices @ M, rtol=0, atol=tol)
    np.testing.assert_allclose(l.joints, r.joints @ M, rtol=0, atol=tol)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_mirror_twice_is_identity(seed):
    m = make_model(seed % 5, dtype=np.float32 if seed % 2 else np.float64)
    mm = mc.mirror(mc.mirror(m))
    assert mm.side == m.side
    for f in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "parents",
              "faces", "hands_components", "hands_mean", "tip_vertex_ids"):
        a, b = getattr(mm, f), getattr(m, f)
        assert a.dtype == b.dtype, f
        np.testing.assert_array_equal(a, b, err_msg=f)


def test_mirror_components(model):
    left = mc.mirror(model)
    assert left.side == "left" and model.side == "right"
    np.testing.assert_array_equal(left.v_template, model.v_template @ M)
    np.testing.assert_array_equal(left.rest_joints(), model.rest_joints() @ M)
    np.testing.assert_array_equal(left.shapedirs, np.einsum("ab,vbn->van", M, model.shapedirs))
    np.testing.assert_array_equal(left.weights, model.weights)
    np.testing.assert_array_equal(left.J_regressor, model.J_regressor)
    np.testing.assert_array_equal(left.parents, model.parents)
    np.testing.assert_array_equal(left.faces, model.faces[:, [0, 2, 1]])


def test_posedirs_block_rule(model):
    """P'_n = M P_n with each 3x3 input block pre- and post-multiplied by M (Eq. 5-6)."""
    left = mc.mirror(model)
    p = model.posedirs.reshape(-1, 3, 15, 3, 3)  # (V, a, k, i, j)
    expect = np.einsum("ab,vbkij->vakij", M, p)
    expect = np.einsum("ic,vakcd,dj->vakij", M, expect, M)
    np.testing.assert_array_equal(left.posedirs, expect.reshape(model.posedirs.shape))
    signs = pose_feature_signs()[:, :9]
    np.testing.assert_array_equal(signs[1].reshape(3, 3), [[1, -1, -1], [-1, 1, 1], [-1, 1, 1]])


def test_mirror_pose_is_conjugation(rng):
    aa = rng.normal(size=(20, 3))
    r = mc.lbs.rodrigues(aa)
    r_m = mc.lbs.rodrigues(mc.mirror_pose(aa))
    np.testing.assert_allclose(r_m, M @ r @ M, atol=1e-14)
    with pytest.raises(ValueError, match="multiple of 3"):
        mc.mirror_pose(np.zeros(44))


def test_pca_mirrors_with_the_same_coefficients(model, rng):
    left = mc.mirror(model)
    c = rng.normal(size=(3, 12))
    np.testing.assert_allclose(left.pose_from_pca(c), mc.mirror_pose(model.pose_from_pca(c)),
                               atol=1e-14)


def test_side_from_skeleton(model):
    assert mc.side_from_skeleton(model.rest_joints()) == "right"
    assert mc.side_from_skeleton(mc.mirror(model).rest_joints()) == "left"
    with pytest.raises(ValueError, match="degenerate"):
        mc.side_from_skeleton(np.zeros((16, 3)))


def test_mirror_points_and_faces_winding(model):
    left = mc.mirror(model)
    tri_r = model.v_template[model.faces]
    tri_l = left.v_template[left.faces]
    n_r = np.cross(tri_r[:, 1] - tri_r[:, 0], tri_r[:, 2] - tri_r[:, 0])
    n_l = np.cross(tri_l[:, 1] - tri_l[:, 0], tri_l[:, 2] - tri_l[:, 0])
    # re-wound faces: the left normals are the mirrored right normals (outward stays outward)
    np.testing.assert_allclose(n_l, n_r @ M, atol=1e-15)
    np.testing.assert_array_equal(mc.mirror_points(model.v_template), left.v_template)
