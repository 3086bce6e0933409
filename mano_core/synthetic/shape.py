"""Shape space: PCA of a generated population of subjects meshed like the template."""

from __future__ import annotations

import numpy as np

from ..naming import NUM_BETAS
from .anatomy import sample_params, skeleton
from .mesh import Template, hand_vertices

N_POPULATION = 64  # generated hands for the shape PCA (antithetic pairs)


def shape_space(template: Template, rng: np.random.Generator,
                n: int = N_POPULATION) -> tuple[np.ndarray, np.ndarray, dict]:
    """Population mean, shape blend shapes and the population, from a PCA of ``n`` subjects.

    Returns ``mean`` (V, 3) float, ``shapedirs`` (V, 3, NUM_BETAS) float with
    ``shapedirs[:, :, k] = sqrt(eigenvalue_k) component_k`` in decreasing variance (each sign
    fixed by a fixed probe vector, so reruns agree), and ``info``: ``variance`` (n,) float,
    ``verts`` (n, V, 3) and ``joints`` (n, 16, 3) float of the population, and ``explained``,
    the fraction of the variance the NUM_BETAS components carry.
    """
    pop = sample_params(rng, n)
    sk = skeleton(pop)
    verts = hand_vertices(sk, template)  # (N, V, 3)
    x = verts.reshape(len(verts), -1)
    mean = x.mean(0)
    u, sv, vt = np.linalg.svd(x - mean, full_matrices=False)
    var = sv ** 2 / (len(x) - 1)
    comps = vt[:NUM_BETAS]
    probe = np.random.default_rng(7).standard_normal(x.shape[1])
    comps *= np.sign(comps @ probe)[:, None]
    dirs = (np.sqrt(var[:NUM_BETAS])[:, None] * comps).reshape(NUM_BETAS, -1, 3)
    info = {"variance": var, "verts": verts, "joints": sk.joints, "explained":
            var[:NUM_BETAS].sum() / var.sum()}
    return mean.reshape(-1, 3), np.ascontiguousarray(dirs.transpose(1, 2, 0)), info
