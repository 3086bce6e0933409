"""Converters (mano_core.convert), frame changes (mano_core.frames) and plausibility warnings:
round trips to 1e-12, frame changes to 1e-9 m on the vertices against the slow reference."""

import warnings

import numpy as np
import pytest

import loaders
import mano_core as mc
from mano_core import convert
from mano_core.frames import OPENGL_TO_OPENCV, change_frame, rigid_from_matrix
from synth import make_model


def rotations(rng, n, max_angle=3.0):
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * rng.uniform(0, max_angle, size=(n, 1))


@pytest.mark.parametrize("n", [1, 6, 24, 45])
@pytest.mark.parametrize("flat", [True, False])
def test_pca_round_trip_either_mean(rng, model, n, flat):
    mean = None if flat else model.hands_mean
    c = rng.normal(size=(5, n))
    pose = convert.pose_from_pca(c, model.hands_components, mean)
    assert np.abs(convert.pca_from_pose(pose, model.hands_components, mean, n) - c).max() < 1e-12
    expected = c @ model.hands_components[:n] + (0 if flat else model.hands_mean)
    assert np.abs(pose - expected).max() < 1e-15


def test_full_pose_split(rng):
    full = rng.normal(size=(4, 48))
    orient, pose = convert.split_full_pose(full)
    assert np.array_equal(np.concatenate([orient, pose], 1), full)
    with pytest.raises(ValueError, match="48 numbers"):
        convert.split_full_pose(np.zeros((4, 45)))


def test_matrices_round_trip_16_and_15_joints(rng):
    aa = rotations(rng, 5 * 16).reshape(5, 48)
    r = mc.lbs.rodrigues(aa.reshape(5, 16, 3))
    orient, pose = convert.pose_from_matrices(r)
    assert np.abs(np.concatenate([orient, pose], 1) - aa).max() < 1e-12
    none, pose15 = convert.pose_from_matrices(r[:, 1:])
    assert none is None and np.abs(pose15 - aa[:, 3:]).max() < 1e-12
    # near pi, where the trace formula fails: still exact
    near = np.array([[np.pi - 1e-7, 0, 0], [0, 0, np.pi - 1e-9]])
    assert np.abs(convert.axis_angle_from_matrix(mc.lbs.rodrigues(near)) - near).max() < 1e-9


def test_not_rotations_warn_and_are_projected(rng):
    r = mc.lbs.rodrigues(rotations(rng, 3))
    bad = r * 1.01
    with pytest.warns(mc.ConventionWarning, match="not rotations"):
        aa = convert.axis_angle_from_matrix(bad)
    assert np.abs(mc.lbs.rodrigues(aa) - r).max() < 1e-12
    with pytest.warns(mc.ConventionWarning, match="min det"):
        convert.axis_angle_from_matrix(-r)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        convert.axis_angle_from_matrix(r)


@pytest.mark.parametrize("order", ["wxyz", "xyzw"])
def test_quaternion_orders_round_trip(rng, order):
    aa = rotations(rng, 4 * 16).reshape(4, 48)
    q = convert.quaternions_from_pose(aa, order)
    assert q.shape == (4, 16, 4)
    w = q[..., 0] if order == "wxyz" else q[..., 3]
    assert np.all(w >= 0)
    orient, pose = convert.pose_from_quaternions(q, order)
    assert np.abs(np.concatenate([orient, pose], 1) - aa).max() < 1e-12
    # either sign; and the other order reads a different rotation
    orient2, pose2 = convert.pose_from_quaternions(-q, order)
    assert np.abs(np.concatenate([orient2, pose2], 1) - aa).max() < 1e-12
    other = "xyzw" if order == "wxyz" else "wxyz"
    assert np.abs(np.concatenate(convert.pose_from_quaternions(q, other), 1) - aa).max() > 0.1
    # against an independent formula (scalar first)
    qw = q if order == "wxyz" else q[..., [3, 0, 1, 2]]
    assert np.abs(loaders.quat_wxyz_to_matrix(qw[1, 5]) - loaders.rotation(aa[1, 15:18])).max() < 1e-12


def test_quaternions_not_unit_warn(rng):
    q = convert.quaternions_from_pose(rotations(rng, 16).reshape(1, 48)) * 2
    with pytest.warns(mc.ConventionWarning, match="not unit length"):
        convert.pose_from_quaternions(q)
    with pytest.raises(ValueError, match="order"):
        convert.pose_from_quaternions(q, "wxzy")


@pytest.mark.parametrize("layout", ["columns", "rows"])
def test_rot6d_round_trip(rng, layout):
    r = mc.lbs.rodrigues(rotations(rng, 20))
    six = convert.rot6d_from_matrix(r, layout)
    assert np.abs(convert.matrix_from_rot6d(six, layout) - r).max() < 1e-12
    expected = np.concatenate([r[:, :, 0], r[:, :, 1]], 1) if layout == "columns" else \
        np.concatenate([r[:, 0], r[:, 1]], 1)
    assert np.array_equal(six, expected)
    # Gram-Schmidt of a perturbed, scaled 6-D vector gives back the rotation
    a1, a2 = six[:, :3] * 3, six[:, 3:] + 0.2 * six[:, :3]
    assert np.abs(convert.matrix_from_rot6d(np.concatenate([a1, a2], 1), layout) - r).max() < 1e-12


