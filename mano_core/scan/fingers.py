"""Finger restarts: each finger (kinematic chain from the wrist) re-fitted from a few curls.

Scan-to-mesh fits from a rough start often stop with a finger in a wrong basin: lying in
another finger's points, folded back, twisted. With the rest of the hand in place, the same
fit from a restart of that finger alone usually finds it. :func:`finger_restarts` tries, for
each finger, its joints set to ``scale * hands_mean`` (the mean pose's rotation axes are the
flexion axes; 0 is a flat finger, 2 about a fist) and keeps a restart that lowers the cost.

Each restart moves one chain's 9 pose coordinates only (:class:`ChainFit`): the mesh parts it
does not move are fixed, so every scan point's distance to them is computed once
(:class:`FloorScanTerm`), and only points that those parts do not explain (beyond ``SEEN``)
take part. The cost is the scan-to-mesh term of :mod:`.solver` on those points, the
model-to-scan term of the chain's vertices (:class:`SubsetModelToScan`: a finger cannot
lower the cost by leaving the scan) and the chain's priors.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .distance import MeshDistance
from .solver import FD_STEP, MAX_TURN, MM, HandFit, ModelToScanTerm, ScanTerm, State, huber, solve

__all__ = ["ChainFit", "FloorScanTerm", "SubsetModelToScan", "chains", "finger_restarts"]

SEEN = 0.002  # points within this of the fixed parts are explained without the finger
MOVES = 1e-3  # vertices with less skinning weight on a chain move with the fixed parts


def chains(parents: np.ndarray) -> list[np.ndarray]:
    """Joint ids (in tree order) of each chain hanging from the root: parents (J,) int."""
    parents = np.asarray(parents)
    out = []
    for first in np.flatnonzero(parents == 0):
        chain, frontier = [], [first]
        while frontier:
            j = frontier.pop(0)
            chain.append(j)
            frontier.extend(np.flatnonzero(parents == j))
        out.append(np.array(chain))
    return out


class ChainFit:
    """The pose coordinates of one chain as the only variables of a full-space :class:`HandFit`.

    hf : HandFit with the full pose space (``k is None``); joints : (C,) int joint ids (1..15).
    States are the hf's; only ``z`` at the chain's coordinates changes.
    """

    def __init__(self, hf: HandFit, joints: np.ndarray) -> None:
        if hf.k is not None:
            raise ValueError("ChainFit needs the full pose space")
        self.hf = hf
        self.joints = np.asarray(joints)
        self.idx = (3 * (self.joints[:, None] - 1) + np.arange(3)).ravel()
        self.nx = len(self.idx)

    def vertices(self, s: State) -> np.ndarray:
        return self.hf.vertices(s)

    def jacobian(self, s: State) -> tuple[np.ndarray, np.ndarray]:
        """World vertices (V, 3) and their Jacobian (3V, 3C) in the chain's coordinates."""
        hf = self.hf
        poses = np.repeat(s.z[None], 1 + self.nx, 0)
        poses[1 + np.arange(self.nx), self.idx] += FD_STEP
        out = hf.model32.forward(s.betas, poses).vertices.astype(np.float64)
        dv = (out[1:] - out[0]) / FD_STEP  # (3C, V, 3)
        jac = np.ascontiguousarray((dv @ s.rot.T).transpose(1, 2, 0)).reshape(-1, self.nx)
        return hf.vertices(s), jac

    def prior(self, s: State) -> tuple[np.ndarray, np.ndarray]:
        """The hf's prior rows that the chain's coordinates move, and their Jacobian in them
        (the other rows are constant here)."""
        r, j = self.hf.prior(s)
        j = j[:, 6 + self.hf.ns + self.idx]
        moved = np.any(j != 0, axis=1)
        return r[moved], j[moved]

    def step(self, s: State, dx: np.ndarray) -> State:
        turn = np.abs(dx).max(initial=0.0)
        if turn > MAX_TURN:
            dx = dx * (MAX_TURN / turn)
        z = s.z.copy()
        z[self.idx] += dx
        return State(s.rot, s.c, s.betas, z)


