"""The quad control cage of B hands: fixed topology, positions from their skeletons.

Palm rings from the open wrist loop to the knuckles, a hexagonal tube per digit (the thumb
grows from a hexagon left open on the radial palm corner), web quads between the fingers.
Every cage vertex carries joint weights; one Catmull-Clark step of the cage
(:mod:`.topology`) is the mesh before projection onto the implicit surface.
"""

from __future__ import annotations

import numpy as np

from .anatomy import Skeleton
from .dimensions import PALM_U1, PALM_ZC, WRIST, to_mano, unit

_HEX = np.radians([240.0, 300.0, 0.0, 60.0, 120.0, 180.0])  # ring angles about a digit axis
_FINGER_COLS = {2: 0, 3: 2, 1: 4, 0: 6}  # digit -> first palm column (pinky at -z)
_PALM_STATIONS = (-0.015, 0.012, 0.036, 0.058)  # u of the palm rings (x s * palm_len)
_CAGE_GROW = 1.12  # cage rings sit outside the surface; subdivision pulls them in


class Cage:
    """Quad control cage of B hands, built vertex by vertex.

    pos : list of (B, 3) float, one entry per cage vertex
    w : list of (16,) float, each vertex's joint weights
    faces : list of 4-tuples of vertex ids (windings made consistent later)
    wrist : list of vertex ids, the open boundary loop at the wrist
    """

    def __init__(self) -> None:
        self.pos: list[np.ndarray] = []
        self.w: list[np.ndarray] = []
        self.faces: list[tuple[int, int, int, int]] = []
        self.wrist: list[int] = []  # the open boundary loop

    def vert(self, p: np.ndarray, **w: float) -> int:
        """Add a vertex at ``p`` (B, 3) with weights given as ``w<joint>=value``; its id."""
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

    def cap(self, ring: list[int]) -> None:
        """Close a hexagonal ring (a digit's end) with two quads."""
        self.faces.append((ring[0], ring[1], ring[2], ring[3]))
        self.faces.append((ring[3], ring[4], ring[5], ring[0]))


def _ring(cage: Cage, center, axis_z, axis_y, radius, angles, w: dict) -> list[int]:
    """Vertices on a circle: center, axes (B, 3), radius (B,), angles (n,) -> n vertex ids."""
    pts = [center + (radius * np.cos(t))[:, None] * axis_z
           + (radius * np.sin(t))[:, None] * axis_y for t in angles]
    return [cage.vert(p, **w) for p in pts]


def build_cage(sk: Skeleton) -> Cage:
    """The control cage of B hands: same topology for every hand, positions from ``sk``."""
    c = Cage()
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
        c.cap(prev)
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
        e1 = unit(o[:, 0])
        e2 = np.cross(dv, e1)
        turn = np.sign(np.sum(o[:, 1] * e2, -1))[:, None]
        ring = [c.vert(cen + (grow * rad)[:, None] * (np.cos(k * np.pi / 3) * e1
                                                      + turn * np.sin(k * np.pi / 3) * e2), **w)
                for k in range(6)]
        c.band(prev, ring)
        prev = ring
    c.cap(prev)
    return c

