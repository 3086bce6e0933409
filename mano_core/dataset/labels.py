"""Exact labels of synthetic samples from ``mano_core`` (numpy only).

For a batch of sample indices: the canonical MANO parameters of each hand in the world frame,
the camera (K, world -> camera extrinsics), the 21 keypoints in camera coordinates and in
pixels, the hands' boxes, which keypoints fall inside the image, and optionally the vertices.
Visibility against the rendered depth and mask is :func:`visibility` (render mode).

Conventions: metres; camera frame OpenCV (x right, y down, z forward); pixel coordinates with
the origin at the top-left corner of the top-left pixel (pixel ``(r, c)`` covers
``[c, c + 1) x [r, r + 1)``); keypoints are MANO's 16 joints then the tips thumb, index,
middle, ring, pinky (``mano_core.naming.KEYPOINT_NAMES``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..naming import SIDES, SMPLX_TIP_VERTEX_IDS
from ..quaternion import quat_from_matrix, quat_multiply, quat_to_axis_angle
from . import sampling

__all__ = ["HandLabels", "Labels", "LabelMaker", "project", "visibility", "BLOCK"]

#: Batches are padded to a multiple of BLOCK samples (a sample alone too, so ``forward`` runs its
#: batched path, whose rows do not depend on the batch) and evaluated GROUP at a time.
BLOCK = 64
GROUP = 16 * BLOCK
#: Slack of the visibility test beyond each keypoint's depth under the skin, metres.
VISIBILITY_SLACK = 0.004


@dataclass(frozen=True)
class HandLabels:
    """Labels of one side for a batch of B samples.

    betas (B, S), hand_pose (B, 45), global_orient (B, 3), transl (B, 3): canonical MANO
    parameters in the world frame; keypoints_3d (B, 21, 3) camera frame, metres;
    keypoints_2d (B, 21, 2) pixels; in_frame (B, 21) bool, in front of the camera and inside
    the image; box (B, 4) x0, y0, x1, y1 pixels of the projected mesh; vertices (B, V, 3)
    float32 camera frame, or None.
    """

    betas: np.ndarray
    hand_pose: np.ndarray
    global_orient: np.ndarray
    transl: np.ndarray
    keypoints_3d: np.ndarray
    keypoints_2d: np.ndarray
    in_frame: np.ndarray
    box: np.ndarray
    vertices: np.ndarray | None = None


@dataclass(frozen=True)
class Labels:
    """Labels of a batch: index (B,), K (B, 3, 3), extrinsics (B, 4, 4), hands {side: HandLabels},
    look: render-only randomness (:func:`sampling.appearance`)."""

    index: np.ndarray
    K: np.ndarray
    extrinsics: np.ndarray
    hands: dict
    look: dict

    def __len__(self) -> int:
        return len(self.index)


def project(points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixels (B, N, 2) of camera-frame points (B, N, 3) through intrinsics (B, 3, 3)."""
    uvw = points @ K.transpose(0, 2, 1)
    return uvw[..., :2] / uvw[..., 2:3]


def keypoint_model(model):
    """``model`` with fingertips: the model's own, else smplx's ids for MANO's 778 vertices."""
    if model.tip_vertex_ids is not None:
        return model
    if model.num_verts == 778:
        return model.replace(tip_vertex_ids=SMPLX_TIP_VERTEX_IDS)
    raise ValueError(f"model {model.name!r} names no fingertip vertices; keypoints need them "
                     "(HandModel.tip_vertex_ids)")


def depth_tolerances(model) -> np.ndarray:
    """(21,) metres: how far in front of each keypoint the visible surface may lie.

    A joint: 1.5 times its distance to the nearest rest vertex (its depth under the skin) plus
    :data:`VISIBILITY_SLACK`; a tip (a vertex on the skin): twice the slack.
    """
    joints = model.rest_joints()
    d = np.linalg.norm(model.v_template[None] - joints[:, None], axis=2).min(1)
    return np.concatenate([1.5 * d + VISIBILITY_SLACK, np.full(5, 2 * VISIBILITY_SLACK)])


