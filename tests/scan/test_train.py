"""Training recovers a model's pose blend shapes, shape space and pose PCA from registrations."""

import numpy as np
import pytest

import mano_core as mc
from mano_core import synthetic as syn
from mano_core.scan import Registrations, fit_registrations, mirror_augment, train_model


@pytest.fixture(scope="module")
def data(model):
    rng = np.random.default_rng(0)
    axes = syn.mesh_joint_axes(model.v_template, model.rest_joints(), model.tip_vertex_ids)
    r, n_subj = 240, 8
    subject = np.arange(r) % n_subj
    betas = rng.normal(size=(n_subj, model.num_betas))
    poses = np.concatenate([syn.sample_poses(rng, r // 2, axes),
                            syn.independent_poses(rng, r - r // 2, axes)])
    orient = rng.normal(size=(r, 3))
    transl = rng.normal(scale=0.1, size=(r, 3))
    verts = model.forward(betas[subject], poses, orient, transl).vertices
    return dict(verts=verts, poses=poses, orient=orient, transl=transl, subject=subject,
                betas=betas)


def test_recovers_pose_blend_shapes(model, data):
    d = data
    regs = Registrations(d["verts"], d["poses"], d["orient"], d["transl"], d["subject"],
                         betas=d["betas"][d["subject"]])
    initial = model.replace(posedirs=np.zeros_like(model.posedirs))
    trained = train_model(initial, regs, ridge=1e-12)
    scale = np.abs(model.posedirs).max()
    assert np.abs(trained.posedirs - model.posedirs).max() < 1e-7 * scale
    # shape space: template = mean subject, the subjects lie in its span
    rest = model.shaped_vertices(d["betas"])
    assert np.abs(trained.v_template - rest.mean(0)).max() < 1e-9
    basis = trained.shapedirs.reshape(-1, model.num_betas)
    diff = (rest - trained.v_template).reshape(len(rest), -1).T
    coef = np.linalg.lstsq(basis, diff, rcond=None)[0]
    assert np.abs(basis @ coef - diff).max() < 1e-9
    assert np.array_equal(trained.J_regressor, model.J_regressor)
    assert np.array_equal(trained.weights, model.weights)
    # pose PCA of the training poses
    assert np.allclose(trained.hands_mean, d["poses"].mean(0))
    comps = trained.hands_components
    assert np.allclose(comps @ comps.T, np.eye(45), atol=1e-10)
    var = np.var((d["poses"] - d["poses"].mean(0)) @ comps.T, axis=0)
    assert np.all(np.diff(var) <= 1e-12)


def test_mirror_augment_trains_the_same_right_model(model, data):
    """Left registrations of the mirrored model, mirrored, train the right model's
    pose blend shapes again: the seed's single model for both hands."""
    d = data
    left = mc.mirror(model)
    p = mc.HandParams(d["betas"][d["subject"]], d["poses"], d["orient"], d["transl"])
    pm = p.mirrored()
    lverts = left.forward(pm.betas, pm.hand_pose, pm.global_orient, pm.transl).vertices
    assert np.allclose(lverts, mc.mirror_points(d["verts"]))
    lregs = Registrations(lverts, pm.hand_pose, pm.global_orient, pm.transl, d["subject"],
                          side="left", betas=pm.betas)
    aug = mirror_augment(lregs)
    assert aug.side == "right"
    assert np.allclose(aug.vertices, d["verts"]) and np.allclose(aug.hand_pose, d["poses"])
    again = mirror_augment(aug)
    assert np.array_equal(again.vertices, lregs.vertices)
    trained = train_model(model.replace(posedirs=np.zeros_like(model.posedirs)), aug,
                          ridge=1e-12)
    assert np.abs(trained.posedirs - model.posedirs).max() < 1e-7 * np.abs(model.posedirs).max()
    with pytest.raises(ValueError, match="mirror_augment"):
        train_model(model, lregs)


def test_fit_registrations(model, data):
    d = data
    regs = fit_registrations(model, d["verts"][:4], d["subject"][:4])
    assert np.abs(regs.hand_pose - d["poses"][:4]).max() < 1e-4
    assert np.abs(regs.transl - d["transl"][:4]).max() < 1e-6
    assert np.abs(regs.betas - d["betas"][d["subject"][:4]]).max() < 1e-3


def test_concat_keeps_subjects_apart(model, data):
    d = data
    a = Registrations(d["verts"][:4], d["poses"][:4], d["orient"][:4], d["transl"][:4],
                      np.array([0, 0, 1, 1]))
    both = Registrations.concat(a, a)
    assert both.subject.tolist() == [0, 0, 1, 1, 2, 2, 3, 3]
    with pytest.raises(ValueError, match="both sides"):
        Registrations.concat(a, mirror_augment(a))


def test_bad_registrations(model, data):
    d = data
    with pytest.raises(ValueError, match="hand_pose"):
        Registrations(d["verts"][:2], d["poses"][:3], d["orient"][:2], d["transl"][:2],
                      np.zeros(2, int))
    with pytest.raises(ValueError, match="subject"):
        Registrations(d["verts"][:2], d["poses"][:2], d["orient"][:2], d["transl"][:2],
                      np.zeros(2))
    regs = Registrations(d["verts"][:2, :100], d["poses"][:2], d["orient"][:2],
                         d["transl"][:2], np.zeros(2, int))
    with pytest.raises(ValueError, match="vertices"):
        train_model(model, regs)
