"""Converters from the ways MANO poses are stored to the canonical form, and back.

Canonical form (see :mod:`mano_core.params`): per joint axis-angle, no mean pose added (smplx
``flat_hand_mean=True``), metres. Every converter is exact in float64 (round trips to about
1e-15); shapes use ``J`` = 16 joints with the wrist first, or 15 without it.

- PCA coefficients: :func:`pose_from_pca` / :func:`pca_from_pose`, either mean convention;
- full 48-D poses: :func:`split_full_pose`;
- rotation matrices ``(..., J, 3, 3)``: :func:`axis_angle_from_matrix`, :func:`pose_from_matrices`;
- quaternions ``(..., J, 4)``, w first or last: :func:`pose_from_quaternions`,
  :func:`quaternions_from_pose`;
- the 6-D rotation representation: :func:`matrix_from_rot6d`, :func:`rot6d_from_matrix`;
- lengths in other units: :func:`to_metres`.
"""

from __future__ import annotations

import warnings

import numpy as np

from .errors import ConventionWarning
from .lbs import rodrigues
from .model import pose_from_pca
from .naming import NUM_JOINTS, NUM_POSE
from .quaternion import quat_from_matrix, quat_to_axis_angle
from .validate import float_array

__all__ = [
    "QUATERNION_ORDERS", "ROT6D_LAYOUTS", "UNITS", "axis_angle_from_matrix",
    "matrix_from_axis_angle", "matrix_from_rot6d", "nearest_rotation", "pca_from_pose", "pose_from_matrices", "pose_from_pca", "pose_from_quaternions",
    "quaternions_from_pose", "rot6d_from_matrix", "split_full_pose", "to_metres",
]

#: Quaternion component orders: scalar first (pytorch3d, manotorch, OakInk, transforms3d) or
#: last (scipy, ROS, Unity, Eigen's coeffs()).
QUATERNION_ORDERS = ("wxyz", "xyzw")
#: 6-D rotations (Zhou et al. 2019): the first two columns of R (the paper's code, manopth's
#: rot6d) or its first two rows (pytorch3d's ``matrix_to_rotation_6d``).
ROT6D_LAYOUTS = ("columns", "rows")
#: Metres per unit.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: How far from orthonormal (max |R R^T - I|) a "rotation" may be before it is called out.
ROTATION_TOLERANCE = 1e-4


def pca_from_pose(hand_pose, components: np.ndarray, mean: np.ndarray | None = None,
                  n: int = NUM_POSE) -> np.ndarray:
    """PCA coefficients whose :func:`pose_from_pca` is closest to ``hand_pose`` (least squares).

    hand_pose : (45,) or (T, 45); components : (45, 45) basis rows; mean : (45,) or None
    (``flat_hand_mean=True``); n : components kept -> (n,) or (T, n). Exact for n = 45.
    """
    p = float_array("hand_pose", hand_pose)
    if p.shape[-1:] != (NUM_POSE,) or p.ndim > 2:
        raise ValueError(f"hand_pose: expected shape (45,) or (T, 45), got {p.shape}")
    if not 1 <= n <= NUM_POSE:
        raise ValueError(f"n: expected 1..45 components, got {n}")
    c = np.asarray(components, dtype=np.float64)[:n]
    d = p - (0.0 if mean is None else np.asarray(mean, dtype=np.float64))
    # d = x @ c  ->  c.T x.T = d.T, least squares
    x = np.linalg.lstsq(c.T, d.T.reshape(NUM_POSE, -1), rcond=None)[0].T
    return x.reshape(p.shape[:-1] + (n,))


def split_full_pose(full) -> tuple[np.ndarray, np.ndarray]:
    """A 48-D pose (wrist first) as ``global_orient (..., 3)`` and ``hand_pose (..., 45)``."""
    f = float_array("pose", full)
    if f.ndim == 0 or f.shape[-1] != 3 * NUM_JOINTS:
        raise ValueError(f"pose: expected 48 numbers per frame, got shape {f.shape}")
    return f[..., :3].copy(), f[..., 3:].copy()


