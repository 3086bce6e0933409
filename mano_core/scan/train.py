"""Training a hand model from registrations, as MANO is trained from its scans.

A registration is a mesh in the model's topology (vertex i the same place of the hand in
every registration) with its fitted pose and placement. From a set of them,
:func:`train_model` learns what the seed's model learns, keeping the initial model's joint
regressor, skinning weights, kinematic tree and faces:

- pose blend shapes: each registration is unposed by the inverse of its blended LBS
  transforms (at its subject's own rest joints); the rest-frame meshes of one subject differ
  only by the pose correctives, so the correctives are the regularized least-squares fit of
  those differences on the 135 pose features, per group of vertices with the same
  influences (:func:`mano_core.synthetic.correctives.fit_correctives`), and each subject's
  rest shape is its mean rest-frame mesh less the correctives of its mean pose features;
- shape space: PCA of the subjects' pose-normalized rest shapes (template = their mean,
  blend shapes scaled so that betas have unit variance);
- pose PCA: ``hands_mean`` and ``hands_components`` from the training poses.

:func:`mirror_augment` turns left registrations into right ones (``p M``, mirrored poses):
one right model is trained from both hands and the left model is ``mirror`` of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..lbs import pose_features, rigid_transforms, rodrigues
from ..mirror import mirror_points, mirror_pose
from ..model import HandModel
from ..naming import NUM_POSE, check_side, other_side
from ..synthetic.correctives import fit_correctives
from ..validate import float_array
from .solver import HandFit, VertexTerm, solve

__all__ = ["RIDGE", "Registrations", "fit_registrations", "mirror_augment", "train_model"]

RIDGE = 1e-3  # relative ridge of the pose blend-shape regression


@dataclass(frozen=True, eq=False)
class Registrations:
    """R registrations of one side, in a model's topology.

    vertices : (R, V, 3) float, posed meshes, metres; hand_pose : (R, 45) float;
    global_orient : (R, 3) float; transl : (R, 3) float (``forward`` semantics);
    subject : (R,) int, registrations with equal labels share one rest shape (one hand of
    one person); side : 'right' or 'left'; betas : (R, S) float or None, fitted shapes
    (they start the rest shapes of :func:`train_model`).
    """

    vertices: np.ndarray
    hand_pose: np.ndarray
    global_orient: np.ndarray
    transl: np.ndarray
    subject: np.ndarray
    side: str = "right"
    betas: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        v = float_array("vertices", self.vertices, (None, None, 3))
        r = len(v)
        if r == 0:
            raise ValueError("vertices: no registrations")
        set_(self, "vertices", v)
        set_(self, "hand_pose", float_array("hand_pose", self.hand_pose, (r, NUM_POSE)))
        set_(self, "global_orient", float_array("global_orient", self.global_orient, (r, 3)))
        set_(self, "transl", float_array("transl", self.transl, (r, 3)))
        s = np.asarray(self.subject)
        if s.shape != (r,) or s.dtype.kind not in "iu":
            raise ValueError(f"subject: expected ({r},) integers, got {s.dtype} {s.shape}")
        set_(self, "subject", s.astype(np.int64))
        set_(self, "side", check_side(self.side))
        if self.betas is not None:
            set_(self, "betas", float_array("betas", self.betas, (r, None)))

    def __len__(self) -> int:
        return len(self.vertices)

    @staticmethod
    def concat(*parts: "Registrations") -> "Registrations":
        """Registrations of one side together; subjects of different parts stay distinct."""
        sides = {p.side for p in parts}
        if len(sides) != 1:
            raise ValueError(f"concat: registrations of both sides {sorted(sides)}; "
                             "mirror_augment the left ones first")
        labels, offset = [], 0
        for p in parts:
            _, inv = np.unique(p.subject, return_inverse=True)
            labels.append(inv + offset)
            offset += inv.max() + 1
        cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
        betas = None if any(p.betas is None for p in parts) else cat("betas")
        return Registrations(cat("vertices"), cat("hand_pose"), cat("global_orient"),
                             cat("transl"), np.concatenate(labels), sides.pop(), betas)


def mirror_augment(regs: Registrations) -> Registrations:
    """Registrations of the other side: vertices ``p M``, poses and orientations mirrored,
    translations ``t M``; subjects kept. Left registrations become right ones, so that a
    right model is trained from both hands (the seed's augmented dataset)."""
    return Registrations(mirror_points(regs.vertices), mirror_pose(regs.hand_pose),
                         mirror_pose(regs.global_orient), mirror_points(regs.transl),
                         regs.subject, other_side(regs.side), regs.betas)


def fit_registrations(model: HandModel, vertices, subject, *, shape: bool = True,
                      max_iter: int = 30) -> Registrations:
    """Fit a model to meshes in its topology (known correspondences): poses and placements.

    vertices : (R, V, 3) float; subject : (R,) int. Each mesh is fitted vertex to vertex
    (full pose, shape if ``shape``, placement from a Procrustes start) with weak priors.
    Returns :class:`Registrations` of ``model.side``.
    """
    verts = float_array("vertices", vertices, (None, model.num_verts, 3))
    hf = HandFit(model, None, shape, 1e-6, 1e-6)
    rest = hf.model.forward(None, hf.model.hands_mean).vertices
    out = np.zeros((len(verts), 3, 3))
    poses = np.zeros((len(verts), NUM_POSE))
    betas = np.zeros((len(verts), hf.model.num_betas))
    for i, target in enumerate(verts):
        rot, c = _procrustes(rest, target, hf.center)
        s0 = hf.state(np.zeros(hf.model.num_betas), hf.model.hands_mean,
                      np.zeros(3), np.zeros(3))
        s0 = type(s0)(rot, c, s0.betas, s0.z)
        sol = solve(hf, s0, [VertexTerm(target)], max_iter=max_iter, tol=1e-9)
        betas[i], poses[i], out[i, 0], out[i, 1] = hf.params(sol.state)
    return Registrations(verts, poses, out[:, 0], out[:, 1], subject, model.side, betas)


def _procrustes(src: np.ndarray, dst: np.ndarray, center: np.ndarray):
    """Rotation R and c with ``R (src - center) + center + c`` nearest ``dst`` (Kabsch)."""
    ms, md = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((dst - md).T @ (src - ms))
    d = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag([1.0, 1.0, d]) @ vt
    return rot, md - center - rot @ (ms - center)


def train_model(initial: HandModel, regs: Registrations, *, ridge: float = RIDGE,
                rounds: int = 20, tol: float = 1e-8,
                num_betas: int | None = None) -> HandModel:
    """A model trained from registrations (see the module docstring).

    initial : the model to start from (its J_regressor, weights, parents, faces stay);
    regs : registrations of ``initial.side`` (``mirror_augment`` the other side's first);
    ridge : relative ridge of the pose blend shapes; rounds, tol : at most ``rounds``
    alternations of rest shapes (and so rest joints) and correctives, until no rest vertex
    moves by more than ``tol`` metres. Rest shapes start from the initial model's shape of
    each subject's mean fitted betas (``regs.betas``; the template without them); num_betas : shape components (default: the
    initial model's); components the subjects cannot support (more than subjects - 1) are
    zero. Returns a new HandModel (same side and topology).
    """
    if regs.side != initial.side:
        raise ValueError(f"regs: {regs.side} registrations for a {initial.side} model; "
                         "use mirror_augment")
    if regs.vertices.shape[1] != initial.num_verts:
        raise ValueError(f"regs: {regs.vertices.shape[1]} vertices, the model has "
                         f"{initial.num_verts}")
    m = initial.astype(np.float64)
    labels, subj = np.unique(regs.subject, return_inverse=True)
    n_subj = len(labels)
    full = np.concatenate([regs.global_orient[:, None], regs.hand_pose.reshape(-1, 15, 3)], 1)
    rot = rodrigues(full)  # (R, 16, 3, 3)
    feats = pose_features(rot)  # (R, 135)
    posedirs = np.zeros_like(m.posedirs)
    count = np.bincount(subj, minlength=n_subj).astype(float)
    if regs.betas is not None and regs.betas.shape[1] == m.num_betas:
        mean_b = np.zeros((n_subj, m.num_betas))
        np.add.at(mean_b, subj, regs.betas)
        rest = m.shaped_vertices(mean_b / count[:, None])
    else:
        rest = np.stack([m.v_template] * n_subj)
    for _ in range(max(1, rounds)):
        unposed = _unpose(m, regs, rot, rest[subj])
        mean_u = np.zeros_like(rest)
        mean_f = np.zeros((n_subj, feats.shape[1]))
        np.add.at(mean_u, subj, unposed)
        np.add.at(mean_f, subj, feats)
        mean_u /= count[:, None, None]
        mean_f /= count[:, None]
        posedirs = fit_correctives(feats - mean_f[subj], unposed - mean_u[subj], m.weights,
                                   ridge)
        new = mean_u - np.einsum("vcp,sp->svc", posedirs, mean_f)
        moved = np.abs(new - rest).max()
        rest = new
        if moved < tol:
            break
    template, shapedirs = _shape_space(rest, num_betas or m.num_betas)
    hands_mean, comps = _pose_pca(regs.hand_pose)
    return m.replace(v_template=template, shapedirs=shapedirs, posedirs=posedirs,
                     hands_mean=hands_mean, hands_components=comps,
                     name=f"{initial.name} (trained on {len(regs)} registrations, "
                          f"{n_subj} hands)")


def _unpose(m: HandModel, regs: Registrations, rot: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Rest-frame meshes (R, V, 3): each registration through the inverse of its blended
    LBS transforms at its subject's rest joints ``J_regressor @ rest``."""
    joints = np.einsum("jv,rvc->rjc", m.J_regressor, rest)
    _, a = rigid_transforms(rot, joints, np.asarray(m.parents))
    tv = np.einsum("vj,rjcd->rvcd", m.weights, a)  # (R, V, 3, 4)
    x = regs.vertices - regs.transl[:, None]
    return np.linalg.solve(tv[..., :3], (x - tv[..., 3])[..., None])[..., 0]


def _shape_space(rest: np.ndarray, num_betas: int) -> tuple[np.ndarray, np.ndarray]:
    """Template (V, 3) and shape blend shapes (V, 3, S) from subjects' rest shapes (n, V, 3)."""
    n, v = rest.shape[:2]
    template = rest.mean(0)
    d = (rest - template).reshape(n, -1)
    shapedirs = np.zeros((v, 3, num_betas))
    if n > 1:
        _, sing, vt = np.linalg.svd(d, full_matrices=False)
        k = min(num_betas, n - 1)
        std = sing[:k] / np.sqrt(n - 1)
        dirs = vt[:k] * std[:, None]
        dirs *= np.sign(dirs.sum(1, keepdims=True) + 1e-300)  # a fixed sign per component
        shapedirs[..., :k] = dirs.reshape(k, v, 3).transpose(1, 2, 0)
    return template, shapedirs


def _pose_pca(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean (45,) and components (45, 45), rows by decreasing variance, signs fixed."""
    mean = poses.mean(0)
    cov = np.cov((poses - mean).T) if len(poses) > 1 else np.zeros((NUM_POSE, NUM_POSE))
    val, vec = np.linalg.eigh(cov)
    comps = vec[:, np.argsort(val)[::-1]].T
    big = np.argmax(np.abs(comps), 1)
    comps *= np.sign(comps[np.arange(NUM_POSE), big])[:, None]
    return mean, comps
