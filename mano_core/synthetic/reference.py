"""The reference deformation: what the bundled model's pose correctives are learned from.

Dual-quaternion skinning (Kavan et al. 2007) of the rest mesh plus palm-side flesh bulges at
bent joints. It is deliberately *not* linear blend skinning: it keeps volume at bent joints
where LBS collapses, so ``reference - LBS`` is what pose correctives have to learn, as MANO's
are learned from scans. Works for any hand in correspondence with the template, at its own
rest mesh and rest joints.
"""

from __future__ import annotations

import numpy as np

from .. import lbs
from ..naming import NUM_JOINTS, NUM_POSE, PARENTS
from ..quaternion import quat_from_matrix, quat_multiply
from ..validate import float_array
from .dimensions import unit
from .poses import mesh_joint_axes

BULGE = 0.25  # flesh bulge of a joint bent 90 degrees, as a fraction of its radius


def pose_transforms(joints: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations and skinning transforms of hand poses, wrist unrotated.

    joints : (16, 3) float, rest joints; poses : (B, 45) float, axis-angle of joints 1..15
    -> rotations (B, 16, 3, 3) float and transforms ``A`` (B, 16, 3, 4) float (as in
    :func:`mano_core.lbs.rigid_transforms`).
    """
    full = np.concatenate([np.zeros((len(poses), 3)), poses], 1).reshape(-1, 16, 3)
    rot = lbs.rodrigues(full)
    _, a = lbs.rigid_transforms(rot, np.broadcast_to(joints, (len(poses), 16, 3)).copy(),
                                np.asarray(PARENTS))
    return rot, a


def dqs(weights: np.ndarray, a: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Dual-quaternion skinning (Kavan et al. 2007).

    weights : (V, J) float; a : (B, J, 3, 4) float, rigid skinning transforms; verts : (V, 3)
    or (B, V, 3) float -> (B, V, 3) float. Quaternions are sign-aligned to each vertex's
    strongest joint before blending.
    """
    qr = quat_from_matrix(a[..., :3])  # (B, J, 4)
    t = np.concatenate([np.zeros(a.shape[:2] + (1,)), a[..., 3]], -1)
    qd = 0.5 * quat_multiply(t, qr)  # dual parts: half the translation times the rotation
    pivot = qr[:, np.argmax(weights, 1)]  # (B, V, 4)
    sign = np.sign(np.einsum("bjc,bvc->bvj", qr, pivot))
    sign[sign == 0] = 1.0
    ws = weights[None] * sign  # (B, V, J)
    br = np.einsum("bvj,bjc->bvc", ws, qr)
    bd = np.einsum("bvj,bjc->bvc", ws, qd)
    nrm = np.linalg.norm(br, axis=-1, keepdims=True)
    br, bd = br / nrm, bd / nrm
    w0, v0 = br[..., :1], br[..., 1:]
    we, ve = bd[..., :1], bd[..., 1:]
    p = np.broadcast_to(verts, br.shape[:2] + (3,))
    rot = p + 2 * np.cross(v0, np.cross(v0, p) + w0 * p)
    trans = 2 * (w0 * ve - we * v0 + np.cross(v0, ve))
    return rot + trans


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals of a triangle mesh.

    verts : (V, 3) float; faces : (F, 3) int -> (V, 3) float.
    """
    n = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    out = np.zeros_like(verts)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return unit(out)


def bulge_basis(verts: np.ndarray, joints: np.ndarray, weights: np.ndarray, faces: np.ndarray,
                tip_vertex_ids: np.ndarray) -> np.ndarray:
    """Rest-frame flesh bulge of joints 1..15 per unit ``1 - cos(angle_k)``.

    verts : (V, 3) float, rest mesh; joints : (16, 3) float, its rest joints; weights :
    (V, 16) float; faces : (F, 3) int; tip_vertex_ids : (5,) int -> (V, 15, 3) float.
    Around each joint (a Gaussian along the bone, about one limb radius wide), skin on the
    flexion side moves out along its normal, fading with the joint's own skinning weight so
    that only vertices the joint influences move.
    """
    v, w = verts, weights
    axes = mesh_joint_axes(v, joints, tip_vertex_ids)
    normals = vertex_normals(v, faces)
    out = np.zeros((len(v), 15, 3))
    for k in range(1, 16):
        flex, _, bone = axes[k - 1]
        motion = np.cross(flex, bone)  # where the bone goes when the joint flexes
        rel = v - joints[k]
        along = rel @ bone
        radial = np.linalg.norm(rel - along[:, None] * bone, axis=1)
        near = (w[:, k] > 0.2) & (np.abs(along) < 0.01)
        r = np.median(radial[near])
        g = (np.exp(-(along / r) ** 2) * np.clip(normals @ motion, 0.0, None) ** 2
             * np.clip(w[:, k] / 0.3, 0.0, 1.0))
        out[:, k - 1] = (BULGE * r * g)[:, None] * normals
    return out


def _deform(verts, joints, weights, poses, bulge):
    """Reference (B, V, 3), pose features (B, 135) and transforms (B, 16, 3, 4)."""
    rot, a = pose_transforms(joints, poses)
    feats = lbs.pose_features(rot)
    bend = -0.5 * (feats[:, 0::9] + feats[:, 4::9] + feats[:, 8::9])  # (B, 15) 1 - cos
    ref = dqs(weights, a, verts + np.einsum("bk,vkd->bvd", bend, bulge))
    return ref, feats, a


def reference_deform(verts: np.ndarray, joints: np.ndarray, poses: np.ndarray, rig,
                     bulge: np.ndarray | None = None) -> np.ndarray:
    """A hand posed by the reference deformation (dual-quaternion skinning plus flesh bulges).

    verts : (V, 3) float, the hand's rest mesh, in correspondence with ``rig``;
    joints : (16, 3) float, its rest joints; poses : (B, 45) float, axis-angle of joints
    1..15 (no global rotation); rig : a :class:`~mano_core.HandModel` or
    :class:`~.mesh.Template` with the mesh's ``weights`` (V, 16), ``faces`` (F, 3) and
    ``tip_vertex_ids`` (5,); bulge : (V, 15, 3) float, :func:`bulge_basis` of this hand, to
    reuse over calls (computed when None) -> (B, V, 3) float. The zero pose gives ``verts``.
    Bad shapes, NaN or infinite values raise ``ValueError`` naming the argument.
    """
    verts = float_array("verts", verts, (len(rig.weights), 3))
    joints = float_array("joints", joints, (NUM_JOINTS, 3))
    poses = float_array("poses", poses, (None, NUM_POSE))
    if bulge is None:
        bulge = bulge_basis(verts, joints, rig.weights, rig.faces, rig.tip_vertex_ids)
    return _deform(verts, joints, np.asarray(rig.weights), poses, bulge)[0]


def corrective_targets(model, poses: np.ndarray,
                       bulge: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """What pose correctives of ``model`` (a HandModel) must add, for poses (B, 45) float.

    Returns pose features (B, 135), rest-frame residuals (B, V, 3) and the reference
    (B, V, 3) of the model's template at its rest joints. The residual
    ``T_v^-1 (reference) - v`` undoes each vertex's blended LBS transform ``T_v``, so that
    ``LBS(v + residual)`` equals the reference exactly. Uses the model's template, weights,
    faces, fingertips and rest joints only (not its correctives).
    """
    verts, weights = model.v_template, model.weights
    joints = model.rest_joints()
    if bulge is None:
        bulge = bulge_basis(verts, joints, weights, model.faces, model.tip_vertex_ids)
    ref, feats, a = _deform(verts, joints, weights, poses, bulge)
    tv = np.einsum("vj,bjcd->bvcd", weights, a)  # (B, V, 3, 4)
    res = np.linalg.solve(tv[..., :3], (ref - tv[..., 3])[..., None])[..., 0] - verts
    return feats, res, ref
