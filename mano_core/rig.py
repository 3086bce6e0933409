"""Rig math for skeletons that reproduce MANO exactly (numpy only; used by the Blender add-on).

Shapes as in :mod:`mano_core.lbs` (V vertices, J = 16 joints, P = 135 pose features).

A bone k has its head at joint ``J_k``, its rest orientation ``B_k`` (3x3, armature space,
columns = the bone's x, y, z axes, y pointing head -> tail) and a local pose quaternion
``Q_k``. MANO's relative rotation is then ``R_k = B_k Q_k B_k^T``, so

* ``R_k - I = B_k (Q_k - I) B_k^T``: the pose blend shapes can be rebased into bone frames,
  ``P'[c, d] = sum_ab B[a, c] B[b, d] P[a, b]`` per joint block, and each corrective then
  depends only on its own bone's quaternion (:func:`rebase_posedirs`);
* the wrist's pose location ``B_0^T transl`` carries MANO's translation.

Bone frames follow Blender's bone convention (``vec_roll_to_mat3``): the frame of a bone is the
minimal rotation taking +y to the bone direction, then a rotation by ``roll`` about it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lbs import rodrigues
from .mirror import M as MIRROR
from .naming import JOINT_NAMES
from .quaternion import axis_angle_to_quat, quat_to_axis_angle

__all__ = [
    "BoneFrames",
    "MIRROR",
    "vec_roll_to_mat3",
    "mat3_to_roll",
    "bone_frames",
    "mirror_frames",
    "rebase_posedirs",
    "QUAT_MINUS_I_EXPRESSIONS",
    "pose_to_bone_quats",
    "bone_quats_to_pose",
    "transl_to_wrist_location",
    "wrist_location_to_transl",
]

_WRIST, _INDEX1, _MIDDLE1, _PINKY1 = 0, 1, 4, 7
#: Joint whose bone points at each fingertip vertex, in tip order (thumb, index, middle, ring, pinky).
_TIP_JOINTS = (
    JOINT_NAMES.index("thumb3"), JOINT_NAMES.index("index3"), JOINT_NAMES.index("middle3"),
    JOINT_NAMES.index("ring3"), JOINT_NAMES.index("pinky3"),
)


@dataclass(frozen=True)
class BoneFrames:
    """Rest frames of the 16 bones, armature space (= MANO model coordinates, metres).

    heads : (16, 3) float, = the rest joints J
    tails : (16, 3) float, ``heads + lengths * rest[:, :, 1]``
    rolls : (16,) float, radians, Blender's bone roll
    rest : (16, 3, 3) float, orientation B_k (columns: bone x, y, z axes)
    lengths : (16,) float, bone lengths
    """

    heads: np.ndarray
    tails: np.ndarray
    rolls: np.ndarray
    rest: np.ndarray
    lengths: np.ndarray

    def moved_to(self, joints: np.ndarray) -> "BoneFrames":
        """The same orientations and lengths with heads at ``joints`` (16, 3)."""
        j = np.asarray(joints, dtype=float)
        return BoneFrames(j.copy(), j + self.lengths[:, None] * self.rest[:, :, 1],
                          self.rolls, self.rest, self.lengths)


# ---------------------------------------------------------------------- Blender's bone frame
def vec_roll_to_mat3(direction: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Bone orientation from a direction and a roll, as Blender computes it.

    direction : (N, 3) float (normalized here), roll : (N,) float radians -> (N, 3, 3).
    Column 1 of the result is the unit direction.
    """
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    theta = 1.0 + y
    theta_alt = x * x + z * z
    # near -y Blender switches to a series expansion, then to a fixed flip (same thresholds)
    theta = np.where(theta <= 6.1e-3, theta_alt * 0.5 + theta_alt * theta_alt * 0.125, theta)
    flip = (1.0 + y <= 6.1e-3) & (theta_alt <= 2.5e-4 ** 2)
    theta = np.where(flip, 1.0, theta)
    b = np.empty((len(d), 3, 3))
    b[:, :, 0] = np.stack([1 - x * x / theta, -x, -x * z / theta], -1)
    b[:, :, 1] = d
    b[:, :, 2] = np.stack([-x * z / theta, -z, 1 - z * z / theta], -1)
    b[flip] = np.diag([-1.0, -1.0, 1.0])
    return rodrigues(d * np.asarray(roll, dtype=float)[:, None]) @ b  # roll about the bone


