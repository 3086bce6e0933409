"""Sampling and labels (numpy only): determinism per (seed, index), geometry of the labels
checked against independent float64 computations."""

from __future__ import annotations

import numpy as np
import pytest

import mano_core as mc
from mano_core.dataset import labels, sampling
from mano_core.quaternion import axis_angle_to_quat, quat_to_matrix

BOTH = {"right": mc.default_model("right"), "left": mc.default_model("left")}


def maker(seed=3, sides=("right", "left"), **kw):
    cfg = sampling.SamplingConfig(sides=sides, resolution=kw.pop("resolution", 128), **kw)
    return labels.LabelMaker(cfg, seed, {s: BOTH[s] for s in sides}, vertices=True)


def flat(lab):
    out = {"index": lab.index, "K": lab.K, "E": lab.extrinsics}
    for s, h in lab.hands.items():
        out.update({f"{s}.{f}": getattr(h, f) for f in labels.HandLabels.__dataclass_fields__})
    return out


def test_same_seed_same_labels_and_alone_equals_batched():
    m = maker()
    a, b = flat(m(np.arange(1100))), flat(maker()(np.arange(1100)))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    for i in (0, 63, 64, 1023, 1024, 1099):  # block and group boundaries
        alone = flat(m([i]))
        for k in a:
            assert np.array_equal(alone[k][0], a[k][i]), (i, k)
    other = flat(maker(seed=4)(np.arange(8)))
    assert not np.array_equal(other["right.betas"], a["right.betas"][:8])


def test_one_hand_draws_the_same_right_hand_as_two_hands():
    """A hand's numbers sit at fixed places: adding the left hand leaves the right's shape."""
    one, two = maker(sides=("right",))(np.arange(16)), maker()(np.arange(16))
    assert np.array_equal(one.hands["right"].betas, two.hands["right"].betas)
    assert np.array_equal(one.hands["right"].hand_pose, two.hands["right"].hand_pose)


def _pinhole(points, K):
    out = np.empty(points.shape[:-1] + (2,))
    for idx in np.ndindex(points.shape[:-1]):
        x, y, z = points[idx]
        k = K[idx[0]]
        out[idx] = (k[0, 0] * x / z + k[0, 2], k[1, 1] * y / z + k[1, 2])
    return out


def test_world_params_reproduce_the_camera_keypoints():
    """forward(world params) in float64, moved by the extrinsics, gives keypoints_3d; their
    pinhole projection gives keypoints_2d; the box holds every projected vertex."""
    lab = maker()(np.arange(12))
    for side, h in lab.hands.items():
        model = labels.keypoint_model(BOTH[side])
        out = model.forward(h.betas, h.hand_pose, h.global_orient, h.transl)
        R, t = lab.extrinsics[:, :3, :3], lab.extrinsics[:, :3, 3]
        kp = np.einsum("bij,bnj->bni", R, out.keypoints) + t[:, None]
        assert np.abs(kp - h.keypoints_3d).max() < 2e-6  # float32 forward in the labels
        verts = np.einsum("bij,bnj->bni", R, out.vertices) + t[:, None]
        assert np.abs(verts - h.vertices).max() < 2e-6
        px = _pinhole(h.keypoints_3d, lab.K)
        assert np.abs(px - h.keypoints_2d).max() < 1e-9
        vpx = _pinhole(verts[:3], lab.K[:3])
        assert (vpx.min(1) >= h.box[:3, :2] - 1e-3).all()
        assert (vpx.max(1) <= h.box[:3, 2:] + 1e-3).all()


def test_camera_is_a_rigid_opencv_camera_with_the_hands_in_frame():
    m = maker(resolution=256)
    lab = m(np.arange(300))
    R = lab.extrinsics[:, :3, :3]
    assert np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max() < 1e-12
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.array_equal(lab.K[:, 0, 2], np.full(300, 128.0))
    cam_dist = np.linalg.norm(np.linalg.inv(lab.extrinsics)[:, :3, 3], axis=1)
    lo, hi = m.cfg.distance
    assert (cam_dist > lo * 0.95).all() and (cam_dist < hi * 1.2).all()
    for h in lab.hands.values():
        assert (h.keypoints_3d[..., 2] > 0).all()
        assert h.in_frame.mean() > 0.97
        assert ((h.box[:, 2] - h.box[:, 0]) > 10).all()


def test_uniform_orientation_and_cone_toward_the_camera():
    lab = maker(sides=("right",))(np.arange(2000))
    rot = quat_to_matrix(axis_angle_to_quat(lab.hands["right"].global_orient))
    assert np.abs(rot.mean(0)).max() < 0.06  # uniform on SO(3): E[R] = 0
    m = maker(sides=("right",), orientation="cone", cone_deg=30.0)
    lab = m(np.arange(500))
    h = lab.hands["right"]
    rot = quat_to_matrix(axis_angle_to_quat(h.global_orient))
    palm = rot @ sampling.PALM_NORMAL
    cam = np.linalg.inv(lab.extrinsics)[:, :3, 3]
    centre = h.keypoints_3d.mean(1)  # camera frame; toward the camera is -centre
    to_cam_world = np.einsum("bji,bj->bi", lab.extrinsics[:, :3, :3], -centre)
    to_cam_world /= np.linalg.norm(to_cam_world, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip((palm * to_cam_world).sum(1), -1, 1)))
    assert np.percentile(angle, 90) < 45 and angle.mean() < 30
    assert cam.shape == (500, 3)


def test_poses_file_rows_are_used_and_mirrored_for_the_left_hand():
    poses = np.random.default_rng(0).normal(scale=0.2, size=(7, 45))
    cfg = sampling.SamplingConfig(sides=("right", "left"))
    m = labels.LabelMaker(cfg, 1, BOTH, poses={"right": poses, "left": mc.mirror_pose(poses)})
    lab = m(np.arange(40))
    right = lab.hands["right"].hand_pose
    rows = [np.flatnonzero((poses == r).all(1)) for r in right]
    assert all(len(r) == 1 for r in rows)
    assert len({int(r[0]) for r in rows}) > 3
    left = lab.hands["left"].hand_pose
    assert all(((mc.mirror_pose(poses) == r).all(1)).any() for r in left)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="side"):
        sampling.SamplingConfig(sides=("middle",))
    with pytest.raises(ValueError, match="resolution"):
        sampling.SamplingConfig(resolution=2)
    with pytest.raises(ValueError, match="seed"):
        sampling.random_blocks(-1, np.arange(3))
    no_tips = BOTH["right"].replace(tip_vertex_ids=None)
    with pytest.raises(ValueError, match="fingertip"):
        labels.LabelMaker(sampling.SamplingConfig(), 0, {"right": no_tips})
