"""Names, shape keys, drivers and mesh layout of a built hand."""

import numpy as np
import pytest

import mano_core as mc
from mano_core import naming
from bl_helpers import evaluated_vertices, hand_objects, random_params


@pytest.mark.parametrize("side", ["right", "left"])
def test_names_keys_and_layout(clean_scene, side):
    bpy = clean_scene
    bpy.ops.mano.add_hand(side=side.upper())
    arm, mesh_obj = hand_objects(bpy, side)
    model = mc.default_model(side)
    names = [naming.bone_name(k, side) for k in range(16)]
    assert [b.name for b in arm.data.bones] == names
    assert [g.name for g in mesh_obj.vertex_groups] == names
    assert all(pb.rotation_mode == "QUATERNION" for pb in arm.pose.bones)
    assert arm.data.bones[names[1]].parent.name == names[0]
    assert np.allclose(np.array(mesh_obj.matrix_parent_inverse), np.eye(4))
    assert np.allclose(np.array(mesh_obj.matrix_local), np.eye(4))
    keys = mesh_obj.data.shape_keys.key_blocks
    expected = ["Basis"] + [naming.beta_key(n) for n in range(10)] + list(naming.corrective_keys())
    assert [k.name for k in keys] == expected
    assert max(abs(k.value) for k in keys[1:]) < 1e-6  # drivers at rest give ~0
    assert all(k.slider_min <= -5 and k.slider_max >= 5 for k in keys[1:11])
    assert all(k.slider_min == -2 and k.slider_max == 2 for k in keys[11:])
    me = mesh_obj.data
    assert len(me.vertices) == model.num_verts and len(me.polygons) == len(model.faces)
    assert len(me.edges) > 0 and not me.validate()  # a valid mesh: validate() changed nothing
    co = np.empty(3 * len(me.vertices), np.float32)
    me.vertices.foreach_get("co", co)
    assert np.abs(co.reshape(-1, 3) - model.v_template).max() < 1e-6
    loops = np.empty(3 * len(me.polygons), np.int32)
    me.polygons.foreach_get("vertices", loops)
    assert np.array_equal(loops.reshape(-1, 3), model.faces)
    smooth = np.empty(len(me.polygons), bool)
    me.polygons.foreach_get("use_smooth", smooth)
    assert smooth.all()
    mod = mesh_obj.modifiers["Armature"]
    assert mod.object == arm and not mod.use_deform_preserve_volume
    # weights are the model's
    w = np.zeros((model.num_verts, 16))
    for v in me.vertices:
        for g in v.groups:
            w[v.index, g.group] = g.weight
    assert np.abs(w - model.weights).max() < 1e-6


def test_drivers_are_simple_expressions_and_run_without_python(clean_scene):
    bpy = clean_scene
    prefs = bpy.context.preferences.filepaths
    old = prefs.use_scripts_auto_execute
    prefs.use_scripts_auto_execute = False
    try:
        bpy.ops.mano.add_hand(side="RIGHT")
        arm, mesh_obj = hand_objects(bpy, "right")
        drivers = mesh_obj.data.shape_keys.animation_data.drivers
        assert len(drivers) == 135
        for fc in drivers:
            d = fc.driver
            assert d.is_simple_expression, d.expression
            assert d.is_valid and "**" not in d.expression
            assert len(fc.keyframe_points) == 0 and len(fc.modifiers) == 0
            for var in d.variables:
                t = var.targets[0]
                assert var.type == "TRANSFORMS" and t.transform_space == "LOCAL_SPACE"
                assert t.rotation_mode == "QUATERNION" and t.id == arm
        betas, hp, go, tr = random_params(np.random.default_rng(21), pose_scale=0.8)
        bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3), global_orient=go, transl=tr)
        ref = mc.default_model("right").forward(None, hp, go, tr).vertices
        assert np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max() <= 1e-6
        # drivers produce values outside [0, 1] (no clamping F-curve)
        vals = np.array([k.value for k in mesh_obj.data.shape_keys.key_blocks[11:]])
        assert vals.min() < -0.1 and np.abs(vals).max() <= 2.0
    finally:
        prefs.use_scripts_auto_execute = old


def test_randomize_and_reset_shape(clean_scene):
    bpy = clean_scene
    bpy.ops.mano.add_hand(side="RIGHT")
    arm, mesh_obj = hand_objects(bpy, "right")
    assert bpy.ops.mano.randomize_shape(seed=3) == {"FINISHED"}
    b = np.array([mesh_obj.data.shape_keys.key_blocks[naming.beta_key(n)].value
                  for n in range(10)])
    assert np.abs(b).max() > 0.1
    heads = np.array([bone.head_local for bone in arm.data.bones])
    assert np.abs(heads - mc.default_model("right").rest_joints(b)).max() < 1e-6
    assert bpy.ops.mano.reset_shape() == {"FINISHED"}
    heads = np.array([bone.head_local for bone in arm.data.bones])
    assert np.abs(heads - mc.default_model("right").rest_joints()).max() < 1e-6


