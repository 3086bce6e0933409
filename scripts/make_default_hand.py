"""Generate the bundled synthetic right hand, ``mano_core/data/default_right.npz``.

A stand-in in MANO's layout, *not* MANO. Deterministic and numpy-only (so the test suite can
re-run it under numpy 1.x and 2.x). Stages:

1. skeleton and limb radii from hand parameters (lengths, widths, thickness, size);
2. mesh: a quad control cage of palm, four fingers and thumb (fixed topology, open at the
   wrist), one Catmull-Clark step written as a fixed linear map ``S``, then projection onto an
   implicit surface of smoothly blended round cones, which gives the final shape;
3. skinning weights: per-cage-vertex weights mapped through the same ``S`` (so they are smooth
   and convex), pruned to at most 4 influences of at least ``MIN_WEIGHT``;
4. joint regressor: a local patch of vertices per joint, non-negative, rows summing to 1,
   reproducing the skeleton exactly from the template;
5. shape space: PCA of a generated population of hands, each meshed in correspondence with
   the template (template moved by its subdivided cage change, then projected);
6. pose PCA of a synergy-based distribution of plausible poses;
7. pose correctives: ridge regression of (reference - LBS), taken back to the rest frame,
   against the 135 pose features, as MANO's are learned; each vertex only on the features of
   the joints that influence it. Reference: dual-quaternion skinning plus palm-side flesh
   bulges at bent joints.

Run ``python scripts/make_default_hand.py [--out PATH]``; it prints timings and the held-out
errors of LBS alone and of LBS plus correctives against the reference.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import mano_core as mc  # noqa: E402
from mano_core import lbs  # noqa: E402
from mano_core.naming import PARENTS  # noqa: E402

OUT_PATH = ROOT / "mano_core" / "data" / "default_right.npz"
SEED = 20261213
NAME = "synthetic right hand (mano_hands stand-in, not MANO)"
#: Wrist joint of the template, near MANO's mean right hand.
WRIST = np.array([0.096, 0.006, 0.006])
REG_PATCH = 48  # vertices per joint-regressor row
MIN_WEIGHT = 1e-3  # smallest kept skinning influence
MAX_INFLUENCES = 4
NUM_BETAS = 10
N_POPULATION = 64  # generated hands for the shape PCA (antithetic pairs)
N_POSE_PCA = 6000
N_TRAIN, N_TEST = 500, 150
RIDGE = 1e-3  # relative ridge for the pose correctives
BULGE = 0.25  # reference flesh bulge of a joint bent 90 degrees, as a fraction of its radius

# Digits in MANO joint-block order: digit d owns joints 1+3d, 2+3d, 3+3d.
DIGITS = ("index", "middle", "pinky", "ring", "thumb")
TIP_DIGITS = (4, 0, 1, 3, 2)  # thumb, index, middle, ring, pinky (tip_vertex_ids order)

# Fingers in the hand frame (u toward the fingertips, y dorsal, z toward the thumb), metres:
# MCP (u, y, z), fan angle (deg, + toward the thumb), bone lengths (MCP-PIP, PIP-DIP,
# DIP-inner tip), radii at MCP, PIP, DIP and tip.
FINGERS = {
    "index": ((0.083, 0.002, 0.0285), 6.0, (0.040, 0.024, 0.016),
              (0.0092, 0.0084, 0.0076, 0.0070)),
    "middle": ((0.087, 0.002, 0.0065), 0.0, (0.045, 0.028, 0.017),
               (0.0095, 0.0086, 0.0078, 0.0071)),
    "pinky": ((0.074, 0.001, -0.0335), -13.0, (0.033, 0.020, 0.015),
              (0.0079, 0.0072, 0.0066, 0.0061)),
    "ring": ((0.082, 0.002, -0.0145), -6.0, (0.042, 0.027, 0.017),
             (0.0089, 0.0081, 0.0074, 0.0068)),
}
# Thumb: CMC joint (thumb1), bone directions (u, y, z), lengths, radii at CMC, MCP, IP, tip.
THUMB_CMC = (0.022, -0.008, 0.020)
THUMB_DIRS = ((0.60, -0.25, 0.72), (0.78, -0.12, 0.55), (0.85, -0.08, 0.48))
THUMB_LEN = (0.040, 0.031, 0.019)
THUMB_RAD = (0.0125, 0.0105, 0.0095, 0.0088)
# Palm: half widths (z) and half thicknesses (y) at the wrist and from u = 0.05 on; it ends
# just past the knuckle line, and the forearm stub goes to u = -0.06.
PALM_HZ = (0.029, 0.0385)
PALM_HY = (0.0165, 0.0125)
PALM_U1 = 0.076  # distal palm ring reference (cage stations scale with it)
WEB = 0.006  # the palm (and so the webs between fingers) reaches this far past the knuckles
PALM_ZC = (0.0, -0.0018)


def to_mano(u, y, z) -> np.ndarray:
    """Hand-frame coordinates (u along the fingers) -> MANO right-hand coordinates, (..., 3)."""
    u, y, z = np.broadcast_arrays(u, y, z)
    return np.stack([WRIST[0] - u, WRIST[1] + y, WRIST[2] + z], axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ---------------------------------------------------------------------------- 1. skeleton
@dataclass(frozen=True)
class Params:
    """Hand parameters, one value per hand: (B,) arrays, or (B, 5) for ``finger_len``.

    scale: overall size; palm_len/palm_wid: palm length and width; thick: palm and finger
    thickness; finger_wid: finger radii; finger_len: (B, 5) per digit (index, middle, pinky,
    ring, thumb). All are factors around 1.
    """

    scale: np.ndarray
    palm_len: np.ndarray
    palm_wid: np.ndarray
    thick: np.ndarray
    finger_wid: np.ndarray
    finger_len: np.ndarray

    @property
    def batch(self) -> int:
        return self.scale.shape[0]


def mean_params(batch: int = 1) -> Params:
    one = np.ones(batch)
    return Params(one, one, one, one, one, np.ones((batch, 5)))


def sample_params(rng: np.random.Generator, n: int) -> Params:
    """``n`` hands (n even): antithetic pairs ``1 + x`` and ``1 - x``, so the mean is exact."""
    h = n // 2

    def g(sd, shape=()):
        x = np.clip(rng.standard_normal((h,) + shape), -2.5, 2.5) * sd
        return np.concatenate([1 + x, 1 - x])

    common = np.clip(rng.standard_normal(h), -2.5, 2.5) * 0.045
    own = np.clip(rng.standard_normal((h, 5)), -2.5, 2.5) * 0.03
    fl = np.concatenate([1 + common[:, None] + own, 1 - common[:, None] - own])
    return Params(scale=g(0.05), palm_len=g(0.04), palm_wid=g(0.05), thick=g(0.08),
                  finger_wid=g(0.05), finger_len=fl)


@dataclass(frozen=True)
class Skeleton:
    """Joints and limb sizes of B hands (MANO right-hand frame, metres).

    joints : (B, 16, 3); tips : (B, 5, 3) inner fingertip points per digit (DIGITS order);
    dirs : (B, 5, 3, 3) unit direction of each digit bone; radii : (B, 5, 4) at the digit's
    three joints and the tip; lateral : (B, 5, 3) unit side direction of each finger, toward
    the thumb (zero for the thumb, whose cage rings follow its base instead); palm_hz,
    palm_hy : (B, 2) palm half width / half thickness at the wrist and distally; palm_u1 :
    (B,) distal palm reference length (scales the cage's palm rings); s : (B,) overall scale.
    """

    joints: np.ndarray
    tips: np.ndarray
    dirs: np.ndarray
    radii: np.ndarray
    lateral: np.ndarray
    palm_hz: np.ndarray
    palm_hy: np.ndarray
    palm_u1: np.ndarray
    s: np.ndarray


def skeleton(p: Params) -> Skeleton:
    """Skeleton and limb sizes of B hands from their parameters (the tables above, scaled)."""
    b = p.batch
    s = p.scale
    su, sz, sy = s * p.palm_len, s * p.palm_wid, s * p.thick
    joints = np.zeros((b, 16, 3))
    joints[:, 0] = WRIST
    tips = np.zeros((b, 5, 3))
    dirs = np.zeros((b, 5, 3, 3))
    radii = np.zeros((b, 5, 4))
    lateral = np.zeros((b, 5, 3))
    rad_scale = s * p.finger_wid * (0.75 + 0.25 * p.thick)
    for d, name in enumerate(DIGITS[:4]):
        (mu, my, mz), fan, lengths, rad = FINGERS[name]
        a = np.radians(fan)
        dvec = np.array([-np.cos(a), 0.0, np.sin(a)])  # MANO frame
        # knuckle spacing follows the palm width and the finger width, so fingers never fuse
        j = to_mano(mu * su, my * sy, mz * s * (0.5 * p.palm_wid + 0.5 * p.finger_wid))
        joints[:, 1 + 3 * d] = j
        for i in range(3):
            j = j + (s * p.finger_len[:, d] * lengths[i])[:, None] * dvec
            if i < 2:
                joints[:, 2 + 3 * d + i] = j
            dirs[:, d, i] = dvec
        tips[:, d] = j
        radii[:, d] = np.asarray(rad)[None] * rad_scale[:, None]
        lateral[:, d] = np.array([np.sin(a), 0.0, np.cos(a)])
    j = to_mano(THUMB_CMC[0] * su, THUMB_CMC[1] * sy, THUMB_CMC[2] * sz)
    joints[:, 13] = j
    for i in range(3):
        du, dy, dz = THUMB_DIRS[i]
        dvec = _unit(np.array([-du, dy, dz]))
        j = j + (s * p.finger_len[:, 4] * THUMB_LEN[i])[:, None] * dvec
        if i < 2:
            joints[:, 14 + i] = j
        dirs[:, 4, i] = dvec
    tips[:, 4] = j
    radii[:, 4] = np.asarray(THUMB_RAD)[None] * rad_scale[:, None]
    return Skeleton(
        joints=joints, tips=tips, dirs=dirs, radii=radii, lateral=lateral,
        palm_hz=np.asarray(PALM_HZ)[None] * sz[:, None],
        palm_hy=np.asarray(PALM_HY)[None] * sy[:, None],
        palm_u1=PALM_U1 * su, s=s,
    )


# ---------------------------------------------------------------------------- 2a. implicit
def _smin(a: np.ndarray, b: np.ndarray, k) -> np.ndarray:
    """Polynomial smooth minimum of fields (B, N); ``k`` : (B,) blend width in metres."""
    k = np.asarray(k)[:, None]
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _cone(pts: np.ndarray, a: np.ndarray, b: np.ndarray, ra, rb) -> np.ndarray:
    """Round cone from ``a`` to ``b`` with radii ``ra``, ``rb``.

    pts : (B, N, 3); a, b : (B, 3); ra, rb : (B,) -> (B, N) approximate signed distance.
    """
    ab = b - a
    ap = pts - a[:, None, :]
    t = np.clip(np.einsum("bnc,bc->bn", ap, ab) / np.einsum("bc,bc->b", ab, ab)[:, None], 0, 1)
    r = np.asarray(ra)[:, None] + t * (np.asarray(rb) - np.asarray(ra))[:, None]
    q = ap - t[..., None] * ab[:, None, :]
    return np.sqrt(np.einsum("bnc,bnc->bn", q, q)) - r


def _palm(pts: np.ndarray, sk: Skeleton) -> np.ndarray:
    """Tapered rounded box of the palm and forearm stub: (B, N, 3) -> (B, N)."""
    q = pts - WRIST
    u, y, z = -q[..., 0], q[..., 1], q[..., 2]
    t = np.clip(u / (0.05 * sk.s[:, None]), 0.0, 1.0)
    hz = sk.palm_hz[:, :1] + t * (sk.palm_hz[:, 1:] - sk.palm_hz[:, :1])
    hy = sk.palm_hy[:, :1] + t * (sk.palm_hy[:, 1:] - sk.palm_hy[:, :1])
    zc = PALM_ZC[0] + t * (PALM_ZC[1] - PALM_ZC[0])
    u0 = -0.06 * sk.s[:, None]
    u1 = _knuckle_line(z, sk)
    rr = 0.75 * sk.palm_hy[:, 1:]
    d = np.stack([np.abs(u - 0.5 * (u0 + u1)) - 0.5 * (u1 - u0),
                  np.abs(y) - hy, np.abs(z - zc) - hz], axis=-1) + rr[..., None]
    return (np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(-1), 0.0)
            - rr)


def _knuckle_line(z: np.ndarray, sk: Skeleton) -> np.ndarray:
    """Distal end of the palm (u, hand frame) at lateral positions ``z`` (B, N): through the
    four MCP joints plus ``WEB`` (piecewise linear, constant beyond pinky and index)."""
    order = (2, 3, 1, 0)  # pinky, ring, middle, index: increasing z
    mz = np.stack([sk.joints[:, 1 + 3 * d, 2] - WRIST[2] for d in order], 1)  # (B, 4)
    mu = np.stack([WRIST[0] - sk.joints[:, 1 + 3 * d, 0] for d in order], 1) + WEB * sk.s[:, None]
    out = np.broadcast_to(mu[:, :1], z.shape).copy()
    for i in range(3):
        t = np.clip((z - mz[:, i:i + 1]) / (mz[:, i + 1:i + 2] - mz[:, i:i + 1]), 0.0, 1.0)
        out += t * (mu[:, i + 1:i + 2] - mu[:, i:i + 1])
    return out


def hand_sdf(pts: np.ndarray, sk: Skeleton) -> np.ndarray:
    """Signed distance (approximate, negative inside) of B hands: (B, N, 3) -> (B, N)."""
    s = sk.s
    jt, r = sk.joints, sk.radii
    dist = _palm(pts, sk)
    # hypothenar pad along the little-finger side of the palm
    ha = to_mano(0.012 * s, -0.004 * s, -0.021 * s)
    hb = to_mano(0.062 * s, -0.004 * s, -0.027 * s)
    dist = _smin(dist, _cone(pts, ha, hb, 0.012 * s, 0.0105 * s), 0.010 * s)
    # thumb: thenar mound, then the three bones
    ta = to_mano(0.006 * s, -0.005 * s, 0.010 * s)
    th = _cone(pts, ta, jt[:, 14], 0.0150 * s, r[:, 4, 1])
    th = np.minimum(th, _cone(pts, jt[:, 13], jt[:, 14], r[:, 4, 0], r[:, 4, 1]))
    th = _smin(th, _cone(pts, jt[:, 14], jt[:, 15], r[:, 4, 1], r[:, 4, 2]), 0.003 * s)
    th = _smin(th, _cone(pts, jt[:, 15], sk.tips[:, 4], r[:, 4, 2], r[:, 4, 3]), 0.003 * s)
    dist = _smin(dist, th, 0.018 * s)
    # first web space: a skin fold from the index knuckle to the thumb's metacarpal
    wa = jt[:, 1] + 0.15 * (jt[:, 0] - jt[:, 1]) + np.array([0.0, -0.002, 0.0]) * s[:, None]
    wb = jt[:, 13] + 0.75 * (jt[:, 14] - jt[:, 13])
    dist = _smin(dist, _cone(pts, wa, wb, 0.0065 * s, 0.0080 * s), 0.010 * s)
    dorsal = np.array([0.0, 1.0, 0.0])
    palm = dist
    for d in range(4):
        j1, j2, j3 = jt[:, 1 + 3 * d], jt[:, 2 + 3 * d], jt[:, 3 + 3 * d]
        dv = sk.dirs[:, d, 0]
        f = _cone(pts, j1 - 0.014 * s[:, None] * dv, j1, r[:, d, 0], r[:, d, 0])
        f = _smin(f, _cone(pts, j1, j2, r[:, d, 0], r[:, d, 1]), 0.002 * s)
        f = _smin(f, _cone(pts, j2, j3, r[:, d, 1], r[:, d, 2]), 0.002 * s)
        f = _smin(f, _cone(pts, j3, sk.tips[:, d], r[:, d, 2], r[:, d, 3]), 0.002 * s)
        # knuckles: slight dorsal bumps at the MCP and PIP joints
        for jj, rj, amt in ((j1, r[:, d, 0], 0.30), (j2, r[:, d, 1], 0.18)):
            c = jj + (amt * rj)[:, None] * dorsal
            q = pts - c[:, None]
            f = _smin(f, np.sqrt(np.einsum("bnc,bnc->bn", q, q)) - 0.78 * rj[:, None], 0.003 * s)
        # each finger blends into the palm only; fingers join each other with a narrow blend
        with_palm = _smin(palm, f, 0.0055 * s)
        dist = with_palm if d == 0 else _smin(dist, with_palm, 0.0015 * s)
    return dist


def _sdf_grad(pts: np.ndarray, sk: Skeleton, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Field value (B, N) and forward-difference gradient (B, N, 3)."""
    f0 = hand_sdf(pts, sk)
    g = np.empty(pts.shape)
    for a in range(3):
        p = pts.copy()
        p[..., a] += h
        g[..., a] = (hand_sdf(p, sk) - f0) / h
    return f0, g


# ---------------------------------------------------------------------------- 2b. cage mesh
_HEX = np.radians([240.0, 300.0, 0.0, 60.0, 120.0, 180.0])  # ring angles about a digit axis
_FINGER_COLS = {2: 0, 3: 2, 1: 4, 0: 6}  # digit -> first palm column (pinky at -z)
_PALM_STATIONS = (-0.015, 0.012, 0.036, 0.058)  # u of the palm rings (x s * palm_len)
_CAGE_GROW = 1.12  # cage rings sit outside the surface; subdivision pulls them in


class _Cage:
    """Quad control cage: vertex positions (B, 3) with per-vertex joint weights (16,)."""

    def __init__(self) -> None:
        self.pos: list[np.ndarray] = []
        self.w: list[np.ndarray] = []
        self.faces: list[tuple[int, int, int, int]] = []
        self.wrist: list[int] = []  # the open boundary loop

    def vert(self, p: np.ndarray, **w: float) -> int:
        wv = np.zeros(16)
        for k, val in w.items():
            wv[int(k[1:])] = val
        self.pos.append(p)
        self.w.append(wv)
        return len(self.pos) - 1

    def band(self, a: list[int], b: list[int]) -> None:
        """Quads joining two closed rings of equal length."""
        n = len(a)
        for i in range(n):
            self.faces.append((a[i], a[(i + 1) % n], b[(i + 1) % n], b[i]))


def _ring(cage: _Cage, center, axis_z, axis_y, radius, angles, w: dict) -> list[int]:
    pts = [center + (radius * np.cos(t))[:, None] * axis_z
           + (radius * np.sin(t))[:, None] * axis_y for t in angles]
    return [cage.vert(p, **w) for p in pts]


def build_cage(sk: Skeleton) -> _Cage:
    """The control cage of B hands: same topology for every hand, positions from ``sk``."""
    c = _Cage()
    b = sk.s.shape[0]
    jt, r = sk.joints, sk.radii
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), (b, 3))
    grow = _CAGE_GROW
    # finger base hexagons at the MCP joints = the distal palm ring and end face
    hexes = {}
    for d in range(4):
        ez = sk.lateral[:, d]
        hexes[d] = _ring(c, jt[:, 1 + 3 * d], ez, ey, grow * r[:, d, 0], _HEX,
                         {"w0": 0.5, f"w{1 + 3 * d}": 0.5})
    front, back, mid = [0] * 8, [0] * 8, [0] * 8
    for d, col in _FINGER_COLS.items():
        h = hexes[d]
        front[col], front[col + 1], mid[col + 1] = h[0], h[1], h[2]
        back[col + 1], back[col], mid[col] = h[3], h[4], h[5]
    end_ring = front + [mid[7]] + back[::-1] + [mid[0]]
    end_pos = np.stack([c.pos[i] for i in end_ring], 1)  # (B, 18, 3)
    end_z = end_pos[..., 2] - WRIST[2]
    zc_end = 0.5 * (end_z[:, 0] + end_z[:, 7])
    half_end = 0.5 * (end_z[:, 7] - end_z[:, 0])
    # palm rings, proximal to distal; the first is the open wrist boundary
    rings = []
    for st, u_st in enumerate(_PALM_STATIONS):
        u = u_st * sk.palm_u1 / PALM_U1
        t = np.clip(u / (0.05 * sk.s), 0, 1)
        hz = sk.palm_hz[:, 0] + t * (sk.palm_hz[:, 1] - sk.palm_hz[:, 0])
        hy = sk.palm_hy[:, 0] + t * (sk.palm_hy[:, 1] - sk.palm_hy[:, 0])
        zc = PALM_ZC[0] + t * (PALM_ZC[1] - PALM_ZC[0])
        zcols = zc[:, None] + (end_z[:, :8] - zc_end[:, None]) * (grow * hz / half_end)[:, None]
        ring = []
        thumb_cols = {6, 7} if st in (1, 2) else set()
        for k in range(18):
            if k < 8:
                z, y = zcols[:, k], -grow * hy
            elif k == 8:
                z, y = zcols[:, 7] + 0.45 * hy, 0 * hy
            elif k < 17:
                z, y = zcols[:, 16 - k], grow * hy
            else:
                z, y = zcols[:, 0] - 0.45 * hy, 0 * hy
            w = {"w0": 1.0}
            if (k < 8 and k in thumb_cols) or (k == 8 and thumb_cols):
                w = {"w0": 0.5, "w13": 0.5}
            ring.append(c.vert(to_mano(u, y, z), **w))
        rings.append(ring)
    rings.append(end_ring)
    # palm bands, leaving out the two quads where the thumb attaches
    thumb_quads = {(rings[1][6], rings[1][7]), (rings[1][7], rings[1][8])}
    for a, bb in zip(rings[:-1], rings[1:]):
        for i in range(18):
            if (a[i], a[(i + 1) % 18]) in thumb_quads:
                continue
            c.faces.append((a[i], a[(i + 1) % 18], bb[(i + 1) % 18], bb[i]))
    c.wrist = rings[0]
    # web quads between neighbouring finger bases
    for col in (1, 3, 5):
        c.faces.append((front[col], front[col + 1], mid[col + 1], mid[col]))
        c.faces.append((mid[col], mid[col + 1], back[col + 1], back[col]))
    # fingers
    for d in range(4):
        j1, j2, j3 = (jt[:, k + 3 * d] for k in (1, 2, 3))
        tip, rr, dv = sk.tips[:, d], r[:, d], sk.dirs[:, d, 0]
        a1, a2, a3 = (f"w{k + 3 * d}" for k in (1, 2, 3))
        specs = [
            (0.5 * (j1 + j2), 0.5 * (rr[:, 0] + rr[:, 1]), {a1: 1.0}),
            (j2, rr[:, 1], {a1: 0.5, a2: 0.5}),
            (0.5 * (j2 + j3), 0.5 * (rr[:, 1] + rr[:, 2]), {a2: 1.0}),
            (j3, rr[:, 2], {a2: 0.5, a3: 0.5}),
            (0.5 * (j3 + tip), 0.5 * (rr[:, 2] + rr[:, 3]), {a3: 1.0}),
            (tip, rr[:, 3], {a3: 1.0}),
            (tip + (0.62 * rr[:, 3])[:, None] * dv, 0.62 * rr[:, 3], {a3: 1.0}),
        ]
        prev = hexes[d]
        for cen, rad, w in specs:
            ring = _ring(c, cen, sk.lateral[:, d], ey, grow * rad, _HEX, w)
            c.band(prev, ring)
            prev = ring
        c.faces.append((prev[0], prev[1], prev[2], prev[3]))
        c.faces.append((prev[3], prev[4], prev[5], prev[0]))
    # thumb from the hexagon left open on the radial palm corner
    base = [rings[1][6], rings[1][7], rings[1][8], rings[2][8], rings[2][7], rings[2][6]]
    bpos = np.stack([c.pos[i] for i in base], 1)  # (B, 6, 3)
    bcen = bpos.mean(1)
    t2, t3, tip = jt[:, 14], jt[:, 15], sk.tips[:, 4]
    rr = r[:, 4]
    meta = 0.5 * (bcen + t2)
    specs = [
        (meta, 0.5 * (rr[:, 0] + rr[:, 1]), {"w13": 1.0}, sk.dirs[:, 4, 0]),
        (t2, rr[:, 1], {"w13": 0.5, "w14": 0.5}, sk.dirs[:, 4, 1]),
        (0.5 * (t2 + t3), 0.5 * (rr[:, 1] + rr[:, 2]), {"w14": 1.0}, sk.dirs[:, 4, 1]),
        (t3, rr[:, 2], {"w14": 0.5, "w15": 0.5}, sk.dirs[:, 4, 2]),
        (0.5 * (t3 + tip), 0.5 * (rr[:, 2] + rr[:, 3]), {"w15": 1.0}, sk.dirs[:, 4, 2]),
        (tip, rr[:, 3], {"w15": 1.0}, sk.dirs[:, 4, 2]),
        (tip + (0.62 * rr[:, 3])[:, None] * sk.dirs[:, 4, 2], 0.62 * rr[:, 3], {"w15": 1.0},
         sk.dirs[:, 4, 2]),
    ]
    prev = base
    off = bpos - bcen[:, None]
    for cen, rad, w, dv in specs:
        # evenly spaced directions about the bone, starting at and turning like the base
        o = off - np.sum(off * dv[:, None], -1, keepdims=True) * dv[:, None]
        e1 = _unit(o[:, 0])
        e2 = np.cross(dv, e1)
        turn = np.sign(np.sum(o[:, 1] * e2, -1))[:, None]
        ring = [c.vert(cen + (grow * rad)[:, None] * (np.cos(k * np.pi / 3) * e1
                                                      + turn * np.sin(k * np.pi / 3) * e2), **w)
                for k in range(6)]
        c.band(prev, ring)
        prev = ring
    c.faces.append((prev[0], prev[1], prev[2], prev[3]))
    c.faces.append((prev[3], prev[4], prev[5], prev[0]))
    return c