class FloorScanTerm(ScanTerm):
    """Scan-to-mesh against moving faces, each point's distance at most its ``floor``.

    points : (N, 3) float; faces : (F, 3) int, the moving triangles; floor : (N,) float, each
    point's distance to the fixed triangles. Points nearer to the fixed ones keep a constant
    residual (a zero Jacobian row). ``scale`` : the weight of one point (as in the full term).
    """

    def __init__(self, points: np.ndarray, faces: np.ndarray, floor: np.ndarray,
                 scale: float, huber: float = 0.005) -> None:
        super().__init__(points, faces, huber=huber)
        self.floor = floor
        self.scale = scale

    def update(self, x: np.ndarray) -> float:
        super().update(x)
        self.active = self.d < self.floor
        self.d = np.minimum(self.d, self.floor)
        self.w, rho = huber(self.d, self.huber)
        return float(self.scale ** 2 * rho.sum())

    def rows(self, jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, j = super().rows(jac)
        return r, j * self.active[:, None]  # points held by their floor do not move


class SubsetModelToScan(ModelToScanTerm):
    """Model-to-scan of some vertices only: points (N, 3) float; sel (V,) bool, the vertices;
    num_verts : V (each vertex weighs as in a full term of V vertices)."""

    def __init__(self, points: np.ndarray, sel: np.ndarray, num_verts: int) -> None:
        super().__init__(points, num_verts)
        self.sel = sel
        self.rows_sel = (3 * np.flatnonzero(sel)[:, None] + np.arange(3)).ravel()

    def update(self, x: np.ndarray) -> float:
        return super().update(x[self.sel])

    def rows(self, jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return super().rows(jac[self.rows_sel])


def finger_restarts(hf: HandFit, s: State, points: np.ndarray, scales, *, passes: int = 2,
                    max_iter: int = 8) -> tuple[State, int]:
    """Restart each finger (farthest from the scan first) from each curl in ``scales``;
    keep those that lower the cost.

    hf : full-space HandFit (its priors are the restarts'); s : its state; points : (N, 3)
    float scan points; scales : curls, multiples of each chain's ``hands_mean``; passes :
    rounds over all fingers (a round stops early once no finger changed); max_iter : per
    restart. Each point weighs as in a scan-to-mesh term on ``points``.
    Returns the state and the iterations spent.
    """
    model = hf.model
    weights = np.asarray(model.weights)
    faces = hf.faces
    scale = np.sqrt(1.0 / len(points)) / MM
    iters = 0
    tree = cKDTree(points)
    for _ in range(passes):
        changed = False
        for joints in _worst_first(chains(model.parents), weights, hf.vertices(s), tree):
            moving_v = weights[:, joints].sum(1) > MOVES
            moving_f = moving_v[faces].any(1)
            x = hf.vertices(s)
            floor = MeshDistance(x, faces[~moving_f]).query(points).distances
            near = floor > SEEN
            term = FloorScanTerm(points[near], faces[moving_f], floor[near], scale)
            m2s = SubsetModelToScan(points, moving_v, len(x))
            cf = ChainFit(hf, joints)
            r, _ = cf.prior(s)
            best_cost, best = term.update(x) + m2s.update(x) + float(r @ r), None
            for sc in scales:
                z = s.z.copy()
                z[cf.idx] = sc * model.hands_mean[cf.idx]
                sol = solve(cf, State(s.rot, s.c, s.betas, z), [term, m2s], max_iter=max_iter,
                            tol=1e-4)
                iters += sol.iterations
                if sol.cost < best_cost:
                    best_cost, best = sol.cost, sol.state
            if best is not None:
                s, changed = best, True
        if not changed:
            break
    return s, iters


def _worst_first(chain_list: list[np.ndarray], weights: np.ndarray, x: np.ndarray,
                 tree: cKDTree) -> list[np.ndarray]:
    """Chains ordered by the mean distance of their vertices (weight > 1/2) to the scan,
    farthest first: a finger far from the scan restarts before a neighbour can take its
    points."""
    d, _ = tree.query(x)
    far = [d[weights[:, c].sum(1) > 0.5].mean() for c in chain_list]
    return [chain_list[i] for i in np.argsort(far)[::-1]]
