"""An independent, slow reference of the MANO forward model (loops, no shared code)."""

from __future__ import annotations

import math

import numpy as np


def rotation(aa) -> np.ndarray:
    """Axis-angle -> 3x3 through the unit quaternion (a different route from Rodrigues)."""
    x, y, z = (float(c) for c in aa)
    angle = math.sqrt(x * x + y * y + z * z)
    if angle == 0.0:
        return np.eye(3)
    s = math.sin(angle / 2) / angle
    qw, qx, qy, qz = math.cos(angle / 2), x * s, y * s, z * s
    return np.array([
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
        [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
        [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
    ])


def forward(model, betas, hand_pose, global_orient, transl):
    """One hand, following the MANO paper step by step. Returns (V, 3) vertices, (16, 3) joints."""
    v_t = np.asarray(model.v_template, float)
    sd = np.asarray(model.shapedirs, float)
    pd = np.asarray(model.posedirs, float)
    nv = v_t.shape[0]
    v_shaped = v_t.copy()
    for n in range(sd.shape[2]):
        v_shaped += betas[n] * sd[:, :, n]
    joints = np.zeros((16, 3))
    for k in range(16):
        for i in range(nv):
            joints[k] += model.J_regressor[k, i] * v_shaped[i]
    pose = np.concatenate([global_orient, hand_pose]).reshape(16, 3)
    rots = [rotation(p) for p in pose]
    v_posed = v_shaped.copy()
    for k in range(1, 16):
        d = rots[k] - np.eye(3)
        for i in range(3):
            for j in range(3):
                v_posed += d[i, j] * pd[:, :, 9 * (k - 1) + 3 * i + j]
    world = []
    for k in range(16):
        local = np.eye(4)
        local[:3, :3] = rots[k]
        par = model.parents[k]
        local[:3, 3] = joints[k] - (joints[par] if par >= 0 else 0.0)
        world.append(local if par < 0 else world[par] @ local)
    out = np.zeros((nv, 3))
    for i in range(nv):
        p = np.append(v_posed[i], 1.0)
        acc = np.zeros(4)
        for k in range(16):
            to_joint = np.eye(4)
            to_joint[:3, 3] = -joints[k]
            acc += model.weights[i, k] * (world[k] @ to_joint @ p)
        out[i] = acc[:3] + transl
    posed_joints = np.array([world[k][:3, 3] for k in range(16)]) + transl
    return out, posed_joints
