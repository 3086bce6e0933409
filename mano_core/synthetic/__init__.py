"""The generator of the bundled synthetic right hand, and its parts for synthetic data.

``mano_core/data/default_right.npz`` is a stand-in in MANO's layout, *not* MANO, made by
:func:`build` (``python scripts/make_default_hand.py``). numpy only and deterministic. Not
imported by ``import mano_core``: use ``from mano_core import synthetic``.

Stages (one module each):

1. :mod:`.anatomy` — a subject's proportions (:class:`SubjectParams`, not to be confused with
   MANO's :class:`mano_core.HandParams`) and the skeleton they give, from :mod:`.dimensions`;
2. :mod:`.cage`, :mod:`.topology`, :mod:`.sdf`, :mod:`.mesh` — a quad control cage of palm,
   fingers and thumb, one Catmull-Clark step as a fixed linear map, projection onto an
   implicit surface of blended round cones;
3. :mod:`.rigging` — skinning weights (cage weights through the same map, pruned), fingertip
   vertices, a joint regressor (local non-negative patches, NNLS);
4. :mod:`.shape` — shape space: PCA of a generated population meshed in correspondence;
5. :mod:`.poses` — joint axes and limits, a synergy pose distribution, pose PCA;
6. :mod:`.reference`, :mod:`.correctives` — pose correctives learned, per group of vertices
   with the same influences, from the reference deformation (dual-quaternion skinning plus
   flesh bulges), as MANO's are learned from scans;
7. :mod:`.assemble` — :func:`build`.

Public API, e.g. for synthetic scans of subjects that are not the model::

    import numpy as np
    from mano_core import synthetic as syn

    rng = np.random.default_rng(0)
    tpl = syn.make_template()                 # the mean hand; faces, weights, tips
    sk = syn.skeleton(syn.sample_params(rng, 4))
    verts = syn.hand_vertices(sk, tpl)        # (4, V, 3) rest meshes, template's topology
    joints = sk.joints                        # (4, 16, 3) their rest joints
    axes = syn.joint_axes(joints[0], sk.tips[0])           # (15, 3, 3)
    poses = syn.sample_poses(rng, 8, axes, grasp=(0.3, 1.0))   # (8, 45)
    scans = syn.reference_deform(verts[0], joints[0], poses, tpl)  # (8, V, 3), not LBS

========================  ======================================================================
:func:`build`             the bundled model and its figures
:func:`sample_params`     ``(rng, n)`` -> :class:`SubjectParams` of n random subjects
:func:`mean_params`       the template's parameters
:func:`skeleton`          SubjectParams -> :class:`Skeleton` (joints (B, 16, 3), limb sizes)
:func:`make_template`     the mean hand's :class:`Template` (mesh, faces, weights, tips)
:func:`hand_vertices`     subjects' rest meshes (B, V, 3) in correspondence with the template
:func:`reference_deform`  rest mesh (V, 3), rest joints (16, 3), poses (B, 45) -> (B, V, 3)
:func:`bulge_basis`       the flesh bulges of one hand, to reuse over reference_deform calls
:func:`sample_poses`      synergy poses (n, 45); ``grasp`` range, ``spread``, ``offset``
:func:`independent_poses` every joint uniform inside its limits
:func:`joint_axes`        (flexion, abduction, twist) axes of joints 1..15 of a skeleton
:func:`mesh_joint_axes`   the same from a mesh, its joints and fingertip vertices
:func:`joint_limits`      lower and upper limits (15, 3), degrees about those axes
:func:`corrective_errors` LBS and LBS + correctives of a model against the reference
========================  ======================================================================
"""

from .anatomy import Skeleton, SubjectParams, mean_params, sample_params, skeleton
from .assemble import build
from .correctives import corrective_errors
from .mesh import Template, hand_vertices, make_template
from .poses import independent_poses, joint_axes, joint_limits, mesh_joint_axes, sample_poses
from .reference import bulge_basis, reference_deform

__all__ = [
    "Skeleton", "SubjectParams", "Template", "build", "bulge_basis", "corrective_errors",
    "hand_vertices", "independent_poses", "joint_axes", "joint_limits", "make_template",
    "mean_params", "mesh_joint_axes", "reference_deform", "sample_params", "sample_poses",
    "skeleton",
]
