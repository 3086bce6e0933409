"""``bpy.ops.mano.export`` and ``export_hand``: presets, errors, atomic writes, restored state."""

from __future__ import annotations

import numpy as np
import pytest

import mano_core as mc
from export_support import TOL, build_hand
from gltf_eval import GltfAsset, gltf_to_blender

pytestmark = pytest.mark.blender


def test_operator_writes_each_preset_for_the_active_hand(clean_scene, addon, tmp_path, motion):
    bpy = clean_scene
    arm = build_hand(bpy, addon, "right", betas=motion.betas, motion=motion)
    mesh = addon.hand.mesh_of(arm)
    for preset in addon.presets.PRESETS.values():
        path = tmp_path / f"hand_{preset.id}{preset.extension}"
        bpy.context.view_layer.objects.active = mesh  # the mesh selects its hand too
        assert bpy.ops.mano.export(preset=preset.id, filepath=str(path)) == {"FINISHED"}
        assert path.stat().st_size > 100_000
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"hand_{p.id}{p.extension}" for p in addon.presets.PRESETS.values())


def test_operator_errors_are_reported(clean_scene, addon, tmp_path):
    bpy = clean_scene
    with pytest.raises(RuntimeError, match="context is incorrect"):  # poll: no hand
        bpy.ops.mano.export(preset="GLTF_WEB", filepath=str(tmp_path / "x.glb"))
    build_hand(bpy, addon, "left")
    with pytest.raises(RuntimeError, match=r"writes \.glb files"):
        bpy.ops.mano.export(preset="GLTF_WEB", filepath=str(tmp_path / "x.fbx"))
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.mano.export(preset="FBX_UNITY", filepath=str(tmp_path / "no" / "x.fbx"))
    assert list(tmp_path.iterdir()) == []


def test_failed_export_keeps_the_existing_file(clean_scene, addon, tmp_path):
    bpy = clean_scene
    arm = build_hand(bpy, addon, "right")
    target = tmp_path / "hand.glb"
    target.write_bytes(b"previous export")
    ex, pr = addon.export, addon.presets
    broken = pr.ExportPreset("BROKEN", "broken", ".glb", "exporter rejects its options",
                             pr.GltfOptions(export_format="NOT_A_FORMAT"))
    with pytest.raises(addon.errors.ExportError, match="hand.glb"):
        ex.export_hand(arm, target, broken)
    assert target.read_bytes() == b"previous export"
    assert [p.name for p in tmp_path.iterdir()] == ["hand.glb"]  # no temporary left behind
    ex.export_hand(arm, target, "GLTF_WEB")  # a good export replaces it
    assert target.read_bytes()[:4] == b"glTF"


def test_export_restores_state_and_ignores_the_correctives_toggle(clean_scene, addon, tmp_path,
                                                                   motion):
    """Muted correctives are exported anyway; selection, active object, frames and mutes
    are as before afterwards."""
    bpy = clean_scene
    right = build_hand(bpy, addon, "right", betas=motion.betas, motion=motion)
    left = build_hand(bpy, addon, "left")
    addon.hand.set_correctives(right, False)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 3, 40
    scene.frame_set(5)
    for ob in bpy.context.view_layer.objects:
        ob.select_set(ob is left)
    bpy.context.view_layer.objects.active = left
    bpy.ops.object.mode_set(mode="POSE")  # exporting while posing the other hand
    addon.hand.mesh_of(right).hide_set(True)
    path = addon.export.export_hand(right, tmp_path / "right.glb", "GLTF_WEB")
    assert bpy.context.mode == "POSE"
    bpy.ops.object.mode_set(mode="OBJECT")
    assert addon.hand.mesh_of(right).hide_get()
    assert (scene.frame_start, scene.frame_end, scene.frame_current) == (3, 40, 5)
    assert [ob.name for ob in bpy.context.view_layer.objects if ob.select_get()] == [left.name]
    assert bpy.context.view_layer.objects.active is left
    assert not addon.hand.correctives_enabled(right)
    a = GltfAsset(path)
    assert len(a.target_names()) == 145
    ref = motion.reference(mc.default_model("right"))
    fps = scene.render.fps
    err = max(np.abs(gltf_to_blender(a.evaluate(k / fps)) - ref[k]).max()
              for k in range(motion.frames))
    assert err <= TOL


def test_static_fbx_has_no_animation(clean_scene, addon, tmp_path):
    from fbx_readback import fbx_summary

    bpy = clean_scene
    arm = build_hand(bpy, addon, "right")
    path = addon.export.export_hand(arm, tmp_path / "rest.fbx", "FBX_UNITY")
    s = fbx_summary(path)
    assert ("AnimationStack", "") not in s["objects"]
    assert len(s["limb_names"]) == 16 and len(s["shape_names"]) == 145


def test_every_preset_is_accepted_by_this_blenders_exporters(addon):
    """The presets' option names exist in the running Blender's exporters (4.2 .. 5.x)."""
    import bpy

    for p in addon.presets.PRESETS.values():
        op = bpy.ops.export_scene.gltf if p.is_gltf else bpy.ops.export_scene.fbx
        known = set(op.get_rna_type().properties.keys())
        assert set(p.kwargs()) <= known, (p.id, sorted(set(p.kwargs()) - known))


def test_placed_hand_exports_in_its_model_frame(clean_scene, addon, tmp_path, motion):
    """A hand moved in the scene (armature object transform) exports in MANO coordinates,
    and stays where it was placed."""
    from fbx_readback import import_fbx

    bpy = clean_scene
    arm = build_hand(bpy, addon, "left", betas=motion.betas, motion=motion)
    arm.location, arm.rotation_euler = (0.3, -0.2, 0.5), (0.4, -0.3, 1.1)
    bpy.context.view_layer.update()
    world = np.array(arm.matrix_world)
    assert not np.allclose(world, np.eye(4))
    glb = addon.export.export_hand(arm, tmp_path / "placed.glb", "GLTF_WEB")
    fbx = addon.export.export_hand(arm, tmp_path / "placed.fbx", "FBX_UNREAL")
    np.testing.assert_allclose(np.array(arm.matrix_world), world, atol=1e-12)
    ref = motion.reference(mc.default_model("left"))
    a = GltfAsset(glb)
    fps = bpy.context.scene.render.fps
    err_gltf = max(np.abs(gltf_to_blender(a.evaluate(k / fps)) - ref[k]).max()
                   for k in range(motion.frames))
    h = import_fbx(fbx, anim_offset=0.0)
    err_fbx = np.abs(h.play(range(motion.frames)) - ref).max()
    print(f"placed hand: glTF {err_gltf:.2e} m, FBX {err_fbx:.2e} m")
    assert err_gltf <= TOL and err_fbx <= TOL


def test_keyframe_motion_checks_its_input(clean_scene, addon):
    bpy = clean_scene
    arm = build_hand(bpy, addon, "right")
    km = addon.keyframes.keyframe_motion
    with pytest.raises(ValueError, match=r"\(T, 45\)"):
        km(arm, np.zeros((3, 44)), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        km(arm, np.full((2, 45), np.nan), np.zeros((2, 3)), np.zeros((2, 3)))
    assert arm.animation_data is None or arm.animation_data.action is None
    action = km(arm, np.zeros((4, 45)), np.zeros((4, 3)), np.zeros((4, 3)), frame_start=10)
    assert tuple(action.frame_range) == (10.0, 13.0)
    assert (bpy.context.scene.frame_start, bpy.context.scene.frame_end) == (10, 13)
