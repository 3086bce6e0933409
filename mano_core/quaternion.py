"""Unit quaternions ``(w, x, y, z)`` (scalar first), in one place for the core, the rig and the
synthetic-hand generator. Shapes: ``(..., 4)`` quaternions, ``(..., 3)`` axis-angle vectors,
``(..., 3, 3)`` rotation matrices.

A rotation matrix is a quadratic form of its unit quaternion: ``(R - I)[i, j] = q^T C_ij q``
with the constant coefficients :data:`R_MINUS_I` (``(4, 4, 3, 3)``); the fast forward engine
and the Blender drivers both rely on this.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "R_MINUS_I",
    "axis_angle_to_quat",
    "quat_to_axis_angle",
    "quat_minus_identity",
    "quat_to_matrix",
    "quat_from_matrix",
    "quat_multiply",
]


def _r_minus_i() -> np.ndarray:
    """(4, 4, 3, 3) coefficients: ``(R - I)[i, j] = sum_ab q_a q_b C[a, b, i, j]``, symmetric in
    (a, b): ``[0,0] = -2(y²+z²)``, ``[0,1] = 2(xy - wz)``, ``[0,2] = 2(xz + wy)``, ..."""
    w, x, y, z = range(4)
    terms = {  # (i, j): [(a, b, coefficient of q_a q_b)]
        (0, 0): [(y, y, -2), (z, z, -2)],
        (0, 1): [(x, y, 2), (w, z, -2)],
        (0, 2): [(x, z, 2), (w, y, 2)],
        (1, 0): [(x, y, 2), (w, z, 2)],
        (1, 1): [(x, x, -2), (z, z, -2)],
        (1, 2): [(y, z, 2), (w, x, -2)],
        (2, 0): [(x, z, 2), (w, y, -2)],
        (2, 1): [(y, z, 2), (w, x, 2)],
        (2, 2): [(x, x, -2), (y, y, -2)],
    }
    c = np.zeros((4, 4, 3, 3))
    for (i, j), quadratic in terms.items():
        for a, b, k in quadratic:
            if a == b:
                c[a, a, i, j] += k
            else:  # split cross terms over (a, b) and (b, a)
                c[a, b, i, j] += k / 2
                c[b, a, i, j] += k / 2
    c.setflags(write=False)
    return c


#: ``(R - I)[i, j] = q^T R_MINUS_I[:, :, i, j] q`` for a unit quaternion q: (4, 4, 3, 3).
R_MINUS_I = _r_minus_i()


def axis_angle_to_quat(aa: np.ndarray) -> np.ndarray:
    """Unit quaternions of axis-angle vectors: (..., 3) -> (..., 4), ``w >= 0`` for angles <= pi."""
    aa = np.asarray(aa, dtype=float)
    angle = np.linalg.norm(aa, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(t/2)/t, with its limit 1/2 at t = 0
    scale = np.where(angle < 1e-12, 0.5, np.sin(half) / np.where(angle < 1e-12, 1.0, angle))
    return np.concatenate([np.cos(half), aa * scale], axis=-1)


def quat_to_axis_angle(q: np.ndarray) -> np.ndarray:
    """Axis-angle vectors (angle in [0, pi]) of quaternions (normalized here): (..., 4) -> (..., 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    return v * np.where(s < 1e-12, 2.0, angle / np.where(s < 1e-12, 1.0, s))


def quat_minus_identity(q: np.ndarray) -> np.ndarray:
    """``R - I`` of unit quaternions, the quadratics of :data:`R_MINUS_I`: (..., 4) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return 2.0 * np.stack([
        np.stack([-(y * y + z * z), x * y - w * z, x * z + w * y], -1),
        np.stack([x * y + w * z, -(x * x + z * z), y * z - w * x], -1),
        np.stack([x * z - w * y, y * z + w * x, -(x * x + y * y)], -1),
    ], -2)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions (normalized here): (..., 4) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.eye(3) + quat_minus_identity(q)


def quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation matrices (..., 3, 3) -> (..., 4), either sign.

    Uses the largest of the four diagonal combinations, so it is accurate at every angle.
    """
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    cand = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22,
                     1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    big = np.argmax(cand, -1)
    s = 0.5 * np.sqrt(np.maximum(np.take_along_axis(cand, big[..., None], -1)[..., 0], 1e-30))
    f = 0.25 / s
    d21 = r[..., 2, 1] - r[..., 1, 2]
    d02 = r[..., 0, 2] - r[..., 2, 0]
    d10 = r[..., 1, 0] - r[..., 0, 1]
    s01 = r[..., 0, 1] + r[..., 1, 0]
    s02 = r[..., 0, 2] + r[..., 2, 0]
    s12 = r[..., 1, 2] + r[..., 2, 1]
    q = np.stack([
        np.select([big == 0, big == 1, big == 2], [s, d21 * f, d02 * f], d10 * f),
        np.select([big == 0, big == 1, big == 2], [d21 * f, s, s01 * f], s02 * f),
        np.select([big == 0, big == 1, big == 2], [d02 * f, s01 * f, s], s12 * f),
        np.select([big == 0, big == 1, big == 2], [d10 * f, s02 * f, s12 * f], s),
    ], -1)
    return q


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a b`` of quaternions: (..., 4), (..., 4) -> (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], -1)
