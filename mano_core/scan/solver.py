"""Levenberg-Marquardt fitting of a hand model to points, using the model's structure.

The fitted hand is ``X = R (v(betas, pose) - m) + m + c``: ``v`` the model's vertices without
global rotation or translation, ``R`` and ``c`` a rigid motion about the fixed point ``m`` (the
centre of the model's mean-pose mesh), updated as ``R <- exp(w) R``. Vertex Jacobians:

- rotation and translation analytically (``dX/dw = -[X - m - c]x``, ``dX/dc = I``);
- shape and pose by forward differences from ONE batched forward of ``1 + S + P`` parameter
  sets, in float32 (~50k hands/s, so a full 61-column Jacobian costs about a millisecond; the
  residuals and the vertices stay float64); the pose is linear in its coordinates (PCA
  coefficients or the 45 axis-angle numbers), so each column is one perturbed pose.

Least-squares terms (:class:`ScanTerm` scan-to-mesh, :class:`ModelToScanTerm` model-to-scan,
:class:`VertexTerm` known vertex targets) turn these into residual rows; :func:`solve` runs
damped Gauss-Newton on their sum plus the priors of :class:`HandFit`.

Cost, in units of squared millimetres: ``mean_i rho(d_i) / (1 mm)^2 + shape_prior |betas|^2
+ pose_prior |hand_pose - hands_mean|^2 + twist_prior sum_i (hand_pose_i . bone_i)^2``
(radians), ``rho`` Huber's function.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse

from ..lbs import rodrigues
from ..model import HandModel
from ..naming import NUM_POSE
from ..quaternion import quat_from_matrix, quat_to_axis_angle
from ..rig import bone_frames
from .distance import MeshDistance, barycentric

MM = 1e-3  # the data term's length scale: residuals are counted in millimetres
FD_STEP = 1e-3  # forward-difference step of shape (units of beta) and pose (radians), float32
MAX_TURN = 0.5  # largest rotation of a joint in one step, radians
BETA_LIMIT = 3.0  # shape coefficients beyond this (in standard deviations) cost 1 mm^2 per unit


@dataclass(frozen=True)
class State:
    """One hand's fit variables: rot (3, 3), c (3,), betas (S,), z (P,) pose coordinates."""

    rot: np.ndarray
    c: np.ndarray
    betas: np.ndarray
    z: np.ndarray


