"""Fitting a hand model to a scan: :func:`fit_scan` -> :class:`FitResult`.

The scan may lie in any rigid placement (a scanner's own frame). Without ``init``:

1. placement: on ~600 scan points, 24 starts align the principal axes of the scan with those
   of the model's mean-pose mesh (every proper rotation taking axes to axes, signs
   included); each start is fitted rigidly for a few iterations; the 4 best go on with shape
   and the first 2 pose components, and the better one with 4, 8 and 16 components (few
   components first, so that the fingers find their parts of the scan; a full pose space
   from the start lets one finger settle into another's points);
2. finger restarts (full pose space only, :mod:`.fingers`): each finger re-fitted alone from
   flat, mean and fist curls, the rest of the hand held, keeping a restart that lowers the
   cost (a finger that settled in a neighbour's points finds its own);
3. refinement: the requested pose space and shape on ~3000 points with strong priors and the
   model-to-scan term, then with the given priors, then on every point.

Every stage is Levenberg-Marquardt (:mod:`.solver`) on the scan-to-mesh distances, with the
closest surface points refreshed by an AABB tree at every step. The placement stages also
pull every model vertex to its nearest scan point (model-to-scan), so that the model moves
into the scan from a rough start. Distances use Huber's function beyond 5 mm, so stray
points do not drag the fit.

Priors (documented in the README): ``shape_prior |betas|^2`` and ``pose_prior |hand_pose -
hands_mean|^2`` (radians), 1e-4 per unit by default and at least 1e-2 during the placement
search, against a data term that is the mean squared distance in mm^2; and a wall
``max(|beta_n| - 3, 0)^2`` (no hand is three standard deviations from the mean). While the
basin is found (stage 2 and the strong-prior stage of 3), also a twist prior: 1 per rad^2 of
each joint's rotation about its rest bone (finger joints hardly twist, and a scan barely sees
a round phalanx turn about its axis); during the restarts the shape prior is 1. A 0.5 mm
noise scan has a data term of about 0.25 mm^2, so observed parts are fitted as if there were
no prior; parts a scan misses stay at the mean shape and pose. From ``init`` the placement search
and the strong-prior stage are skipped.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..model import HandModel
from ..params import HandParams
from ..quaternion import axis_angle_to_quat, quat_to_axis_angle
from .distance import distance_stats, scan_to_mesh
from .fingers import finger_restarts
from .io import check_points
from .solver import HandFit, ModelToScanTerm, ScanTerm, State, solve

__all__ = ["FitResult", "MIN_POINTS", "POSE_PRIOR", "SHAPE_PRIOR", "fit_scan"]

SHAPE_PRIOR = 1e-4
POSE_PRIOR = 1e-4
MIN_POINTS = 100
PLACEMENT_POINTS = 600
REFINE_POINTS = 3000
STRONG_PRIOR = 1e-2
M2S_WEIGHT = 1.0
COARSE_COMPONENTS = (2, 4, 8, 16)
REFINE_ITERATIONS = 30  # with the given priors, on the subsample
FINAL_ITERATIONS = 20  # on every point, after converging on the subsample
FINAL_TOL = 1e-4  # relative; noisy scans creep on by less for many iterations
PLACEMENTS_KEPT = 4
CURLS = (0.0, 1.0, 2.0)  # finger restarts: multiples of hands_mean (flat, mean, fist)
RESTART_SHAPE_PRIOR = 1.0  # the shape stays put while fingers restart
TWIST_PRIOR = 1.0  # per rad^2 of a joint's twist about its bone, while finding the basin


@dataclass(frozen=True, eq=False)
class FitResult:
    """A model fitted to a scan (canonical parameters, ready for ``model.forward``).

    betas : (S,) float; hand_pose : (45,) float, full axis-angle, flat mean (PCA fits give
    ``pose_from_pca(pca)``); global_orient : (3,) float; transl : (3,) float, metres;
    vertices : (V, 3) float, the fitted mesh; s2m : (N,) float, each scan point's distance
    to it, metres; pca : (k,) float or None, the PCA coefficients of a ``n_components=k``
    fit; side : the model's side; iterations : Levenberg-Marquardt iterations in all;
    seconds : wall time.
    """

    betas: np.ndarray
    hand_pose: np.ndarray
    global_orient: np.ndarray
    transl: np.ndarray
    vertices: np.ndarray
    s2m: np.ndarray
    pca: np.ndarray | None
    side: str
    iterations: int
    seconds: float

    def params(self) -> HandParams:
        """The fit as canonical :class:`~mano_core.HandParams` (one frame)."""
        return HandParams(self.betas, self.hand_pose, self.global_orient, self.transl,
                          self.side)

    def stats(self) -> dict[str, float]:
        """Mean, median, 90th percentile and max of ``s2m``, metres."""
        return distance_stats(self.s2m)


def fit_scan(model: HandModel, points, *, n_components: int | None = None,
             shape: bool = True, init=None, shape_prior: float = SHAPE_PRIOR,
             pose_prior: float = POSE_PRIOR, seed: int = 0) -> FitResult:
    """Fit ``model`` to scan points.

    model : HandModel (either side; a left scan needs a left model, or mirror the scan);
    points : (N, 3) float, metres, N >= 100, finite; n_components : None for the full 45-D
    pose space, else k in 1..45, the pose restricted to ``hands_mean`` plus the first k PCA
    components; shape : fit the betas (else zeros, or those of ``init``); init : starting
    parameters (:class:`~mano_core.HandParams` of one frame, a :class:`FitResult`, or a
    mapping with ``betas, hand_pose, global_orient, transl``): skips the placement search;
    shape_prior, pose_prior : prior weights (see the module docstring); seed : the scan
    subsampling of the early stages (the fit is deterministic for a given seed).
    """
    t0 = time.perf_counter()
    pts = check_points(points, "points", MIN_POINTS)
    if not isinstance(model, HandModel):
        raise TypeError(f"model: expected a HandModel, got {type(model).__name__}")
    rng = np.random.default_rng(seed)
    final = HandFit(model, n_components, shape, shape_prior, pose_prior)
    iters = 0
    if init is None:
        state, iters = _placement(model, pts, final, shape, rng)
    else:
        state = final.state(*_init_params(init, model))
    sub = _subsample(pts, REFINE_POINTS, rng)
    s2m = ScanTerm(sub, final.faces)
    m2s = ModelToScanTerm(sub, model.num_verts, weight=M2S_WEIGHT)
    # from a rough placement, strong priors and model-to-scan first; from init, straight on
    stages = [(final, [s2m], REFINE_ITERATIONS, 1e-7)]
    if init is None:
        stages.insert(0, (_strong(final), [s2m, m2s], 15, 1e-4))
    if init is None and final.k is None:  # fingers in other fingers' points: restart them
        state, n = finger_restarts(final.with_priors(RESTART_SHAPE_PRIOR, STRONG_PRIOR,
                                                     TWIST_PRIOR), state, sub, CURLS)
        iters += n
    for hf, terms, max_iter, tol in stages:
        sol = solve(hf, state, terms, max_iter=max_iter, tol=tol)
        state, iters = sol.state, iters + sol.iterations
    if len(sub) < len(pts):
        sol = solve(final, state, [ScanTerm(pts, final.faces)], max_iter=FINAL_ITERATIONS,
                    tol=FINAL_TOL)
        iters += sol.iterations
    betas, pose, orient, transl = final.params(sol.state)
    if final.k is None:  # the same rotations, each joint's angle in [0, pi]
        pose = quat_to_axis_angle(axis_angle_to_quat(pose.reshape(-1, 3))).ravel()
    verts = final.vertices(sol.state)
    s2m = scan_to_mesh(pts, verts, final.faces)
    pca = None if final.k is None else sol.state.z.copy()
    return FitResult(betas, pose, orient, transl, verts, s2m, pca, model.side, iters,
                     time.perf_counter() - t0)


def _strong(hf: HandFit) -> HandFit:
    """The priors of the early stages: at least ``STRONG_PRIOR``, to find the right basin."""
    return hf.with_priors(max(hf.shape_w, STRONG_PRIOR), max(hf.pose_w, STRONG_PRIOR),
                          TWIST_PRIOR)


def _init_params(init, model: HandModel):
    if isinstance(init, FitResult):
        return init.betas, init.hand_pose, init.global_orient, init.transl
    if isinstance(init, HandParams):
        if init.num_frames != 1:
            raise ValueError(f"init: expected one frame, got {init.num_frames}")
        b = init.betas if init.betas.ndim == 1 else init.betas[0]
        return b, init.hand_pose[0], init.global_orient[0], init.transl[0]
    if isinstance(init, Mapping):
        p = HandParams(**{k: init[k] for k in ("betas", "hand_pose", "global_orient", "transl")},
                       side=model.side)
        return _init_params(p, model)
    raise TypeError(f"init: expected HandParams, FitResult or a mapping, got {type(init).__name__}")


def _subsample(pts: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    if len(pts) <= n:
        return pts
    return pts[np.sort(rng.choice(len(pts), n, replace=False))]


def _axes(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) and principal axes (3, 3) of points (columns, decreasing variance)."""
    mu = x.mean(0)
    val, vec = np.linalg.eigh(np.cov((x - mu).T))
    return mu, vec[:, ::-1]


