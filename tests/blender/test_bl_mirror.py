"""Left/right symmetry in Blender: mirrored rest frames, Paste Pose Flipped, mirror operator."""

import numpy as np
import pytest

import mano_core as mc
from bl_helpers import evaluated_vertices, hand_objects, random_params

TOL = 1e-6  # metres: measured ~1e-7 m
M = np.diag([-1.0, 1.0, 1.0])


@pytest.fixture
def both_hands(clean_scene):
    bpy = clean_scene
    assert bpy.ops.mano.add_hand(side="BOTH") == {"FINISHED"}
    return bpy, hand_objects(bpy, "right"), hand_objects(bpy, "left")


def test_both_hands_are_blender_symmetric(both_hands):
    bpy, (right, rmesh), (left, lmesh) = both_hands
    assert right["mano_side"] == rmesh["mano_side"] == "right"
    assert left["mano_side"] == lmesh["mano_side"] == "left"
    assert rmesh.parent == right and lmesh.parent == left
    for b in right.data.bones:
        other = left.data.bones[bpy.utils.flip_name(b.name)]
        assert other.name.endswith(".L") and b.name.endswith(".R")
        br = np.array(b.matrix_local)[:3, :3]
        bl = np.array(other.matrix_local)[:3, :3]
        assert np.abs(bl - M @ br @ M).max() < 1e-6
        assert np.allclose(np.array(other.head_local), M @ np.array(b.head_local), atol=1e-7)
    # edit-bone rolls negate (Blender's symmetrize convention)
    bpy.context.view_layer.objects.active = right
    bpy.ops.object.mode_set(mode="EDIT")
    r_rolls = {b.name: b.roll for b in right.data.edit_bones}
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.view_layer.objects.active = left
    bpy.ops.object.mode_set(mode="EDIT")
    l_rolls = {b.name: b.roll for b in left.data.edit_bones}
    bpy.ops.object.mode_set(mode="OBJECT")
    for name, roll in r_rolls.items():
        assert abs(l_rolls[bpy.utils.flip_name(name)] + roll) < 1e-5


def _pose_mode_select_all(bpy, arm):
    if bpy.context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for ob in bpy.context.view_layer.objects:
        ob.select_set(False)
    arm.select_set(True)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="POSE")
    bpy.ops.pose.select_all(action="SELECT")


@pytest.mark.parametrize("direction", ["right_to_left", "left_to_right"])
def test_paste_pose_flipped_gives_the_mirrored_mano_pose(both_hands, direction):
    bpy, (right, rmesh), (left, lmesh) = both_hands
    src, dst, dst_mesh = (right, left, lmesh) if direction == "right_to_left" else \
        (left, right, rmesh)
    dst_side = dst["mano_side"]
    rng = np.random.default_rng(11)
    betas, hp, go, tr = random_params(rng)
    for arm in (right, left):
        bpy.context.view_layer.objects.active = arm
        arm.mano.betas = betas
    bpy.ops.mano.set_pose(target=src.name, hand_pose=hp.reshape(15, 3), global_orient=go,
                          transl=tr)
    _pose_mode_select_all(bpy, src)
    assert bpy.ops.pose.copy() == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")
    _pose_mode_select_all(bpy, dst)
    assert bpy.ops.pose.paste(flipped=True) == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")

    b = np.array(dst.mano.betas)
    mirrored = mc.default_model(dst_side).forward(
        b, mc.mirror_pose(hp), mc.mirror_pose(go), tr * [-1, 1, 1]).vertices
    got = evaluated_vertices(bpy, dst_mesh)
    assert np.abs(got - mirrored).max() <= TOL
    # and that is the reflection of the source hand's vertices
    src_mesh = rmesh if dst_mesh is lmesh else lmesh
    assert np.abs(got - evaluated_vertices(bpy, src_mesh) @ M).max() <= TOL


def test_mirror_pose_operator(both_hands):
    bpy, (right, rmesh), (left, lmesh) = both_hands
    rng = np.random.default_rng(12)
    betas, hp, go, tr = random_params(rng)
    bpy.context.view_layer.objects.active = right
    right.mano.betas = betas
    bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3), global_orient=go, transl=tr)
    assert bpy.ops.mano.mirror_pose() == {"FINISHED"}
    b32 = np.array(right.mano.betas)
    assert np.allclose(np.array(left.mano.betas), b32)
    ref = mc.default_model("left").forward(b32, mc.mirror_pose(hp), mc.mirror_pose(go),
                                           tr * [-1, 1, 1]).vertices
    assert np.abs(evaluated_vertices(bpy, lmesh) - ref).max() <= TOL
    assert np.abs(evaluated_vertices(bpy, lmesh) - evaluated_vertices(bpy, rmesh) @ M).max() <= TOL
