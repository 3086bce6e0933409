"""The Blender rig reproduces mano_core's forward model: shape keys + bones + drivers."""

import numpy as np
import pytest

import mano_core as mc
from bl_helpers import evaluated_vertices, hand_objects, random_params, set_pose_independently

TOL = 1e-6  # metres: measured ~1e-7 m


@pytest.fixture(scope="module")
def models():
    return {side: mc.default_model(side) for side in ("right", "left")}


def _set_betas_by_keys(bpy, mesh_obj, betas):
    blocks = mesh_obj.data.shape_keys.key_blocks
    for n, b in enumerate(betas):
        blocks[f"beta_{n:02d}"].value = b
    assert bpy.ops.mano.update_joints() == {"FINISHED"}


@pytest.mark.parametrize("side", ["right", "left"])
def test_evaluated_mesh_equals_forward(clean_scene, models, side):
    bpy = clean_scene
    assert bpy.ops.mano.add_hand(side=side.upper()) == {"FINISHED"}
    arm, mesh_obj = hand_objects(bpy, side)
    model = models[side]
    rng = np.random.default_rng(1 if side == "right" else 2)
    errors = []
    for trial in range(3):
        betas, hp, go, tr = random_params(rng)
        if side == "left":  # the same motion, mirrored
            hp, go, tr = mc.mirror_pose(hp), mc.mirror_pose(go), tr * [-1, 1, 1]
        _set_betas_by_keys(bpy, mesh_obj, betas)
        assert bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3), global_orient=go,
                                     transl=tr) == {"FINISHED"}
        ref = model.forward(betas, hp, go, tr).vertices
        got = evaluated_vertices(bpy, mesh_obj)
        errors.append(np.abs(got - ref).max())
        assert np.abs(got - model.v_template).max() > 1e-2  # it really moved
        # the same pose written from an independent conversion (scipy)
        set_pose_independently(arm, side, hp, go, tr)
        got2 = evaluated_vertices(bpy, mesh_obj)
        errors.append(np.abs(got2 - ref).max())
    print(f"{side}: max |blender - forward| = {max(errors):.3g} m")
    assert max(errors) <= TOL


def test_correctives_matter_and_toggle(clean_scene, models):
    bpy = clean_scene
    bpy.ops.mano.add_hand(side="RIGHT")
    arm, mesh_obj = hand_objects(bpy, "right")
    model = models["right"]
    rng = np.random.default_rng(3)
    betas, hp, go, tr = random_params(rng, pose_scale=0.7)
    _set_betas_by_keys(bpy, mesh_obj, betas)
    bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3), global_orient=go, transl=tr)
    full = model.forward(betas, hp, go, tr).vertices
    flat = model.replace(posedirs=np.zeros_like(model.posedirs)).forward(betas, hp, go, tr).vertices
    assert np.abs(full - flat).max() > 1e-4  # correctives are visible at this pose

    assert bpy.ops.mano.toggle_correctives() == {"FINISHED"}  # off
    assert not arm.mano.use_correctives
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - flat).max() <= TOL
    assert bpy.ops.mano.toggle_correctives(action="ENABLE") == {"FINISHED"}
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - full).max() <= TOL
    arm.mano.use_correctives = False  # the panel's checkbox
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - flat).max() <= TOL


def test_live_beta_sliders_move_joints(clean_scene, models):
    bpy = clean_scene
    bpy.ops.mano.add_hand(side="LEFT")
    arm, mesh_obj = hand_objects(bpy, "left")
    model = models["left"]
    betas = np.random.default_rng(4).normal(size=10) * 2
    arm.mano.betas = betas  # the panel's sliders: update callback sets keys and joints
    b32 = np.array(arm.mano.betas)
    keys = mesh_obj.data.shape_keys.key_blocks
    assert np.allclose([keys[f"beta_{n:02d}"].value for n in range(10)], b32)
    heads = np.array([b.head_local for b in arm.data.bones])
    assert np.abs(heads - model.rest_joints(b32)).max() < 1e-6
    hp = np.random.default_rng(5).normal(size=45) * 0.4
    bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3))
    ref = model.forward(b32, hp).vertices
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max() <= TOL


def test_pca_pose(clean_scene, models):
    bpy = clean_scene
    bpy.ops.mano.add_hand(side="RIGHT")
    _, mesh_obj = hand_objects(bpy, "right")
    model = models["right"]
    c = np.random.default_rng(6).normal(size=6)
    assert bpy.ops.mano.set_pose(pca=" ".join(f"{float(x)!r}" for x in c)) == {"FINISHED"}
    ref = model.forward(None, model.pose_from_pca(c)).vertices
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max() <= TOL


def test_48_values_and_get_pose_roundtrip(clean_scene, addon, models):
    bpy = clean_scene
    bpy.ops.mano.add_hand(side="RIGHT")
    arm, mesh_obj = hand_objects(bpy, "right")
    rng = np.random.default_rng(7)
    full = rng.normal(size=48) * 0.5
    assert bpy.ops.mano.set_pose(values=",".join(f"{float(x)!r}" for x in full),
                                 transl=(0.01, 0.02, 0.03)) == {"FINISHED"}
    hp, go, tr = addon.hand.get_pose(arm)
    assert np.allclose(mc.lbs.rodrigues(hp.reshape(15, 3)),
                       mc.lbs.rodrigues(full[3:].reshape(15, 3)), atol=1e-6)
    assert np.allclose(mc.lbs.rodrigues(go), mc.lbs.rodrigues(full[:3]), atol=1e-6)
    assert np.allclose(tr, (0.01, 0.02, 0.03), atol=1e-7)
    ref = models["right"].forward(None, full[3:], full[:3], tr).vertices
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max() <= TOL
    assert bpy.ops.mano.reset_pose() == {"FINISHED"}
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - models["right"].v_template).max() <= TOL


def test_correctives_follow_any_rotation_mode(clean_scene, models):
    """Drivers read the bone's local rotation matrix, so Euler-posed bones stay exact too."""
    from scipy.spatial.transform import Rotation

    bpy = clean_scene
    bpy.ops.mano.add_hand(side="RIGHT")
    arm, mesh_obj = hand_objects(bpy, "right")
    rng = np.random.default_rng(8)
    aa = np.zeros((16, 3))
    for k, pb in enumerate(arm.pose.bones):
        pb.rotation_mode = "XYZ"
        angles = rng.normal(size=3) * 0.4
        pb.rotation_euler = angles
        b = np.array(arm.data.bones[pb.name].matrix_local)[:3, :3]
        q = Rotation.from_euler("xyz", angles).as_matrix()  # Blender's XYZ: X first
        aa[k] = Rotation.from_matrix(b @ q @ b.T).as_rotvec()
    ref = models["right"].forward(None, aa[1:].ravel(), aa[0]).vertices
    assert np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max() <= TOL
