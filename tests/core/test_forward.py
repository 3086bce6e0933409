"""forward against the independent slow reference; batching, dtypes, PCA, bad input."""

import numpy as np
import pytest

import mano_core as mc
import reference as ref
from synth import make_model, random_params


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_matches_reference(seed):
    m = make_model(seed)
    rng = np.random.default_rng(seed)
    p = random_params(rng, 4)
    out = m.forward(**p)
    assert out.vertices.shape == (4, m.num_verts, 3) and out.joints.shape == (4, 16, 3)
    for b in range(4):
        v, j = ref.forward(m, p["betas"][b], p["hand_pose"][b], p["global_orient"][b],
                           p["transl"][b])
        np.testing.assert_allclose(out.vertices[b], v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.joints[b], j, rtol=0, atol=1e-12)


def test_large_angles_and_zero_pose(model):
    rng = np.random.default_rng(5)
    pose = rng.normal(scale=3.0, size=45)  # angles beyond pi
    pose[:3] = 0.0  # one exactly zero joint
    v, _ = ref.forward(model, np.zeros(10), pose, np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(model.forward(None, pose).vertices, v, atol=1e-12)
    rest = model.forward(np.zeros(10), np.zeros(45))
    np.testing.assert_allclose(rest.vertices, model.v_template, atol=1e-15)
    np.testing.assert_allclose(rest.joints, model.rest_joints(), atol=1e-15)


def test_rodrigues_against_quaternion_route(rng):
    aa = rng.normal(scale=2.0, size=(50, 3))
    aa[0] = 0.0
    aa[1] = [1e-9, 0, 0]
    r = mc.lbs.rodrigues(aa)
    for a, rr in zip(aa, r):
        np.testing.assert_allclose(rr, ref.rotation(a), atol=1e-12)
    np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-12)


def test_unbatched_in_unbatched_out(model, rng):
    p = random_params(rng, 3)
    batched = model.forward(**p)
    for b in range(3):
        single = model.forward(**{k: v[b] for k, v in p.items()})
        assert single.vertices.shape == (model.num_verts, 3)
        assert single.joints.shape == (16, 3)
        np.testing.assert_allclose(single.vertices, batched.vertices[b], atol=1e-14)


def test_broadcasting_of_unbatched_arguments(model, rng):
    p = random_params(rng, 3)
    out = model.forward(p["betas"][0], p["hand_pose"], None, p["transl"][1])
    for b in range(3):
        ref_b = model.forward(p["betas"][0], p["hand_pose"][b], None, p["transl"][1])
        np.testing.assert_allclose(out.vertices[b], ref_b.vertices, atol=1e-14)


def test_batch_larger_than_chunk(model, rng):
    p = random_params(rng, 150)
    out = model.forward(**p)
    for b in (0, 63, 64, 149):
        one = model.forward(**{k: v[b] for k, v in p.items()})
        np.testing.assert_allclose(out.vertices[b], one.vertices, atol=1e-14)


