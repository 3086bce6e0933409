"""InterHand2.6M (``InterHand2.6M_{split}_MANO_NeuralAnnot.json``), as ``tool/MANO_render`` and
``tool/MANO_world_to_camera`` of facebookresearch/InterHand2.6M pose it.

``[capture][frame]['right'|'left']`` is ``{pose (48), shape (10), trans (3)}`` or None, for
``smplx.create('mano', use_pca=False)``, i.e. smplx's default ``flat_hand_mean=False``: the
mean pose is added. World frame, metres. ``camera=`` the split's ``*_camera.json`` with
``camera_id=`` gives the camera frame (``campos`` in millimetres, ``camrot``; world to camera
``R (v - campos)``) by the exact frame change with the wrist correction. ``sequence=`` picks the
capture when the file holds several. Frames are sorted by number; a hand that is None in a frame
is left out there. The left hand used MANO_LEFT with the shapedirs fix
(``shapedirs[:, 0, :] *= -1``), i.e. the mirror of the right model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ModelFormatError
from ..frames import change_frame
from ._common import as_array, read_json

SUMMARY = "InterHand2.6M MANO_NeuralAnnot.json: [capture][frame][hand] pose 48, shape, trans; mean added; world"
USES = ("camera", "camera_id", "sequence")
OPTIONS: dict = {}


def read(path, ctx):
    data = read_json(path)
    if not isinstance(data, dict) or not data:
        raise ModelFormatError(f"{path}: expected {{capture: {{frame: {{hand: ...}}}}}}")
    capture = ctx.sequence
    if capture is None:
        if len(data) != 1:
            raise ValueError(f"{path} holds {len(data)} captures; pick one with sequence= "
                             f"(e.g. {sorted(data)[:5]})")
        capture = next(iter(data))
    if capture not in data or not isinstance(data[capture], dict):
        raise ModelFormatError(f"{path}: no capture {capture!r}")
    frames = data[capture]
    try:
        ids = sorted(frames, key=int)
    except ValueError:
        raise ModelFormatError(f"{path}: frame ids must be numbers") from None
    hands = {}
    for side in ("right", "left"):
        rows = [(i, frames[f][side]) for i, f in enumerate(ids)
                if isinstance(frames[f], dict) and frames[f].get(side) is not None]
        if not rows:
            continue
        src = f"{path} [{capture}] {side}"
        pose = np.stack([as_array(r["pose"], "pose", src, (48,)) for _, r in rows])
        shape = np.stack([as_array(r["shape"], "shape", src, (None,)) for _, r in rows])
        trans = np.stack([as_array(r["trans"], "trans", src, (3,)) for _, r in rows])
        model = ctx.model(side)
        p = ctx.hand(side, src, betas=shape, hand_pose=pose[:, 3:] + model.hands_mean,
                     global_orient=pose[:, :3], transl=trans, frames=[i for i, _ in rows])
        if ctx.camera is not None:
            r, t = _world_to_camera(Path(ctx.camera), capture, ctx.camera_id)
            p = change_frame(p, model, r, t, scale=0.001)
        hands[side] = p
        ctx.note(f"{side} hand: {len(rows)} of {len(ids)} frames; hands_mean added "
                 "(smplx flat_hand_mean=False)")
    if not hands:
        raise ModelFormatError(f"{path}: capture {capture} has no MANO parameters")
    ctx.note(f"camera {ctx.camera_id} frame (extrinsics in mm)" if ctx.camera is not None
             else "world frame, as the dataset")
    return hands


def _world_to_camera(path: Path, capture: str, cam: str | None):
    if cam is None:
        raise ValueError("camera_id: needed with camera= (e.g. '400262')")
    data = read_json(path, "camera file")
    try:
        c = data[capture]
        campos = as_array(c["campos"][cam], "campos", path, (3,))
        camrot = as_array(c["camrot"][cam], "camrot", path, (3, 3))
    except (KeyError, TypeError):
        raise ModelFormatError(f"{path}: no camera {cam} for capture {capture}") from None
    return camrot, -camrot @ campos
