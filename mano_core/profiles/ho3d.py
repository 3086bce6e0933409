"""HO-3D v2/v3 and H2O-3D (``meta/*.pkl`` per frame), as ``vis_HO3D.py`` / ``vis_H2O3D.py``
of shreyashampali/ho3d pose them.

Each frame's pickle holds ``handPose`` (48: 3 global + 45 axis-angle), ``handTrans`` (3) and
``handBeta`` (10), used with MANO's ``load_model(flat_hand_mean=True)``: no mean added. H2O-3D
has ``rightHandPose``/``leftHandPose``, ``rightHandTrans``/``leftHandTrans`` and one
``handBeta``. Camera frame in the OpenGL convention (hand at -z), metres; ``camera='opencv'``
turns it into OpenCV's (``diag(1, -1, -1)``, with the wrist correction). Frames without hand
parameters (the evaluation split) are left out. Read with the allow-list unpickler.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelFormatError
from ..formats.dataset_files import read_pickle
from ..frames import OPENGL_TO_OPENCV, change_frame
from ._common import as_array, files_in

SUMMARY = "HO-3D / H2O-3D meta/*.pkl: handPose 48, handTrans, handBeta; no mean; OpenGL camera"
USES = ("camera",)
OPTIONS: dict = {}
_ONE = {"right": ("handPose", "handTrans")}  # HO-3D: right hands only
_TWO = {"right": ("rightHandPose", "rightHandTrans"), "left": ("leftHandPose", "leftHandTrans")}


def read(path, ctx):
    if ctx.camera not in (None, "opengl", "opencv"):
        raise ValueError(f"camera: expected 'opengl' (the dataset's) or 'opencv', "
                         f"got {ctx.camera!r}")
    files = files_in(path, "*.pkl", "HO-3D meta files")
    rows = {"right": [], "left": []}
    for i, f in enumerate(files):
        meta = read_pickle(f, what="HO-3D meta file")
        if not isinstance(meta, dict):
            raise ModelFormatError(f"{f}: not an HO-3D meta file (a {type(meta).__name__})")
        keys = _TWO if "rightHandPose" in meta else _ONE
        for side, (pose_key, trans_key) in keys.items():
            if meta.get(pose_key) is None:
                continue
            pose = as_array(meta[pose_key], pose_key, f, (48,))
            trans = as_array(meta.get(trans_key), trans_key, f, (3,))
            beta = as_array(meta.get("handBeta"), "handBeta", f, (None,))
            rows[side].append((i, pose, trans, beta))
    hands = {}
    for side, r in rows.items():
        if not r:
            continue
        frames = np.array([x[0] for x in r])
        pose = np.stack([x[1] for x in r])
        p = ctx.hand(side, path, betas=np.stack([x[3] for x in r]), hand_pose=pose[:, 3:],
                     global_orient=pose[:, :3], transl=np.stack([x[2] for x in r]),
                     frames=frames)
        if ctx.camera == "opencv":
            p = change_frame(p, ctx.model(side), OPENGL_TO_OPENCV)
        hands[side] = p
        ctx.note(f"{side} hand: {len(r)} of {len(files)} frames, flat_hand_mean=True")
    if not hands:
        raise ModelFormatError(f"{path}: no hand parameters (handPose) in {len(files)} "
                               "file(s); evaluation-split files hold none")
    ctx.note("OpenCV camera frame (OpenGL flipped about x, about the wrist)"
             if ctx.camera == "opencv" else "OpenGL camera frame, as the dataset")
    return hands
