"""Render the bundled hands for the README: ``docs/hands.png``.

Right and left hand (the left is ``mano_core.mirror`` of the right), at rest and in one posed
example (a pointing gesture; the left hand gets the mirrored pose). Orthographic, Lambert
shading, painter's algorithm with matplotlib (needs ``matplotlib``, a development tool only).

Run ``python scripts/render_hands.py [--out docs/hands.png]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import mano_core as mc  # noqa: E402
from mano_core.synthetic import mesh_joint_axes  # noqa: E402

SKIN = np.array([0.93, 0.76, 0.65])
LIGHT = np.array([-0.35, 0.55, 0.75])


def pointing_pose(model: mc.HandModel) -> np.ndarray:
    """(45,) axis-angle: index straight, other fingers curled, thumb folded over them.

    Angles are in degrees about each joint's rest axes (flexion, abduction, twist) of the
    synthetic hand's skeleton.
    """
    axes = mesh_joint_axes(model.v_template, model.rest_joints(), model.tip_vertex_ids)
    ang = np.zeros((15, 3))
    ang[0:3, 0] = (5, 5, 3)  # index
    for d in (1, 2, 3):  # middle, pinky, ring
        ang[3 * d: 3 * d + 3, 0] = (80, 105, 70)
    ang[12] = (30, 25, 0)
    ang[13, 0], ang[14, 0] = 35, 45
    return np.einsum("kc,kcd->kd", np.radians(ang), axes).ravel()


def _view(points: np.ndarray, tilt_deg: float, yaw_deg: float,
          side: str) -> tuple[np.ndarray, np.ndarray]:
    """Screen (N, 2) and depth (N,): back of the hand toward the viewer, fingers up.

    Right hand: screen x = -z, screen y = -x, depth = y (MANO frame), then tilted about
    screen x and turned by ``yaw_deg`` about screen y. Left hand: the mirror image of that
    view (x mirrored, then screen x flipped), so the two hands appear as mirror images.
    """
    base = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    if side == "left":
        base = np.diag([-1.0, 1.0, 1.0]) @ base @ mc.M
    t = np.radians(tilt_deg)
    tilt = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    a = np.radians(yaw_deg)
    yaw = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    p = points @ (yaw @ tilt @ base).T
    return p[:, :2], p[:, 2]


def draw(ax, verts: np.ndarray, faces: np.ndarray, side: str, tilt_deg: float = -25.0,
         yaw_deg: float = 0.0) -> None:
    """Draw a mesh (V, 3), (F, 3) into ``ax``, shaded, back faces culled."""
    from matplotlib.collections import PolyCollection

    scr, depth = _view(verts, tilt_deg, yaw_deg, side)
    p3 = np.c_[scr, depth]
    tri = p3[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted face normals
    vn = np.zeros_like(p3)
    for k in range(3):
        np.add.at(vn, faces[:, k], n)
    vn /= np.linalg.norm(vn, axis=1, keepdims=True) + 1e-20
    light = LIGHT / np.linalg.norm(LIGHT)
    # smooth look: each face gets the mean of its vertices' Lambert terms
    shade = np.clip(vn @ light, 0.0, 1.0)[faces].mean(1)
    facing = n[:, 2] > 0  # counter-clockwise on screen = facing the viewer
    order = np.argsort(tri[:, :, 2].mean(1))
    order = order[facing[order]]
    col = np.clip((0.25 + 0.75 * shade[order])[:, None] * SKIN, 0, 1)
    ax.add_collection(PolyCollection(tri[order, :, :2], facecolors=col, edgecolors=col,
                                     linewidths=0.3))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_axis_off()


def main(argv: list[str] | None = None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "hands.png")
    args = ap.parse_args(argv)
    right = mc.default_model("right")
    left = mc.default_model("left")
    pose = pointing_pose(right)
    rows = [  # label, right vertices, left vertices, tilt, yaw (degrees)
        ("rest", right.v_template, left.v_template, -25.0, 0.0),
        ("pointing", right.forward(None, pose).vertices,
         left.forward(None, mc.mirror_pose(pose)).vertices, -20.0, -60.0),
    ]
    fig, axes = plt.subplots(2, 2, figsize=(8, 8.6))
    for r, (label, vr, vl, tilt, yaw) in enumerate(rows):
        # the left hand first so that the pair reads like two hands seen from the back
        draw(axes[r, 0], vl, left.faces, "left", tilt, -yaw)
        draw(axes[r, 1], vr, right.faces, "right", tilt, yaw)
        axes[r, 0].set_title(f"left, {label}")
        axes[r, 1].set_title(f"right, {label}")
    lim_x = [min(a.get_xlim()[0] for a in axes.flat), max(a.get_xlim()[1] for a in axes.flat)]
    lim_y = [min(a.get_ylim()[0] for a in axes.flat), max(a.get_ylim()[1] for a in axes.flat)]
    for a in axes.flat:
        a.set_xlim(lim_x)
        a.set_ylim(lim_y)
    fig.suptitle("Bundled synthetic hand (MANO layout, not MANO)", fontsize=11)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
