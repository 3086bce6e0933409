"""smplx's MANO layer (PyTorch) loads our .pkl as it loads the official files and agrees with
``HandModel.forward``. Runs in .venv-torch (torch CPU + smplx), built by ``make test``."""

import sys
from pathlib import Path

import numpy as np
import pytest
import smplx
import torch

import mano_core as mc

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "core"))
from synth import make_model  # noqa: E402

TOL = 2e-6  # smplx evaluates in float32


def t(x):
    return torch.tensor(np.asarray(x), dtype=torch.float32)


@pytest.fixture(params=["synthetic", "default"])
def model(request):
    return make_model(0, verts_per_joint=20) if request.param == "synthetic" else mc.default_model()


def saved(model, tmp_path, name="MANO_RIGHT.pkl"):
    path = tmp_path / name
    mc.save(model, path)
    return path


def test_full_pose_matches(model, tmp_path):
    layer = smplx.MANO(model_path=str(saved(model, tmp_path)), is_rhand=True, use_pca=False,
                       flat_hand_mean=True, num_betas=model.num_betas)
    rng = np.random.default_rng(0)
    b = rng.normal(size=(6, model.num_betas))
    p = rng.normal(scale=0.6, size=(6, 45))
    g = rng.normal(size=(6, 3))
    tr = rng.normal(scale=0.1, size=(6, 3))
    out = layer(betas=t(b), hand_pose=t(p), global_orient=t(g), transl=t(tr))
    ours = model.forward(b, p, g, tr)
    np.testing.assert_allclose(out.vertices.detach().numpy(), ours.vertices, atol=TOL)
    np.testing.assert_allclose(out.joints.detach().numpy()[:, :16], ours.joints, atol=TOL)


def test_pca_convention_matches(model, tmp_path):
    """smplx's defaults (use_pca=True, flat_hand_mean=False) equal forward(pose_from_pca(c))."""
    layer = smplx.MANO(model_path=str(saved(model, tmp_path)), is_rhand=True, use_pca=True,
                       num_pca_comps=6, flat_hand_mean=False, num_betas=model.num_betas)
    rng = np.random.default_rng(1)
    c = rng.normal(size=(4, 6))
    b = rng.normal(size=(4, model.num_betas))
    out = layer(betas=t(b), hand_pose=t(c), global_orient=t(np.zeros((4, 3))))
    ours = model.forward(b, model.pose_from_pca(c))
    np.testing.assert_allclose(out.vertices.detach().numpy(), ours.vertices, atol=TOL)


def test_left_hand_file_matches_mirror(model, tmp_path):
    left = mc.mirror(model)
    layer = smplx.MANO(model_path=str(saved(left, tmp_path, "MANO_LEFT.pkl")), is_rhand=False,
                       use_pca=False, flat_hand_mean=True, num_betas=model.num_betas)
    rng = np.random.default_rng(2)
    b = rng.normal(size=(3, model.num_betas))
    p = rng.normal(scale=0.6, size=(3, 45))
    out = layer(betas=t(b), hand_pose=t(mc.mirror_pose(p)), global_orient=t(np.zeros((3, 3))))
    right = model.forward(b, p)
    np.testing.assert_allclose(out.vertices.detach().numpy(), right.vertices * [-1, 1, 1], atol=TOL)
