"""Tiny synthetic MANO-layout models for the tests (never licensed data)."""

from __future__ import annotations

import numpy as np
import mano_core as mc

# A right-hand rest skeleton in MANO's frame (fingers -x, thumb +z, palm -y), metres.
SKELETON = np.array([
    [0.095, 0.006, 0.006],                                                  # wrist
    [0.008, 0.001, 0.027], [-0.025, 0.005, 0.029], [-0.047, 0.004, 0.029],  # index
    [0.004, 0.005, 0.003], [-0.030, 0.007, 0.002], [-0.055, 0.006, 0.001],  # middle
    [0.030, -0.003, -0.037], [0.012, -0.001, -0.045], [-0.003, 0.000, -0.050],  # pinky
    [0.017, 0.002, -0.019], [-0.011, 0.003, -0.024], [-0.033, 0.003, -0.027],   # ring
    [0.082, -0.012, 0.027], [0.060, -0.015, 0.047], [0.042, -0.020, 0.063],     # thumb
])


def make_model(seed: int = 0, verts_per_joint: int = 6, num_betas: int = 10,
               dtype=np.float64, tips: bool = True) -> mc.HandModel:
    """A random but well-formed right hand: vertices in rings around the skeleton's joints."""
    rng = np.random.default_rng(seed)
    nj = 16
    offsets = rng.normal(scale=0.008, size=(nj, verts_per_joint, 3))
    offsets -= offsets.mean(axis=1, keepdims=True)  # each joint is the mean of its ring
    verts = (SKELETON[:, None, :] + offsets).reshape(-1, 3)
    v = verts.shape[0]
    reg = np.zeros((nj, v))
    for k in range(nj):
        reg[k, k * verts_per_joint:(k + 1) * verts_per_joint] = 1.0 / verts_per_joint
    w = rng.dirichlet(np.full(nj, 0.3), size=v)
    faces = np.stack([rng.permutation(v)[:3] for _ in range(2 * v)])
    faces[:v] = (np.arange(v)[:, None] + [0, 1, 2]) % v  # every vertex in a face
    comps = np.linalg.qr(rng.normal(size=(45, 45)))[0].T
    tip_ids = rng.choice(v, size=5, replace=False) if tips else None
    m = mc.HandModel(
        v_template=verts,
        shapedirs=rng.normal(scale=0.003, size=(v, 3, num_betas)),
        posedirs=rng.normal(scale=0.002, size=(v, 3, 135)),
        J_regressor=reg,
        weights=w,
        parents=np.array(mc.naming.PARENTS),
        faces=faces,
        hands_components=comps,
        hands_mean=rng.normal(scale=0.2, size=45),
        side="right",
        tip_vertex_ids=tip_ids,
        name=f"synthetic-{seed}",
    )
    return m.astype(dtype) if dtype != np.float64 else m


def random_params(rng, b, num_betas=10, scale=0.6):
    return dict(
        betas=rng.normal(size=(b, num_betas)),
        hand_pose=rng.normal(scale=scale, size=(b, 45)),
        global_orient=rng.normal(scale=1.0, size=(b, 3)),
        transl=rng.normal(scale=0.1, size=(b, 3)),
    )
