"""manotorch's ``ManoLayer(rot_mode='axisang', use_pca=False, flat_hand_mean=True,
center_idx=None)`` (its defaults), as ``manotorch/manolayer.py`` of lixiny/manotorch computes it.

File: an ``.npz`` with the forward arguments ``pose_coeffs`` — (T, 48) axis-angle, (T, 3 + n)
PCA with ``use_pca``, or (T, 16, 4) / (T, 64) quaternions (w first) with ``rot_mode='quat'``
(then no PCA and no mean) — and optional ``betas`` (T, 10). manotorch has no translation: it
subtracts joint ``center_idx`` (its 21-joint order) when set; an optional ``transl`` (or
``tsl``) array is added afterwards, as OakInk does. Metres.
"""

from __future__ import annotations

import numpy as np

from ..checks import warn_if_axis_angle
from ..convert import pose_from_quaternions
from ..errors import ModelFormatError
from ..model import pose_from_pca
from ._common import batch, centred_transl, read_arrays

SUMMARY = "manotorch ManoLayer(rot_mode, use_pca, flat_hand_mean, center_idx) .npz: pose_coeffs, betas"
USES = ("side",)
OPTIONS = {"rot_mode": "axisang", "use_pca": False, "ncomps": 15, "flat_hand_mean": True,
           "center_idx": None}


def read(path, ctx):
    side = ctx.side or "right"
    a = read_arrays(path, {"pose": ("pose_coeffs",), "betas": ("betas",),
                           "transl": ("transl", "tsl")}, "manotorch parameter file")
    if "pose" not in a:
        raise ModelFormatError(f"{path}: no pose_coeffs")
    model = ctx.model(side)
    mode = ctx.option("rot_mode")
    if mode == "quat":
        q = a["pose"].reshape(-1, 16, 4)
        orient, hand_pose = pose_from_quaternions(q, "wxyz")
        ctx.note("quaternions (w first), no mean pose (rot_mode='quat')")
    elif mode == "axisang":
        pose = batch(a["pose"])
        use_pca = bool(ctx.option("use_pca"))
        n = int(ctx.option("ncomps")) if use_pca else 45
        if pose.shape[1] != 3 + n:
            raise ModelFormatError(f"{path}: pose_coeffs has {pose.shape[1]} numbers, "
                                   f"expected 3 + {n}")
        mean = None if ctx.option("flat_hand_mean") else model.hands_mean
        if use_pca:
            warn_if_axis_angle(pose[:, 3:], str(path))
            hand_pose = pose_from_pca(pose[:, 3:], model.hands_components, mean)
        else:
            hand_pose = pose[:, 3:] if mean is None else pose[:, 3:] + mean
        orient = pose[:, :3]
        ctx.note(f"{n} {'PCA coefficients' if use_pca else 'axis-angle numbers'}, "
                 + ("no mean" if mean is None else "hands_mean added"))
    else:
        raise ValueError(f"rot_mode: expected 'axisang' or 'quat', got {mode!r}")
    t = len(hand_pose)
    p = ctx.hand(side, path, betas=batch(a.get("betas", np.zeros(model.num_betas))),
                 hand_pose=hand_pose, global_orient=orient, transl=np.zeros((t, 3)))
    extra = batch(a["transl"]) if "transl" in a else None
    p = centred_transl(ctx, side, p, ctx.option("center_idx"), extra)
    ctx.note(f"{side} hand: {t} frames; centre_idx={ctx.option('center_idx')}"
             + (", transl added" if extra is not None else ""))
    return {side: p}
