"""smplx's MANO layer: ``MANO(use_pca=True, num_pca_comps=6, flat_hand_mean=False)`` (its
defaults), as ``smplx/body_models.py`` of vchoutas/smplx computes it.

File: an ``.npz`` with the forward arguments ``hand_pose`` (T, n), and optionally
``global_orient`` (T, 3), ``betas`` (T, 10), ``transl`` (T, 3) (missing ones are zero). With
``use_pca`` the pose is ``hand_pose @ hands_components[:n]``; smplx turns PCA off when
``num_pca_comps == 45``, so 45 numbers are then axis-angle (as smplx reads them). Unless
``flat_hand_mean``, ``hands_mean`` is added. Metres. ``side`` names the hand (default right).
"""

from __future__ import annotations

import numpy as np

from ..checks import warn_if_axis_angle
from ..errors import ModelFormatError
from ..model import pose_from_pca
from ._common import batch, read_arrays

SUMMARY = "smplx MANO(use_pca, num_pca_comps, flat_hand_mean) .npz: global_orient, hand_pose, betas, transl"
USES = ("side",)
OPTIONS = {"use_pca": True, "num_pca_comps": None, "flat_hand_mean": False}


def read(path, ctx):
    side = ctx.side or "right"
    a = read_arrays(path, {k: (k,) for k in ("hand_pose", "global_orient", "betas", "transl")},
                    "smplx parameter file")
    if "hand_pose" not in a:
        raise ModelFormatError(f"{path}: no hand_pose")
    pose = batch(a["hand_pose"])
    t, n = pose.shape
    comps = ctx.option("num_pca_comps") or n
    use_pca = bool(ctx.option("use_pca")) and comps != 45
    if ctx.option("use_pca") and comps == 45:
        ctx.note("num_pca_comps = 45: smplx switches PCA off, hand_pose read as axis-angle")
    model = ctx.model(side)
    mean = None if ctx.option("flat_hand_mean") else model.hands_mean
    if use_pca:
        if n != comps:
            raise ModelFormatError(f"{path}: hand_pose has {n} numbers, num_pca_comps is {comps}")
        warn_if_axis_angle(pose, str(path))
        hand_pose = pose_from_pca(pose, model.hands_components, mean)
    elif n != 45:
        raise ModelFormatError(f"{path}: hand_pose has {n} numbers; axis-angle needs 45")
    else:
        hand_pose = pose if mean is None else pose + mean
    ctx.note(f"{side} hand: {t} frames; " + (f"{n} PCA coefficients" if use_pca else "axis-angle")
             + (", no mean" if mean is None else ", hands_mean added"))
    zeros = np.zeros((t, 3))
    return {side: ctx.hand(side, path, betas=batch(a.get("betas", np.zeros(model.num_betas))),
                           hand_pose=hand_pose, global_orient=batch(a.get("global_orient", zeros)),
                           transl=batch(a.get("transl", zeros)))}