def _rotation_starts(scan_axes: np.ndarray, model_axes: np.ndarray) -> list[np.ndarray]:
    """The 24 rotations ``E_s Q E_m^T`` with Q a signed permutation matrix, det +1."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            q = np.zeros((3, 3))
            q[list(perm), range(3)] = signs
            r = scan_axes @ q @ model_axes.T
            if np.linalg.det(r) > 0:
                out.append(r)
    return out


def _placement(model: HandModel, pts: np.ndarray, final: HandFit, shape: bool,
               rng: np.random.Generator) -> tuple[State, int]:
    """The best rough placement (a state of ``final``) and the iterations it took."""
    sub = _subsample(pts, PLACEMENT_POINTS, rng)
    strong = _strong(final)
    rigid = strong.space(0, False)
    mean_mesh = rigid.vertices(State(np.eye(3), np.zeros(3), np.zeros(model.num_betas),
                                     np.zeros(0)))
    mu_s, ax_s = _axes(sub)
    _, ax_m = _axes(mean_mesh)
    terms = [ScanTerm(sub, rigid.faces), ModelToScanTerm(sub, model.num_verts)]
    zero_b = np.zeros(model.num_betas)
    iters, runs = 0, []
    for rot in _rotation_starts(ax_s, ax_m):
        sol = solve(rigid, State(rot, mu_s - rigid.center, zero_b, np.zeros(0)), terms,
                    max_iter=4, tol=1e-3)
        iters += sol.iterations
        runs.append(sol)
    # pose spaces of growing size: few components first, so fingers find their scan parts
    ks = [k for k in COARSE_COMPONENTS if final.k is None or k < final.k]
    spaces = [strong.space(k, shape) for k in ks]
    best = None
    for sol in sorted(runs, key=lambda r: r.cost)[:PLACEMENTS_KEPT]:
        out = solve(spaces[0], spaces[0].state(*rigid.params(sol.state)), terms, max_iter=10,
                    tol=1e-3)
        iters += out.iterations
        if best is None or out.cost < best.cost:
            best = out
    state, hf = best.state, spaces[0]
    for nxt in spaces[1:]:
        out = solve(nxt, nxt.state(*hf.params(state)), terms, max_iter=10, tol=1e-3)
        state, hf, iters = out.state, nxt, iters + out.iterations
    return final.state(*hf.params(state)), iters
