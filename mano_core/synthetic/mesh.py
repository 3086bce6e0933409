"""Meshes of hands: the template from scratch, and subjects in correspondence with it.

A mesh is the subdivided cage (:mod:`.topology`) projected onto the implicit surface
(:mod:`.sdf`). :class:`Template` bundles the mean hand's mesh with its rig data, as in the
bundled model; :func:`hand_vertices` gives any subject's mesh with the template's vertex
order and faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .anatomy import Skeleton, mean_params, skeleton
from .cage import build_cage
from .dimensions import unit
from .rigging import skinning_weights, tip_vertices
from .sdf import project, sdf_grad
from .topology import Topology, build_topology, triangulate


@dataclass(frozen=True)
class Template:
    """The mean hand's mesh and rig data (V vertices, F faces), as in the bundled model.

    topology : the shared :class:`~.topology.Topology`
    skeleton : :class:`~.anatomy.Skeleton` of the mean hand (batch 1)
    vertices : (V, 3) float, rest mesh, metres (the bundled model's ``v_template``)
    faces : (F, 3) int, outward winding (the bundled model's ``faces``)
    weights : (V, 16) float, skinning weights (the bundled model's ``weights``)
    tip_vertex_ids : (5,) int, fingertips (thumb, index, middle, ring, pinky)
    """

    topology: Topology
    skeleton: Skeleton
    vertices: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    tip_vertex_ids: np.ndarray

    @property
    def joints(self) -> np.ndarray:
        """(16, 3) float, the mean hand's rest joints (the bundled model's ``rest_joints()``
        agree to 1e-6 m)."""
        return self.skeleton.joints[0]


def make_template() -> Template:
    """Build the template from scratch (under a second)."""
    topo = build_topology()
    sk = skeleton(mean_params())
    verts = template_vertices(topo, sk)[0]
    weights = skinning_weights(topo)
    return Template(topology=topo, skeleton=sk, vertices=verts,
                    faces=triangulate(topo.quads, verts), weights=weights,
                    tip_vertex_ids=tip_vertices(verts, weights, sk))


def template_vertices(topo: Topology, sk: Skeleton, rounds: int = 8) -> np.ndarray:
    """Meshes of B hands from scratch, with evenly spaced vertices: (B, V, 3) float.

    The subdivided cage projected onto the implicit surface, then ``rounds`` of tangential
    smoothing, each followed by a projection step.
    """
    cage = np.stack(build_cage(sk).pos, 1)  # (B, Vc, 3)
    v = project(np.einsum("fc,bcd->bfd", topo.S, cage), sk, 3)
    inner = ~topo.boundary
    for _ in range(rounds):
        _, g = sdf_grad(v, sk)
        nrm = unit(g)
        lap = np.einsum("ij,bjd->bid", topo.adjacency, v) - v
        lap -= np.sum(lap * nrm, -1, keepdims=True) * nrm
        v[:, inner] += 0.6 * lap[:, inner]
        v = project(v, sk, 1)
    return project(v, sk, 2)


def hand_vertices(sk: Skeleton, template: Template) -> np.ndarray:
    """Rest meshes of B subjects in correspondence with the template: (B, V, 3) float.

    sk : the subjects' skeleton, ``skeleton(params)``; their rest joints are ``sk.joints``
    (B, 16, 3). Each mesh starts from the template moved by the subdivided change of the
    cage, then is only projected onto the subject's surface (no smoothing), so vertices do
    not slide along the surface between subjects: vertex i is the same place on every hand,
    and ``template.faces``, ``weights`` and ``tip_vertex_ids`` apply to every subject.
    """
    cage = np.stack(build_cage(sk).pos, 1)
    cage0 = np.stack(build_cage(template.skeleton).pos, 1)
    v = template.vertices + np.einsum("fc,bcd->bfd", template.topology.S, cage - cage0)
    return project(v, sk, 4)
