"""The add-on's UI code and life cycle in real Blender: the panel's and the preferences'
``draw()``, disabling and re-enabling with hands in the scene, and a saved ``.blend`` opened in
a Blender where the add-on is not even installed."""

from __future__ import annotations

import os
import subprocess
import sys
import types

import numpy as np
import pytest

import mano_core as mc
from bl_helpers import RecordingLayout, evaluated_vertices, hand_objects, random_params

ADDON_PACKAGE = "bl_ext.user_default.mano_hands"
TOL = 1e-6  # metres: measured ~1e-7 m


def _draw(bpy, cls, context, owner=None):
    """Run ``cls.draw`` with a recording layout; check every prop and operator it names."""
    layout = RecordingLayout()
    self = owner if owner is not None else types.SimpleNamespace()
    self.layout = layout
    cls.draw(self, context)
    for _, (data, name), _, _ in layout.calls("prop"):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
    for _, (idname,), _, props in layout.calls("operator"):
        module, op = idname.split(".")
        rna = getattr(getattr(bpy.ops, module), op).get_rna_type()
        for key, value in vars(props).items():
            prop = rna.properties[key]  # KeyError: the panel sets a property the op lacks
            if prop.type == "ENUM":
                assert value in {item.identifier for item in prop.enum_items}, (idname, value)
    return layout


def test_panel_without_and_with_a_hand(clean_scene, addon):
    bpy = clean_scene
    panel = bpy.types.MANO_PT_hands
    empty = _draw(bpy, panel, bpy.context)
    assert [kw["text"] for _, _, kw, _ in empty.calls("label")] == ["Select a MANO hand"]
    adds = [(args[0], props.side) for _, args, _, props in empty.calls("operator")]
    assert adds == [("mano.add_hand", s) for s in ("RIGHT", "LEFT", "BOTH")]

    assert bpy.ops.mano.add_hand(side="LEFT") == {"FINISHED"}
    layout = _draw(bpy, panel, bpy.context)
    labels = [kw["text"] for _, _, kw, _ in layout.calls("label")]
    assert "MANO.L (left)" in labels
    betas = [kw["index"] for _, (data, name), kw, _ in layout.calls("prop") if name == "betas"]
    assert betas == list(range(10))
    exports = [props.preset for _, (idname,), _, props in layout.calls("operator")
               if idname == "mano.export"]
    assert exports == list(addon.presets.PRESETS)
    ops = {args[0] for _, args, _, _ in layout.calls("operator")}
    assert {"mano.set_pose", "mano.reset_pose", "mano.mirror_pose", "mano.randomize_shape",
            "mano.reset_shape", "mano.update_joints"} <= ops


def test_preferences_draw(blender, addon):
    bpy = blender
    prefs = bpy.context.preferences.addons[ADDON_PACKAGE].preferences
    layout = _draw(bpy, type(prefs), bpy.context, owner=prefs)
    assert [name for _, (_, name), _, _ in layout.calls("prop")] == ["model_path",
                                                                     "model_path_left"]


def test_disable_and_enable_with_hands_in_the_scene(clean_scene):
    """Disabled, the hand still deforms (drivers are simple expressions, not add-on code);
    re-enabled, its settings come back and the operators work on it."""
    bpy = clean_scene
    assert bpy.ops.mano.add_hand(side="RIGHT") == {"FINISHED"}
    arm, mesh = hand_objects(bpy, "right")
    betas, hp, go, tr = random_params(np.random.default_rng(41))
    arm.mano.betas = betas
    b32 = np.array(arm.mano.betas)
    bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3), global_orient=go, transl=tr)
    model = mc.default_model("right")
    ref = model.forward(b32, hp, go, tr).vertices
    bpy.ops.preferences.addon_disable(module=ADDON_PACKAGE)
    try:
        assert not hasattr(bpy.types.Object, "mano")
        bpy.context.scene.frame_set(1)
        assert np.abs(evaluated_vertices(bpy, mesh) - ref).max() <= TOL
    finally:
        bpy.ops.preferences.addon_enable(module=ADDON_PACKAGE)
    np.testing.assert_allclose(np.array(arm.mano.betas), b32)  # stored on the object
    hp2 = hp[::-1].copy()
    assert bpy.ops.mano.set_pose(target=arm.name, hand_pose=hp2.reshape(15, 3),
                                 global_orient=go, transl=tr) == {"FINISHED"}
    ref2 = model.forward(b32, hp2, go, tr).vertices
    assert np.abs(evaluated_vertices(bpy, mesh) - ref2).max() <= TOL
    assert np.abs(ref2 - ref).max() > 1e-3


_OPEN_WITHOUT_ADDON = r"""
import os, sys, numpy as np
import bpy
assert not any(m.startswith("bl_ext") and m.endswith("mano_hands") for m in sys.modules)
bpy.context.preferences.filepaths.use_scripts_auto_execute = False
bpy.ops.wm.open_mainfile(filepath=sys.argv[1], load_ui=False, use_scripts=False)
assert not hasattr(bpy.types, "MANO_OT_add_hand")
out = {}
for side in ("R", "L"):
    ob = bpy.data.objects["MANO_mesh." + side]
    dg = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(dg)
    co = np.empty(3 * len(ev.data.vertices), np.float32)
    ev.data.vertices.foreach_get("co", co)
    out[side] = co.reshape(-1, 3)
np.savez(sys.argv[2], **out)
sys.stdout.flush()
os._exit(0)
"""


def test_saved_blend_opens_where_the_addon_is_not_installed(clean_scene, tmp_path):
    bpy = clean_scene
    assert bpy.ops.mano.add_hand(side="BOTH") == {"FINISHED"}
    refs = {}
    rng = np.random.default_rng(43)
    for side in ("right", "left"):
        arm, _ = hand_objects(bpy, side)
        betas, hp, go, tr = random_params(rng)
        bpy.context.view_layer.objects.active = arm
        arm.mano.betas = betas
        b32 = np.array(arm.mano.betas)
        bpy.ops.mano.set_pose(hand_pose=hp.reshape(15, 3), global_orient=go, transl=tr)
        refs[side] = mc.default_model(side).forward(b32, hp, go, tr).vertices
    path = tmp_path / "hands.blend"
    assert bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True) == {"FINISHED"}
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "fresh_user"))
    r = subprocess.run([sys.executable, "-c", _OPEN_WITHOUT_ADDON, str(path),
                        str(tmp_path / "out.npz")], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    with np.load(tmp_path / "out.npz") as got:
        for side, suffix in (("right", "R"), ("left", "L")):
            err = np.abs(got[suffix] - refs[side]).max()
            print(f"{side} hand in a Blender without the add-on: {err:.2e} m")
            assert err <= TOL