def orient_faces(faces: np.ndarray) -> np.ndarray:
    """Make polygon windings consistent across shared edges (breadth-first from face 0).

    faces : (F, n) int -> (F, n) int. Raises if the surface is not orientable or an edge has
    more than two faces.
    """
    faces = faces.copy()
    n = faces.shape[1]
    owners: dict[tuple[int, int], list[int]] = {}
    for fi, f in enumerate(faces):
        for i in range(n):
            e = tuple(sorted((f[i], f[(i + 1) % n])))
            owners.setdefault(e, []).append(fi)
    if max(len(v) for v in owners.values()) > 2:
        raise ValueError("non-manifold edge in the cage")
    done = np.zeros(len(faces), bool)
    for start in range(len(faces)):
        if done[start]:
            continue
        done[start] = True
        queue = [start]
        while queue:
            fi = queue.pop()
            f = faces[fi]
            for i in range(n):
                a, b = f[i], f[(i + 1) % n]
                for g in owners[tuple(sorted((a, b)))]:
                    if g == fi:
                        continue
                    gf = list(faces[g])
                    same = any(gf[k] == a and gf[(k + 1) % n] == b for k in range(n))
                    if done[g]:
                        if same:
                            raise ValueError("the cage is not orientable")
                        continue
                    if same:
                        faces[g] = faces[g][::-1]
                    done[g] = True
                    queue.append(g)
    return faces


