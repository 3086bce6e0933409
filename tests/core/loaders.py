"""Independent re-statements of how each library / dataset loader turns its parameters into a
mesh, for the profile tests. They follow the published code's flags step by step and use only
the slow loop reference (``reference.forward``), never ``mano_core``'s converters.

Every function returns vertices (T, V, 3) in metres unless it says millimetres.
"""

from __future__ import annotations

import math

import numpy as np

import reference

MANOPTH_ORDER = [0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20]


def lbs(model, betas, full_pose, transl=None):
    """Frames of the slow reference: full_pose (T, 48) axis-angle with the wrist first."""
    t = len(full_pose)
    betas = np.broadcast_to(np.asarray(betas, float), (t, model.num_betas))
    transl = np.zeros((t, 3)) if transl is None else np.broadcast_to(transl, (t, 3))
    out = [reference.forward(model, betas[i], full_pose[i, 3:], full_pose[i, :3], transl[i])
           for i in range(t)]
    return np.stack([v for v, _ in out]), np.stack([j for _, j in out])


def rotation(aa):
    return reference.rotation(aa)


def matrix_to_aa(r):
    """Axis-angle of one rotation matrix by the trace formula (angles well below pi)."""
    angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
    if angle < 1e-12:
        return np.zeros(3)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return axis / (2 * math.sin(angle)) * angle


def quat_wxyz_to_matrix(q):
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def mano_load_model(model, pose, betas, ncomps, flat_hand_mean):
    """MANO's own ``load_model(ncomps, flat_hand_mean)``: ``fullpose = [pose[:3],
    hands_mean + pose[3:] @ hands_components[:ncomps]]``, ``trans`` zero."""
    pose = np.atleast_2d(pose)
    mean = np.zeros(45) if flat_hand_mean else model.hands_mean
    hand = mean + pose[:, 3:3 + ncomps] @ model.hands_components[:ncomps]
    return lbs(model, betas, np.concatenate([pose[:, :3], hand], axis=1))[0]


def smplx_mano(model, global_orient, hand_pose, betas, transl, *, use_pca=True,
               num_pca_comps=6, flat_hand_mean=False, v_template=None):
    """smplx ``MANO(...)``: PCA unless num_pca_comps == 45; pose_mean added unless flat."""
    if v_template is not None:
        model = model.replace(v_template=v_template)
    use_pca = use_pca and num_pca_comps != 45
    hand_pose = np.atleast_2d(hand_pose)
    if use_pca:
        hand_pose = hand_pose @ model.hands_components[:num_pca_comps]
    if not flat_hand_mean:
        hand_pose = hand_pose + model.hands_mean
    full = np.concatenate([np.atleast_2d(global_orient), hand_pose], axis=1)
    return lbs(model, betas, full, transl)[0]


def manopth_layer(model, pose_coeffs, betas, trans=None, *, use_pca=True, ncomps=6,
                  flat_hand_mean=True, center_idx=None, side="right", tips=None):
    """manopth ``ManoLayer``: returns (vertices, 21 joints) in millimetres."""
    pose_coeffs = np.atleast_2d(pose_coeffs)
    n = ncomps if use_pca else 45
    coeffs = pose_coeffs[:, 3:3 + n]
    hand = coeffs @ model.hands_components[:n] if use_pca else coeffs
    mean = np.zeros(45) if flat_hand_mean else model.hands_mean
    full = np.concatenate([pose_coeffs[:, :3], mean + hand], axis=1)
    verts, joints = lbs(model, betas, full)
    jtr = np.concatenate([joints, verts[:, tips]], axis=1)[:, MANOPTH_ORDER]
    if trans is None or np.linalg.norm(trans) == 0:
        if center_idx is not None:
            c = jtr[:, center_idx:center_idx + 1]
            jtr, verts = jtr - c, verts - c
    else:
        jtr, verts = jtr + trans[:, None], verts + trans[:, None]
    return verts * 1000, jtr * 1000


def manotorch_quat(model, quats, betas, center_idx=0, tips=None):
    """manotorch ``ManoLayer(rot_mode='quat', center_idx)``: quaternions (T, 16, 4) w first."""
    full = np.stack([np.concatenate([matrix_to_aa(quat_wxyz_to_matrix(q)) for q in frame])
                     for frame in quats])
    verts, joints = lbs(model, betas, full)
    jtr = np.concatenate([joints, verts[:, tips]], axis=1)[:, MANOPTH_ORDER]
    c = jtr[:, center_idx:center_idx + 1] if center_idx is not None else 0.0
    return verts - c


def transform(verts, r, t):
    """``r v + t`` for (T, V, 3) vertices, r (3, 3) or (T, 3, 3), t (3,) or (T, 3)."""
    r = np.broadcast_to(r, (len(verts), 3, 3))
    t = np.broadcast_to(t, (len(verts), 3))
    return np.stack([v @ ri.T + ti for v, ri, ti in zip(verts, r, t)])
