"""Rig math of the Blender add-on (mano_core.rig), in plain numpy."""

import numpy as np
import pytest

from mano_core import rig
from mano_core.lbs import rodrigues
from mano_core.model import HandModel
from mano_core.naming import PARENTS
from mano_core.quaternion import (axis_angle_to_quat, quat_minus_identity, quat_to_axis_angle,
                                  quat_to_matrix)

M = np.diag([-1.0, 1.0, 1.0])


def _random_model(seed=0, v=60, side="right"):
    rng = np.random.default_rng(seed)
    weights = rng.random((v, 16)) ** 4
    weights /= weights.sum(1, keepdims=True)
    jreg = rng.random((16, v)) ** 8
    jreg /= jreg.sum(1, keepdims=True)
    return HandModel(
        v_template=rng.normal(scale=0.05, size=(v, 3)),
        shapedirs=rng.normal(scale=0.01, size=(v, 3, 10)),
        posedirs=rng.normal(scale=0.01, size=(v, 3, 135)),
        J_regressor=jreg, weights=weights, parents=np.array(PARENTS),
        faces=(np.arange(v)[:, None] + [0, 1, 2]) % v,
        hands_components=np.linalg.qr(rng.normal(size=(45, 45)))[0],
        hands_mean=rng.normal(scale=0.1, size=45), side=side,
    )


def _mirror_joints(j):
    return j @ M


def _frames(model, betas=None):
    return rig.bone_frames(model.rest_joints(betas), model.parents, model.side)


def test_vec_roll_roundtrip_and_orthonormal():
    rng = np.random.default_rng(1)
    d = rng.normal(size=(200, 3))
    d = d[d[:, 1] / np.linalg.norm(d, axis=1) > -0.99]  # Blender approximates near -y
    d[0] = (0, -1, 0)  # Blender's special case
    d[1] = (0.02, -1, 0)  # series branch
    roll = rng.uniform(-np.pi, np.pi, len(d))
    b = rig.vec_roll_to_mat3(d, roll)
    assert np.allclose(b @ np.swapaxes(b, 1, 2), np.eye(3), atol=1e-7)
    assert np.allclose(np.linalg.det(b), 1.0)
    assert np.allclose(b[1:, :, 1], (d / np.linalg.norm(d, axis=1, keepdims=True))[1:], atol=1e-7)
    back = rig.mat3_to_roll(b)
    assert np.allclose(rig.vec_roll_to_mat3(d, back), b, atol=1e-9)