def catmull_clark(faces: np.ndarray, nv: int) -> tuple[np.ndarray, np.ndarray, dict]:
    """One Catmull-Clark step of a quad mesh (with boundary) as a linear map.

    faces : (F, 4) int over ``nv`` vertices. Returns ``S (nv + E + F, nv)`` float with fine
    positions ``S @ coarse``, the fine quads (4F, 4) int (winding kept), and ``edges``, a
    dict mapping each sorted coarse edge to the id of its fine edge point.
    Fine vertex order: coarse vertex points, edge points, face points.
    """
    edges: dict[tuple[int, int], int] = {}
    edge_faces: list[list[int]] = []
    for fi, f in enumerate(faces):
        for i in range(4):
            e = tuple(sorted((int(f[i]), int(f[(i + 1) % 4]))))
            if e not in edges:
                edges[e] = len(edges)
                edge_faces.append([])
            edge_faces[edges[e]].append(fi)
    ne, nf = len(edges), len(faces)
    s = np.zeros((nv + ne + nf, nv))
    fp = np.zeros((nf, nv))
    for fi, f in enumerate(faces):
        fp[fi, f] += 0.25
    s[nv + ne:] = fp
    vert_edges: list[list[int]] = [[] for _ in range(nv)]
    vert_faces: list[list[int]] = [[] for _ in range(nv)]
    boundary_nb: list[list[int]] = [[] for _ in range(nv)]
    for (a, b), ei in edges.items():
        vert_edges[a].append(ei)
        vert_edges[b].append(ei)
        row = s[nv + ei]
        if len(edge_faces[ei]) == 2:
            row[a] += 0.25
            row[b] += 0.25
            row += 0.25 * (fp[edge_faces[ei][0]] + fp[edge_faces[ei][1]])
        else:
            row[a] += 0.5
            row[b] += 0.5
            boundary_nb[a].append(b)
            boundary_nb[b].append(a)
    for fi, f in enumerate(faces):
        for v in f:
            vert_faces[v].append(fi)
    elist = list(edges)
    for v in range(nv):
        if boundary_nb[v]:
            s[v, v] += 0.75
            for u in boundary_nb[v]:
                s[v, u] += 0.125
            continue
        n = len(vert_edges[v])
        favg = fp[vert_faces[v]].mean(0)
        ravg = np.zeros(nv)
        for ei in vert_edges[v]:
            a, b = elist[ei]
            ravg[a] += 0.5 / n
            ravg[b] += 0.5 / n
        s[v] = favg / n + 2.0 * ravg / n
        s[v, v] += (n - 3.0) / n
    quads = []
    for fi, f in enumerate(faces):
        ep = [nv + edges[tuple(sorted((int(f[i]), int(f[(i + 1) % 4]))))] for i in range(4)]
        for i in range(4):
            quads.append((int(f[i]), ep[i], nv + ne + fi, ep[i - 1]))
    return s, np.asarray(quads), edges


