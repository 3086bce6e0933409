"""Left from right: the mirroring of the MANO supplementary, Sec. 1.

The mirror is ``M = diag(-1, 1, 1)`` (Eq. 1), reflecting x about the sagittal plane.
"""

from __future__ import annotations

import numpy as np

from .model import HandModel
from .naming import NUM_JOINTS, other_side
from .validate import float_array

#: The mirroring transformation of Eq. (1).
M = np.diag([-1.0, 1.0, 1.0])
_MDIAG = np.array([-1.0, 1.0, 1.0])
#: Axis-angle sign pattern: M R(r) M = R(r * (1, -1, -1)), since det M = -1.
_AA_SIGN = np.array([1.0, -1.0, -1.0])


def pose_feature_signs() -> np.ndarray:
    """(3, 135) signs ``m_a m_i m_j`` turning posedirs into the mirrored posedirs.

    Entry ``[a, 9k + 3i + j]``: output coordinate ``a`` is mirrored (``M P_n``) and the input
    block entry ``(i, j)`` is un-mirrored (``R' = M R M``), Eq. (5)-(6).
    """
    block = np.outer(_MDIAG, _MDIAG).ravel()  # (9,) m_i m_j: [[+,-,-],[-,+,+],[-,+,+]]
    per_feature = np.tile(block, NUM_JOINTS - 1)  # (135,)
    return _MDIAG[:, None] * per_feature[None, :]


def mirror_pose(pose: np.ndarray) -> np.ndarray:
    """Mirror axis-angle poses: negate the y and z of every joint.

    pose : (..., 3k) float -> same shape. Works for ``hand_pose (..., 45)``,
    ``global_orient (..., 3)`` and full poses (..., 48).
    """
    p = float_array("pose", pose, dtype=None)
    if p.ndim == 0 or p.shape[-1] % 3:
        raise ValueError(f"pose: last axis must be a multiple of 3, got shape {p.shape}")
    return (p.reshape(p.shape[:-1] + (-1, 3)) * _AA_SIGN.astype(p.dtype)).reshape(p.shape)


def mirror_points(points: np.ndarray) -> np.ndarray:
    """``p' = p M``: negate x. points : (..., 3) -> (..., 3). Also mirrors a translation."""
    p = float_array("points", points, dtype=None)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise ValueError(f"points: last axis must be 3, got shape {p.shape}")
    return p * _MDIAG.astype(p.dtype)


def mirror_faces(faces: np.ndarray) -> np.ndarray:
    """Re-wind triangles (F, 3) -> (F, 3): a reflection turns outward normals inward."""
    return np.asarray(faces)[:, [0, 2, 1]]


def mirror(model: HandModel) -> HandModel:
    """The other hand by the seed's mirroring; applied twice it returns the same arrays.

    - template and joints: ``v' = v M`` (the joint regressor is linear in the vertices);
    - shape blend shapes: ``S'_n = M S_n`` (Eq. 2-3);
    - pose blend shapes: output mirrored and each 3x3 input block un-mirrored (Eq. 5-6);
    - weights, joint regressor and kinematic tree untouched; faces re-wound;
    - pose PCA basis and mean mirrored per joint, so the same coefficients give mirrored poses.
    """
    dt = model.dtype  # sign flips are exact: keep the model's precision
    m = _MDIAG.astype(dt)
    aa = np.tile(_AA_SIGN, NUM_JOINTS - 1).astype(dt)  # (45,)
    return HandModel(
        v_template=model.v_template * m,
        shapedirs=model.shapedirs * m[None, :, None],
        posedirs=model.posedirs * pose_feature_signs().astype(dt)[None],
        J_regressor=model.J_regressor,
        weights=model.weights,
        parents=model.parents,
        faces=mirror_faces(model.faces),
        hands_components=model.hands_components * aa[None, :],
        hands_mean=model.hands_mean * aa,
        side=other_side(model.side),
        tip_vertex_ids=model.tip_vertex_ids,
        name=model.name,
    )