def test_bone_frames_geometry():
    m = _random_model()
    f = _frames(m)
    j = m.rest_joints()
    assert np.allclose(f.heads, j)
    assert np.allclose(f.rest @ np.swapaxes(f.rest, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(f.rest), 1.0)
    d = f.tails - f.heads
    assert np.allclose(d / np.linalg.norm(d, axis=1, keepdims=True), f.rest[:, :, 1])
    assert np.allclose(f.tails[1], j[2])  # index1 points at index2
    assert np.allclose(f.tails[0], j[4])  # wrist at middle1
    assert np.allclose(rig.vec_roll_to_mat3(d, f.rolls), f.rest, atol=1e-9)


def test_mirrored_frames_are_m_b_m_with_negated_roll():
    m = _random_model(2)
    fr = _frames(m)
    fl = rig.bone_frames(_mirror_joints(m.rest_joints()), m.parents, "left")
    assert np.allclose(fl.rest, rig.mirror_frames(fr.rest), atol=1e-12)
    assert np.allclose(fl.rolls, -fr.rolls, atol=1e-9)
    assert np.allclose(fl.tails, fr.tails @ M)


def test_rebased_correctives_match_posedirs():
    m = _random_model(3)
    f = _frames(m)
    rng = np.random.default_rng(4)
    aa = rng.normal(scale=0.8, size=(5, 16, 3))
    r = rodrigues(aa)
    q = np.swapaxes(f.rest, 1, 2)[None] @ r @ f.rest[None]  # B^T R B
    feat_r = (r[:, 1:] - np.eye(3)).reshape(5, 135)
    feat_q = (q[:, 1:] - np.eye(3)).reshape(5, 135)
    p = m.posedirs.reshape(-1, 135)
    p2 = rig.rebase_posedirs(m.posedirs, f.rest).reshape(-1, 135)
    assert np.abs(feat_r @ p.T - feat_q @ p2.T).max() < 1e-12
    assert np.abs(feat_r @ p.T).max() > 1e-3  # the correctives are not trivially zero


def test_expressions_equal_quadratics():
    rng = np.random.default_rng(5)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ref = quat_to_matrix(q) - np.eye(3)
    mine = quat_minus_identity(q)
    assert np.allclose(mine, ref)
    for e, (expr, names) in enumerate(rig.QUAT_MINUS_I_EXPRESSIONS):
        assert "**" not in expr
        env = dict(zip("wxyz", q.T))
        assert set(names) <= set("wxyz")
        val = eval(expr, {"__builtins__": {}}, {n: env[n] for n in names})
        assert np.allclose(val, ref[:, e // 3, e % 3])


def test_quat_matrix_matches_rodrigues():
    rng = np.random.default_rng(6)
    aa = rng.normal(scale=1.5, size=(100, 3))
    assert np.allclose(quat_to_matrix(axis_angle_to_quat(aa)), rodrigues(aa), atol=1e-12)
    back = quat_to_axis_angle(axis_angle_to_quat(aa))
    assert np.allclose(rodrigues(back), rodrigues(aa), atol=1e-12)
    assert np.allclose(axis_angle_to_quat(np.zeros(3)), [1, 0, 0, 0])


def test_pose_to_bone_quats_and_back():
    m = _random_model(7)
    f = _frames(m)
    rng = np.random.default_rng(8)
    hp, go = rng.normal(scale=0.7, size=45), rng.normal(scale=0.7, size=3)
    q = rig.pose_to_bone_quats(hp, go, f.rest)
    assert q.shape == (16, 4)
    r = rodrigues(np.concatenate([go, hp]).reshape(16, 3))
    assert np.allclose(f.rest @ quat_to_matrix(q) @ np.swapaxes(f.rest, 1, 2), r, atol=1e-12)
    hp2, go2 = rig.bone_quats_to_pose(q, f.rest)
    assert np.allclose(rodrigues(hp2.reshape(15, 3)), r[1:], atol=1e-12)
    assert np.allclose(rodrigues(go2), r[0], atol=1e-12)
    qb = rig.pose_to_bone_quats(np.stack([hp, hp]), np.stack([go, go]), f.rest)
    assert qb.shape == (2, 16, 4) and np.allclose(qb[1], q)


def test_transl_location_roundtrip():
    rest0 = rig.vec_roll_to_mat3(np.array([[0.3, -0.2, 0.9]]), np.array([0.7]))[0]
    t = np.array([0.1, -0.2, 0.3])
    loc = rig.transl_to_wrist_location(t, rest0)
    assert np.allclose(rest0 @ loc, t)
    assert np.allclose(rig.wrist_location_to_transl(loc, rest0), t)


def _bone_skinning(m, frames, betas, quats, loc):
    """Blender's armature evaluation written out: pose = parent_pose rest_p^-1 rest_k T(loc) Q."""
    basis = m.joint_basis()
    joints = basis[0] + np.tensordot(betas, basis[1:], axes=1)
    fr = frames.moved_to(joints)
    rest4 = np.tile(np.eye(4), (16, 1, 1))
    rest4[:, :3, :3], rest4[:, :3, 3] = fr.rest, fr.heads
    pose = np.empty((16, 4, 4))
    for k in range(16):
        local = np.eye(4)
        local[:3, :3] = quat_to_matrix(quats[k])
        if k == 0:
            local[:3, 3] = loc
            pose[k] = rest4[k] @ local
        else:
            p = m.parents[k]
            pose[k] = pose[p] @ np.linalg.inv(rest4[p]) @ rest4[k] @ local
    a = pose @ np.linalg.inv(rest4)
    feat = (quat_to_matrix(quats[1:]) - np.eye(3)).reshape(135)
    pd = rig.rebase_posedirs(m.posedirs, fr.rest)
    v = m.v_template + m.shapedirs @ betas + pd @ feat
    t = np.einsum("vk,kab->vab", m.weights, a)
    return np.einsum("vab,vb->va", t[:, :3, :3], v) + t[:, :3, 3]


@pytest.mark.parametrize("side", ["right", "left"])
def test_bone_skinning_equals_forward(side):
    m = _random_model(9, side=side)
    frames = _frames(m)  # orientations fixed at beta = 0, heads moved to J(beta)
    rng = np.random.default_rng(10)
    for _ in range(3):
        betas = rng.normal(size=10)
        hp, go, tr = rng.normal(scale=0.6, size=45), rng.normal(size=3), rng.normal(size=3) * 0.1
        q = rig.pose_to_bone_quats(hp, go, frames.rest)
        loc = rig.transl_to_wrist_location(tr, frames.rest[0])
        got = _bone_skinning(m, frames, betas, q, loc)
        ref = m.forward(betas, hp, go, tr).vertices
        assert np.abs(got - ref).max() < 1e-12


def test_joint_basis_matches_rest_joints():
    m = _random_model(11)
    b = np.random.default_rng(12).normal(size=10)
    basis = m.joint_basis()
    assert basis.shape == (11, 16, 3)
    assert np.allclose(basis[0] + np.tensordot(b, basis[1:], axes=1), m.rest_joints(b))


def test_rig_imports_no_blender():
    import sys
    import subprocess
    code = "import mano_core.rig, sys; assert not {'bpy','mathutils','bmesh'} & set(sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True)
