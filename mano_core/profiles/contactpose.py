"""ContactPose (``full<P>_<intent>/<object>/mano_fits_<N>.json``), as ``utilities/dataset.py``
and ``utilities/misc.py`` (``load_mano_meshes``) of facebookresearch/ContactPose pose it.

A list ``[left, right]``, each ``{pose (3 + N), betas (10), valid, mTc {translation, rotation}}``
(rotation a quaternion, w first: transforms3d), for MANO's own
``load_model(ncomps=N, flat_hand_mean=False)``: the pose is ``coeffs @ hands_components[:N] +
hands_mean``, ``trans`` zero. The mesh is then moved by ``hTm = inv(mTc)`` into the grasp's
frame (the object frame of the static grasp); this import applies that rigid change exactly,
wrist correction included. One frame. ContactPose loads the official MANO_LEFT.pkl (shapedirs
not fixed).
"""

from __future__ import annotations

import numpy as np

from ..checks import warn_if_axis_angle
from ..errors import ModelFormatError
from ..frames import change_frame
from ..model import pose_from_pca
from ..quaternion import quat_to_matrix
from ._common import as_array, read_json

SUMMARY = "ContactPose mano_fits_N.json: [left, right] pose 3 + N PCA, betas, mTc; mean added"
USES = ()
OPTIONS: dict = {}


def read(path, ctx):
    data = read_json(path)
    if not (isinstance(data, list) and len(data) == 2):
        raise ModelFormatError(f"{path}: expected a list [left, right]")
    hands = {}
    for side, p in zip(("left", "right"), data):
        if not isinstance(p, dict) or not p.get("valid"):
            continue
        src = f"{path} {side}"
        try:
            pose = as_array(p["pose"], "pose", src, (None,))
            mtc = p["mTc"]
            t, q = as_array(mtc["translation"], "translation", src, (3,)), \
                as_array(mtc["rotation"], "rotation", src, (4,))
        except (KeyError, TypeError):
            raise ModelFormatError(f"{src}: expected pose, betas, valid, mTc") from None
        n = pose.size - 3
        if not 1 <= n <= 45:
            raise ModelFormatError(f"{src}: pose has {pose.size} numbers, expected 3 + 1..45")
        model = ctx.model(side)
        warn_if_axis_angle(pose[None, 3:], src)
        hand_pose = pose_from_pca(pose[None, 3:], model.hands_components, model.hands_mean)
        h = ctx.hand(side, src, betas=as_array(p.get("betas"), "betas", src, (None,)),
                     hand_pose=hand_pose, global_orient=pose[None, :3], transl=np.zeros((1, 3)))
        r = quat_to_matrix(q)  # m_T_c; the mesh goes to h = inv(m_T_c)
        hands[side] = change_frame(h, model, r.T, -r.T @ t)
        ctx.note(f"{side} hand: {n} PCA coefficients with hands_mean; moved by inv(mTc)")
    if not hands:
        raise ModelFormatError(f"{path}: no valid hand")
    return hands
