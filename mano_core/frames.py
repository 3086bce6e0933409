"""Rigid frame changes of MANO parameters: the posed mesh moves, the hand does not change.

MANO rotates the hand about its wrist joint ``J0(betas)``, not about the origin, and adds
``transl`` last: ``v = R0 (u - J0) + J0 + transl`` with ``u`` the mesh posed without the global
rotation. A rigid change ``v' = R v + t`` is therefore
``global_orient' = R R0`` and ``transl' = R (J0 + transl) + t - J0``; forgetting ``J0`` shifts the
hand by ``(R - I) J0`` (about 0.1 m for MANO, whose wrist is 0.1 m from the origin).
"""

from __future__ import annotations

import numpy as np

from .convert import axis_angle_from_matrix, matrix_from_axis_angle
from .model import HandModel
from .params import HandParams
from .validate import float_array

__all__ = ["OPENGL_TO_OPENCV", "change_frame", "rigid_from_matrix"]

#: OpenGL camera (x right, y up, looking along -z) to OpenCV camera (x right, y down, +z):
#: a rotation by pi about x.
OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


def rigid_from_matrix(m) -> tuple[np.ndarray, np.ndarray]:
    """``(R (..., 3, 3), t (..., 3))`` of homogeneous transforms (..., 4, 4) or (..., 3, 4)."""
    m = float_array("transform", m)
    if m.ndim < 2 or m.shape[-2] not in (3, 4) or m.shape[-1] != 4:
        raise ValueError(f"transform: expected shape (..., 4, 4) or (..., 3, 4), got {m.shape}")
    return m[..., :3, :3].copy(), m[..., :3, 3].copy()


def change_frame(params: HandParams, model: HandModel, rotation, translation=None,
                 scale: float = 1.0) -> HandParams:
    """Parameters of the same hand seen in another frame: its posed mesh becomes ``R v + scale t``.

    params : the hand; model : the model they are meant for (its ``J0(betas)`` is the centre
    MANO rotates about; a ``params.v_template`` replaces the model's template, as in forward).
    rotation : (3, 3) or (T, 3, 3) rotation R (a reflection is refused: it would turn the hand
    into the other one; use ``params.mirrored()``). translation : (3,) or (T, 3) t, or None.
    scale : metres per unit of ``t`` (0.001 for millimetres): in that unit the new mesh is
    ``R v_u + t`` (``v_u`` the original mesh in the same unit), i.e. ``scale (R v_u + t)``
    metres. The hand keeps its size; the result is exact to float64 round-off.
    """
    t_frames = params.num_frames
    r = float_array("rotation", rotation)
    if r.shape not in ((3, 3), (t_frames, 3, 3)):
        raise ValueError(f"rotation: expected shape (3, 3) or ({t_frames}, 3, 3), got {r.shape}")
    err = np.abs(r @ np.swapaxes(r, -1, -2) - np.eye(3)).max()
    if err > 1e-6 or np.any(np.linalg.det(r) <= 0):
        raise ValueError("rotation: not a rotation matrix (orthonormal with det +1); "
                         "a reflection would turn the hand into the other hand")
    t = np.zeros(3) if translation is None else float_array("translation", translation)
    if t.shape not in ((3,), (t_frames, 3)):
        raise ValueError(f"translation: expected shape (3,) or ({t_frames}, 3), got {t.shape}")
    scale = float(float_array("scale", scale, ()))
    if not scale > 0:
        raise ValueError(f"scale: must be positive, got {scale}")
    j0 = params.model_for(model).rest_joints(params.betas)[..., 0, :]  # (3,) or (T, 3)
    r_orient = r @ matrix_from_axis_angle(params.global_orient)  # (T, 3, 3)
    centre = j0 + params.transl  # where the wrist is: (T, 3)
    moved = np.einsum("...ij,...j->...i", r, centre) + scale * t
    return params.replace(global_orient=axis_angle_from_matrix(r_orient), transl=moved - j0)