def mat3_to_roll(rest: np.ndarray) -> np.ndarray:
    """Roll of bone orientations (inverse of :func:`vec_roll_to_mat3`).

    rest : (N, 3, 3) rotation matrices -> (N,) radians, the twist about column 1.
    """
    rest = np.asarray(rest, dtype=float)
    base = vec_roll_to_mat3(rest[:, :, 1], np.zeros(len(rest)))
    t = np.swapaxes(base, 1, 2) @ rest  # a rotation about +y by the roll
    return np.arctan2(t[:, 0, 2], t[:, 0, 0])


# ---------------------------------------------------------------------- frames of a MANO skeleton
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def bone_frames(
    joints: np.ndarray,
    parents: np.ndarray,
    side: str,
    tip_points: np.ndarray | None = None,
) -> BoneFrames:
    """Bone rest frames for a MANO skeleton.

    joints : (16, 3) rest joints; parents : (16,) int; side : 'right' | 'left';
    tip_points : (5, 3) fingertip positions (thumb, index, middle, ring, pinky) or None.

    Each bone points at its (only) child joint; the wrist at middle1; a last finger bone at its
    fingertip, or along its parent bone without tips. The bone's z axis is the back-of-hand
    normal made orthogonal to the bone, so fingers flex about their x axes. The construction
    commutes with mirroring: frames of the mirrored joints are ``M B M`` and rolls negate.
    """
    j = np.asarray(joints, dtype=float)
    parents = np.asarray(parents)
    n = len(j)
    children = {k: [c for c in range(n) if parents[c] == k] for k in range(n)}
    target = np.empty_like(j)
    for k in range(n):
        if k == _WRIST:
            target[k] = j[_MIDDLE1]
        elif len(children[k]) == 1:
            target[k] = j[children[k][0]]
        else:
            target[k] = j[k] + (j[k] - j[parents[k]])
    if tip_points is not None:
        tips = np.asarray(tip_points, dtype=float)
        for t, k in enumerate(_TIP_JOINTS):
            target[k] = tips[t]
    vec = target - j
    lengths = np.linalg.norm(vec, axis=1)
    if np.any(lengths < 1e-9):
        raise ValueError(f"bone of joint {JOINT_NAMES[int(np.argmin(lengths))]} has zero length")
    y_axis = vec / lengths[:, None]
    # palm normal: cross(index1 - wrist, pinky1 - wrist) points out of the palm of a right hand
    palm = np.cross(j[_INDEX1] - j[_WRIST], j[_PINKY1] - j[_WRIST])
    back = _unit(-palm if side == "right" else palm)
    z_axis = back[None, :] - (y_axis @ back)[:, None] * y_axis
    znorm = np.linalg.norm(z_axis, axis=1)
    rest = vec_roll_to_mat3(y_axis, np.zeros(n))  # fallback for a bone along the normal
    ok = znorm > 1e-6
    z_axis = z_axis[ok] / znorm[ok, None]
    rest[ok] = np.stack([np.cross(y_axis[ok], z_axis), y_axis[ok], z_axis], axis=-1)
    rolls = mat3_to_roll(rest)
    return BoneFrames(j.copy(), j + vec, rolls, rest, lengths)


def mirror_frames(rest: np.ndarray) -> np.ndarray:
    """Mirrored bone orientations ``M B M``: (..., 3, 3) -> (..., 3, 3)."""
    return MIRROR @ np.asarray(rest) @ MIRROR


