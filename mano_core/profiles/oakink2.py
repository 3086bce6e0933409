"""OakInk2 (``anno_preview/<sequence>.pkl``), as ``oakink2_toolkit/dataset.py`` and
``launch/viz/seg_3d.py`` of oakink/OakInk2 pose it with manotorch
``ManoLayer(rot_mode='quat', center_idx=0, use_pca=False, flat_hand_mean=True)``.

``raw_mano[frame]`` holds ``rh__pose_coeffs (1, 16, 4)`` quaternions (w first), ``rh__tsl
(1, 3)`` and ``rh__betas (1, 10)``, and ``lh__*`` for the left hand; the mesh is
``mano(q, beta) - J0 + tsl`` in the mocap world frame, metres. ``camera=<name>`` moves it into
that camera with the file's per-frame ``cam_extr[name][frame]`` (world to camera). Values are
torch tensors, read by the allow-list unpickler's torch stand-ins without torch. ``frames`` are
the mocap frame ids minus the first. manotorch reads the official MANO_LEFT.pkl (shapedirs not
fixed).
"""

from __future__ import annotations

import numpy as np

from ..convert import pose_from_quaternions
from ..errors import ModelFormatError
from ..formats.dataset_files import read_pickle
from ..formats.torch_pickle import TORCH_GLOBALS
from ..frames import change_frame, rigid_from_matrix
from ._common import as_array

SUMMARY = "OakInk2 anno .pkl: raw_mano[frame] rh__/lh__ pose_coeffs (1, 16, 4) quaternions, tsl, betas"
USES = ("camera",)
OPTIONS: dict = {}
_PREFIX = {"right": "rh__", "left": "lh__"}


def read(path, ctx):
    d = read_pickle(path, extra=TORCH_GLOBALS, what="OakInk2 annotation")
    raw = d.get("raw_mano") if isinstance(d, dict) else None
    if not isinstance(raw, dict) or not raw:
        raise ModelFormatError(f"{path}: no raw_mano (not an OakInk2 annotation file)")
    try:
        fids = sorted(int(k) for k in raw)
    except (TypeError, ValueError):
        raise ModelFormatError(f"{path}: raw_mano frame ids must be integers") from None
    hands = {}
    for side, pre in _PREFIX.items():
        keys = (pre + "pose_coeffs", pre + "tsl", pre + "betas")
        rows = [(f, raw[f]) for f in fids if isinstance(raw[f], dict)
                and all(raw[f].get(k) is not None for k in keys)]
        if not rows:
            continue
        src = f"{path} {side}"
        q = np.stack([as_array(r[keys[0]], keys[0], src).reshape(16, 4) for _, r in rows])
        tsl = np.stack([as_array(r[keys[1]], keys[1], src).reshape(3) for _, r in rows])
        betas = np.stack([as_array(r[keys[2]], keys[2], src).reshape(-1) for _, r in rows])
        orient, pose = pose_from_quaternions(q)
        model = ctx.model(side)
        j0 = model.rest_joints(betas)[:, 0]
        p = ctx.hand(side, src, betas=betas, hand_pose=pose, global_orient=orient,
                     transl=tsl - j0, frames=[f - fids[0] for f, _ in rows])
        if ctx.camera is not None:
            r, t = rigid_from_matrix(_extrinsics(d, str(ctx.camera), [f for f, _ in rows], path))
            p = change_frame(p, model, r, t)
        hands[side] = p
        ctx.note(f"{side} hand: {len(rows)} of {len(fids)} frames; quaternions w first, "
                 "flat_hand_mean=True, centre_idx=0")
    if not hands:
        raise ModelFormatError(f"{path}: no hand has pose_coeffs, tsl and betas")
    ctx.note(f"camera {ctx.camera} frame" if ctx.camera else "world (mocap) frame, as the dataset")
    return hands


def _extrinsics(d, cam: str, fids, path):
    extr = d.get("cam_extr", {})
    if not isinstance(extr, dict) or cam not in extr:
        names = sorted(extr) if isinstance(extr, dict) else []
        raise ValueError(f"camera: {path} has no camera {cam!r} (has {names})")
    per = {int(k): v for k, v in extr[cam].items()}
    missing = [f for f in fids if f not in per]
    if missing:
        raise ModelFormatError(f"{path}: camera {cam} has no extrinsics for frame {missing[0]}")
    return np.stack([as_array(per[f], "cam_extr", path, (4, 4)) for f in fids])