def test_blender_bone_frames_equal_rig_math(clean_scene):
    """mano_core.rig reproduces Blender's bone frame from head, tail and roll."""
    from mano_core import rig

    bpy = clean_scene
    for side in ("right", "left"):
        bpy.ops.mano.add_hand(side=side.upper())
        arm, _ = hand_objects(bpy, side)
        m = mc.default_model(side)
        tips = None if m.tip_vertex_ids is None else m.v_template[m.tip_vertex_ids]
        f = rig.bone_frames(m.rest_joints(), m.parents, side, tips)
        got = np.array([np.array(b.matrix_local)[:3, :3] for b in arm.data.bones])
        assert np.abs(got - f.rest).max() < 1e-6
        assert np.abs(np.array([b.tail_local for b in arm.data.bones]) - f.tails).max() < 1e-6


def test_hand_at_cursor_and_preferences_model(clean_scene, addon, tmp_path):
    from blender_synth import make_model

    bpy = clean_scene
    model = make_model(9)
    path = tmp_path / "prefs_model.npz"
    mc.save(model, path)
    prefs = bpy.context.preferences.addons[addon.__name__].preferences
    prefs.model_path = str(path)
    try:
        bpy.context.scene.cursor.location = (0.5, -0.2, 1.0)
        assert bpy.ops.mano.add_hand(side="LEFT") == {"FINISHED"}
    finally:
        prefs.model_path = ""
        bpy.context.scene.cursor.location = (0.0, 0.0, 0.0)
    arm, mesh_obj = hand_objects(bpy, "left")
    assert np.allclose(arm.location, (0.5, -0.2, 1.0))
    left = mc.mirror(model)
    assert len(mesh_obj.data.vertices) == left.num_verts
    hp = np.random.default_rng(2).normal(size=45) * 0.5
    bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3))
    ref = left.forward(None, hp).vertices
    local = evaluated_vertices(bpy, mesh_obj)
    assert np.abs(local - ref).max() <= 1e-6
    world = local @ np.array(mesh_obj.matrix_world)[:3, :3].T + np.array(mesh_obj.matrix_world)[:3, 3]
    assert np.abs(world - (ref + [0.5, -0.2, 1.0])).max() <= 1e-6


def test_panel_is_in_the_sidebar(blender):
    p = blender.types.MANO_PT_hands
    assert (p.bl_space_type, p.bl_region_type, p.bl_category) == ("VIEW_3D", "UI", "MANO")


def test_update_joints_on_a_hidden_hand_in_pose_mode(clean_scene):
    bpy = clean_scene
    bpy.ops.mano.add_hand(side="RIGHT")
    arm, mesh_obj = hand_objects(bpy, "right")
    bpy.ops.object.mode_set(mode="POSE")
    arm.mano.betas = [1.0, -1.0] + [0.0] * 8
    assert bpy.context.mode == "POSE"
    bpy.ops.object.mode_set(mode="OBJECT")
    arm.hide_set(True)
    mesh_obj.data.shape_keys.key_blocks["beta_02"].value = 2.0
    assert bpy.ops.mano.update_joints(target=arm.name) == {"FINISHED"}
    assert arm.hide_get()
    heads = np.array([b.head_local for b in arm.data.bones])
    b = np.array([1.0, -1.0, 2.0] + [0.0] * 7)
    assert np.abs(heads - mc.default_model("right").rest_joints(b)).max() < 1e-6


def test_saved_file_reopened_without_python_autorun(clean_scene, tmp_path):
    """A .blend with the hand, opened with Auto Run Python Scripts off, still deforms exactly."""
    bpy = clean_scene
    bpy.ops.mano.add_hand(side="BOTH")
    path = tmp_path / "hands.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    prefs = bpy.context.preferences.filepaths
    old = prefs.use_scripts_auto_execute
    prefs.use_scripts_auto_execute = False
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False, use_scripts=False)
        key = hand_objects(bpy, "right")[1].data.shape_keys
        assert all(fc.driver.is_simple_expression for fc in key.animation_data.drivers)
        for side in ("right", "left"):
            arm, mesh_obj = hand_objects(bpy, side)
            betas, hp, go, tr = random_params(np.random.default_rng(31))
            bpy.context.view_layer.objects.active = arm
            arm.mano.betas = betas
            b32 = np.array(arm.mano.betas)
            if side == "left":
                hp, go, tr = mc.mirror_pose(hp), mc.mirror_pose(go), tr * [-1, 1, 1]
            bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3), global_orient=go, transl=tr)
            ref = mc.default_model(side).forward(b32, hp, go, tr).vertices
            assert np.abs(evaluated_vertices(bpy, mesh_obj) - ref).max() <= 1e-6
    finally:
        prefs.use_scripts_auto_execute = old
