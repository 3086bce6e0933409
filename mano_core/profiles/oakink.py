"""OakInk (OakInk-Image ``anno/general_info/*.pkl``, its packed ``anno_packed/*.pkl``, and
OakInk-Shape ``hand_param.pkl``), as ``oikit`` of oakink/OakInk poses them with manotorch
``ManoLayer(center_idx=0, flat_hand_mean=True)`` (vertices relative to the wrist joint).

- general_info: ``hand_anno {hand_pose (16, 4) quaternions w first, world; hand_shape (10);
  hand_tsl (3) world}`` and ``cam_extr`` (4x4 world to camera). The mesh is
  ``mano(q, beta) - J0 + hand_tsl`` in the world, then ``cam_extr``; the result is in the camera
  frame (``camera='world'`` keeps the world). oikit places the image mesh with ``hand_j[0]``
  (the camera-frame wrist), which is this same point.
- packed: ``mano_pose (16, 3)`` camera-frame axis-angle, ``mano_shape``, ``hand_j (21, 3)``;
  ``transl = hand_j[0] - J0``.
- hand_param: ``pose`` (16 x 4 quaternions, or 48 axis-angle), ``shape``, ``tsl`` (the wrist,
  object frame).

Values may be torch tensors: they are read by the allow-list unpickler's torch stand-ins
without torch. Right hands; a folder is read in name order, one frame per file.
"""

from __future__ import annotations

import numpy as np

from ..convert import pose_from_quaternions, split_full_pose
from ..errors import ModelFormatError
from ..formats.dataset_files import read_pickle
from ..formats.torch_pickle import TORCH_GLOBALS
from ..frames import change_frame, rigid_from_matrix
from ._common import as_array, files_in

SUMMARY = "OakInk general_info / packed / hand_param .pkl: quaternions (16, 4) w first, centred on the wrist"
USES = ("camera", "side")
OPTIONS: dict = {}


def read(path, ctx):
    if ctx.camera not in (None, "camera", "world"):
        raise ValueError(f"camera: expected 'camera' (default) or 'world', got {ctx.camera!r}")
    side = ctx.side or "right"
    model = ctx.model(side)
    rows = [_frame(f, ctx.camera == "world") for f in files_in(path, "*.pkl", "OakInk files")]
    kinds = {r[0] for r in rows}
    if len(kinds) != 1:
        raise ModelFormatError(f"{path}: mixes OakInk file kinds {sorted(kinds)}")
    orient = np.stack([r[1] for r in rows])
    betas = np.stack([r[3] for r in rows])
    wrist = np.stack([r[4] for r in rows])
    j0 = model.rest_joints(betas)[:, 0]
    p = ctx.hand(side, path, betas=betas, hand_pose=np.stack([r[2] for r in rows]),
                 global_orient=orient, transl=wrist - j0)
    extr = [r[5] for r in rows]
    if extr[0] is not None:  # general_info: world parameters, then the camera
        r, t = rigid_from_matrix(np.stack(extr))
        p = change_frame(p, model, r, t)
    ctx.note(f"{side} hand: {len(rows)} {kinds.pop()} file(s); manotorch flat_hand_mean=True, "
             "centre_idx=0 (translation is the wrist)")
    return {side: p}


def _frame(f, keep_world: bool):
    d = read_pickle(f, extra=TORCH_GLOBALS, what="OakInk annotation")
    if not isinstance(d, dict):
        raise ModelFormatError(f"{f}: not an OakInk annotation (a {type(d).__name__})")
    if "hand_anno" in d:
        h = d["hand_anno"]
        try:
            q, beta, tsl = h["hand_pose"], h["hand_shape"], h["hand_tsl"]
        except (TypeError, KeyError):
            raise ModelFormatError(f"{f}: hand_anno needs hand_pose, hand_shape, hand_tsl") from None
        orient, pose = pose_from_quaternions(as_array(q, "hand_pose", f).reshape(1, 16, 4))
        extr = None if keep_world else as_array(d.get("cam_extr"), "cam_extr", f, (4, 4))
        return ("general_info", orient[0], pose[0], as_array(beta, "hand_shape", f, (None,)),
                as_array(tsl, "hand_tsl", f).reshape(3), extr)
    if "mano_pose" in d:
        orient, pose = split_full_pose(as_array(d["mano_pose"], "mano_pose", f).reshape(48))
        joints = as_array(d.get("hand_j"), "hand_j", f, (21, 3))
        return ("packed", orient, pose, as_array(d.get("mano_shape"), "mano_shape", f, (None,)),
                joints[0], None)
    if "pose" in d and "tsl" in d:
        x = as_array(d["pose"], "pose", f).reshape(-1)
        if x.size == 64:
            orient, pose = pose_from_quaternions(x.reshape(1, 16, 4))
            orient, pose = orient[0], pose[0]
        elif x.size == 48:
            orient, pose = split_full_pose(x)
        else:
            raise ModelFormatError(f"{f}: pose has {x.size} numbers (expected 64 or 48)")
        return ("hand_param", orient, pose, as_array(d.get("shape"), "shape", f, (None,)),
                as_array(d["tsl"], "tsl", f).reshape(3), None)
    raise ModelFormatError(f"{f}: not an OakInk annotation (no hand_anno, mano_pose or pose)")
