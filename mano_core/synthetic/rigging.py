"""Rig data of the template: skinning weights, fingertip vertices and the joint regressor.

The regressor rows are solved with a small Lawson-Hanson NNLS (:func:`nnls`), so the
generator needs numpy only.
"""

from __future__ import annotations

import numpy as np

from ..naming import PARENTS
from .anatomy import Skeleton
from .dimensions import TIP_DIGITS
from .topology import Topology

REG_PATCH = 48  # vertices per joint-regressor row
MIN_WEIGHT = 1e-3  # smallest kept skinning influence
MAX_INFLUENCES = 4


def skinning_weights(topo: Topology) -> np.ndarray:
    """Skinning weights of the fine mesh: (V, 16) float, rows summing to 1.

    The cage weights through the subdivision map (smooth and convex), then
    :func:`prune_weights`: at most ``MAX_INFLUENCES`` per vertex, none below ``MIN_WEIGHT``.
    """
    w = topo.S @ topo.cage_weights
    return prune_weights(w)


def prune_weights(w: np.ndarray, k: int = MAX_INFLUENCES, floor: float = MIN_WEIGHT) -> np.ndarray:
    """Keep the ``k`` largest influences per row, drop those below ``floor``, renormalise.

    w : (V, J) float, non-negative -> (V, J) float, rows sum to 1.

    Not :func:`mano_core.weights.prune_weights`, on purpose. That one prunes a finished
    :class:`~mano_core.HandModel` and tests the floor on the raw weights. This one works on
    the raw array before any model exists, rounds it to 12 decimals first (so that BLAS
    round-off in ``S @ cage_weights`` cannot change which influences win a tie) and tests the
    floor on the weights renormalised over the ``k`` kept (an influence that renormalising
    lifts over the floor stays). On the bundled hand both keep the same influences and agree
    to 1e-16, but only this one reproduces the committed ``default_right.npz`` bit for bit.
    """
    # rounding makes ties exact, so BLAS round-off cannot change which influences are kept
    w = np.round(np.clip(w, 0.0, None), 12)
    order = np.argsort(-w, axis=1, kind="stable")
    keep = np.zeros_like(w, bool)
    np.put_along_axis(keep, order[:, :k], True, axis=1)
    # the floor applies to renormalised weights; dropping one only lifts the others, so the
    # passes after the first change nothing
    for _ in range(3):
        w = np.where(keep, w, 0.0)
        w = w / w.sum(1, keepdims=True)
        keep &= w >= floor
    w = np.where(keep, w, 0.0)
    return w / w.sum(1, keepdims=True)


def joint_regressor(verts: np.ndarray, joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Joint regressor ``R`` (16, V) float: ``R @ verts == joints`` to round-off, rows sum to 1.

    verts : (V, 3) float; joints : (16, 3) float; weights : (V, 16) float.

    Each row uses a local 3-D patch: the ``REG_PATCH`` vertices nearest to the joint among
    those skinned mostly to the joint or its parent (so a neighbouring finger never takes
    part). Weights stay close to a smooth fall-off, non-negative where possible.
    """
    reg = np.zeros((16, verts.shape[0]))
    for j in range(16):
        own = weights[:, j] + (weights[:, PARENTS[j]] if j else 0.0)
        d = np.linalg.norm(verts - joints[j], axis=1)
        d_own = np.where(own >= 0.5, d, np.inf)
        idx = np.argsort(d_own, kind="stable")[:REG_PATCH]
        reg[j, idx] = _constrained_weights(verts[idx], joints[j], d[idx])
    return reg


def _constrained_weights(pts: np.ndarray, target: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Weights (n,) near a Gaussian fall-off with ``w @ pts = target``, ``sum w = 1``, >= 0
    up to the final correction.

    pts : (n, 3) float; target : (3,) float; dist : (n,) float, distances to the target.
    Solved as a non-negative least-squares problem (constraints weighted heavily), then made
    exact by a minimum-norm correction on the support.
    """
    w0 = np.exp(-(dist / (dist.min() + 0.01)) ** 2)
    w0 /= w0.sum()
    a = np.vstack([(pts - target).T, np.ones(len(pts))])  # (4, n): rows are the constraints
    b = np.array([0.0, 0.0, 0.0, 1.0])
    big = 1e4
    w = nnls(np.vstack([big * a, 0.1 * np.eye(len(pts))]), np.concatenate([big * b, 0.1 * w0]))
    sup = w > 0
    asup = a[:, sup]
    w[sup] += asup.T @ np.linalg.lstsq(asup @ asup.T, b - asup @ w[sup], rcond=None)[0]
    return w


def nnls(a: np.ndarray, b: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Lawson-Hanson non-negative least squares: argmin ``|a x - b|`` with ``x >= 0``.

    a : (m, n) float, b : (m,) float -> x : (n,) float.
    """
    n = a.shape[1]
    passive = np.zeros(n, bool)
    x = np.zeros(n)
    grad = a.T @ (b - a @ x)
    for _ in range(3 * n):
        if passive.all() or grad[~passive].max() <= tol:
            break
        passive[np.argmax(np.where(passive, -np.inf, grad))] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(a[:, passive], b, rcond=None)[0]
            if z[passive].min() > 0:
                break
            neg = passive & (z <= 0)
            alpha = np.min(x[neg] / (x[neg] - z[neg]))
            x = x + alpha * (z - x)
            passive &= x > tol
        x = z
        grad = a.T @ (b - a @ x)
    return x


def tip_vertices(verts: np.ndarray, weights: np.ndarray, sk: Skeleton) -> np.ndarray:
    """Fingertip vertices: the vertex farthest along each distal bone among those skinned
    (>= 0.9) to that bone.

    verts : (V, 3) float; weights : (V, 16) float; sk : the skeleton of that hand (batch 1)
    -> (5,) int, in tip_vertex_ids order (thumb, index, middle, ring, pinky).
    """
    ids = []
    for d in TIP_DIGITS:
        j3 = 3 + 3 * d
        along = (verts - sk.joints[0, j3]) @ sk.dirs[0, d, 2]
        along[weights[:, j3] < 0.9] = -np.inf
        ids.append(int(np.argmax(along)))
    return np.asarray(ids)
