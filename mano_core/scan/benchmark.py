"""A synthetic scan benchmark built on the project's hand generator (:mod:`mano_core.synthetic`).

There are no public MANO scans, so the seed's experiment runs on generated ones:

- subjects: proportions from :func:`~mano_core.synthetic.sample_params`; each subject's left
  hand differs a little from the right (every proportion times ``1 + N(0, asymmetry)``, and
  left hands ``left_scale`` the size), an asymmetry no right-only dataset can see;
- poses: synergy poses (:func:`~mano_core.synthetic.sample_poses`) at each hand's own joint
  axes, from a different, overlapping distribution per hand (:data:`RIGHT_POSES`,
  :data:`LEFT_POSES`: left hands grasp more, spread less and hold the thumb further out);
- deformation: the generator's reference deformation (dual-quaternion skinning plus flesh
  bulges), not linear blend skinning: no model in this project reproduces it exactly;
- left hands: built as right hands, then mirrored (``p M``), so they are true left hands;
- scans: area-uniform points on the posed surface, Gaussian scanner noise, a few missing
  spherical regions, in a random rigid placement: point clouds never in correspondence
  with any model; registrations (for training) are the posed meshes themselves, in the
  template's topology, as a perfect registration would give them;
- split by subject into training and test subjects.

:func:`make_dataset` builds it, deterministically for a given seed.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from .. import synthetic as syn
from ..lbs import rodrigues
from ..mirror import mirror_points

__all__ = ["Config", "Dataset", "LEFT_POSES", "RIGHT_POSES", "make_dataset", "model_scan",
           "sample_surface"]

#: Pose distributions of the two hands (keyword arguments of ``sample_poses``).
RIGHT_POSES = dict(grasp=(-0.1, 0.8), spread=1.0)
LEFT_POSES = dict(grasp=(0.1, 1.0), spread=0.6,
                  offset=np.pad(np.array([[8.0, 10.0, 0.0]]), ((12, 2), (0, 0))))


@dataclass(frozen=True)
class Config:
    """Sizes of the benchmark. Lengths in metres.

    train_subjects, test_subjects : subjects in each split (both hands each);
    train_poses, test_poses : poses per hand; points : scan points; noise : scanner noise
    (standard deviation per coordinate); holes : missing regions per scan, each ``hole``
    in radius; asymmetry : left/right proportion noise; left_scale : size of left hands;
    seed : everything random comes from it.
    """

    train_subjects: int = 16
    test_subjects: int = 10
    train_poses: int = 12
    test_poses: int = 2
    points: int = 2000
    noise: float = 0.0003
    holes: int = 2
    hole: float = 0.012
    asymmetry: float = 0.02
    left_scale: float = 0.98
    seed: int = 0


@dataclass(frozen=True)
class Dataset:
    """The benchmark's data.

    train_right, train_left : (R, V, 3) float posed meshes of the training subjects' right
    and left hands (left ones in left-hand geometry); train_subject : (R,) int;
    test_scans : list of (N, 3) float point clouds in random placements; test_sides : list
    of 'right' / 'left'; test_meshes : list of (V, 3) float, the surfaces they were sampled
    from (in the scans' placements); faces : (F, 3) int of the right hand.
    """

    config: Config
    train_right: np.ndarray
    train_left: np.ndarray
    train_subject: np.ndarray
    test_scans: list
    test_sides: list
    test_meshes: list
    faces: np.ndarray

    def summary(self) -> dict:
        c = self.config
        return {"seed": c.seed, "train_subjects": c.train_subjects,
                "test_subjects": c.test_subjects, "train_registrations_per_side":
                int(len(self.train_right)), "test_scans": len(self.test_scans),
                "test_scans_right": self.test_sides.count("right"),
                "points_per_scan": c.points, "noise_mm": c.noise * 1e3, "holes": c.holes,
                "hole_radius_mm": c.hole * 1e3, "asymmetry": c.asymmetry,
                "left_scale": c.left_scale,
                "right_poses": _jsonable(RIGHT_POSES), "left_poses": _jsonable(LEFT_POSES)}


def _jsonable(d: dict) -> dict:
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def make_dataset(cfg: Config = Config()) -> Dataset:
    """Generate the benchmark (see the module docstring)."""
    rng = np.random.default_rng(cfg.seed)
    rng_subj, rng_pose, rng_scan = rng.spawn(3)
    tpl = syn.make_template()
    n = cfg.train_subjects + cfg.test_subjects
    right = syn.sample_params(rng_subj, n + n % 2)
    right = replace(right, **{f.name: getattr(right, f.name)[:n] for f in fields(right)})
    left = _asymmetric(right, rng_subj, cfg)
    meshes = {}
    for side, params, dist in (("right", right, RIGHT_POSES), ("left", left, LEFT_POSES)):
        sk = syn.skeleton(params)
        rest = syn.hand_vertices(sk, tpl)
        per_subject = []
        for i in range(n):
            count = cfg.train_poses if i < cfg.train_subjects else cfg.test_poses
            axes = syn.joint_axes(sk.joints[i], sk.tips[i])
            poses = syn.sample_poses(rng_pose, count, axes, **dist)
            posed = syn.reference_deform(rest[i], sk.joints[i], poses, tpl)
            per_subject.append(posed if side == "right" else mirror_points(posed))
        meshes[side] = per_subject
    t = cfg.train_subjects
    subject = np.repeat(np.arange(t), cfg.train_poses)
    scans, sides, truth = [], [], []
    faces_left = tpl.faces[:, [0, 2, 1]]
    for i in range(t, n):
        for side in ("right", "left"):
            for mesh in meshes[side][i]:
                placed = _place(mesh, rng_scan)
                faces = tpl.faces if side == "right" else faces_left
                scans.append(_scan(placed, faces, cfg, rng_scan))
                sides.append(side)
                truth.append(placed)
    return Dataset(cfg, np.concatenate(meshes["right"][:t]), np.concatenate(meshes["left"][:t]),
                   subject, scans, sides, truth, tpl.faces)


def _asymmetric(p, rng: np.random.Generator, cfg: Config):
    """The left hands' proportions: each factor times ``1 + N(0, asymmetry)``, scaled."""
    out = {}
    for f in fields(p):
        a = getattr(p, f.name)
        out[f.name] = a * (1.0 + cfg.asymmetry * rng.standard_normal(a.shape))
    out["scale"] = out["scale"] * cfg.left_scale
    return type(p)(**out)


def _place(verts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random rigid placement of a mesh (V, 3): any rotation, a shift of up to 0.3 m."""
    q = rng.standard_normal(4)
    axis_angle = q[1:] / np.linalg.norm(q[1:]) * 2 * np.arccos(abs(q[0]) / np.linalg.norm(q))
    rot = rodrigues(axis_angle)
    centre = verts.mean(0)
    return (verts - centre) @ rot.T + centre + rng.uniform(-0.3, 0.3, 3)


def sample_surface(verts: np.ndarray, faces: np.ndarray, n: int,
                   rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform over the area of a triangle mesh: (V, 3), (F, 3) -> (n, 3)."""
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    f = rng.choice(len(faces), n, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(n)), rng.random(n)
    return ((1 - r1)[:, None] * a[f] + (r1 * (1 - r2))[:, None] * b[f]
            + (r1 * r2)[:, None] * c[f])


def _scan(verts: np.ndarray, faces: np.ndarray, cfg: Config,
          rng: np.random.Generator) -> np.ndarray:
    """A point cloud of a posed mesh: holes cut, then ``cfg.points`` noisy points."""
    dense = sample_surface(verts, faces, 3 * cfg.points, rng)
    keep = np.ones(len(dense), bool)
    for centre in dense[rng.choice(len(dense), cfg.holes, replace=False)]:
        keep &= np.linalg.norm(dense - centre, axis=1) > cfg.hole
    pts = dense[keep][: cfg.points]
    return pts + rng.normal(scale=cfg.noise, size=pts.shape)


def model_scan(model, seed: int, n: int = 10_000, noise: float = 0.0):
    """A scan made by a model itself (for checking fits): random betas, a synergy pose at the
    model's joint axes, a random placement, ``n`` area-uniform points with Gaussian ``noise``.

    Returns the parameters (:class:`~mano_core.HandParams`), the vertices (V, 3) and the
    points (n, 3). Needs fingertip vertices (``model.tip_vertex_ids``) for the joint axes.
    """
    from ..params import HandParams

    rng = np.random.default_rng(seed)
    axes = syn.mesh_joint_axes(model.v_template, model.rest_joints(), model.tip_vertex_ids)
    betas = rng.normal(size=model.num_betas)
    pose = syn.sample_poses(rng, 1, axes)[0]
    orient = rng.normal(size=3)
    orient *= rng.uniform(0, np.pi) / np.linalg.norm(orient)
    transl = rng.normal(scale=0.2, size=3)
    verts = model.forward(betas, pose, orient, transl).vertices
    pts = sample_surface(verts, model.faces, n, rng)
    if noise:
        pts = pts + rng.normal(scale=noise, size=pts.shape)
    return HandParams(betas, pose, orient, transl, model.side), verts, pts
