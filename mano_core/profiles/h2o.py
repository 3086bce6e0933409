"""H2O (``subjectN/<seq>/camK/hand_pose_MANO/*.txt`` per frame), as ``h2oplayer.py`` of
taeinkwon/h2oplayer poses it.

124 numbers: the left hand then the right, each ``[valid, trans (3), pose (48), shape (10)]``
(62 per hand; the dataset README's "59" is a typo), for manopth
``ManoLayer(use_pca=False, flat_hand_mean=True)`` called without a translation, then
``verts / 1000 + trans``: no mean, translation in metres. ``valid == 0``: left out. Camera
frame of ``camK``, metres. ``camera='world'`` moves the hands to the world frame with the
per-frame ``camK/cam_pose/*.txt`` (4x4 camera-to-world), or give ``camera=`` that folder or one
file. manopth reads the official MANO_LEFT.pkl (shapedirs not fixed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ModelFormatError
from ..frames import change_frame, rigid_from_matrix
from ._common import files_in, numbers

SUMMARY = "H2O hand_pose_MANO/*.txt: 124 numbers, left then right [valid, trans, pose 48, shape]"
USES = ("camera",)
OPTIONS: dict = {}
_OFFSETS = {"left": 0, "right": 62}


def read(path, ctx):
    files = files_in(path, "*.txt", "H2O hand_pose_MANO files")
    rows = []
    for f in files:
        x = numbers(f, "H2O hand pose file")
        if x.size != 124:
            raise ModelFormatError(f"{f}: expected 124 numbers (2 x [valid, trans, pose 48, "
                                   f"shape 10]), got {x.size}")
        rows.append(x)
    x = np.stack(rows)
    cams = _camera_poses(files, ctx)
    hands = {}
    for side, o in _OFFSETS.items():
        keep = np.flatnonzero(x[:, o] != 0)
        if not keep.size:
            continue
        h = x[keep, o:o + 62]
        p = ctx.hand(side, path, betas=h[:, 52:62], hand_pose=h[:, 7:52],
                     global_orient=h[:, 4:7], transl=h[:, 1:4], frames=keep)
        if cams is not None:
            r, t = rigid_from_matrix(cams[keep])
            p = change_frame(p, ctx.model(side), r, t)
        hands[side] = p
        ctx.note(f"{side} hand: {keep.size} of {len(files)} frames valid; flat_hand_mean=True")
    if not hands:
        raise ModelFormatError(f"{path}: no frame has a valid hand")
    ctx.note("world frame (cam_pose)" if cams is not None else "camera frame, as the dataset")
    return hands


def _camera_poses(files, ctx):
    cam = ctx.camera
    if cam is None:
        return None
    folder = files[0].parent.parent / "cam_pose" if cam == "world" else Path(cam)
    if folder.is_file():
        return np.broadcast_to(_matrix(folder), (len(files), 4, 4))
    mats = []
    for f in files:
        c = folder / f.name
        if not c.is_file():
            raise ModelFormatError(f"camera pose {c} not found (camera= a cam_pose folder)")
        mats.append(_matrix(c))
    return np.stack(mats)


def _matrix(f):
    m = numbers(f, "H2O camera pose")
    if m.size != 16:
        raise ModelFormatError(f"{f}: expected 16 numbers (a 4x4 matrix), got {m.size}")
    return m.reshape(4, 4)