class HandFit:
    """A model with a pose space (full 45-D or its first k PCA components) and priors.

    model : HandModel (evaluated in float64); n_components : None for the full pose space,
    else 0..45 (0: the pose stays ``hands_mean``, a rigid fit); shape : fit the betas (else
    they stay as given); shape_prior, pose_prior : weights of ``|betas|^2`` and ``|hand_pose -
    hands_mean|^2`` against the data term (mm^2); the twist prior is 0 unless set by
    :meth:`with_priors`.
    """

    def __init__(self, model: HandModel, n_components: int | None, shape: bool,
                 shape_prior: float, pose_prior: float, _models=None) -> None:
        self.model = model if model.dtype == np.float64 else model.astype(np.float64)
        m = self.model
        if n_components is not None and not 0 <= int(n_components) <= NUM_POSE:
            raise ValueError(f"n_components: expected 1..{NUM_POSE} or None, got {n_components}")
        self.k = None if n_components is None else int(n_components)
        self.basis = np.eye(NUM_POSE) if self.k is None else m.hands_components[: self.k]
        self.ns = m.num_betas if shape else 0
        self.np = self.basis.shape[0]
        self.nx = 6 + self.ns + self.np
        if _models is None:
            self.model32 = model if model.dtype == np.float32 else model.astype(np.float32)
            self.center = m.forward(None, m.hands_mean).vertices.mean(0)
        else:
            self.model32, self.center = _models
        self.shape_w, self.pose_w = float(shape_prior), float(pose_prior)
        self.twist_w = 0.0
        self.faces = np.ascontiguousarray(m.faces, dtype=np.int64)
        self.bones = bone_directions(m)

    def space(self, n_components: int | None, shape: bool) -> "HandFit":
        """Another pose space (and shape on or off) of the same model and priors."""
        return HandFit(self.model, n_components, shape, self.shape_w, self.pose_w,
                       _models=(self.model32, self.center))

    def with_priors(self, shape_prior: float, pose_prior: float,
                    twist_prior: float = 0.0) -> "HandFit":
        """The same pose space with other prior weights (``twist_prior``: see :meth:`prior`)."""
        other = copy.copy(self)
        other.shape_w, other.pose_w = float(shape_prior), float(pose_prior)
        other.twist_w = float(twist_prior)
        return other

    # ------------------------------------------------------------------ parameters
    def pose(self, z: np.ndarray) -> np.ndarray:
        """Hand pose (45,) of pose coordinates z (P,)."""
        return z @ self.basis if self.k is None else z @ self.basis + self.model.hands_mean

    def z_of_pose(self, hand_pose: np.ndarray) -> np.ndarray:
        """Pose coordinates nearest (least squares) to a hand pose (45,)."""
        if self.k is None:
            return np.array(hand_pose, dtype=float)
        if self.k == 0:
            return np.zeros(0)
        d = np.asarray(hand_pose, float) - self.model.hands_mean
        return np.linalg.lstsq(self.basis.T, d, rcond=None)[0]

    def state(self, betas, hand_pose, global_orient, transl) -> State:
        """The fit state of canonical parameters (see :meth:`params`)."""
        m = self.model
        rot = rodrigues(np.asarray(global_orient, float))
        j0 = m.rest_joints(betas)[0]
        # X = R (v - j0) + j0 + t = R (v - m) + m + c  =>  c = t - (I - R)(m - j0)
        c = np.asarray(transl, float) - (np.eye(3) - rot) @ (self.center - j0)
        return State(rot, c, np.array(betas, dtype=float), self.z_of_pose(hand_pose))

    def params(self, s: State) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Canonical ``betas, hand_pose, global_orient, transl`` of a state, for ``forward``."""
        j0 = self.model.rest_joints(s.betas)[0]
        orient = quat_to_axis_angle(quat_from_matrix(s.rot))
        transl = s.c + (np.eye(3) - s.rot) @ (self.center - j0)
        return s.betas.copy(), self.pose(s.z), orient, transl

    def step(self, s: State, dx: np.ndarray) -> State:
        """The state moved by ``dx`` (nx,): rotation increment, translation, betas, pose.

        A step turning any joint (or the whole hand) by more than ``MAX_TURN`` radians is
        scaled down to that: far from the minimum, weakly observed joints (e.g. a fingertip's
        twist) would otherwise spin.
        """
        turn = max(np.abs(dx[:3]).max(), np.abs((dx[6 + self.ns:] @ self.basis)).max(initial=0.0))
        if turn > MAX_TURN:
            dx = dx * (MAX_TURN / turn)
        rot = rodrigues(dx[:3]) @ s.rot
        betas = s.betas + dx[6:6 + self.ns] if self.ns else s.betas
        return State(rot, s.c + dx[3:6], betas, s.z + dx[6 + self.ns:])

    # ------------------------------------------------------------------ evaluation
    def vertices(self, s: State) -> np.ndarray:
        """World vertices (V, 3) of a state."""
        v = self.model.forward(s.betas, self.pose(s.z)).vertices
        return (v - self.center) @ s.rot.T + self.center + s.c

    def jacobian(self, s: State) -> tuple[np.ndarray, np.ndarray]:
        """World vertices (V, 3) and their Jacobian (3V, nx), rows ``3 i + coordinate``."""
        ny = self.ns + self.np
        betas = np.repeat(s.betas[None], 1 + ny, 0)
        poses = np.repeat(self.pose(s.z)[None], 1 + ny, 0)
        betas[1 + np.arange(self.ns), np.arange(self.ns)] += FD_STEP
        poses[1 + self.ns:] += FD_STEP * self.basis
        # the differences in float32 (twice as fast; the residuals stay float64)
        out = self.model32.forward(betas, poses).vertices.astype(np.float64)  # (1 + ny, V, 3)
        v0 = self.model.forward(s.betas, self.pose(s.z)).vertices
        x = (v0 - self.center) @ s.rot.T + self.center + s.c
        jac = np.empty((x.shape[0], 3, self.nx))
        a = x - self.center - s.c  # d x / d w = e_j x a
        zero = np.zeros(len(a))
        jac[:, :, 0] = np.stack([zero, -a[:, 2], a[:, 1]], 1)
        jac[:, :, 1] = np.stack([a[:, 2], zero, -a[:, 0]], 1)
        jac[:, :, 2] = np.stack([-a[:, 1], a[:, 0], zero], 1)
        jac[:, :, 3:6] = np.eye(3)
        if ny:
            dv = (out[1:] - out[0]) / FD_STEP  # (ny, V, 3)
            jac[:, :, 6:] = np.einsum("yvc,dc->vdy", dv, s.rot)
        return x, jac.reshape(-1, self.nx)

    def prior(self, s: State) -> tuple[np.ndarray, np.ndarray]:
        """Prior residual rows and their Jacobian: ``sqrt(w) betas``, ``max(|betas| - 3, 0)``,
        ``sqrt(w) (pose - mean)`` and, with a twist prior, ``sqrt(w) pose_i . bone_i`` (each
        joint's rotation about its rest bone, :func:`bone_directions`)."""
        rows, jacs = [], []
        if self.ns:
            j = np.zeros((self.ns, self.nx))
            j[:, 6:6 + self.ns] = np.sqrt(self.shape_w) * np.eye(self.ns)
            rows.append(np.sqrt(self.shape_w) * s.betas)
            jacs.append(j)
            # a steep wall beyond |beta| = BETA_LIMIT: no hand is that far from the mean
            over = np.abs(s.betas) - BETA_LIMIT
            j = np.zeros((self.ns, self.nx))
            j[:, 6:6 + self.ns] = np.diag(np.where(over > 0, np.sign(s.betas), 0.0))
            rows.append(np.maximum(over, 0.0))
            jacs.append(j)
        j = np.zeros((NUM_POSE, self.nx))
        j[:, 6 + self.ns:] = np.sqrt(self.pose_w) * self.basis.T
        rows.append(np.sqrt(self.pose_w) * (self.pose(s.z) - self.model.hands_mean))
        jacs.append(j)
        if self.twist_w:
            tw = np.sqrt(self.twist_w)
            # twist of joint i: its axis-angle along its rest bone
            proj = np.einsum("pic,ic->pi", self.basis.reshape(self.np, -1, 3), self.bones)
            j = np.zeros((len(self.bones), self.nx))
            j[:, 6 + self.ns:] = tw * proj.T
            rows.append(tw * np.einsum("ic,ic->i", self.pose(s.z).reshape(-1, 3), self.bones))
            jacs.append(j)
        return np.concatenate(rows), np.concatenate(jacs)


def huber(d: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """IRLS weights and Huber's ``rho`` of distances d (N,): ``d^2`` up to h, then linear."""
    inside = d <= h
    return (np.where(inside, 1.0, h / np.maximum(d, 1e-300)),
            np.where(inside, d ** 2, 2 * h * d - h ** 2))


def bone_directions(model: HandModel) -> np.ndarray:
    """Unit rest-pose bone directions (15, 3) of joints 1..15 (the y axes of
    :func:`~mano_core.rig.bone_frames`: to the joint's child; a fingertip's joint continues
    its parent's bone)."""
    frames = bone_frames(model.rest_joints(), model.parents, model.side)
    return frames.rest[1:, :, 1]


class ScanTerm:
    """Scan-to-mesh: each point's distance to the fitted surface, Huber-weighted.

    points : (N, 3) float; weight : factor of ``mean rho(d) / mm^2``; huber : metres.
    ``update`` finds the closest surface points (AABB tree of the current mesh); the
    Jacobian moves each closest point with its triangle's vertices (barycentric weights),
    projected on the unit vector from the surface to the point: the gradient of the distance.
    """

    def __init__(self, points: np.ndarray, faces: np.ndarray, weight: float = 1.0,
                 huber: float = 0.005) -> None:
        self.points = np.ascontiguousarray(points, dtype=np.float64)
        self.faces = faces
        self.scale = np.sqrt(weight / len(self.points)) / MM
        self.huber = huber

    def update(self, x: np.ndarray) -> float:
        """Closest points on the mesh with vertices ``x`` (V, 3); returns this term's cost."""
        cl = MeshDistance(x, self.faces).query(self.points)
        self.d, self.fid = cl.distances, cl.face_ids
        diff = self.points - cl.points
        tri = self.faces[self.fid]
        # unit direction surface -> point; a point on the surface uses its triangle's normal
        n = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        tiny = self.d < 1e-12
        u = np.where(tiny[:, None], n, diff / np.where(tiny, 1.0, self.d)[:, None])
        self.u = u
        self.bary = np.clip(barycentric(cl.points, x[tri]), 0.0, 1.0)
        self.w, rho = huber(self.d, self.huber)
        return float(self.scale ** 2 * rho.sum())

    def rows(self, jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residuals (N,) and Jacobian rows (N, nx) at the last :meth:`update`."""
        n = len(self.points)
        sw = self.scale * np.sqrt(self.w)
        tri = self.faces[self.fid]
        coef = -(self.bary[:, :, None] * self.u[:, None, :]) * sw[:, None, None]  # (N, 3, 3)
        cols = 3 * tri[:, :, None] + np.arange(3)
        s = scipy.sparse.csr_matrix((coef.ravel(), (np.repeat(np.arange(n), 9), cols.ravel())),
                                    shape=(n, jac.shape[0]))
        return sw * self.d, s @ jac


class VertexTerm:
    """Vertices to target points, ``x_i - target_i``, for known correspondences.

    targets : (V, 3) float; weight : factor of ``mean |x_i - target_i|^2 / mm^2``.
    """

    def __init__(self, targets: np.ndarray, weight: float = 1.0) -> None:
        self.targets = np.asarray(targets, dtype=np.float64)
        self.scale = np.sqrt(weight / len(self.targets)) / MM
        self.w = np.ones(len(self.targets))

    def update(self, x: np.ndarray) -> float:
        self.e = x - self.targets
        return float(self.scale ** 2 * (self.e ** 2).sum())

    def rows(self, jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sw = np.repeat(self.scale * np.sqrt(self.w), 3)
        return sw * self.e.ravel(), sw[:, None] * jac


class ModelToScanTerm(VertexTerm):
    """Model-to-scan: each vertex to its nearest scan point (KD-tree), Huber-weighted.

    points : (N, 3) float scan points; weight as for :class:`VertexTerm`; huber : metres.
    Pulls the whole model into the scan while the placement is still rough; vertices in
    regions the scan misses only pull with a bounded (linear) force.
    """

    def __init__(self, points: np.ndarray, num_verts: int, weight: float = 1.0,
                 huber: float = 0.005) -> None:
        from scipy.spatial import cKDTree

        self.tree = cKDTree(points)
        self.points = points
        self.scale = np.sqrt(weight / num_verts) / MM
        self.huber = huber

    def update(self, x: np.ndarray) -> float:
        d, idx = self.tree.query(x)
        self.e = x - self.points[idx]
        self.w, rho = huber(d, self.huber)
        return float(self.scale ** 2 * rho.sum())


@dataclass(frozen=True)
class Solved:
    state: State
    cost: float
    iterations: int


def solve(hf: HandFit, s: State, terms: list, *, max_iter: int = 20, tol: float = 1e-6,
          lam: float = 1e-3) -> Solved:
    """Levenberg-Marquardt from state ``s`` on the terms' costs plus the priors.

    Each iteration builds the Jacobian once, then tries damped steps until one lowers the
    cost (each try refreshes the closest points). Stops when an accepted step lowers the cost
    by less than ``tol`` (relative) or after ``max_iter`` iterations.
    """
    def cost_at(state):
        x = hf.vertices(state)
        r, _ = hf.prior(state)
        return sum(t.update(x) for t in terms) + float(r @ r)

    cost = cost_at(s)
    it = 0
    for it in range(1, max_iter + 1):
        _, jac = hf.jacobian(s)  # the terms hold the closest points of s (its cost_at)
        rs, js = zip(*(t.rows(jac) for t in terms))
        rp, jp = hf.prior(s)
        r = np.concatenate(rs + (rp,))
        j = np.concatenate(js + (jp,))
        h = j.T @ j
        g = j.T @ r
        diag = np.maximum(np.diag(h), 1e-12 * max(np.diag(h).max(), 1e-300))
        accepted = False
        for _ in range(10):
            dx = scipy.linalg.cho_solve(scipy.linalg.cho_factor(h + lam * np.diag(diag)), -g)
            trial = hf.step(s, dx)
            c = cost_at(trial)
            if c < cost:
                accepted = True
                lam = max(lam / 3.0, 1e-9)
                break
            lam *= 4.0
        if not accepted:
            break
        rel = (cost - c) / max(cost, 1e-300)
        s, cost = trial, c
        if rel < tol:
            break
    return Solved(s, cost, it)