def axis_angle_from_matrix(r) -> np.ndarray:
    """Axis-angle (angle in [0, pi]) of rotation matrices: (..., 3, 3) -> (..., 3).

    Matrices that are not rotations (``|R R^T - I| > 1e-4`` or a reflection) give a
    :class:`ConventionWarning` and are replaced by the nearest rotation first.
    """
    r = float_array("rotation matrices", r)
    if r.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices: expected shape (..., 3, 3), got {r.shape}")
    r = nearest_rotation(r)
    return quat_to_axis_angle(quat_from_matrix(r))


def nearest_rotation(r: np.ndarray) -> np.ndarray:
    """``r`` (..., 3, 3) unchanged if every matrix is a rotation, else projected onto SO(3) (SVD)
    with a :class:`ConventionWarning` saying how far off they were."""
    eye = np.eye(3)
    err = np.abs(r @ np.swapaxes(r, -1, -2) - eye).max(axis=(-2, -1))
    det = np.linalg.det(r)
    bad = (err > ROTATION_TOLERANCE) | (det <= 0)
    if not bad.any():
        return r
    warnings.warn(f"{int(bad.sum())} of {bad.size} rotation matrices are not rotations "
                  f"(max |R R^T - I| = {float(err.max()):.3g}, min det = {float(det.min()):.3g}); "
                  "using the nearest rotations", ConventionWarning, stacklevel=3)
    u, _, vt = np.linalg.svd(r)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return np.where(bad[..., None, None], u @ vt, r)


def pose_from_matrices(r) -> tuple[np.ndarray | None, np.ndarray]:
    """``(global_orient (T, 3) or None, hand_pose (T, 45))`` from rotation matrices
    ``(T, 16, 3, 3)`` (wrist first) or ``(T, 15, 3, 3)`` (no wrist: global_orient None)."""
    r = float_array("rotation matrices", r)
    if r.ndim != 4 or r.shape[1] not in (NUM_JOINTS, NUM_JOINTS - 1) or r.shape[2:] != (3, 3):
        raise ValueError(f"rotation matrices: expected shape (T, 16, 3, 3) or (T, 15, 3, 3), "
                         f"got {r.shape}")
    aa = axis_angle_from_matrix(r)
    if r.shape[1] == NUM_JOINTS:
        return aa[:, 0].copy(), aa[:, 1:].reshape(len(r), NUM_POSE)
    return None, aa.reshape(len(r), NUM_POSE)


def _quat_wxyz(q, order: str) -> np.ndarray:
    if order not in QUATERNION_ORDERS:
        raise ValueError(f"order: expected one of {QUATERNION_ORDERS}, got {order!r}")
    q = float_array("quaternions", q)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise ValueError(f"quaternions: expected shape (..., 4), got {q.shape}")
    norm = np.linalg.norm(q, axis=-1)
    if np.any(norm < 1e-8):
        raise ValueError("quaternions: some have zero length")
    if np.abs(norm - 1).max() > 1e-3:
        warnings.warn(f"quaternions are not unit length (norms {float(norm.min()):.4g}.."
                      f"{float(norm.max()):.4g}); normalizing them", ConventionWarning, stacklevel=3)
    return q if order == "wxyz" else q[..., [3, 0, 1, 2]]


def pose_from_quaternions(q, order: str = "wxyz") -> tuple[np.ndarray | None, np.ndarray]:
    """``(global_orient (T, 3) or None, hand_pose (T, 45))`` from quaternions ``(T, 16, 4)``
    (wrist first) or ``(T, 15, 4)``; ``order`` 'wxyz' (scalar first) or 'xyzw' (scalar last).
    Either sign of a quaternion gives the same rotation; non-unit ones are normalized."""
    q = _quat_wxyz(q, order)
    if q.ndim != 3 or q.shape[1] not in (NUM_JOINTS, NUM_JOINTS - 1):
        raise ValueError(f"quaternions: expected shape (T, 16, 4) or (T, 15, 4), got {q.shape}")
    aa = quat_to_axis_angle(q)
    if q.shape[1] == NUM_JOINTS:
        return aa[:, 0].copy(), aa[:, 1:].reshape(len(q), NUM_POSE)
    return None, aa.reshape(len(q), NUM_POSE)