@dataclass(frozen=True)
class Topology:
    """Fixed mesh structure shared by every generated hand.

    S : (V, Vc) subdivision map; quads : (Q, 4) fine quads; adjacency : (V, V) row-normalised
    neighbour averaging; boundary : (V,) bool, the open wrist ring; cage_weights : (Vc, 16).
    """

    S: np.ndarray
    quads: np.ndarray
    adjacency: np.ndarray
    boundary: np.ndarray
    cage_weights: np.ndarray


def build_topology() -> Topology:
    sk = skeleton(mean_params())
    cage = build_cage(sk)
    faces = orient_faces(np.asarray(cage.faces))
    pos = np.stack(cage.pos, 1)[0]
    if _signed_volume(pos, faces, cage.wrist) < 0:
        faces = faces[:, ::-1]
    nv = len(cage.pos)
    s, quads, edges = catmull_clark(faces, nv)
    nf = s.shape[0]
    adj = np.zeros((nf, nf))
    for q in quads:
        for i in range(4):
            a, b = q[i], q[(i + 1) % 4]
            adj[a, b] = adj[b, a] = 1.0
    adj /= adj.sum(1, keepdims=True)
    boundary = np.zeros(nf, bool)
    wr = cage.wrist
    boundary[wr] = True
    for i in range(len(wr)):
        boundary[nv + edges[tuple(sorted((wr[i], wr[(i + 1) % len(wr)])))]] = True
    return Topology(S=s, quads=quads, adjacency=adj, boundary=boundary,
                    cage_weights=np.asarray(cage.w))


