"""FreiHAND (``training_mano.json`` / ``evaluation_mano.json``), as ``utils/model.py`` of
lmb-freiburg/freihand poses it.

Each sample is ``[[61 numbers]]``: ``[0:48]`` pose (3 global + 45 articulation axis-angle, used
with ``use_mean_pose=True``, i.e. ``flat_hand_mean=False``: ``hands_mean`` is added),
``[48:58]`` betas, ``[58:60]`` the root keypoint's image position ``uv`` and ``[60]`` a scale,
which are *not* a translation: the root (keypoint 9, MANO joint 4 regressed from the posed
mesh) is placed at ``[(uv - pp), f] / scale`` with ``f`` and ``pp`` from the sample's camera
(``training_K.json``, found beside the file, or ``camera=``). Camera frame (OpenCV), metres;
right hands only. Samples are separate images, not a motion.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import ModelFormatError
from ._common import as_array, read_json

SUMMARY = "FreiHAND *_mano.json (+ *_K.json): 48 pose + 10 betas + uv root + scale, mean pose added"
USES = ("camera",)
OPTIONS: dict = {}
ROOT_JOINT = 4  # FreiHAND keypoint 9, the middle finger's MCP


def read(path, ctx):
    if path.is_dir():
        path = path / "training_mano.json"
    theta = as_array(read_json(path), "mano", path)
    theta = theta.reshape(len(theta), -1) if theta.ndim >= 2 else theta[None]
    if theta.shape[1] != 61:
        raise ModelFormatError(f"{path}: expected 61 numbers per sample, got {theta.shape[1]}")
    k = _intrinsics(path, ctx, len(theta))
    poses, betas, uv, scale = theta[:, :48], theta[:, 48:58], theta[:, 58:60], theta[:, 60]
    if np.any(scale <= 0):
        raise ModelFormatError(f"{path}: non-positive scale")
    focal = 0.5 * (k[:, 0, 0] + k[:, 1, 1])
    root = np.concatenate([uv - k[:, :2, 2], focal[:, None]], axis=1) / scale[:, None]
    model = ctx.model("right")
    hand_pose = poses[:, 3:] + model.hands_mean
    verts = model.forward(betas, hand_pose, poses[:, :3]).vertices
    placed = np.einsum("v,tvc->tc", model.J_regressor[ROOT_JOINT], verts)
    ctx.note(f"{len(theta)} samples; hands_mean added (use_mean_pose=True); root keypoint "
             "placed from uv, scale and the camera")
    return {"right": ctx.hand("right", path, betas=betas, hand_pose=hand_pose,
                              global_orient=poses[:, :3], transl=root - placed)}


def _intrinsics(path, ctx, n: int) -> np.ndarray:
    cam = ctx.camera
    if cam is None:
        cam = path.with_name(path.name.replace("_mano.json", "_K.json"))
        if cam == path or not cam.is_file():
            raise ModelFormatError(f"{path}: FreiHAND places the hand with the camera "
                                   f"intrinsics; {cam.name} not found (give camera=)")
    src = cam
    if isinstance(cam, (str, os.PathLike)):
        cam = read_json(Path(cam))
    k = as_array(cam, "K", src)
    k = np.broadcast_to(k, (n, 3, 3)) if k.shape == (3, 3) else k
    if k.shape != (n, 3, 3):
        raise ModelFormatError(f"{src}: expected {n} 3x3 camera matrices, got shape {k.shape}")
    return k
