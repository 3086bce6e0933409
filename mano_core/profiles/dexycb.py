"""DexYCB (``labels_XXXXXX.npz`` per camera and frame), as dex-ycb-toolkit poses it
(``examples/visualize_pose.py``, ``layers/mano_layer.py``).

``pose_m`` (1, 51): ``[0:3]`` global axis-angle, ``[3:48]`` 45 PCA coefficients, ``[48:51]``
translation, for manopth ``ManoLayer(flat_hand_mean=False, ncomps=45, use_pca=True)``: the pose is
``coeffs @ hands_components + hands_mean``; the translation is added in metres (manopth's
millimetre output is divided by 1000). An all-zero ``pose_m`` means no annotation: left out.
Camera frame (OpenCV), metres. The side is ``meta.yml``'s ``mano_sides`` and the betas the
subject's ``calibration/mano_<calib>/mano.yml`` (found from the sequence folder), or give
``side=`` / ``betas=``. DexYCB used the official ``MANO_LEFT.pkl`` (shapedirs not fixed).
"""

from __future__ import annotations

import numpy as np

from ..checks import warn_if_axis_angle
from ..errors import ModelFormatError
from ..formats.arrays import read_file_bytes, read_npz
from ..model import pose_from_pca
from ._common import as_array, files_in, read_yaml

SUMMARY = "DexYCB labels_*.npz: pose_m (1, 51) = 3 + 45 PCA + 3 transl, mean added; betas in mano.yml"
USES = ("side", "betas")
OPTIONS: dict = {}


def read(path, ctx):
    files = files_in(path, "labels_*.npz", "DexYCB label files")
    side, betas = _side_and_betas(files[0], ctx)
    frames, poses = [], []
    for i, f in enumerate(files):
        arrays = read_npz(read_file_bytes(f, what="DexYCB label file"), ["pose_m"], source=str(f))
        if "pose_m" not in arrays:
            raise ModelFormatError(f"{f}: no pose_m (not a DexYCB label file)")
        pm = as_array(arrays["pose_m"], "pose_m", f, (1, 51))[0]
        if np.all(pm == 0):
            continue
        frames.append(i)
        poses.append(pm)
    if not poses:
        raise ModelFormatError(f"{path}: no frame has a hand annotation (pose_m all zero)")
    pm = np.stack(poses)
    model = ctx.model(side)
    warn_if_axis_angle(pm[:, 3:48], str(path))
    hand_pose = pose_from_pca(pm[:, 3:48], model.hands_components, model.hands_mean)
    ctx.note(f"{side} hand: {len(pm)} of {len(files)} frames annotated; 45 PCA coefficients "
             "with hands_mean (manopth flat_hand_mean=False)")
    return {side: ctx.hand(side, path, betas=betas, hand_pose=hand_pose,
                           global_orient=pm[:, :3], transl=pm[:, 48:51], frames=frames)}


def _side_and_betas(first, ctx):
    side, betas = ctx.side, ctx.betas
    if side is None or betas is None:
        meta_file = first.parent.parent / "meta.yml"  # <seq>/<camera serial>/labels_*.npz
        if not meta_file.is_file():
            raise ModelFormatError(
                f"{first}: DexYCB keeps the side in the sequence's meta.yml and the betas in "
                f"calibration/mano_<subject>/mano.yml; {meta_file} not found: give side= and "
                "betas= (the mano.yml)")
        meta = read_yaml(meta_file, "DexYCB meta.yml")
        try:
            side = side or str(meta["mano_sides"][0])
            calib = str(meta["mano_calib"][0])
        except (TypeError, KeyError, IndexError):
            raise ModelFormatError(f"{meta_file}: no mano_sides / mano_calib") from None
        if betas is None:
            calib_file = meta_file.parents[2] / "calibration" / f"mano_{calib}" / "mano.yml"
            if not calib_file.is_file():
                raise ModelFormatError(f"{first}: betas file {calib_file} not found; give betas=")
            from ._common import read_betas
            betas = read_betas(calib_file)
            ctx.note(f"betas from {calib_file}")
        ctx.note(f"side {side} from {meta_file}")
    return side, betas
