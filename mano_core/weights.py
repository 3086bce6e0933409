"""Skinning-weight pruning, so every file format deforms a model alike."""

from __future__ import annotations

import numpy as np

from .model import HandModel


def prune_weights(model: HandModel, max_influences: int = 4, min_weight: float = 1e-3) -> HandModel:
    """The model with at most ``max_influences`` weights per vertex, none below ``min_weight``.

    Keeps each vertex's largest weights, zeroes the rest and renormalizes the rows to sum to 1.
    Engines and glTF readers commonly use 4 influences, and Blender's glTF exporter drops weights
    <= 1e-4; a pruned model exports without loss, so the file deforms exactly like
    ``pruned.forward``. Official MANO weights are dense (16 per vertex): pruning changes the model,
    measure it with ``forward`` of both. weights (V, 16) -> (V, 16).
    """
    if not 1 <= max_influences <= model.weights.shape[1]:
        raise ValueError(f"max_influences must be in 1..{model.weights.shape[1]}, got {max_influences}")
    if not 0.0 <= min_weight < 1.0 / max_influences:
        raise ValueError(f"min_weight must be in [0, 1/max_influences), got {min_weight}")
    w = np.array(model.weights)
    order = np.argsort(-w, axis=1, kind="stable")
    keep = np.zeros_like(w, dtype=bool)
    np.put_along_axis(keep, order[:, :max_influences], True, axis=1)
    keep &= w >= min_weight
    keep[np.arange(len(w)), order[:, 0]] = True  # never empty a row
    w = np.where(keep, w, 0.0)
    w /= w.sum(axis=1, keepdims=True)
    return model.replace(weights=w)
