"""Renders agree with the labels (real Blender, the bpy wheel, tiny images): Blender's camera
projects like the labels' K and extrinsics, keypoints land on their hand's mask, the depth
pass matches the keypoints' depth."""

from __future__ import annotations

import numpy as np
import pytest

import mano_core as mc
from mano_core.dataset import labels, sampling

pytestmark = pytest.mark.slow
RES = 160


@pytest.fixture(scope="module")
def scene(bpy_module):
    from mano_core.dataset.render import RenderSession

    cfg = sampling.SamplingConfig(sides=("right", "left"), resolution=RES)
    maker = labels.LabelMaker(cfg, 11, {"right": mc.default_model("right"),
                                        "left": mc.default_model("left")}, vertices=True)
    session = RenderSession(maker.models, RES, samples=4)
    yield maker, session
    session.close()


def _evaluated_world_vertices(bpy, mesh_obj) -> np.ndarray:
    dg = bpy.context.evaluated_depsgraph_get()
    ev = mesh_obj.evaluated_get(dg)
    me = ev.to_mesh()
    try:
        co = np.empty(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
    finally:
        ev.to_mesh_clear()
    mw = np.array(mesh_obj.matrix_world)
    return co.reshape(-1, 3) @ mw[:3, :3].T + mw[:3, 3]


def test_blender_camera_projects_like_the_labels(scene, bpy_module):
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    maker, session = scene
    lab = maker(np.arange(3))
    worst_px, worst_m = 0.0, 0.0
    for row in range(3):
        session.pose(lab, row)
        bpy_module.context.view_layer.update()
        for side, arm in session.arms.items():
            verts = _evaluated_world_vertices(bpy_module, session.addon.hand.mesh_of(arm))
            cam = verts @ lab.extrinsics[row, :3, :3].T + lab.extrinsics[row, :3, 3]
            worst_m = max(worst_m, np.abs(cam - lab.hands[side].vertices[row]).max())
            px = cam @ lab.K[row].T
            px = px[:, :2] / px[:, 2:]
            for i in range(0, len(verts), 7):
                ndc = world_to_camera_view(session.scene, session.camera, Vector(verts[i]))
                blender_px = np.array([ndc.x * RES, (1.0 - ndc.y) * RES])
                worst_px = max(worst_px, np.abs(blender_px - px[i]).max())
    assert worst_px <= 0.5 * 1e-2, worst_px  # measured ~1e-5 px; the bound is 0.5 px
    assert worst_m < 2e-5, worst_m  # Blender's mesh = the labels' forward


def test_keypoints_land_on_their_hand_and_on_the_depth(scene):
    maker, session = scene
    lab = maker(np.arange(4))
    on_mask, tips_dz, joints_dz = [], [], []
    for row in range(4):
        r = session.render(lab, row)
        depth, mask = r["depth"], r["mask"]
        assert set(np.unique(mask)) <= {0, 1, 2}
        assert ((depth > 0) == (mask > 0)).mean() > 0.99
        for side in ("right", "left"):
            h = lab.hands[side]
            vis = labels.visibility(lab, row, side, depth, mask, maker.tolerances[side])
            px = np.floor(h.keypoints_2d[row]).astype(int)
            inside = h.in_frame[row]
            own = np.zeros(21, bool)
            own[inside] = mask[px[inside, 1], px[inside, 0]] == (1 if side == "right" else 2)
            on_mask.append(own[1:16][inside[1:16]])  # joints sit inside the mesh
            z = h.keypoints_3d[row, :, 2]
            dz = np.where(vis, depth[np.clip(px[:, 1], 0, RES - 1),
                                     np.clip(px[:, 0], 0, RES - 1)] - z, np.nan)
            for k in np.flatnonzero(vis[16:]) + 16:  # a tip may sit on the silhouette: the
                c, r_ = px[k]                          # nearest depth of its 3x3 pixels
                win = depth[max(r_ - 1, 0):r_ + 2, max(c - 1, 0):c + 2]
                tips_dz.append(np.abs(win[win > 0] - z[k]).min())
            joints_dz.append(dz[1:16])
    on_mask = np.concatenate(on_mask)
    assert on_mask.mean() > 0.9, on_mask.mean()  # the rest: hidden behind the other hand
    tips, joints = np.array(tips_dz), np.concatenate(joints_dz)
    joints = joints[~np.isnan(joints)]
    assert len(tips) >= 8 and len(joints) >= 40
    # tips on the skin: a tip vertex sits on its finger's silhouette in most views, so the
    # nearest depth of its 3x3 pixels (1.6 mm each here) is off by the fingertip's curvature
    assert tips.max() < 0.005 and np.median(tips) < 0.002, np.round(tips * 1e3, 1)
    # a visible joint lies under the skin seen at its pixel (a few pixels graze a silhouette)
    assert (joints < 0.002).mean() > 0.9, np.round(joints * 1e3, 1)
    assert -0.015 < np.median(joints) < -0.003


def test_the_wheel_renders_rgb_with_distinct_skin_and_background(scene):
    maker, session = scene
    lab = maker(np.arange(2))
    from mano_core.dataset import shards

    r = session.render(lab, 0)
    img = shards.decode_png(r["image_png"]).astype(float)
    assert img.shape == (RES, RES, 3)
    hand, bg = img[r["mask"] > 0].mean(0), img[r["mask"] == 0].mean(0)
    assert np.abs(hand - bg).max() > 10
