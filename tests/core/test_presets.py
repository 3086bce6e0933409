"""The add-on's export presets are plain data: importable and checkable without Blender."""

import subprocess
import sys

import pytest

from blender_addon import presets


def test_presets_import_without_blender():
    code = ("import sys, blender_addon.presets, blender_addon.errors; "
            "assert not {'bpy', 'mathutils', 'bmesh'} & set(sys.modules), sorted(sys.modules)")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=presets.__file__.rsplit("/", 2)[0])


def test_presets_and_their_documented_conventions():
    assert list(presets.PRESETS) == ["GLTF_WEB", "FBX_UNITY", "FBX_UNREAL"]
    for p in presets.PRESETS.values():
        kw = p.kwargs()
        assert kw["use_selection"] is True
        assert p.bake_shape == (not p.is_gltf)  # FBX readers may ignore stored key weights
        if p.is_gltf:
            assert kw["export_yup"] and kw["export_armature_object_remove"]
            assert not kw["export_leaf_bone"] and kw["export_influence_nb"] == 4
            # nodes and default morph weights come from the frame the export stands on
            assert kw["export_current_frame"] and kw["export_frame_range"]
        else:
            assert kw["add_leaf_bones"] is False and kw["bake_anim"] is True
            assert kw["axis_forward"] == "-Z" and kw["axis_up"] == "Y"
        for word in ("+Y up", "root"):
            assert word.lower() in p.description.lower(), (p.id, word)
    assert presets.FBX_UNREAL.kwargs()["apply_scale_options"] == "FBX_SCALE_NONE"
    assert presets.FBX_UNITY.kwargs()["apply_scale_options"] == "FBX_SCALE_ALL"
    assert presets.FBX_UNITY.kwargs(bake_anim=False)["bake_anim"] is False
    with pytest.raises(ValueError, match="unknown GLTF_WEB exporter options"):
        presets.GLTF_WEB.kwargs(no_such_option=1)
