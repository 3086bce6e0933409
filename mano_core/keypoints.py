"""Fitting MANO to 21 hand keypoints (hand trackers, MediaPipe world landmarks, mocap).

:func:`fit_keypoints` returns canonical parameters per frame and the per-keypoint residuals.
How (all numpy, built on the model's structure rather than on a generic optimizer):

- The 21 keypoints of a pose (16 joints along the chain, 5 fingertip vertices skinned exactly)
  cost a few small products; their Jacobian is analytic: a joint's axis-angle moves every
  keypoint below it by ``-[p - j_k]x R_k^glob J_r(theta_k)`` (``J_r`` the SO(3) right Jacobian),
  fingertips treated as carried by their last joint for the Jacobian only (the residual is
  exact). Gauss-Newton with Levenberg damping, 51 unknowns per frame.
- Twist about a bone moves no keypoint: a Gaussian prior on the pose PCA coefficients (about
  ``hands_mean``, standard deviations decaying with the component index, since MANO's
  components are sorted by variance) keeps twists plausible.
- Frames are fitted in order, each starting from the previous one (a warm start: 2-4 steps),
  with an optional smoothness weight pulling it towards the previous frame; a frame whose fit
  stays poor is fitted again from a rigid alignment of the palm.
- With ``shape=True`` one set of betas is fitted for the sequence: first from bone lengths,
  then alternating pose fits on a subset of frames with the exact linear solve for betas at
  fixed rotations (keypoints are affine in betas when the rotations are fixed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lbs import _SKEW, chain_levels, rodrigues
from .model import HandModel
from .naming import JOINT_NAMES, KEYPOINT_NAMES, NUM_JOINTS, NUM_KEYPOINTS, PARENTS, TIP_NAMES
from .params import HandParams
from .validate import float_array

__all__ = ["KEYPOINT_ORDERS", "MEDIAPIPE_LANDMARKS", "KeypointFit", "fit_keypoints"]

_FINGERS = ("thumb", "index", "middle", "ring", "pinky")
#: Wrist, then per finger (thumb to pinky) its three joints and the tip: OpenPose's, MediaPipe's
#: and manopth's order, as MANO keypoint names.
_WRIST_FIRST = ("wrist",) + tuple(n for f in _FINGERS for n in (f + "1", f + "2", f + "3", f + "_tip"))
#: Keypoint orders by name: each lists the MANO keypoint at each input position.
KEYPOINT_ORDERS = {"mano": KEYPOINT_NAMES, "openpose": _WRIST_FIRST, "mediapipe": _WRIST_FIRST}
#: MediaPipe's 21 hand landmarks, in its order (the MANO names in ``KEYPOINT_ORDERS``).
MEDIAPIPE_LANDMARKS = ("WRIST", "THUMB_CMC", "THUMB_MCP", "THUMB_IP", "THUMB_TIP") + tuple(
    f"{f}_{j}" for f in ("INDEX_FINGER", "MIDDLE_FINGER", "RING_FINGER", "PINKY")
    for j in ("MCP", "PIP", "DIP", "TIP"))

_EYE3 = np.eye(3)
_TIP_BONE = tuple(JOINT_NAMES.index(f + "3") for f in _FINGERS)  # tips ride on these
_PALM = tuple(JOINT_NAMES.index(n) for n in ("wrist", "index1", "middle1", "ring1", "pinky1",
                                             "thumb1"))


@dataclass(frozen=True)
class KeypointFit:
    """Result of :func:`fit_keypoints`.

    params : canonical parameters (T frames) for the model that was fitted.
    keypoints : (T, 21, 3) float, the fitted model's keypoints in the input order, metres.
    residuals : (T, 21) float, distance of each fitted keypoint to its target, metres (NaN where
        the target was missing).
    """

    params: HandParams
    keypoints: np.ndarray
    residuals: np.ndarray

    @property
    def mean_error(self) -> float:
        return float(np.nanmean(self.residuals))


def fit_keypoints(model: HandModel, keypoints, *, order: str = "mano", shape: bool = True,
                  betas=None, scale: float = 1.0, confidence=None, prior_weight: float = 1e-6,
                  shape_prior_weight: float = 1e-6, smoothness: float = 0.0,
                  iterations: int = 30) -> KeypointFit:
    """Canonical MANO parameters whose 21 keypoints match ``keypoints``, frame by frame.

    model : the hand to fit (right or left; it must name its fingertip vertices).
    keypoints : (21, 3) (one frame, T = 1) or (T, 21, 3) float in ``order`` ('mano': the 16 joints then the tips;
        'mediapipe' / 'openpose': wrist, then thumb to pinky, base to tip), in metres after
        multiplying by ``scale`` (e.g. 0.001 for millimetres). NaN marks a missing keypoint.
    shape : fit one set of betas for the sequence; else use ``betas`` (default zeros).
    confidence : (T, 21) or (21,) weights >= 0 per keypoint (e.g. a tracker's scores).
    prior_weight : weight of the pose PCA prior, in m^2 per unit of squared z-score.
    shape_prior_weight : same for betas. smoothness : weight pulling each frame towards the
        previous one (m^2 per rad^2 / per m^2), 0 for none.
    iterations : Gauss-Newton steps for a frame fitted from scratch (warm starts use fewer).
    Returns a :class:`KeypointFit`.
    """
    if model.tip_vertex_ids is None:
        raise ValueError("model: names no fingertip vertices (tip_vertex_ids); set them with "
                         "model.replace(tip_vertex_ids=...)")
    if order not in KEYPOINT_ORDERS:
        raise ValueError(f"order: expected one of {sorted(KEYPOINT_ORDERS)}, got {order!r}")
    kp = float_array("keypoints", keypoints, finite=False)
    kp = kp[None] if kp.ndim == 2 else kp
    if kp.ndim != 3 or kp.shape[1:] != (NUM_KEYPOINTS, 3) or len(kp) == 0:
        raise ValueError(f"keypoints: expected shape (21, 3) or (T, 21, 3), got {kp.shape}")
    if np.isinf(kp).any():
        raise ValueError("keypoints: contains infinite values")
    perm = np.array([KEYPOINT_NAMES.index(n) for n in KEYPOINT_ORDERS[order]])  # input -> MANO
    target = np.empty_like(kp)
    target[:, perm] = kp * float(scale)
    w = np.ones(kp.shape[:2]) if confidence is None else np.broadcast_to(
        float_array("confidence", confidence), kp.shape[:2]).copy()
    if np.any(w < 0):
        raise ValueError("confidence: weights must be >= 0")
    weights = np.empty_like(w)
    weights[:, perm] = w
    weights[np.isnan(target).any(-1)] = 0.0
    if np.any((weights > 0).sum(1) < 4):
        raise ValueError("keypoints: every frame needs at least 4 keypoints with weight > 0")
    target = np.nan_to_num(target)

    solver = _Solver(model, prior_weight, smoothness, iterations)
    if shape:
        b = _fit_shape(model, solver, target, weights, shape_prior_weight)
    else:
        b = np.zeros(model.num_betas) if betas is None else float_array(
            "betas", betas, (model.num_betas,))
    solver.set_shape(b)
    x = solver.fit_sequence(target, weights)
    fitted = np.stack([solver.keypoints(xi) for xi in x])  # (T, 21, 3) MANO order
    res = np.linalg.norm(fitted - target, axis=-1)
    res[weights == 0] = np.nan
    params = HandParams(b, x[:, 3:48], x[:, :3], x[:, 48:], model.side)
    return KeypointFit(params, fitted[:, perm], res[:, perm])


# ---------------------------------------------------------------------- the solver
def _right_jacobian(aa: np.ndarray) -> np.ndarray:
    """SO(3) right Jacobians of axis-angle vectors (16, 3) -> (16, 3, 3):
    ``R(a + d) = R(a) exp([J_r(a) d]x)`` to first order;
    ``J_r = I - (1 - cos t)/t^2 [a]x + (t - sin t)/t^3 [a]x^2`` with ``[a]x^2 = a a^T - t^2 I``."""
    t2 = (aa * aa).sum(-1)
    t = np.sqrt(t2)
    small = t < 1e-6
    ts = np.where(small, 1.0, t)
    a = np.where(small, 0.5, (1 - np.cos(ts)) / (ts * ts))
    b = np.where(small, 1.0 / 6.0, (ts - np.sin(ts)) / (ts * ts * ts))
    out = (aa @ (-_SKEW)).reshape(-1, 3, 3) * a[:, None, None]
    out += (b[:, None] * aa)[:, :, None] * aa[:, None, :]
    out += (1 - b * t2)[:, None, None] * _EYE3
    return out


class _Solver:
    """Per-frame Gauss-Newton on ``x = [global_orient (3), hand_pose (45), transl (3)]``."""

    def __init__(self, model: HandModel, prior_weight: float, smoothness: float,
                 iterations: int):
        self.model = model.astype(np.float64)
        self.levels = chain_levels(np.asarray(model.parents))
        self.tips = np.asarray(model.tip_vertex_ids)
        self.iterations = int(iterations)
        self.smoothness = float(smoothness)
        # ancestors (incl. itself) of each keypoint: joints, then the tips' last joints
        anc = np.zeros((NUM_KEYPOINTS, NUM_JOINTS), bool)
        for i in range(NUM_KEYPOINTS):
            k = i if i < NUM_JOINTS else _TIP_BONE[i - NUM_JOINTS]
            while k >= 0:
                anc[i, k] = True
                k = PARENTS[k]
        self.mask3 = anc[:, :, None].astype(np.float64)
        self._eye = np.eye(3)
        self._jbuf = np.zeros((NUM_KEYPOINTS, 3, 51))
        self._jbuf[:, :, 48:] = np.eye(3)  # transl: identity for every keypoint
        # pose prior: z = (theta - mean) @ inv(components) / sigma, sorted by variance
        m = self.model
        inv = np.linalg.inv(m.hands_components)
        sigma = 1.5 * 0.9 ** np.arange(45)
        p = inv / sigma
        self.mean = m.hands_mean
        self.prior_h = prior_weight * (p @ p.T)  # (45, 45) on hand_pose
        self.weights_tip = m.weights[self.tips]  # (5, 16)
        self.posedirs_tip = m.posedirs[self.tips].reshape(15, -1)  # (15, 135)

    def set_shape(self, betas: np.ndarray) -> None:
        m = self.model
        self.betas = np.asarray(betas, float)
        self.j_rest = m.rest_joints(self.betas)
        self.tip_rest = m.shaped_vertices(self.betas)[self.tips]
        par = np.array(PARENTS)
        offsets = self.j_rest - np.where(par[:, None] >= 0, self.j_rest[par], 0.0)
        self.level_offsets = [(k, p, offsets[k][..., None]) for k, p in self.levels]
        self.j_rest_col = self.j_rest[..., None]

    # ------------------------------------------------------------------ forward
    def _chain(self, x):
        r = rodrigues(x[:48].reshape(NUM_JOINTS, 3))
        g = np.empty_like(r)
        pos = np.empty((NUM_JOINTS, 3))
        g[0], pos[0] = r[0], self.j_rest[0]
        for kids, pars, off in self.level_offsets:
            gp = g[pars]
            g[kids] = gp @ r[kids]
            pos[kids] = pos[pars] + (gp @ off)[..., 0]
        feat = (r[1:] - self._eye).reshape(-1)
        v = self.tip_rest + (self.posedirs_tip @ feat).reshape(5, 3)
        shift = pos - (g @ self.j_rest_col)[..., 0]
        rot_t = (self.weights_tip @ g.reshape(NUM_JOINTS, 9)).reshape(5, 3, 3)
        tips = (rot_t @ v[..., None])[..., 0] + self.weights_tip @ shift
        kp = np.concatenate([pos, tips]) + x[48:]
        return kp, g, pos + x[48:]

    def keypoints(self, x) -> np.ndarray:
        return self._chain(x)[0]

    def affine_in_betas(self, x):
        """Keypoints at betas = 0 without translation (21, 3), and their derivative (63, S)
        w.r.t. betas at the rotations of ``x`` (exact: they are affine in betas then)."""
        m = self.model
        basis = m.joint_basis()  # (1 + S, 16, 3): J = basis[0] + sum b_n basis[n]
        tip_b = np.concatenate([m.v_template[None, self.tips],
                                m.shapedirs[self.tips].transpose(2, 0, 1)])  # (1 + S, 5, 3)
        r = rodrigues(x[:48].reshape(NUM_JOINTS, 3))
        g = np.empty_like(r)
        g[0] = r[0]
        for kids, pars in self.levels:
            g[kids] = g[pars] @ r[kids]
        par = np.array(PARENTS)
        off = basis - np.where(par[:, None] >= 0, basis[:, par], 0.0)  # (1 + S, 16, 3)
        pos = np.empty_like(basis)
        pos[:, 0] = basis[:, 0]
        for kids, pars in self.levels:
            pos[:, kids] = pos[:, pars] + (g[pars] @ off[:, kids][..., None])[..., 0]
        feat = (r[1:] - self._eye).reshape(-1)
        v = tip_b.copy()
        v[0] += (self.posedirs_tip @ feat).reshape(5, 3)  # pose blend shapes: not in betas
        shift = pos - (g @ basis[..., None])[..., 0]
        rot_t = (self.weights_tip @ g.reshape(NUM_JOINTS, 9)).reshape(5, 3, 3)
        tips = (rot_t @ v[..., None])[..., 0] + self.weights_tip @ shift
        kp = np.concatenate([pos, tips], axis=1)  # (1 + S, 21, 3)
        return kp[0], kp[1:].reshape(len(kp) - 1, -1).T

    def _jacobian(self, x, kp, g, pos) -> np.ndarray:
        m = g @ _right_jacobian(x[:48].reshape(NUM_JOINTS, 3))  # (16, 3, 3): columns = axes
        d = (kp[:, None, :] - pos[None, :, :]) * self.mask3  # (21, 16, 3), zero off-ancestors
        # -[d]x m_c = m_c x d for each column c: (21, 16, 3 axis, 3 c)
        mx, my, mz = m[:, 0, :], m[:, 1, :], m[:, 2, :]  # (16, 3 c)
        dx, dy, dz = d[..., 0:1], d[..., 1:2], d[..., 2:3]  # (21, 16, 1)
        out = self._jbuf
        out[:, 0, :48] = (my * dz - mz * dy).reshape(NUM_KEYPOINTS, 48)
        out[:, 1, :48] = (mz * dx - mx * dz).reshape(NUM_KEYPOINTS, 48)
        out[:, 2, :48] = (mx * dy - my * dx).reshape(NUM_KEYPOINTS, 48)
        return out.reshape(3 * NUM_KEYPOINTS, 51)

    # ------------------------------------------------------------------ one frame
    def fit_frame(self, target, w, x0, prev=None, iterations=None):
        """GN/LM from x0; returns (x, mean weighted residual in m)."""
        x = x0.copy()
        sw = np.repeat(np.sqrt(w), 3)
        lam = 1e-4
        kp, g, pos = self._chain(x)
        cost = self._cost(kp, target, sw, x, prev)
        for _ in range(iterations or self.iterations):
            jac = self._jacobian(x, kp, g, pos) * sw[:, None]
            r = (kp - target).reshape(-1) * sw
            h = jac.T @ jac
            grad = jac.T @ r
            dh = x[3:48] - self.mean
            h[3:48, 3:48] += self.prior_h
            grad[3:48] += self.prior_h @ dh
            if prev is not None and self.smoothness > 0:
                h[np.diag_indices(51)] += self.smoothness
                grad += self.smoothness * (x - prev)
            while True:
                hd = h.copy()
                hd[np.diag_indices(51)] += lam * (np.diag(h) + 1e-9)
                step = np.linalg.solve(hd, -grad)
                xn = x + step
                kpn, gn, posn = self._chain(xn)
                cn = self._cost(kpn, target, sw, xn, prev)
                if cn <= cost:
                    lam = max(lam * 0.3, 1e-7)
                    break
                lam *= 10
                if lam > 1e4:
                    return x, self._error(kp, target, w)
            # converged: steps below a micrometre / microradian, or the cost stalls
            small = np.abs(step).max() < 1e-6 or cost - cn < 1e-4 * cost + 1e-16
            x, kp, g, pos, cost = xn, kpn, gn, posn, cn
            if small:
                break
        return x, self._error(kp, target, w)

    def _cost(self, kp, target, sw, x, prev):
        r = (kp - target).reshape(-1) * sw
        dh = x[3:48] - self.mean
        c = r @ r + dh @ self.prior_h @ dh
        if prev is not None and self.smoothness > 0:
            c += self.smoothness * float((x - prev) @ (x - prev))
        return 0.5 * c

    @staticmethod
    def _error(kp, target, w):
        e = np.linalg.norm(kp - target, axis=-1)
        return float((e * (w > 0)).sum() / max((w > 0).sum(), 1))

    def rigid_start(self, target, w) -> np.ndarray:
        """Flat mean pose, palm rigidly aligned (Kabsch on wrist, MCPs and thumb base)."""
        x = np.zeros(51)
        x[3:48] = self.mean
        rest, _, _ = self._chain(x)
        idx = [i for i in _PALM if w[i] > 0]
        if len(idx) < 3:
            idx = list(np.flatnonzero(w > 0))
        a, b = rest[idx], target[idx]
        ca, cb = a.mean(0), b.mean(0)
        u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
        d = np.sign(np.linalg.det(vt.T @ u.T))
        r = vt.T @ np.diag([1, 1, d]) @ u.T  # b ~ r a + (cb - r ca)
        from .convert import axis_angle_from_matrix
        x[:3] = axis_angle_from_matrix(r)
        j0 = self.j_rest[0]
        x[48:] = r @ j0 + cb - r @ ca - j0  # rotation about J0, not the origin
        return x

    def fit_sequence(self, targets, weights, init=None) -> np.ndarray:
        """Frames in order, each warm-started from the previous one (or from ``init[t]``)."""
        xs = np.empty((len(targets), 51))
        prev = None
        for t, (tg, w) in enumerate(zip(targets, weights)):
            start = prev if init is None else init[t]
            if start is None:
                x, err = self.fit_frame(tg, w, self.rigid_start(tg, w))
            else:
                x, err = self.fit_frame(tg, w, start, prev, iterations=8)
                if err > 0.01:  # lost: start again from the palm
                    x2, err2 = self.fit_frame(tg, w, self.rigid_start(tg, w), prev)
                    if err2 < err:
                        x, err = x2, err2
            xs[t] = prev = x
        return xs


# ---------------------------------------------------------------------- shape
def _fit_shape(model, solver, targets, weights, prior) -> np.ndarray:
    """Betas for a sequence: from bone lengths, then alternating pose fits on up to 16 frames
    with the exact linear least squares for betas (and translations) at fixed rotations."""
    m = solver.model
    s = m.num_betas
    basis = m.joint_basis()  # (1 + S, 16, 3)
    par = np.array(PARENTS)
    # bone vectors of the 15 joint bones as affine functions of betas
    a = (basis[0, 1:] - basis[0, par[1:]])  # (15, 3)
    bmat = (basis[1:, 1:] - basis[1:, par[1:]]).transpose(1, 2, 0)  # (15, 3, S)
    ok = (weights[:, 1:NUM_JOINTS] > 0) & (weights[:, par[1:]] > 0)
    lengths = np.linalg.norm(targets[:, 1:NUM_JOINTS] - targets[:, par[1:]], axis=-1)
    with np.errstate(invalid="ignore"):
        obs = np.nansum(np.where(ok, lengths, 0), 0) / np.maximum(ok.sum(0), 1)
    use = ok.sum(0) > 0
    b = np.zeros(s)
    for _ in range(10):  # Gauss-Newton on |a + B b| = observed length
        v = a + bmat @ b
        n = np.linalg.norm(v, axis=-1)
        jac = np.einsum("kc,kcs->ks", v / n[:, None], bmat)[use]
        r = (n - obs)[use]
        h = jac.T @ jac + prior * np.eye(s) * 1e3
        b = b - np.linalg.solve(h, jac.T @ r + prior * 1e3 * b)
    frames = np.unique(np.linspace(0, len(targets) - 1, min(len(targets), 16)).astype(int))
    xs = None
    for _ in range(4):
        solver.set_shape(b)
        xs = solver.fit_sequence(targets[frames], weights[frames], xs)
        b = _betas_at_fixed_rotations(solver, xs, targets[frames], weights[frames], prior)
    return b


def _betas_at_fixed_rotations(solver, xs, targets, weights, prior) -> np.ndarray:
    """Exact least squares for betas (shared) and translations (per frame) with the rotations
    of ``xs`` fixed: keypoints are affine in both then."""
    s = solver.model.num_betas
    n = len(xs)
    big = np.zeros((3 * NUM_KEYPOINTS * n + s, s + 3 * n))
    vec = np.zeros(3 * NUM_KEYPOINTS * n + s)
    eye = np.tile(np.eye(3), (NUM_KEYPOINTS, 1))
    for i, (x, tg, w) in enumerate(zip(xs, targets, weights)):
        base, d = solver.affine_in_betas(x)
        sw = np.repeat(np.sqrt(w), 3)
        rows = slice(63 * i, 63 * (i + 1))
        big[rows, :s] = d * sw[:, None]
        big[rows, s + 3 * i:s + 3 * i + 3] = eye * sw[:, None]
        vec[rows] = (tg - base).reshape(-1) * sw
    big[63 * n:, :s] = np.sqrt(prior) * np.eye(s)
    return np.linalg.lstsq(big, vec, rcond=None)[0][:s]
