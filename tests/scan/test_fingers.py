"""Finger restarts and the twist prior of the scan fitter."""

import numpy as np

from mano_core.scan.benchmark import model_scan
from mano_core.scan.fingers import chains, finger_restarts
from mano_core.scan.solver import HandFit


def _chain_rows(chain):
    return (3 * (np.asarray(chain)[:, None] - 1) + np.arange(3)).ravel()


def test_chains_of_the_hand(model):
    found = chains(model.parents)
    assert sorted(np.concatenate(found).tolist()) == list(range(1, 16))
    for chain in found:  # each chain starts at the wrist and goes joint to child
        assert model.parents[chain[0]] == 0
        assert all(model.parents[b] == a for a, b in zip(chain, chain[1:]))


def test_a_finger_in_the_wrong_place_finds_its_points(model):
    """Seed 2's ring finger is almost straight; curled into a fist it is 76 mm off. A restart
    brings it back while the other fingers stay."""
    params, verts, pts = model_scan(model, 2, n=3000)
    hf = HandFit(model, None, True, 1.0, 1e-2).with_priors(1.0, 1e-2, 1.0)
    ring = chains(model.parents)[3]
    pose = params.hand_pose[0].copy()
    rows = _chain_rows(ring)
    pose[rows] = 2.0 * model.hands_mean[rows]
    start = hf.state(params.betas, pose, params.global_orient[0], params.transl[0])
    on_ring = np.asarray(model.weights)[:, ring].sum(1) > 0.5
    before = np.linalg.norm(hf.vertices(start) - verts, axis=1)
    assert before[on_ring].mean() > 0.05
    out, iters = finger_restarts(hf, start, pts, (0.0, 1.0, 2.0))
    after = np.linalg.norm(hf.vertices(out) - verts, axis=1)
    assert after[on_ring].mean() < 1.2e-3  # measured 0.86 mm (the strong priors pull)
    assert after[~on_ring].max() < 3e-3 and iters > 0
    assert np.array_equal(out.betas, start.betas)  # restarts move pose coordinates only


def test_twist_prior_rows(model):
    """Twist rows are sqrt(w) times each joint's axis-angle along its rest bone (child joint
    minus joint; a fingertip joint continues its parent's bone), built here joint by joint."""
    rest = model.rest_joints()
    par = list(model.parents)
    bones = []
    for j in range(1, 16):
        child = [c for c in range(16) if par[c] == j]
        d = rest[child[0]] - rest[j] if child else rest[j] - rest[par[j]]
        bones.append(d / np.linalg.norm(d))
    rng = np.random.default_rng(3)
    pose = rng.normal(scale=0.4, size=45)
    w = 0.7
    plain = HandFit(model, None, True, 1e-4, 1e-4)
    hf = plain.with_priors(1e-4, 1e-4, w)
    s = hf.state(np.zeros(model.num_betas), pose, np.zeros(3), np.zeros(3))
    r0, j0 = plain.prior(s)
    r, j = hf.prior(s)
    expected = [np.sqrt(w) * pose[3 * i:3 * i + 3] @ bones[i] for i in range(15)]
    assert np.allclose(r[: len(r0)], r0) and np.allclose(r[len(r0):], expected, atol=1e-12)
    # the rows' Jacobian against finite differences of the residuals in the pose coordinates
    eps = 1e-6
    for col in (0, 7, 44):
        dz = np.zeros(45)
        dz[col] = eps
        moved = hf.prior(type(s)(s.rot, s.c, s.betas, s.z + dz))[0]
        assert np.allclose((moved - r) / eps, j[:, 6 + model.num_betas + col], atol=1e-6)
    # a PCA space's twist rows are the same function of its pose
    pca = HandFit(model, 6, True, 1e-4, 1e-4).with_priors(1e-4, 1e-4, w)
    z = rng.normal(size=6)
    sp = pca.state(np.zeros(model.num_betas), model.pose_from_pca(z), np.zeros(3), np.zeros(3))
    full_pose = pca.pose(sp.z)
    expected = [np.sqrt(w) * full_pose[3 * i:3 * i + 3] @ bones[i] for i in range(15)]
    assert np.allclose(pca.prior(sp)[0][-15:], expected, atol=1e-12)
