"""Profiles against the real libraries (.venv-torch: torch CPU + smplx): smplx's MANO layer
evaluates the smplx-profile files to the imported parameters' forward; torch's own pickles of
tensors (OakInk, OakInk2) are read without torch, and the core tier's torch-free writer
(tests/core/torchpickle.py) writes bytes that real torch loads into the same tensors."""

import pickle
import sys
from pathlib import Path

import numpy as np
import pytest
import smplx
import torch

import mano_core as mc
from mano_core.formats.safe_pickle import safe_load
from mano_core.formats.torch_pickle import TORCH_GLOBALS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "core"))
from synth import make_model  # noqa: E402

TOL = 2e-6  # smplx evaluates in float32


def t(x):
    return torch.tensor(np.asarray(x), dtype=torch.float32)


@pytest.mark.parametrize("flags", [dict(use_pca=True, num_pca_comps=6, flat_hand_mean=False),
                                   dict(use_pca=True, num_pca_comps=45, flat_hand_mean=False),
                                   dict(use_pca=False, flat_hand_mean=True)])
@pytest.mark.parametrize("is_rhand", [True, False])
def test_smplx_profile_matches_smplx(tmp_path, flags, is_rhand):
    right = make_model(0, verts_per_joint=20)
    model = right if is_rhand else mc.mirror(right)
    path = tmp_path / ("MANO_RIGHT.pkl" if is_rhand else "MANO_LEFT.pkl")
    mc.save(model, path)
    layer = smplx.MANO(model_path=str(path), is_rhand=is_rhand, num_betas=10, **flags)
    rng = np.random.default_rng(0)
    n = 45 if not flags["use_pca"] else flags["num_pca_comps"]
    a = dict(hand_pose=rng.normal(scale=0.4, size=(4, n)), global_orient=rng.normal(size=(4, 3)),
             betas=rng.normal(size=(4, 10)), transl=rng.normal(scale=0.1, size=(4, 3)))
    np.savez(tmp_path / "p.npz", **a)
    side = "right" if is_rhand else "left"
    hands = mc.read_params(tmp_path / "p.npz", "smplx", model=model, side=side, **flags)
    p = hands[side]
    ours = model.forward(p.betas, p.hand_pose, p.global_orient, p.transl).vertices
    theirs = layer(**{k: t(v) for k, v in a.items()}).vertices.detach().numpy()
    assert np.abs(ours - theirs).max() < TOL


def test_real_torch_pickles_are_read_without_torch():
    x = torch.randn(4, 5, dtype=torch.float64)
    d = {"rh__pose_coeffs": torch.randn(1, 16, 4), "view": x.t(), "slice": x[1:3, 2:],
         "ids": torch.arange(7), "flags": torch.tensor([True, False]), "empty": torch.zeros(0, 3),
         "n": 3, "text": "abc"}
    for protocol in (2, 4, 5):
        r = safe_load(pickle.dumps(d, protocol=protocol), extra=TORCH_GLOBALS, object_arrays=True)
        for k, v in d.items():
            if isinstance(v, torch.Tensor):
                assert r[k].dtype == v.numpy().dtype and np.array_equal(r[k], v.numpy()), k
        assert r["n"] == 3 and r["text"] == "abc"


def test_core_writer_bytes_load_in_real_torch():
    sys.modules.pop("torchpickle", None)
    saved = {k: sys.modules.pop(k) for k in list(sys.modules) if k == "torch" or k.startswith("torch.")}
    try:
        import torchpickle
        a = np.random.default_rng(1).normal(size=(1, 16, 4)).astype(np.float32)
        blob = torchpickle.dumps({"q": torchpickle.Tensor(a, offset=2), "n": 1}, protocol=4)
    finally:
        sys.modules.update(saved)
    back = pickle.loads(blob)
    assert isinstance(back["q"], torch.Tensor) and np.array_equal(back["q"].numpy(), a)
