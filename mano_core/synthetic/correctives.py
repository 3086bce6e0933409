"""Learning the pose correctives from the reference deformation, and measuring them."""

from __future__ import annotations

import numpy as np

from ..model import HandModel
from .reference import corrective_targets

RIDGE = 1e-3  # relative ridge for the pose correctives


def fit_correctives(feats: np.ndarray, res: np.ndarray, weights: np.ndarray,
                    ridge: float = RIDGE) -> np.ndarray:
    """Pose correctives by ridge least squares of residuals on pose features.

    feats : (B, 135) float; res : (B, V, 3) float, from :func:`~.reference.corrective_targets`;
    weights : (V, 16) float; ridge : float, relative to the mean feature variance ->
    posedirs (V, 3, 135) float. Both skinning methods commute with a
    common rigid motion, and each bulge is confined to vertices its joint influences, so a
    vertex's residual depends only on the rotations of the joints that influence it: each
    group of vertices with the same influences is fitted on those joints' features alone.
    This keeps every corrective local, whatever correlations the training poses have.
    """
    v = res.shape[1]
    posedirs = np.zeros((v, 3, 135))
    influence = weights > 0
    groups: dict[tuple, list[int]] = {}
    for i, row in enumerate(influence):
        groups.setdefault(tuple(np.flatnonzero(row)), []).append(i)
    for joints, verts in sorted(groups.items()):
        if joints == (0,):
            continue  # rigid with the wrist: nothing to correct
        cols = np.concatenate([np.arange(9 * (k - 1), 9 * k) for k in joints if k > 0])
        f = feats[:, cols]
        g = f.T @ f
        lam = ridge * np.trace(g) / g.shape[0]
        y = res[:, verts].reshape(len(res), -1)
        coef = np.linalg.solve(g + lam * np.eye(len(cols)), f.T @ y)  # (C, 3 n)
        block = coef.reshape(len(cols), len(verts), 3).transpose(1, 2, 0)  # (n, 3, C)
        posedirs[np.ix_(verts, range(3), cols)] = block
    return posedirs


def corrective_errors(model: HandModel, poses: np.ndarray) -> dict:
    """Per-vertex errors of LBS and LBS + correctives against the reference deformation.

    poses : (B, 45) float -> dict of floats, metres: ``lbs_mean``, ``lbs_max`` (the model
    without its correctives), ``cor_mean``, ``cor_max`` (with them), over vertices and poses.
    """
    _, _, ref = corrective_targets(model, poses)
    plain = model.replace(posedirs=np.zeros_like(model.posedirs))
    e_lbs = np.linalg.norm(plain.forward(None, poses).vertices - ref, axis=-1)
    e_cor = np.linalg.norm(model.forward(None, poses).vertices - ref, axis=-1)
    return {"lbs_mean": e_lbs.mean(), "lbs_max": e_lbs.max(),
            "cor_mean": e_cor.mean(), "cor_max": e_cor.max()}
