"""A small synthetic right hand in MANO's layout for Blender tests (numpy only, never MANO data).

Rings of vertices around the joints of a right-hand skeleton (fingers -x, thumb +z, palm -y);
every joint is the mean of its ring, weights are dense (all 16 joints, many tiny values).
"""

from __future__ import annotations

import numpy as np

import mano_core as mc
from mano_core.naming import PARENTS

SKELETON = np.array([
    [0.095, 0.006, 0.006],
    [0.008, 0.001, 0.027], [-0.025, 0.005, 0.029], [-0.047, 0.004, 0.029],
    [0.004, 0.005, 0.003], [-0.030, 0.007, 0.002], [-0.055, 0.006, 0.001],
    [0.030, -0.003, -0.037], [0.012, -0.001, -0.045], [-0.003, 0.000, -0.050],
    [0.017, 0.002, -0.019], [-0.011, 0.003, -0.024], [-0.033, 0.003, -0.027],
    [0.082, -0.012, 0.027], [0.060, -0.015, 0.047], [0.042, -0.020, 0.063],
])


def make_model(seed: int = 0, ring: int = 8) -> mc.HandModel:
    rng = np.random.default_rng(seed)
    offsets = rng.normal(scale=0.007, size=(16, ring, 3))
    offsets -= offsets.mean(axis=1, keepdims=True)
    verts = (SKELETON[:, None] + offsets).reshape(-1, 3)
    v = len(verts)
    reg = np.kron(np.eye(16), np.full((1, ring), 1.0 / ring))
    w = rng.dirichlet(np.full(16, 0.2), size=v)
    faces = np.array([[i, (i + 1) % v, (i + ring) % v] for i in range(v)])
    return mc.HandModel(
        v_template=verts,
        shapedirs=rng.normal(scale=0.003, size=(v, 3, 10)),
        posedirs=rng.normal(scale=0.003, size=(v, 3, 135)),
        J_regressor=reg, weights=w, parents=np.array(PARENTS), faces=faces,
        hands_components=np.linalg.qr(rng.normal(size=(45, 45)))[0].T,
        hands_mean=rng.normal(scale=0.1, size=45), side="right",
        tip_vertex_ids=np.array([15 * ring, 3 * ring, 6 * ring, 12 * ring, 9 * ring]) + 1,
        name="synthetic",
    )