def quaternions_from_pose(pose, order: str = "wxyz") -> np.ndarray:
    """Unit quaternions (w >= 0) of axis-angle poses: (..., 3k) -> (..., k, 4) in ``order``."""
    if order not in QUATERNION_ORDERS:
        raise ValueError(f"order: expected one of {QUATERNION_ORDERS}, got {order!r}")
    p = float_array("pose", pose)
    if p.ndim == 0 or p.shape[-1] % 3:
        raise ValueError(f"pose: last axis must be a multiple of 3, got shape {p.shape}")
    aa = p.reshape(p.shape[:-1] + (-1, 3))
    angle = np.linalg.norm(aa, axis=-1, keepdims=True)
    small = angle < 1e-12
    scale = np.where(small, 0.5, np.sin(0.5 * angle) / np.where(small, 1.0, angle))
    q = np.concatenate([np.cos(0.5 * angle), aa * scale], axis=-1)
    q = np.where(q[..., :1] < 0, -q, q)
    return q if order == "wxyz" else q[..., [1, 2, 3, 0]]


def _check_layout(layout: str) -> None:
    if layout not in ROT6D_LAYOUTS:
        raise ValueError(f"layout: expected one of {ROT6D_LAYOUTS}, got {layout!r}")


def matrix_from_rot6d(x, layout: str = "columns") -> np.ndarray:
    """Rotation matrices (..., 3, 3) from 6-D rotations (..., 6) by Gram-Schmidt.

    layout : 'columns' (the 6 numbers are R's first two columns, a1 then a2: Zhou et al.'s code,
    manopth) or 'rows' (R's first two rows: pytorch3d).
    """
    _check_layout(layout)
    x = float_array("rot6d", x)
    if x.ndim == 0 or x.shape[-1] != 6:
        raise ValueError(f"rot6d: expected shape (..., 6), got {x.shape}")
    a1, a2 = x[..., :3], x[..., 3:]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    b1 = a1 / n1
    a2 = a2 - (b1 * a2).sum(-1, keepdims=True) * b1
    n2 = np.linalg.norm(a2, axis=-1, keepdims=True)
    if np.any(n1 < 1e-12) or np.any(n2 < 1e-12):
        raise ValueError("rot6d: degenerate (zero or parallel) vectors")
    b2 = a2 / n2
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1 if layout == "columns" else -2)


def rot6d_from_matrix(r, layout: str = "columns") -> np.ndarray:
    """6-D rotations (..., 6) of rotation matrices (..., 3, 3), in ``layout`` (see
    :func:`matrix_from_rot6d`)."""
    _check_layout(layout)
    r = float_array("rotation matrices", r)
    if r.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices: expected shape (..., 3, 3), got {r.shape}")
    if layout == "columns":
        return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)
    return r[..., :2, :].reshape(r.shape[:-2] + (6,))


def to_metres(x, unit: str) -> np.ndarray:
    """Lengths in ``unit`` ('m', 'cm' or 'mm') as metres (manopth's output is millimetres)."""
    if unit not in UNITS:
        raise ValueError(f"unit: expected one of {sorted(UNITS)}, got {unit!r}")
    return float_array("lengths", x) * UNITS[unit]


def matrix_from_axis_angle(aa) -> np.ndarray:
    """Rotation matrices of axis-angle vectors: (..., 3) -> (..., 3, 3) (Rodrigues)."""
    return rodrigues(float_array("axis-angle", aa))
