"""The MANO forward model as pure functions over numpy arrays, written for reading.

``HandModel.forward`` evaluates the same mathematics through :mod:`mano_core.engine`, arranged
for fewer numpy calls; the rig and the bundled hand's generator use these functions.

Glossary of shapes
------------------
B   batch size
V   vertices (778 for MANO)
F   faces
J   joints (16: wrist and 3 per finger)
S   shape components (10 for MANO)
P   pose features, 9 (J - 1) = 135

Conventions follow smplx's MANO layer (``use_pca=False``, ``flat_hand_mean=True``): axis-angle
poses, pose feature ``9 (k - 1) + 3 i + j`` = ``(R_k - I)[i, j]``, metres.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "rodrigues",
    "pose_features",
    "rigid_transforms",
    "skin",
    "chain_levels",
    "joint_depths",
    "joints_from_basis",
]


# vec([k]x) = k @ _SKEW: the skew-symmetric (cross-product) matrix as one product.
_SKEW = np.zeros((3, 9))
_SKEW[2, 1], _SKEW[1, 2], _SKEW[2, 3] = -1.0, 1.0, 1.0
_SKEW[0, 5], _SKEW[1, 6], _SKEW[0, 7] = -1.0, -1.0, 1.0


def rodrigues(aa: np.ndarray) -> np.ndarray:
    """Rotation matrices from axis-angle vectors.

    aa : (..., 3) float -> (..., 3, 3) float, ``R = cos t I + sin t [k]x + (1 - cos t) k k^T``
    with ``t = |aa|``, ``k = aa / t``. Exact identity at zero angle; float32 stays float32.
    """
    aa = np.asarray(aa)
    dt = np.result_type(aa.dtype, np.float32)
    aa = aa.astype(dt, copy=False)
    theta = np.sqrt((aa * aa).sum(-1, keepdims=True))  # (..., 1)
    k = aa / (theta + (theta == 0))  # unit axis; zero at zero angle
    c = np.cos(theta)
    rot = k[..., :, None] * ((1 - c)[..., None] * k[..., None, :])  # (1 - cos t) k k^T
    rot += c[..., None] * np.eye(3, dtype=dt)
    rot += ((np.sin(theta) * k) @ _SKEW.astype(dt, copy=False)).reshape(rot.shape)
    return rot


def joints_from_basis(basis: np.ndarray, betas: np.ndarray | None) -> np.ndarray:
    """Rest joints of a shape from the joint basis ``J(b) = basis[0] + sum_n b_n basis[1 + n]``.

    basis : (1 + S, J, 3) (``HandModel.joint_basis()``); betas : (S,) or (B, S) or None
    -> (J, 3) or (B, J, 3).
    """
    if betas is None:
        return basis[0].copy()
    return basis[0] + np.tensordot(np.asarray(betas, dtype=basis.dtype), basis[1:], axes=1)


def pose_features(rot: np.ndarray) -> np.ndarray:
    """Pose-corrective features from joint rotations.

    rot : (B, J, 3, 3) -> (B, 9 (J - 1)): ``(R_k - I)`` of joints 1..J-1, row-major.
    """
    eye = np.eye(3, dtype=rot.dtype)
    return (rot[:, 1:] - eye).reshape(rot.shape[0], -1)


def chain_levels(parents: np.ndarray) -> list[tuple[object, object]]:
    """Joints grouped by depth in the kinematic tree, below the root.

    parents : (J,) int with -1 at joint 0 and parents before children ->
    list of ``(joints, their parents)`` per depth 1, 2, ...; each a slice when the indices are
    evenly spaced (MANO's fingers are), else an index array.
    """
    parents = np.asarray(parents)
    depth = joint_depths(parents)
    return [(_as_slice(np.flatnonzero(depth == d)), _as_slice(parents[depth == d]))
            for d in range(1, depth.max() + 1)]


def joint_depths(parents: np.ndarray) -> np.ndarray:
    """Depth of each joint in the tree: parents (J,) int, -1 at joint 0, parents before children
    -> (J,) int, 0 at the root."""
    depth = np.zeros(len(parents), dtype=int)
    for k in range(1, len(parents)):
        depth[k] = depth[parents[k]] + 1
    return depth


def _as_slice(idx: np.ndarray):
    steps = np.diff(idx)
    if len(idx) > 1 and steps[0] > 0 and np.all(steps == steps[0]):
        return slice(int(idx[0]), int(idx[-1]) + 1, int(steps[0]))
    if len(idx) == 1:
        return slice(int(idx[0]), int(idx[0]) + 1)
    return idx


def rigid_transforms(
    rot: np.ndarray,
    joints: np.ndarray,
    parents: np.ndarray,
    levels: list | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Posed joint positions and skinning transforms along the kinematic chain.

    rot : (B, J, 3, 3) relative rotations; joints : (B, J, 3) rest joints; parents : (J,) int,
    joint 0 the root. Returns ``posed_joints (B, J, 3)`` and ``A (B, J, 3, 4)``, the skinning
    transforms ``A_k = G_k T(-J_k)`` with ``G_k = G_parent [R_k | J_k - J_parent]``.
    Joints at the same depth are composed in one batched product.
    """
    if levels is None:
        levels = chain_levels(parents)
    b, nj = rot.shape[:2]
    g = np.zeros((b, nj, 4, 4), dtype=rot.dtype)  # local, then global, 4x4 transforms
    g[..., :3, :3] = rot
    g[..., 3, 3] = 1.0
    # offsets to the parents; the root's parent index -1 picks the appended zero joint
    padded = np.concatenate([joints, np.zeros_like(joints[:, :1])], axis=1)
    g[..., :3, 3] = joints - padded[:, parents]
    for kids, pars in levels:
        g[:, kids] = g[:, pars] @ g[:, kids]
    a = g[..., :3, :].copy()
    # translation of A_k: G_k applied to -J_k
    a[..., 3] -= (g[..., :3, :3] @ joints[..., None])[..., 0]
    return g[..., :3, 3].copy(), a


def skin(weights_t: np.ndarray, a: np.ndarray, verts_t: np.ndarray) -> np.ndarray:
    """Linear blend skinning, coordinates-first layout.

    weights_t : (J, V) transposed weights, a : (B, J, 3, 4) transforms,
    verts_t : (B, 3, V) rest-frame vertices -> (B, 3, V) posed vertices.
    Per vertex ``sum_k w_vk A_k [v; 1]``: the blended 3x4 transforms are one matrix product.
    """
    b, nj = a.shape[:2]
    # column-major 3x4 per joint: row 3 j + i of a_cols is A[i, j]
    a_cols = a.transpose(0, 3, 2, 1).reshape(b, 12, nj)
    # (B, 12, J) x (J, V) -> (B, 12, V): blended transform entries per vertex
    t = (a_cols @ weights_t).reshape(b, 4, 3, -1)
    out = t[:, 3].copy()
    out += t[:, 0] * verts_t[:, 0:1]
    out += t[:, 1] * verts_t[:, 1:2]
    out += t[:, 2] * verts_t[:, 2:3]
    return out