def _signed_volume(pos: np.ndarray, polys: np.ndarray, hole: list[int]) -> float:
    """Signed volume of polygons (n, k) over ``pos`` (V, 3), positive for outward winding.

    The open ``hole`` is left open: its cap (a flat, small wrist section) would change the
    value but not its sign, so this is only used to choose the orientation.
    """
    tris = np.asarray([(p[0], p[i], p[i + 1]) for p in polys for i in range(1, len(p) - 1)])
    t = pos[tris]
    return float(np.sum(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))) / 6.0)


def _project(v: np.ndarray, sk: Skeleton, iters: int) -> np.ndarray:
    """Newton steps ``v - f grad f / |grad f|^2`` onto the zero set (steps capped at 1 cm)."""
    for _ in range(iters):
        f, g = _sdf_grad(v, sk)
        step = (f / np.maximum(np.sum(g * g, -1), 1e-12))[..., None] * g
        n = np.linalg.norm(step, axis=-1, keepdims=True)
        v = v - step * np.minimum(1.0, 0.01 / np.maximum(n, 1e-12))
    return v


def template_vertices(topo: Topology, sk: Skeleton, rounds: int = 8) -> np.ndarray:
    """Mesh of B hands from scratch: (B, V, 3), the subdivided cage projected onto the
    implicit surface, with tangential relaxation rounds to even out the spacing."""
    cage = np.stack(build_cage(sk).pos, 1)  # (B, Vc, 3)
    v = _project(np.einsum("fc,bcd->bfd", topo.S, cage), sk, 3)
    inner = ~topo.boundary
    for _ in range(rounds):
        _, g = _sdf_grad(v, sk)
        nrm = _unit(g)
        lap = np.einsum("ij,bjd->bid", topo.adjacency, v) - v
        lap -= np.sum(lap * nrm, -1, keepdims=True) * nrm
        v[:, inner] += 0.6 * lap[:, inner]
        v = _project(v, sk, 1)
    return _project(v, sk, 2)


def hand_vertices(topo: Topology, sk: Skeleton, template: np.ndarray,
                  template_sk: Skeleton) -> np.ndarray:
    """Meshes of B hands in correspondence with ``template`` (V, 3): (B, V, 3).

    Each starts from the template moved by the subdivided change of its cage, then is only
    projected (no relaxation), so vertices do not slide along the surface between hands.
    """
    cage = np.stack(build_cage(sk).pos, 1)
    cage0 = np.stack(build_cage(template_sk).pos, 1)
    v = template + np.einsum("fc,bcd->bfd", topo.S, cage - cage0)
    return _project(v, sk, 4)


# ---------------------------------------------------------------------------- 3-4. rig
def skinning_weights(topo: Topology) -> np.ndarray:
    """(V, 16) weights: cage weights through the subdivision map, pruned and renormalised."""
    w = topo.S @ topo.cage_weights
    return prune_weights(w)


