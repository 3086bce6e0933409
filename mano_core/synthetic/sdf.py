"""The hand's implicit surface: smoothly blended round cones and a rounded palm box.

:func:`hand_sdf` is an approximate signed distance (negative inside) of B hands at once, from
their :class:`~.anatomy.Skeleton`; :func:`project` moves points onto its zero set.
"""

from __future__ import annotations

import numpy as np

from .anatomy import Skeleton
from .dimensions import PALM_ZC, WEB, WRIST, to_mano


def _smin(a: np.ndarray, b: np.ndarray, k) -> np.ndarray:
    """Polynomial smooth minimum of fields (B, N); ``k`` : (B,) blend width in metres."""
    k = np.asarray(k)[:, None]
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _cone(pts: np.ndarray, a: np.ndarray, b: np.ndarray, ra, rb) -> np.ndarray:
    """Round cone from ``a`` to ``b`` with radii ``ra``, ``rb``.

    pts : (B, N, 3); a, b : (B, 3); ra, rb : (B,) -> (B, N) approximate signed distance.
    """
    ab = b - a
    ap = pts - a[:, None, :]
    t = np.clip(np.einsum("bnc,bc->bn", ap, ab) / np.einsum("bc,bc->b", ab, ab)[:, None], 0, 1)
    r = np.asarray(ra)[:, None] + t * (np.asarray(rb) - np.asarray(ra))[:, None]
    q = ap - t[..., None] * ab[:, None, :]
    return np.sqrt(np.einsum("bnc,bnc->bn", q, q)) - r


def _palm(pts: np.ndarray, sk: Skeleton) -> np.ndarray:
    """Tapered rounded box of the palm and forearm stub: (B, N, 3) -> (B, N)."""
    q = pts - WRIST
    u, y, z = -q[..., 0], q[..., 1], q[..., 2]
    t = np.clip(u / (0.05 * sk.s[:, None]), 0.0, 1.0)
    hz = sk.palm_hz[:, :1] + t * (sk.palm_hz[:, 1:] - sk.palm_hz[:, :1])
    hy = sk.palm_hy[:, :1] + t * (sk.palm_hy[:, 1:] - sk.palm_hy[:, :1])
    zc = PALM_ZC[0] + t * (PALM_ZC[1] - PALM_ZC[0])
    u0 = -0.06 * sk.s[:, None]
    u1 = _knuckle_line(z, sk)
    rr = 0.75 * sk.palm_hy[:, 1:]
    d = np.stack([np.abs(u - 0.5 * (u0 + u1)) - 0.5 * (u1 - u0),
                  np.abs(y) - hy, np.abs(z - zc) - hz], axis=-1) + rr[..., None]
    return (np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(-1), 0.0)
            - rr)


def _knuckle_line(z: np.ndarray, sk: Skeleton) -> np.ndarray:
    """Distal end of the palm (u, hand frame) at lateral positions ``z`` (B, N): through the
    four MCP joints plus ``WEB`` (piecewise linear, constant beyond pinky and index)."""
    order = (2, 3, 1, 0)  # pinky, ring, middle, index: increasing z
    mz = np.stack([sk.joints[:, 1 + 3 * d, 2] - WRIST[2] for d in order], 1)  # (B, 4)
    mu = np.stack([WRIST[0] - sk.joints[:, 1 + 3 * d, 0] for d in order], 1) + WEB * sk.s[:, None]
    out = np.broadcast_to(mu[:, :1], z.shape).copy()
    for i in range(3):
        t = np.clip((z - mz[:, i:i + 1]) / (mz[:, i + 1:i + 2] - mz[:, i:i + 1]), 0.0, 1.0)
        out += t * (mu[:, i + 1:i + 2] - mu[:, i:i + 1])
    return out


