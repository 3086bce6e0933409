"""manopth's ``ManoLayer(use_pca=True, ncomps=6, flat_hand_mean=True)`` (its defaults), as
``manopth/manolayer.py`` of hassony2/manopth computes it.

File: an ``.npz`` with the forward arguments ``pose_coeffs`` (or ``th_pose_coeffs``): (T, 3 + n)
with ``root_rot_mode='axisang'``, (T, 6 + n) with ``'rot6d'`` (R's first two columns), or
(T, 16, 3, 3) rotation matrices with ``joint_rot_mode='rotmat'`` (then no PCA and no mean);
optional ``betas`` (T, 10) and ``trans`` (T, 3). The pose is ``coeffs @ hands_components[:n]``
(``use_pca``) or the 45 numbers as they are, plus ``hands_mean`` unless ``flat_hand_mean``.
``trans`` is in metres and added before manopth scales its output to millimetres; when it is all
zero and ``center_idx`` is set, manopth centres the hand on that joint instead (its 21-joint
order). The result is in metres: divide manopth's vertices by 1000 to compare.
"""

from __future__ import annotations

import numpy as np

from ..checks import warn_if_axis_angle
from ..convert import matrix_from_rot6d, axis_angle_from_matrix, pose_from_matrices
from ..errors import ModelFormatError
from ..model import pose_from_pca
from ._common import batch, centred_transl, read_arrays

SUMMARY = "manopth ManoLayer(use_pca, ncomps, flat_hand_mean) .npz: pose_coeffs, betas, trans (m)"
USES = ("side",)
OPTIONS = {"use_pca": True, "ncomps": None, "flat_hand_mean": True, "center_idx": None,
           "root_rot_mode": "axisang", "joint_rot_mode": "axisang"}


def read(path, ctx):
    side = ctx.side or "right"
    a = read_arrays(path, {"pose": ("pose_coeffs", "th_pose_coeffs"),
                           "betas": ("betas", "th_betas"), "trans": ("trans", "th_trans")},
                    "manopth parameter file")
    if "pose" not in a:
        raise ModelFormatError(f"{path}: no pose_coeffs")
    model = ctx.model(side)
    use_pca = bool(ctx.option("use_pca"))
    if use_pca or ctx.option("joint_rot_mode") == "axisang":
        orient, hand_pose = _axisang(batch(a["pose"]), model, ctx, path, use_pca)
    elif ctx.option("joint_rot_mode") == "rotmat":
        orient, hand_pose = pose_from_matrices(a["pose"] if a["pose"].ndim == 4
                                               else a["pose"][None])
        ctx.note("rotation matrices (joint_rot_mode='rotmat'): no mean pose")
    else:
        raise ValueError(f"joint_rot_mode: expected 'axisang' or 'rotmat', "
                         f"got {ctx.option('joint_rot_mode')!r}")
    t = len(hand_pose)
    trans = batch(a["trans"]) if "trans" in a else np.zeros((t, 3))
    centre = ctx.option("center_idx")
    zero_trans = not np.any(trans)  # manopth: torch.norm(th_trans) == 0
    p = ctx.hand(side, path, betas=batch(a.get("betas", np.zeros(model.num_betas))),
                 hand_pose=hand_pose, global_orient=orient,
                 transl=trans if not zero_trans else np.zeros((t, 3)))
    if zero_trans and centre is not None:
        p = centred_transl(ctx, side, p, centre)
        ctx.note(f"trans is zero: centred on joint {centre} (center_idx)")
    ctx.note(f"{side} hand: {t} frames; metres (manopth's output is millimetres)")
    return {side: p}


def _axisang(pose, model, ctx, path, use_pca):
    rot = {"axisang": 3, "rot6d": 6}.get(ctx.option("root_rot_mode"))
    if rot is None:
        raise ValueError(f"root_rot_mode: expected 'axisang' or 'rot6d', "
                         f"got {ctx.option('root_rot_mode')!r}")
    n = ctx.option("ncomps") if use_pca else 45
    n = pose.shape[1] - rot if n is None else int(n)
    if pose.ndim != 2 or pose.shape[1] < rot + n:
        raise ModelFormatError(f"{path}: pose_coeffs {pose.shape} needs {rot} + {n} numbers")
    coeffs = pose[:, rot:rot + n]
    mean = None if ctx.option("flat_hand_mean") else model.hands_mean
    if use_pca:
        warn_if_axis_angle(coeffs, str(path))
        hand_pose = pose_from_pca(coeffs, model.hands_components, mean)
    else:
        hand_pose = coeffs if mean is None else coeffs + mean
    root = pose[:, :rot]
    orient = root if rot == 3 else axis_angle_from_matrix(matrix_from_rot6d(root, "columns"))
    ctx.note(f"{n} {'PCA coefficients' if use_pca else 'axis-angle numbers'}, "
             + ("no mean" if mean is None else "hands_mean added") + f", root {ctx.option('root_rot_mode')}")
    return orient, hand_pose
