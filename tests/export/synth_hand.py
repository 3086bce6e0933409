"""A small synthetic hand in MANO's layout for export tests (numpy only).

Tubes of 8-vertex rings around each finger chain and the palm; every joint is the mean of its
ring, so ``J_regressor`` is exact. ``dense=True`` spreads every vertex's weight over all 16
joints with many tiny values, as the official MANO files do.
"""

from __future__ import annotations

import numpy as np

import mano_core as mc
from mano_core.naming import PARENTS

RING = 8
_FINGER1 = {"index": 1, "middle": 4, "pinky": 7, "ring": 10, "thumb": 13}
# base joint, direction of the finger (right hand: fingers toward -x, thumb toward +z)
_LAYOUT = {
    "index": ((-0.088, 0.002, 0.024), (-1.0, -0.08, 0.08)),
    "middle": ((-0.094, 0.003, 0.002), (-1.0, -0.10, 0.0)),
    "ring": ((-0.088, 0.002, -0.018), (-1.0, -0.08, -0.08)),
    "pinky": ((-0.076, 0.0, -0.036), (-1.0, -0.06, -0.16)),
    "thumb": ((-0.022, -0.012, 0.028), (-0.55, -0.25, 0.80)),
}
_SEGMENTS = (0.032, 0.024, 0.021)  # joint1 -> joint2 -> joint3 -> tip


def _ring(center, axis, radius):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([0.0, 1.0, 0.0]) if abs(axis[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    a = np.linspace(0.0, 2 * np.pi, RING, endpoint=False)
    return np.asarray(center) + radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)


def _tube_faces(r0: int, r1: int) -> list[tuple[int, int, int]]:
    """Triangles joining ring starting at vertex r0 to ring at r1 (consistent winding)."""
    out = []
    for i in range(RING):
        a, b = r0 + i, r0 + (i + 1) % RING
        c, d = r1 + (i + 1) % RING, r1 + i
        out += [(a, b, c), (a, c, d)]
    return out


def synthetic_hand(*, dense: bool = False, seed: int = 0) -> mc.HandModel:
    """A right hand: V = 176 vertices, 16 joints, 10 shape and 135 pose blend shapes."""
    rng = np.random.default_rng(seed)
    rings, faces, weights = [], [], []
    joint_ring = {}
    tips = []

    def add_ring(center, axis, radius, w):
        start = RING * len(rings)
        rings.append(_ring(center, axis, radius))
        weights.append(w)
        return start

    def onehot(**parts):
        w = np.zeros(16)
        for k, x in parts.items():
            w[int(k[1:])] = x
        return w

    wrist = np.zeros(3)
    palm_axis = np.array([-1.0, 0.0, 0.0])
    joint_ring[0] = add_ring(wrist, palm_axis, 0.03, onehot(j0=1.0))
    palm = add_ring(wrist + 0.05 * palm_axis, palm_axis, 0.03, onehot(j0=0.6, j4=0.4))
    faces += _tube_faces(joint_ring[0], palm)
    joints = np.zeros((16, 3))
    for name, (base, direction) in _LAYOUT.items():
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        k1 = _FINGER1[name]
        p = np.asarray(base, float)
        prev = None
        for s in range(4):
            k = k1 + s
            if s < 3:
                joints[k] = p
                w = onehot(**{f"j{k}": 0.7, f"j{PARENTS[k]}": 0.3})
                r = add_ring(p, d, 0.009 - 0.001 * s, w)
                joint_ring[k] = r
            else:
                r = add_ring(p, d, 0.005, onehot(**{f"j{k1 + 2}": 1.0}))
                tips.append((name, r))
            if prev is not None:
                faces += _tube_faces(prev, r)
            prev = r
            if s < 3:
                bend = np.array([0.0, -0.12, 0.0]) * (s + 1)  # curl slightly toward the palm
                dd = d + bend
                p = p + _SEGMENTS[s] * dd / np.linalg.norm(dd)
    v = np.concatenate(rings)  # (V, 3)
    nv = len(v)
    w = np.repeat(np.array(weights), RING, axis=0)  # (V, 16)
    if dense:
        tiny = 10.0 ** rng.uniform(-7, -2.5, size=w.shape)
        w = w * (1.0 - tiny.sum(1, keepdims=True)) + tiny
    jreg = np.zeros((16, nv))
    for k, r in joint_ring.items():
        jreg[k, r:r + RING] = 1.0 / RING
    assert np.allclose(jreg @ v, joints)
    tip_order = ("thumb", "index", "middle", "ring", "pinky")
    tip_ids = [dict(tips)[n] for n in tip_order]
    q, _ = np.linalg.qr(rng.normal(size=(45, 45)))
    return mc.HandModel(
        v_template=v,
        shapedirs=rng.normal(0.0, 0.002, size=(nv, 3, 10)),
        posedirs=rng.normal(0.0, 0.002, size=(nv, 3, 135)),
        J_regressor=jreg,
        weights=w,
        parents=np.array(PARENTS),
        faces=np.array(faces),
        hands_components=q,
        hands_mean=rng.normal(0.0, 0.1, size=45),
        side="right",
        tip_vertex_ids=np.array(tip_ids),
        name=f"synthetic{'-dense' if dense else ''}",
    )