# ---------------------------------------------------------------------- pose correctives
def rebase_posedirs(posedirs: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Pose blend shapes multiplying ``(Q_k - I)`` instead of ``(R_k - I)``.

    posedirs : (V, 3, 135), rest : (16, 3, 3) bone orientations (joint 0's is unused)
    -> (V, 3, 135) with ``P'[c, d] = sum_ab B[a, c] B[b, d] P[a, b]`` for each joint block.
    """
    p = np.asarray(posedirs)
    v = p.shape[0]
    blocks = p.reshape(v, 3, 15, 3, 3)  # (vertex, coord, joint-1, a, b)
    b = np.asarray(rest, dtype=p.dtype)[1:]  # (15, 3, 3)
    out = np.einsum("vokab,kac,kbd->vokcd", blocks, b, b, optimize=True)
    return out.reshape(v, 3, 135)


#: ``(Q - I)[i, j]`` of a unit quaternion (w, x, y, z), row-major, as Blender simple
#: expressions (products only, no ``**``), each with the variables it reads; the same
#: quadratics as :func:`mano_core.quaternion.quat_minus_identity`.
QUAT_MINUS_I_EXPRESSIONS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("-2*(y*y+z*z)", ("y", "z")),
    ("2*(x*y-w*z)", ("w", "x", "y", "z")),
    ("2*(x*z+w*y)", ("w", "x", "y", "z")),
    ("2*(x*y+w*z)", ("w", "x", "y", "z")),
    ("-2*(x*x+z*z)", ("x", "z")),
    ("2*(y*z-w*x)", ("w", "x", "y", "z")),
    ("2*(x*z-w*y)", ("w", "x", "y", "z")),
    ("2*(y*z+w*x)", ("w", "x", "y", "z")),
    ("-2*(x*x+y*y)", ("x", "y")),
)


def pose_to_bone_quats(
    hand_pose: np.ndarray,
    global_orient: np.ndarray | None,
    rest: np.ndarray,
) -> np.ndarray:
    """Local bone quaternions of a MANO pose, ``Q_k = B_k^T R_k B_k``.

    hand_pose : (45,) or (B, 45) axis-angle of joints 1..15; global_orient : (3,) or (B, 3) or
    None; rest : (16, 3, 3) -> (16, 4) or (B, 16, 4) quaternions (w, x, y, z).
    Conjugating by B_k rotates the axis, so ``aa(Q_k) = B_k^T aa(R_k)``.
    """
    hp = np.asarray(hand_pose, dtype=float)
    single = hp.ndim == 1
    hp = hp.reshape(-1, 15, 3)
    go = np.zeros((hp.shape[0], 1, 3)) if global_orient is None else \
        np.asarray(global_orient, dtype=float).reshape(-1, 1, 3)
    aa = np.concatenate([np.broadcast_to(go, (hp.shape[0], 1, 3)), hp], axis=1)  # (B, 16, 3)
    local = np.einsum("kab,nka->nkb", np.asarray(rest, dtype=float), aa)  # B^T aa
    q = axis_angle_to_quat(local)
    return q[0] if single else q


def bone_quats_to_pose(quats: np.ndarray, rest: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`pose_to_bone_quats`.

    quats : (16, 4) or (B, 16, 4); rest : (16, 3, 3) -> ``hand_pose (45,)`` and
    ``global_orient (3,)`` (batched: (B, 45), (B, 3)); angles in [0, pi].
    """
    q = np.asarray(quats, dtype=float)
    single = q.ndim == 2
    q = q.reshape(-1, 16, 4)
    aa = np.einsum("kab,nkb->nka", np.asarray(rest, dtype=float), quat_to_axis_angle(q))
    hp, go = aa[:, 1:].reshape(-1, 45), aa[:, 0]
    return (hp[0], go[0]) if single else (hp, go)


def transl_to_wrist_location(transl: np.ndarray, rest0: np.ndarray) -> np.ndarray:
    """Wrist pose-bone location of a MANO translation: ``B_0^T transl``, (..., 3) -> (..., 3)."""
    return np.asarray(transl, dtype=float) @ np.asarray(rest0, dtype=float)


def wrist_location_to_transl(location: np.ndarray, rest0: np.ndarray) -> np.ndarray:
    """MANO translation of a wrist pose-bone location: ``B_0 loc``, (..., 3) -> (..., 3)."""
    return np.asarray(location, dtype=float) @ np.asarray(rest0, dtype=float).T