def prune_weights(w: np.ndarray, k: int = MAX_INFLUENCES, floor: float = MIN_WEIGHT) -> np.ndarray:
    """Keep the ``k`` largest influences per row, drop those below ``floor``, renormalise.

    w : (V, J) non-negative -> (V, J), rows sum to 1.
    """
    # rounding makes ties exact, so BLAS round-off cannot change which influences are kept
    w = np.round(np.clip(w, 0.0, None), 12)
    order = np.argsort(-w, axis=1, kind="stable")
    keep = np.zeros_like(w, bool)
    np.put_along_axis(keep, order[:, :k], True, axis=1)
    for _ in range(3):  # renormalising can lift a weight over the floor; iterate to a fixpoint
        w = np.where(keep, w, 0.0)
        w = w / w.sum(1, keepdims=True)
        keep &= w >= floor
    w = np.where(keep, w, 0.0)
    return w / w.sum(1, keepdims=True)


def joint_regressor(verts: np.ndarray, joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(16, V) regressor with ``R @ verts == joints`` exactly, rows summing to 1.

    Each row uses a local 3-D patch: the ``REG_PATCH`` vertices nearest to the joint among
    those skinned mostly to the joint or its parent (so a neighbouring finger never takes
    part). Weights stay close to a smooth fall-off, non-negative where possible.
    """
    reg = np.zeros((16, verts.shape[0]))
    for j in range(16):
        own = weights[:, j] + (weights[:, PARENTS[j]] if j else 0.0)
        d = np.linalg.norm(verts - joints[j], axis=1)
        d_own = np.where(own >= 0.5, d, np.inf)
        idx = np.argsort(d_own, kind="stable")[:REG_PATCH]
        reg[j, idx] = _constrained_weights(verts[idx], joints[j], d[idx])
    return reg


def _constrained_weights(pts: np.ndarray, target: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Non-negative weights (n,) near a Gaussian fall-off with ``w @ pts = target``, ``sum w = 1``.

    pts : (n, 3), target : (3,), dist : (n,) distances to the target. Solved as a
    non-negative least-squares problem (constraints weighted heavily), then made exact by a
    minimum-norm correction on the support.
    """
    w0 = np.exp(-(dist / (dist.min() + 0.01)) ** 2)
    w0 /= w0.sum()
    a = np.vstack([(pts - target).T, np.ones(len(pts))])  # (4, n): rows are the constraints
    b = np.array([0.0, 0.0, 0.0, 1.0])
    big = 1e4
    w = nnls(np.vstack([big * a, 0.1 * np.eye(len(pts))]), np.concatenate([big * b, 0.1 * w0]))
    sup = w > 0
    asup = a[:, sup]
    w[sup] += asup.T @ np.linalg.lstsq(asup @ asup.T, b - asup @ w[sup], rcond=None)[0]
    return w


def nnls(a: np.ndarray, b: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """Lawson-Hanson non-negative least squares: argmin ``|a x - b|`` with ``x >= 0``.

    a : (m, n), b : (m,) -> x : (n,).
    """
    n = a.shape[1]
    passive = np.zeros(n, bool)
    x = np.zeros(n)
    grad = a.T @ (b - a @ x)
    for _ in range(3 * n):
        if passive.all() or grad[~passive].max() <= tol:
            break
        passive[np.argmax(np.where(passive, -np.inf, grad))] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(a[:, passive], b, rcond=None)[0]
            if z[passive].min() > 0:
                break
            neg = passive & (z <= 0)
            alpha = np.min(x[neg] / (x[neg] - z[neg]))
            x = x + alpha * (z - x)
            passive &= x > tol
        x = z
        grad = a.T @ (b - a @ x)
    return x


# ---------------------------------------------------------------------------- 5. shape space
def shape_space(topo: Topology, rng: np.random.Generator, template: np.ndarray,
                template_sk: Skeleton) -> tuple[np.ndarray, np.ndarray, dict]:
    """Template (V, 3), shapedirs (V, 3, NUM_BETAS) and the population used, from PCA.

    shapedirs[:, :, n] = sqrt(eigenvalue_n) * component_n, ordered by variance; the sign of
    each component is fixed by a fixed probe vector so reruns agree.
    """
    pop = sample_params(rng, N_POPULATION)
    sk = skeleton(pop)
    verts = hand_vertices(topo, sk, template, template_sk)  # (N, V, 3)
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


# ---------------------------------------------------------------------------- 6. poses
def joint_axes(joints: np.ndarray, tips: np.ndarray) -> np.ndarray:
    """Rest-pose motion axes of joints 1..15: (15, 3, 3) rows (flexion, abduction, twist).

    joints : (16, 3); tips : (5, 3) in DIGITS order. Positive flexion curls a digit toward the
    palm (-y) — for the thumb, toward the palm centre; positive abduction moves a finger
    toward the thumb.
    """
    axes = np.zeros((15, 3, 3))
    for k in range(1, 16):
        d, i = divmod(k - 1, 3)
        child = joints[k + 1] if i < 2 else tips[d]
        bone = _unit(child - joints[k])
        if d < 4:
            motion = np.array([0.0, -1.0, 0.0])
        else:
            motion = np.array([0.0, -0.5, -1.0])
        motion = _unit(motion - (motion @ bone) * bone)
        flex = np.cross(bone, motion)
        if d < 4:  # about the palm normal: positive moves the finger toward the thumb
            abd = _unit(np.array([0.0, 1.0, 0.0]) - bone[1] * bone)
        else:
            abd = np.cross(bone, flex)
        axes[k - 1] = [flex, abd, bone]
    return axes


def _limits() -> tuple[np.ndarray, np.ndarray]:
    """Joint limits (15, 3) in degrees, (flexion, abduction, twist) of joints 1..15."""
    lo = np.tile([[-25.0, -25.0, -8.0], [-5.0, -6.0, -6.0], [-5.0, -5.0, -5.0]], (5, 1))
    hi = np.tile([[90.0, 25.0, 8.0], [110.0, 6.0, 6.0], [85.0, 5.0, 5.0]], (5, 1))
    lo[12:] = [[-20.0, -25.0, -10.0], [-10.0, -8.0, -8.0], [-15.0, -5.0, -5.0]]
    hi[12:] = [[50.0, 35.0, 10.0], [60.0, 8.0, 8.0], [85.0, 5.0, 5.0]]
    return lo, hi


def sample_poses(rng: np.random.Generator, n: int, axes: np.ndarray) -> np.ndarray:
    """(n, 45) axis-angle hand poses from a synergy model within the joint limits.

    A common grasp level drives every finger's curl (MCP, PIP, DIP = 2/3 PIP), each finger
    deviates from it, a spread factor opens the fingers (less when curled), the thumb flexes
    and opposes with the grasp; small independent noise on every degree of freedom (of a
    different size per degree of freedom, so that no two pose-PCA variances tie).
    """
    deg = np.pi / 180.0
    grasp = rng.uniform(-0.1, 1.0, n)
    spread = rng.standard_normal(n)
    ang = np.zeros((n, 15, 3))
    spread_dir = {0: 9.0, 1: 2.0, 2: -13.0, 3: -6.0}
    for d in range(4):
        curl = np.clip(grasp + 0.22 * rng.standard_normal(n) + 0.04 * d, -0.2, 1.1)
        mcp = np.clip(curl * 78 + 8 * rng.standard_normal(n), -25, 90)
        pip = np.clip(curl * 92 + 9 * rng.standard_normal(n), -5, 110)
        dip = np.clip(0.67 * pip + 6 * rng.standard_normal(n), -5, 80)
        abd = np.clip(spread * spread_dir[d] * (1 - 0.7 * np.clip(curl, 0, 1))
                      + 3 * rng.standard_normal(n), -25, 25)
        k = 3 * d
        ang[:, k, 0], ang[:, k + 1, 0], ang[:, k + 2, 0] = mcp, pip, dip
        ang[:, k, 1] = abd
    opp = np.clip(0.7 * grasp + 0.35 * rng.standard_normal(n), -0.3, 1.1)
    ang[:, 12, 0] = np.clip(opp * 35 + 6 * rng.standard_normal(n), -20, 50)
    ang[:, 12, 1] = np.clip(opp * 20 + 10 * rng.standard_normal(n), -25, 35)
    ang[:, 13, 0] = np.clip(grasp * 40 + 10 * rng.standard_normal(n), -10, 60)
    ang[:, 14, 0] = np.clip(grasp * 55 + 15 * rng.standard_normal(n), -15, 85)
    ang += rng.standard_normal(ang.shape) * (1.5 + 0.05 * np.arange(45).reshape(15, 3))
    lo, hi = _limits()
    ang = np.clip(ang, lo, hi)
    aa = np.einsum("nkc,kcd->nkd", ang * deg, axes)
    return aa.reshape(n, 45)


def independent_poses(rng: np.random.Generator, n: int, axes: np.ndarray) -> np.ndarray:
    """(n, 45) poses with every joint drawn on its own inside the joint limits.

    Used with :func:`sample_poses` to train the correctives, so that no joint's effect is
    confounded with another's by the synergies.
    """
    deg = np.pi / 180.0
    lo, hi = _limits()
    ang = lo + (hi - lo) * rng.uniform(size=(n, 15, 3))
    return np.einsum("nkc,kcd->nkd", ang * deg, axes).reshape(n, 45)


def pose_pca(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean (45,) and components (45, 45), rows ordered by decreasing variance."""
    mean = poses.mean(0)
    cov = np.cov(poses - mean, rowvar=False)
    val, vec = np.linalg.eigh(cov)
    order = np.argsort(val)[::-1]
    comps = vec[:, order].T
    probe = np.random.default_rng(11).standard_normal(45)
    comps *= np.sign(comps @ probe)[:, None]
    return mean, comps


# ---------------------------------------------------------------------------- 7. correctives
def _quat_from_rot(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 4) unit quaternions (w, x, y, z)."""
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    cand = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22,
                     1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    big = np.argmax(cand, -1)
    s = 0.5 * np.sqrt(np.maximum(np.take_along_axis(cand, big[..., None], -1)[..., 0], 1e-30))
    f = 0.25 / s
    d21 = r[..., 2, 1] - r[..., 1, 2]
    d02 = r[..., 0, 2] - r[..., 2, 0]
    d10 = r[..., 1, 0] - r[..., 0, 1]
    s01 = r[..., 0, 1] + r[..., 1, 0]
    s02 = r[..., 0, 2] + r[..., 2, 0]
    s12 = r[..., 1, 2] + r[..., 2, 1]
    q = np.stack([
        np.select([big == 0, big == 1, big == 2], [s, d21 * f, d02 * f], d10 * f),
        np.select([big == 0, big == 1, big == 2], [d21 * f, s, s01 * f], s02 * f),
        np.select([big == 0, big == 1, big == 2], [d02 * f, s01 * f, s], s12 * f),
        np.select([big == 0, big == 1, big == 2], [d10 * f, s02 * f, s12 * f], s),
    ], -1)
    return q


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], -1)


def dqs(weights: np.ndarray, a: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Dual-quaternion skinning (Kavan et al. 2007), the reference deformation.

    weights : (V, J); a : (B, J, 3, 4) rigid skinning transforms; verts : (V, 3) -> (B, V, 3).
    Quaternions are sign-aligned to each vertex's strongest joint before blending.
    """
    qr = _quat_from_rot(a[..., :3])  # (B, J, 4)
    t = np.concatenate([np.zeros(a.shape[:2] + (1,)), a[..., 3]], -1)
    qd = 0.5 * _qmul(t, qr)
    pivot = qr[:, np.argmax(weights, 1)]  # (B, V, 4)
    sign = np.sign(np.einsum("bjc,bvc->bvj", qr, pivot))
    sign[sign == 0] = 1.0
    ws = weights[None] * sign  # (B, V, J)
    br = np.einsum("bvj,bjc->bvc", ws, qr)
    bd = np.einsum("bvj,bjc->bvc", ws, qd)
    nrm = np.linalg.norm(br, axis=-1, keepdims=True)
    br, bd = br / nrm, bd / nrm
    w0, v0 = br[..., :1], br[..., 1:]
    we, ve = bd[..., :1], bd[..., 1:]
    p = np.broadcast_to(verts, br.shape[:2] + (3,))
    rot = p + 2 * np.cross(v0, np.cross(v0, p) + w0 * p)
    trans = 2 * (w0 * ve - we * v0 + np.cross(v0, ve))
    return rot + trans


def _transforms(joints: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (B, 16, 3, 3) and skinning transforms (B, 16, 3, 4) of hand poses (B, 45)."""
    full = np.concatenate([np.zeros((len(poses), 3)), poses], 1).reshape(-1, 16, 3)
    rot = lbs.rodrigues(full)
    _, a = lbs.rigid_transforms(rot, np.broadcast_to(joints, (len(poses), 16, 3)).copy(),
                                np.asarray(PARENTS))
    return rot, a


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3) of a triangle mesh (V, 3), (F, 3)."""
    n = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    out = np.zeros_like(verts)
    for k in range(3):
        np.add.at(out, faces[:, k], n)
    return _unit(out)


def bulge_basis(model: "mc.HandModel") -> np.ndarray:
    """(V, 15, 3) rest-frame flesh bulge of joints 1..15 per unit ``1 - cos(angle_k)``.

    Around each joint (a Gaussian along the bone, about one limb radius wide), skin on the
    flexion side moves out along its normal, fading with the joint's own skinning weight so
    that only vertices the joint influences move. Built from the model's arrays alone.
    """
    v, w = model.v_template, model.weights
    joints = model.rest_joints()
    tips = v[model.tip_vertex_ids][[1, 2, 4, 3, 0]]  # DIGITS order
    axes = joint_axes(joints, tips)
    normals = vertex_normals(v, model.faces)
    out = np.zeros((len(v), 15, 3))
    for k in range(1, 16):
        flex, _, bone = axes[k - 1]
        motion = np.cross(flex, bone)  # where the bone goes when the joint flexes
        rel = v - joints[k]
        along = rel @ bone
        radial = np.linalg.norm(rel - along[:, None] * bone, axis=1)
        near = (w[:, k] > 0.2) & (np.abs(along) < 0.01)
        r = np.median(radial[near])
        g = (np.exp(-(along / r) ** 2) * np.clip(normals @ motion, 0.0, None) ** 2
             * np.clip(w[:, k] / 0.3, 0.0, 1.0))
        out[:, k - 1] = (BULGE * r * g)[:, None] * normals
    return out


def corrective_targets(model: "mc.HandModel", poses: np.ndarray,
                       bulge: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Pose features (B, 135), rest-frame residuals (B, V, 3) and the reference (B, V, 3).

    Reference: dual-quaternion skinning of the template plus the flesh bulges of
    :func:`bulge_basis`. The residual ``T_v^-1 (reference) - v`` undoes each vertex's blended
    LBS transform, so that ``LBS(v + residual)`` equals the reference exactly. Uses the
    model's template, weights and rest joints only.
    """
    verts, weights = model.v_template, model.weights
    rot, a = _transforms(model.rest_joints(), poses)
    feats = lbs.pose_features(rot)
    if bulge is None:
        bulge = bulge_basis(model)
    bend = -0.5 * (feats[:, 0::9] + feats[:, 4::9] + feats[:, 8::9])  # (B, 15) 1 - cos
    ref = dqs(weights, a, verts + np.einsum("bk,vkd->bvd", bend, bulge))
    tv = np.einsum("vj,bjcd->bvcd", weights, a)  # (B, V, 3, 4)
    res = np.linalg.solve(tv[..., :3], (ref - tv[..., 3])[..., None])[..., 0] - verts
    return feats, res, ref


def fit_correctives(feats: np.ndarray, res: np.ndarray, weights: np.ndarray,
                    ridge: float = RIDGE) -> np.ndarray:
    """Ridge least squares of residuals on pose features -> posedirs (V, 3, 135).

    feats : (B, 135); res : (B, V, 3); weights : (V, 16). Both skinning methods commute with a
    common rigid motion, and each bulge is confined to vertices its joint influences, so a
    vertex's residual depends only on the rotations of the joints that influence it: each
    group of vertices with the same influences is fitted on those joints' features alone.
    This keeps every corrective local, whatever correlations the training poses have.
    """
    v = res.shape[1]
    posedirs = np.zeros((v, 3, 135))
    influence = weights > 0
    groups: dict[tuple, list[int]] = {}
    for i, row in enumerate(influence):
        groups.setdefault(tuple(np.flatnonzero(row)), []).append(i)
    for joints, verts in sorted(groups.items()):
        if joints == (0,):
            continue  # rigid with the wrist: nothing to correct
        cols = np.concatenate([np.arange(9 * (k - 1), 9 * k) for k in joints if k > 0])
        f = feats[:, cols]
        g = f.T @ f
        lam = ridge * np.trace(g) / g.shape[0]
        y = res[:, verts].reshape(len(res), -1)
        coef = np.linalg.solve(g + lam * np.eye(len(cols)), f.T @ y)  # (C, 3 n)
        block = coef.reshape(len(cols), len(verts), 3).transpose(1, 2, 0)  # (n, 3, C)
        posedirs[np.ix_(verts, range(3), cols)] = block
    return posedirs


def corrective_errors(model: "mc.HandModel", poses: np.ndarray) -> dict:
    """Per-vertex errors (metres) of LBS and LBS + correctives against the reference."""
    _, _, ref = corrective_targets(model, poses)
    plain = model.replace(posedirs=np.zeros_like(model.posedirs))
    e_lbs = np.linalg.norm(plain.forward(None, poses).vertices - ref, axis=-1)
    e_cor = np.linalg.norm(model.forward(None, poses).vertices - ref, axis=-1)
    return {"lbs_mean": e_lbs.mean(), "lbs_max": e_lbs.max(),
            "cor_mean": e_cor.mean(), "cor_max": e_cor.max()}


# ---------------------------------------------------------------------------- assembly
def triangulate(quads: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Split quads (Q, 4) along the shorter diagonal (with a 2 % bias), keeping the winding."""
    p = verts[quads]
    ac = np.linalg.norm(p[:, 0] - p[:, 2], axis=1)
    bd = np.linalg.norm(p[:, 1] - p[:, 3], axis=1)
    use_ac = ac <= 1.02 * bd
    q = quads
    t1 = np.where(use_ac[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where(use_ac[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return np.concatenate([t1, t2])


def tip_vertices(verts: np.ndarray, weights: np.ndarray, sk: Skeleton) -> np.ndarray:
    """(5,) ids, thumb..pinky: the vertex farthest along each distal bone, among those
    skinned (>= 0.9) to that bone."""
    ids = []
    for d in TIP_DIGITS:
        j3 = 3 + 3 * d
        along = (verts - sk.joints[0, j3]) @ sk.dirs[0, d, 2]
        along[weights[:, j3] < 0.9] = -np.inf
        ids.append(int(np.argmax(along)))
    return np.asarray(ids)


def build(verbose: bool = False) -> tuple["mc.HandModel", dict]:
    """Build the synthetic right hand. Returns the model and a dict of figures."""
    t0 = time.perf_counter()
    log = print if verbose else (lambda *a, **k: None)
    rng = np.random.default_rng(SEED)
    rng_shape, rng_pca, rng_train, rng_test = rng.spawn(4)
    topo = build_topology()
    sk = skeleton(mean_params())
    template = template_vertices(topo, sk)[0]
    joints = sk.joints[0]
    t1 = time.perf_counter()
    log(f"mesh: {template.shape[0]} vertices, {2 * len(topo.quads)} triangles ({t1 - t0:.1f} s)")
    weights = skinning_weights(topo)
    reg = joint_regressor(template, joints, weights)
    pop_mean, shapedirs, sinfo = shape_space(topo, rng_shape, template, sk)
    t2 = time.perf_counter()
    log(f"shape space: {N_POPULATION} hands, 10 components explain "
        f"{100 * sinfo['explained']:.2f} % ({t2 - t1:.1f} s); |population mean - template| "
        f"max {np.abs(pop_mean - template).max() * 1e3:.3f} mm")
    axes = joint_axes(joints, sk.tips[0])
    hands_mean, hands_components = pose_pca(sample_poses(rng_pca, N_POSE_PCA, axes))
    train = np.concatenate([sample_poses(rng_train, N_TRAIN // 2, axes),
                            independent_poses(rng_train, N_TRAIN - N_TRAIN // 2, axes)])
    test = sample_poses(rng_test, N_TEST, axes)
    faces = triangulate(topo.quads, template)
    model = mc.HandModel(
        v_template=template, shapedirs=shapedirs, posedirs=np.zeros((len(template), 3, 135)),
        J_regressor=reg, weights=weights, parents=np.asarray(PARENTS), faces=faces,
        hands_components=hands_components, hands_mean=hands_mean, side="right",
        tip_vertex_ids=tip_vertices(template, weights, sk), name=NAME,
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=OUT_PATH, help="output .npz path")
    args = ap.parse_args(argv)
    model, fig = build(verbose=True)
    mc.save(model, args.out)
    size = args.out.stat().st_size
    print(f"wrote {args.out} ({size / 1e6:.2f} MB) in {fig['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
