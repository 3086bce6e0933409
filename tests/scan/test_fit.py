"""fit_scan recovers known parameters from scans made by the model itself."""

import numpy as np
import pytest

import mano_core as mc
from mano_core.scan import fit_scan, scan_to_mesh
from mano_core.scan.benchmark import model_scan

# Scans whose fits are checked (deterministic). Blind fits of 10k-point scans reach 0.1 mm in
# 29 of seeds 0..31; three stop in a wrong basin (README, Fitting).
SEEDS = (1, 5)
# 0 stopped at 0.22 mm (a twisted index finger) and 25 at 3.2 mm (a finger in a neighbour's
# points) before the twist prior and the finger restarts.
BLIND_SEEDS = SEEDS + (0, 25)


@pytest.mark.parametrize("seed", BLIND_SEEDS)
def test_blind_fit_recovers_vertices(model, seed):
    params, verts, pts = model_scan(model, seed, n=4000)
    res = fit_scan(model, pts)
    err = np.linalg.norm(res.vertices - verts, axis=1)
    assert err.mean() < 1e-4  # <= 0.1 mm mean from an unknown placement, no noise
    assert res.s2m.mean() < 2e-5
    # the result is canonical: forward of its parameters gives its vertices
    again = model.forward(res.betas, res.hand_pose, res.global_orient, res.transl).vertices
    assert np.abs(again - res.vertices).max() < 1e-9
    assert np.allclose(res.s2m, scan_to_mesh(pts, res.vertices, model.faces))


def test_noise_level(model):
    sigma = 0.0005
    params, verts, pts = model_scan(model, SEEDS[0], n=4000, noise=sigma)
    res = fit_scan(model, pts, init=params)
    expected = sigma * np.sqrt(2 / np.pi)  # mean |normal component| of the noise
    assert abs(res.s2m.mean() - expected) < 0.1 * expected


def test_init_and_pca(model):
    params, verts, pts = model_scan(model, SEEDS[1], n=3000)
    start = mc.HandParams(params.betas + 0.3, params.hand_pose + 0.01,
                          params.global_orient + 0.01, params.transl + 0.002)
    res = fit_scan(model, pts, init=start)
    assert np.linalg.norm(res.vertices - verts, axis=1).mean() < 1e-4
    k = 6
    pca = fit_scan(model, pts, n_components=k, init=res)
    assert pca.pca.shape == (k,)
    assert np.allclose(pca.hand_pose, model.pose_from_pca(pca.pca))
    assert pca.s2m.mean() > res.s2m.mean()  # 6 components cannot hold every pose
    fixed = fit_scan(model, pts, shape=False, init=res)
    assert np.array_equal(fixed.betas, res.betas)


def test_mirrored_left_scan_fits_the_right_model(model):
    """A left scan of the mirrored model, mirrored, fits the right model as well as the
    right scan it mirrors."""
    left = mc.mirror(model)
    params, verts, pts = model_scan(model, SEEDS[0], n=3000)
    p = params.mirrored()
    left_verts = left.forward(p.betas, p.hand_pose, p.global_orient, p.transl).vertices
    assert np.allclose(left_verts, mc.mirror_points(verts))
    left_scan = mc.mirror_points(pts)
    back = fit_scan(model, mc.mirror_points(left_scan), init=params)
    orig = fit_scan(model, pts, init=params)
    assert abs(back.s2m.mean() - orig.s2m.mean()) < 1e-9
    on_left = fit_scan(left, left_scan, init=p)  # and the left model fits the left scan
    assert np.allclose(on_left.vertices, mc.mirror_points(orig.vertices), atol=1e-7)


def test_params_file(model, tmp_path):
    params, verts, pts = model_scan(model, SEEDS[0], n=500)
    res = fit_scan(model, pts, init=params)
    path = mc.write_params_file(tmp_path / "p.npz", res.params())
    h = mc.read_params_file(path)["right"]
    assert h.hand_pose.shape == (1, 45) and h.global_orient.shape == (1, 3)
    out = model.forward(h.betas, h.hand_pose, h.global_orient, h.transl).vertices[0]
    assert np.abs(out - res.vertices).max() < 1e-9


def test_not_a_hand_reports_large_error(model):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(2000, 3))
    sphere = 0.05 * d / np.linalg.norm(d, axis=1, keepdims=True) + [0.3, 0.1, 0.0]
    res = fit_scan(model, sphere)
    # a hand scan with 0.5 mm noise fits to about 0.4 mm mean; the sphere measured 2.3 mm
    assert np.isfinite(res.s2m).all() and res.s2m.mean() > 1.5e-3 and res.s2m.max() > 1e-2


@pytest.mark.parametrize("pts, match", [
    (np.zeros((99, 3)), "at least 100"),
    (np.full((200, 3), np.nan), "NaN"),
    (np.zeros((200, 2)), "shape"),
    (np.zeros((0, 3)), "at least 100"),
])
def test_bad_scans(model, pts, match):
    with pytest.raises(ValueError, match=match):
        fit_scan(model, pts)


def test_bad_arguments(model):
    pts = np.random.default_rng(0).normal(size=(200, 3))
    with pytest.raises(ValueError, match="n_components"):
        fit_scan(model, pts, n_components=46)
    with pytest.raises(TypeError, match="init"):
        fit_scan(model, pts, init=[0, 1])
    with pytest.raises(ValueError, match="betas"):
        fit_scan(model, pts, init=dict(betas=np.zeros(3), hand_pose=np.zeros(45),
                                       global_orient=np.zeros(3), transl=np.zeros(3)))


def test_partial_scan(model):
    """A scan missing the index fingertip (3 cm around it): the rest is fitted to the noise
    level, the shape stays plausible (inside the wall at 3 standard deviations)."""
    params, verts, pts = model_scan(model, SEEDS[1], n=3000, noise=0.0003)
    tip = verts[model.tip_vertex_ids[1]]
    res = fit_scan(model, pts[np.linalg.norm(pts - tip, axis=1) > 0.03])
    seen = np.linalg.norm(verts - tip, axis=1) > 0.03
    assert np.linalg.norm(res.vertices - verts, axis=1)[seen].mean() < 5e-4
    assert res.s2m.mean() < 0.3e-3  # the noise level is 0.24 mm
    assert np.abs(res.betas).max() < 3.05