class LabelMaker:
    """Labels of any sample of a dataset from ``(seed, index)``.

    cfg : SamplingConfig; seed : int; models : {side: HandModel} for the sides of ``cfg``;
    poses : {side: (T, 45)} hand poses to draw from instead of the PCA prior, or None;
    vertices : also return each hand's vertices.
    """

    def __init__(self, cfg: "sampling.SamplingConfig", seed: int, models: dict,
                 poses: dict | None = None, vertices: bool = False) -> None:
        self.cfg, self.seed, self.vertices = cfg, int(seed), bool(vertices)
        self.models = {s: keypoint_model(models[s]) for s in cfg.sides}
        self._fast = {s: m.astype(np.float32) for s, m in self.models.items()}
        self.poses = poses or {}
        self.tolerances = {s: depth_tolerances(m) for s, m in self.models.items()}

    def __call__(self, indices) -> Labels:
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        if len(indices) == 0:
            raise ValueError("indices: empty")
        pad = -len(indices) % BLOCK
        full = np.concatenate([indices, np.repeat(indices[-1:], pad)])
        parts = [self._block(full[i:i + GROUP]) for i in range(0, len(full), GROUP)]
        return _take(_concat(parts), len(indices))

    def _block(self, indices: np.ndarray) -> Labels:
        """Labels of one group. Each hand is posed in camera axes at once (the camera's rotation
        folded into its global orientation about the wrist), so its vertices are only shifted,
        never rotated, on the way to the camera frame; the world-frame parameters are the
        labels."""
        cfg = self.cfg
        normals, uniforms = sampling.random_blocks(self.seed, indices)
        to_cam = sampling.camera_directions(normals)
        rot = sampling.camera_rotations(uniforms, to_cam)  # (B, 3, 3) world -> camera axes
        q_cam = quat_from_matrix(rot)
        posed = {}
        for side in cfg.sides:
            m = self._fast[side]
            draw = sampling.sample_hands(cfg, self.models[side], normals, uniforms,
                                         SIDES.index(side), self.poses.get(side))
            q_world = sampling.world_orientations(cfg, draw, to_cam)
            betas = draw.betas.astype(np.float32)
            # R_cam (R (v - J0) + J0) = (R_cam R) (v - J0) + J0 + (R_cam J0 - J0)
            j0 = m.rest_joints(betas)[:, 0].astype(np.float64)
            out = m.forward(betas, draw.hand_pose.astype(np.float32),
                            quat_to_axis_angle(quat_multiply(q_cam, q_world)).astype(np.float32),
                            (np.einsum("bij,bj->bi", rot, j0) - j0).astype(np.float32),
                            coordinate_major=True)
            verts = out.vertices  # (B, 3, V) float32, camera axes, hand not yet placed
            lo, hi = verts.min(2).astype(np.float64), verts.max(2).astype(np.float64)
            centre = (lo + hi) / 2
            radius = np.linalg.norm(hi - lo, axis=1) / 2  # the box's sphere holds every vertex
            posed[side] = (draw, quat_to_axis_angle(q_world), verts,
                           out.keypoints.astype(np.float64), centre, radius)
        radii = np.stack([posed[s][5] for s in cfg.sides], 1)
        scene = sampling.place_scene(cfg, uniforms, rot, radii)
        t = scene.extrinsics[:, :3, 3]
        f = scene.K[:, [0, 1], [0, 1]]
        c = scene.K[:, :2, 2]
        res = cfg.resolution
        hands = {}
        for h, side in enumerate(cfg.sides):
            draw, orient, verts, kps, centre, _ = posed[side]
            # world translation: the box centre (camera axes) moved to the scene's centre
            shift = scene.centres[:, h] - np.einsum("bji,bj->bi", rot, centre)
            off = np.einsum("bij,bj->bi", rot, shift) + t  # camera frame = camera axes + off
            kp_cam = kps + off[:, None]
            kp_px = project(kp_cam, scene.K)
            inside = ((kp_cam[..., 2] > 0) & (kp_px >= 0).all(-1) & (kp_px < res).all(-1))
            o32 = off.astype(np.float32)
            inv_z = 1.0 / (verts[:, 2] + o32[:, 2:3])  # (B, V)
            u = (verts[:, 0] + o32[:, 0:1]) * inv_z
            v = (verts[:, 1] + o32[:, 1:2]) * inv_z
            box = np.stack([u.min(1), v.min(1), u.max(1), v.max(1)], 1).astype(np.float64)
            box = box * np.tile(f, 2) + np.tile(c, 2)
            hands[side] = HandLabels(draw.betas, draw.hand_pose, orient, shift, kp_cam, kp_px,
                                     inside, box,
                                     (verts + o32[..., None]).transpose(0, 2, 1)
                                     if self.vertices else None)
        return Labels(indices, scene.K, scene.extrinsics, hands, sampling.appearance(uniforms))


def visibility(labels: Labels, row: int, side: str, depth: np.ndarray, mask: np.ndarray,
               tolerances: np.ndarray) -> np.ndarray:
    """(21,) bool: keypoints of ``side`` in sample ``row`` seen in a rendered depth and mask.

    A keypoint is visible when it falls inside the image on a pixel of its own hand's mask
    and the surface seen there is less than its tolerance (:func:`depth_tolerances`) in front
    of it. depth : (H, W) metres; mask : (H, W) uint8, 1 right, 2 left.
    """
    hand = labels.hands[side]
    inside = hand.in_frame[row]
    px = np.floor(hand.keypoints_2d[row]).astype(np.int64)
    col = np.clip(px[:, 0], 0, depth.shape[1] - 1)
    r = np.clip(px[:, 1], 0, depth.shape[0] - 1)
    own = mask[r, col] == SIDES.index(side) + 1
    z = hand.keypoints_3d[row, :, 2]
    return inside & own & (depth[r, col] >= z - tolerances)


def _concat(parts: list[Labels]) -> Labels:
    if len(parts) == 1:
        return parts[0]
    cat = lambda xs: np.concatenate(xs)  # noqa: E731
    hands = {}
    for side in parts[0].hands:
        hs = [p.hands[side] for p in parts]
        fields = {f: (None if getattr(hs[0], f) is None else cat([getattr(x, f) for x in hs]))
                  for f in HandLabels.__dataclass_fields__}
        hands[side] = HandLabels(**fields)
    look = {k: cat([p.look[k] for p in parts]) for k in parts[0].look}
    return Labels(cat([p.index for p in parts]), cat([p.K for p in parts]),
                  cat([p.extrinsics for p in parts]), hands, look)


def _take(lab: Labels, n: int) -> Labels:
    if len(lab) == n:
        return lab
    cut = lambda a: None if a is None else a[:n]  # noqa: E731
    hands = {s: HandLabels(**{f: cut(getattr(h, f)) for f in HandLabels.__dataclass_fields__})
             for s, h in lab.hands.items()}
    return Labels(lab.index[:n], lab.K[:n], lab.extrinsics[:n], hands,
                  {k: v[:n] for k, v in lab.look.items()})
