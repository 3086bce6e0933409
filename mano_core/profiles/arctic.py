"""ARCTIC (``raw_seqs/sXX/*.mano.npy``), as ``src/arctic/preprocess_dataset.py`` and
``common/body_models.py`` of zc-alexfan/arctic pose it.

The file is ``np.save`` of a dict (a pickle, read with the allow-list unpickler):
``{'right'|'left': {rot (F, 3), pose (F, 45), trans (F, 3), shape (10,), fitting_err (F,)}}``,
for ``smplx.MANO(use_pca=False, flat_hand_mean=False)``: the mean pose is added. World (mocap)
frame, metres. ARCTIC uses smplx's MANO_LEFT without the shapedirs fix: to reproduce its left
meshes, pass the official left model (``left_model=``).
"""

from __future__ import annotations

from ..errors import ModelFormatError
from ..formats.dataset_files import read_npy
from ._common import as_array

SUMMARY = "ARCTIC *.mano.npy (pickled dict): per hand rot, pose 45, trans, shape; mean added; world"
USES = ()
OPTIONS: dict = {}


def read(path, ctx):
    data = read_npy(path, what="ARCTIC .mano.npy file")
    if not isinstance(data, dict) or not ({"right", "left"} & set(data)):
        raise ModelFormatError(f"{path}: expected a dict with 'right' and 'left' hands")
    hands = {}
    for side in ("right", "left"):
        h = data.get(side)
        if h is None:
            continue
        if not isinstance(h, dict) or not {"rot", "pose", "trans", "shape"} <= set(h):
            raise ModelFormatError(f"{path}: {side}: expected rot, pose, trans, shape")
        src = f"{path} {side}"
        pose = as_array(h["pose"], "pose", src, (None, 45))
        model = ctx.model(side)
        hands[side] = ctx.hand(side, src, betas=as_array(h["shape"], "shape", src),
                               hand_pose=pose + model.hands_mean,
                               global_orient=as_array(h["rot"], "rot", src),
                               transl=as_array(h["trans"], "trans", src))
        ctx.note(f"{side} hand: {len(pose)} frames; hands_mean added (flat_hand_mean=False)")
    ctx.note("world frame, as the dataset")
    return hands
