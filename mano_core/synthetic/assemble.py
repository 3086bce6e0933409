"""Assembly of the bundled synthetic right hand (``mano_core/data/default_right.npz``).

Stages: template mesh and rig data, joint regressor, shape space, pose PCA, then the pose
correctives learned from the reference deformation and checked on held-out poses. Every
random draw comes from one seeded generator, split once, so the result is deterministic.
"""

from __future__ import annotations

import time

import numpy as np

from ..model import HandModel
from ..naming import PARENTS
from .correctives import corrective_errors, fit_correctives
from .mesh import make_template
from .poses import independent_poses, joint_axes, pose_pca, sample_poses
from .reference import corrective_targets
from .rigging import joint_regressor
from .shape import N_POPULATION, NUM_BETAS, shape_space

SEED = 20261213
NAME = "synthetic right hand (mano_hands stand-in, not MANO)"
N_POSE_PCA = 6000  # poses for the pose PCA
N_TRAIN, N_TEST = 500, 150  # poses to fit the correctives / to measure them


def build(verbose: bool = False) -> tuple[HandModel, dict]:
    """Build the synthetic right hand (a few seconds).

    verbose : print each stage's figures -> the model and a dict of figures: the held-out
    errors of :func:`~.correctives.corrective_errors` (metres), ``shape_variance``
    (NUM_BETAS,) float, ``regressor_pop_mean`` / ``regressor_pop_max`` (metres, the joint
    regressor on the shape population) and ``seconds``, the build time.
    """
    t0 = time.perf_counter()
    log = print if verbose else (lambda *a, **k: None)
    rng = np.random.default_rng(SEED)
    rng_shape, rng_pca, rng_train, rng_test = rng.spawn(4)
    tpl = make_template()
    template, joints, weights = tpl.vertices, tpl.joints, tpl.weights
    t1 = time.perf_counter()
    log(f"mesh: {template.shape[0]} vertices, {len(tpl.faces)} triangles ({t1 - t0:.1f} s)")
    reg = joint_regressor(template, joints, weights)
    pop_mean, shapedirs, sinfo = shape_space(tpl, rng_shape)
    t2 = time.perf_counter()
    log(f"shape space: {N_POPULATION} hands, {NUM_BETAS} components explain "
        f"{100 * sinfo['explained']:.2f} % ({t2 - t1:.1f} s); |population mean - template| "
        f"max {np.abs(pop_mean - template).max() * 1e3:.3f} mm")
    axes = joint_axes(joints, tpl.skeleton.tips[0])
    hands_mean, hands_components = pose_pca(sample_poses(rng_pca, N_POSE_PCA, axes))
    train = np.concatenate([sample_poses(rng_train, N_TRAIN // 2, axes),
                            independent_poses(rng_train, N_TRAIN - N_TRAIN // 2, axes)])
    test = sample_poses(rng_test, N_TEST, axes)
    model = HandModel(
        v_template=template, shapedirs=shapedirs, posedirs=np.zeros((len(template), 3, 135)),
        J_regressor=reg, weights=weights, parents=np.asarray(PARENTS), faces=tpl.faces,
        hands_components=hands_components, hands_mean=hands_mean, side="right",
        tip_vertex_ids=tpl.tip_vertex_ids, name=NAME,
    )
    feats, res, _ = corrective_targets(model, train)
    model = model.replace(posedirs=fit_correctives(feats, res, weights))
    err = corrective_errors(model, test)
    t3 = time.perf_counter()
    # regressor on the population: how well J_regressor @ verts follows the generated joints
    jp = np.einsum("jv,bvd->bjd", reg, sinfo["verts"])
    jerr = np.linalg.norm(jp - sinfo["joints"], axis=-1)
    log(f"correctives: {N_TRAIN} training / {N_TEST} held-out poses ({t3 - t2:.1f} s)")
    log(f"held-out error vs the reference (DQS + bulges): LBS mean {err['lbs_mean'] * 1e3:.3f} mm,"
        f" max {err['lbs_max'] * 1e3:.3f} mm; LBS + correctives mean "
        f"{err['cor_mean'] * 1e3:.3f} mm, max {err['cor_max'] * 1e3:.3f} mm")
    log(f"regressor on the population: joint error mean {jerr.mean() * 1e3:.3f} mm, "
        f"max {jerr.max() * 1e3:.3f} mm")
    figures = dict(err, shape_variance=sinfo["variance"][:NUM_BETAS], seconds=t3 - t0,
                   regressor_pop_mean=jerr.mean(), regressor_pop_max=jerr.max())
    return model, figures