def hand_sdf(pts: np.ndarray, sk: Skeleton) -> np.ndarray:
    """Approximate signed distance of B hands, negative inside.

    pts : (B, N, 3) float, MANO frame -> (B, N) float, metres.
    """
    s = sk.s
    jt, r = sk.joints, sk.radii
    dist = _palm(pts, sk)
    # hypothenar pad along the little-finger side of the palm
    ha = to_mano(0.012 * s, -0.004 * s, -0.021 * s)
    hb = to_mano(0.062 * s, -0.004 * s, -0.027 * s)
    dist = _smin(dist, _cone(pts, ha, hb, 0.012 * s, 0.0105 * s), 0.010 * s)
    # thumb: thenar mound, then the three bones
    ta = to_mano(0.006 * s, -0.005 * s, 0.010 * s)
    th = _cone(pts, ta, jt[:, 14], 0.0150 * s, r[:, 4, 1])
    th = np.minimum(th, _cone(pts, jt[:, 13], jt[:, 14], r[:, 4, 0], r[:, 4, 1]))
    th = _smin(th, _cone(pts, jt[:, 14], jt[:, 15], r[:, 4, 1], r[:, 4, 2]), 0.003 * s)
    th = _smin(th, _cone(pts, jt[:, 15], sk.tips[:, 4], r[:, 4, 2], r[:, 4, 3]), 0.003 * s)
    dist = _smin(dist, th, 0.018 * s)
    # first web space: a skin fold from the index knuckle to the thumb's metacarpal
    wa = jt[:, 1] + 0.15 * (jt[:, 0] - jt[:, 1]) + np.array([0.0, -0.002, 0.0]) * s[:, None]
    wb = jt[:, 13] + 0.75 * (jt[:, 14] - jt[:, 13])
    dist = _smin(dist, _cone(pts, wa, wb, 0.0065 * s, 0.0080 * s), 0.010 * s)
    dorsal = np.array([0.0, 1.0, 0.0])
    palm = dist
    for d in range(4):
        j1, j2, j3 = jt[:, 1 + 3 * d], jt[:, 2 + 3 * d], jt[:, 3 + 3 * d]
        dv = sk.dirs[:, d, 0]
        f = _cone(pts, j1 - 0.014 * s[:, None] * dv, j1, r[:, d, 0], r[:, d, 0])
        f = _smin(f, _cone(pts, j1, j2, r[:, d, 0], r[:, d, 1]), 0.002 * s)
        f = _smin(f, _cone(pts, j2, j3, r[:, d, 1], r[:, d, 2]), 0.002 * s)
        f = _smin(f, _cone(pts, j3, sk.tips[:, d], r[:, d, 2], r[:, d, 3]), 0.002 * s)
        # knuckles: slight dorsal bumps at the MCP and PIP joints
        for jj, rj, amt in ((j1, r[:, d, 0], 0.30), (j2, r[:, d, 1], 0.18)):
            c = jj + (amt * rj)[:, None] * dorsal
            q = pts - c[:, None]
            f = _smin(f, np.sqrt(np.einsum("bnc,bnc->bn", q, q)) - 0.78 * rj[:, None], 0.003 * s)
        # each finger blends into the palm only; fingers join each other with a narrow blend
        with_palm = _smin(palm, f, 0.0055 * s)
        dist = with_palm if d == 0 else _smin(dist, with_palm, 0.0015 * s)
    return dist


def sdf_grad(pts: np.ndarray, sk: Skeleton, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Field value and its forward-difference gradient.

    pts : (B, N, 3) float -> ``f`` (B, N) float, ``grad f`` (B, N, 3) float.
    """
    f0 = hand_sdf(pts, sk)
    g = np.empty(pts.shape)
    for a in range(3):
        p = pts.copy()
        p[..., a] += h
        g[..., a] = (hand_sdf(p, sk) - f0) / h
    return f0, g


def project(v: np.ndarray, sk: Skeleton, iters: int) -> np.ndarray:
    """Points moved onto the surface by ``iters`` Newton steps ``v - f grad f / |grad f|^2``.

    v : (B, N, 3) float -> (B, N, 3) float. Each step is capped at 1 cm.
    """
    for _ in range(iters):
        f, g = sdf_grad(v, sk)
        step = (f / np.maximum(np.sum(g * g, -1), 1e-12))[..., None] * g
        n = np.linalg.norm(step, axis=-1, keepdims=True)
        v = v - step * np.minimum(1.0, 0.01 / np.maximum(n, 1e-12))
    return v