#: forward in float32 against float64: measured up to 4e-8 m on these models.
F32_TOL = 2e-7


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("b", [None, 1, 2, 64, 65, 150])
@pytest.mark.parametrize("angle", [0.0, 1e-20, 1e-12, 1e-6, 1e-3])
def test_zero_and_tiny_rotations(model, dtype, b, angle):
    """Exactly zero and tiny joint rotations (default global_orient=None too), single and
    batched, in both dtypes: finite and equal to the reference (float32 once gave NaN here)."""
    m = model.astype(dtype)
    rng = np.random.default_rng(int(angle * 1e3) + (b or 0))
    n = 1 if b is None else b
    direction = rng.normal(size=(n, 45))
    pose = angle * direction / np.linalg.norm(direction.reshape(n, 15, 3), axis=2).repeat(3, 1)
    orient = None if angle == 0.0 else pose[:, :3]
    betas = rng.normal(size=(n, 10))
    out = m.forward(betas[0] if b is None else betas, pose[0] if b is None else pose,
                    None if orient is None else (orient[0] if b is None else orient))
    v = out.vertices if b is not None else out.vertices[None]
    assert v.dtype == dtype and np.isfinite(v).all()
    tol = 1e-12 if dtype == np.float64 else F32_TOL
    for i in sorted({0, n // 2, n - 1}):
        want, _ = ref.forward(m, betas[i], pose[i], np.zeros(3) if orient is None else orient[i],
                              np.zeros(3))
        np.testing.assert_allclose(v[i], want, rtol=0, atol=tol)


def test_float32(model, rng):
    m32 = model.astype(np.float32)
    assert m32.v_template.dtype == np.float32 and m32.posedirs.dtype == np.float32
    p = random_params(rng, 5)
    out32 = m32.forward(**p)
    assert out32.vertices.dtype == np.float32
    np.testing.assert_allclose(out32.vertices, model.forward(**p).vertices, atol=F32_TOL)


def test_keypoints(model, rng):
    p = random_params(rng, 2)
    out = model.forward(**p)
    assert out.keypoints.shape == (2, 21, 3)
    np.testing.assert_array_equal(out.keypoints[:, :16], out.joints)
    np.testing.assert_array_equal(out.keypoints[:, 16:], out.vertices[:, model.tip_vertex_ids])
    assert mc.naming.KEYPOINT_NAMES[16:] == ("thumb_tip", "index_tip", "middle_tip", "ring_tip",
                                              "pinky_tip")
    assert make_model(0, tips=False).forward(None, p["hand_pose"]).keypoints is None


def test_global_orient_rotates_about_the_wrist(model, rng):
    g = rng.normal(size=3)
    out = model.forward(None, np.zeros(45), g)
    wrist = model.rest_joints()[0]
    r = ref.rotation(g)
    np.testing.assert_allclose(out.vertices, (model.v_template - wrist) @ r.T + wrist, atol=1e-12)


def test_pose_from_pca(model, rng):
    c = rng.normal(size=(4, 6))
    pose = model.pose_from_pca(c)
    assert pose.shape == (4, 45)
    np.testing.assert_allclose(pose, c @ model.hands_components[:6] + model.hands_mean, atol=1e-14)
    np.testing.assert_allclose(model.pose_from_pca(c[0]), pose[0], atol=1e-14)
    np.testing.assert_allclose(model.pose_from_pca(np.zeros(45)), model.hands_mean)
    with pytest.raises(ValueError, match="coeffs"):
        model.pose_from_pca(np.zeros(46))


@pytest.mark.parametrize("kwargs, match", [
    (dict(betas=np.zeros(9), hand_pose=np.zeros(45)), "betas"),
    (dict(betas=None, hand_pose=np.zeros(44)), "hand_pose"),
    (dict(betas=None, hand_pose=np.zeros((2, 3, 45))), "hand_pose"),
    (dict(betas=None, hand_pose=np.zeros(45), global_orient=np.zeros(4)), "global_orient"),
    (dict(betas=None, hand_pose=np.zeros(45), transl=np.zeros((2, 2))), "transl"),
    (dict(betas=np.full(10, np.nan), hand_pose=np.zeros(45)), "betas.*NaN"),
    (dict(betas=None, hand_pose=np.r_[np.inf, np.zeros(44)]), "hand_pose.*NaN"),
    (dict(betas=None, hand_pose=np.zeros((2, 45)), transl=np.zeros((3, 3))), "batch sizes"),
    (dict(betas=None, hand_pose=["a"] * 45), "hand_pose"),
])
def test_bad_arguments(model, kwargs, match):
    with pytest.raises(ValueError, match=match):
        model.forward(**kwargs)


def test_model_is_frozen_and_read_only(model):
    with pytest.raises(AttributeError):
        model.side = "left"
    with pytest.raises(ValueError):
        model.v_template[0, 0] = 1.0