def test_units():
    assert np.allclose(convert.to_metres([1000.0, 5.0], "mm"), [1.0, 0.005], rtol=0, atol=1e-15)
    assert convert.to_metres(250.0, "cm") == 2.5
    with pytest.raises(ValueError, match="unit"):
        convert.to_metres(1.0, "inch")


# ---------------------------------------------------------------------- frame changes
def params(rng, t, side="right", per_frame_betas=False):
    return mc.HandParams(rng.normal(size=(t, 10) if per_frame_betas else 10),
                         rng.normal(scale=0.3, size=(t, 45)), rotations(rng, t),
                         rng.normal(scale=0.2, size=(t, 3)), side)


def reference_verts(model, p):
    b = np.broadcast_to(p.betas, (p.num_frames, 10))
    return np.stack([loaders.reference.forward(model, b[i], p.hand_pose[i], p.global_orient[i],
                                               p.transl[i])[0] for i in range(p.num_frames)])


@pytest.mark.parametrize("per_frame", [False, True])
def test_change_frame_moves_the_mesh_exactly(rng, model, per_frame):
    p = params(rng, 4, per_frame_betas=per_frame)
    r = mc.lbs.rodrigues(np.array([0.4, -2.0, 1.1]))
    t = np.array([0.3, -0.2, 1.5])
    before = reference_verts(model, p)
    moved = change_frame(p, model, r, t)
    assert np.abs(reference_verts(model, moved) - loaders.transform(before, r, t)).max() < 1e-9
    # per-frame rotations and millimetre translations
    rs = mc.lbs.rodrigues(rotations(rng, 4))
    ts = rng.normal(scale=500, size=(4, 3))
    moved = change_frame(p, model, rs, ts, scale=0.001)
    assert np.abs(reference_verts(model, moved)
                  - loaders.transform(before, rs, ts * 0.001)).max() < 1e-9
    # forgetting J0 would be wrong by (R - I) J0: the test would see it
    naive = p.replace(global_orient=convert.axis_angle_from_matrix(r @ mc.lbs.rodrigues(p.global_orient)),
                      transl=p.transl @ r.T + t)
    assert np.abs(reference_verts(model, naive) - loaders.transform(before, r, t)).max() > 1e-3


def test_opengl_to_opencv_and_back(rng, model):
    p = params(rng, 3)
    cv = change_frame(p, model, OPENGL_TO_OPENCV)
    v, vcv = reference_verts(model, p), reference_verts(model, cv)
    assert np.abs(vcv - v * [1, -1, -1]).max() < 1e-9
    back = change_frame(cv, model, OPENGL_TO_OPENCV)
    assert np.abs(back.transl - p.transl).max() < 1e-12
    assert np.abs(mc.lbs.rodrigues(back.global_orient) - mc.lbs.rodrigues(p.global_orient)).max() < 1e-12


def test_change_frame_refuses_reflections_and_bad_shapes(rng, model):
    p = params(rng, 2)
    with pytest.raises(ValueError, match="reflection"):
        change_frame(p, model, np.diag([-1.0, 1, 1]))
    with pytest.raises(ValueError, match="rotation: expected shape"):
        change_frame(p, model, np.eye(3)[None].repeat(3, 0))
    with pytest.raises(ValueError, match="scale"):
        change_frame(p, model, np.eye(3), scale=0)
    r, t = rigid_from_matrix(np.eye(4))
    assert np.array_equal(r, np.eye(3)) and np.array_equal(t, np.zeros(3))


def test_change_frame_with_a_template(rng, model):
    p = params(rng, 2).replace(v_template=model.v_template + 0.01)
    r = mc.lbs.rodrigues(np.array([0.0, 0.0, 1.0]))
    moved = change_frame(p, model, r, [0.1, 0, 0])
    m = p.model_for(model)
    assert np.abs(reference_verts(m, moved) - loaders.transform(reference_verts(m, p), r, [0.1, 0, 0])).max() < 1e-9


# ---------------------------------------------------------------------- plausibility
def test_plausibility_warnings():
    from mano_core.checks import warn_implausible
    ok = mc.HandParams(np.zeros(10), np.full((2, 45), 0.2), np.zeros((2, 3)), np.zeros((2, 3)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_implausible(ok, "x")
    for change, match in [(dict(hand_pose=np.full((2, 45), 2.0)), "far outside"),
                          (dict(betas=np.full(10, 7.0)), "betas reach 7"),
                          (dict(transl=np.full((2, 3), 350.0)), "millimetres")]:
        with pytest.warns(mc.ConventionWarning, match=match):
            warn_implausible(ok.replace(**change), "x")


def test_params_files_keep_templates_and_frames(tmp_path, rng):
    model = make_model(1)
    p = params(rng, 3).replace(v_template=model.v_template * 1.01, frames=np.array([2, 3, 9]))
    q = params(rng, 2, side="left")
    mc.write_params_file(tmp_path / "p.npz", {"right": p, "left": q})
    back = mc.read_params_file(tmp_path / "p.npz")
    assert np.array_equal(back["right"].v_template, p.v_template)
    assert list(back["right"].frames) == [2, 3, 9] and back["left"].frames is None
    m = p.mirrored()
    assert np.array_equal(m.v_template, p.v_template * [-1, 1, 1]) and list(m.frames) == [2, 3, 9]
    with pytest.raises(ValueError, match="frames: must be"):
        p.replace(frames=np.array([3, 2, 9]))
