"""Exported files read by three.js (0.187, GLTFLoader / FBXLoader under node), a web client
nobody here wrote: skinned and morphed vertices at rest and at every frame, for both hands and
every preset, compared with ``mano_core`` forward; node names as three.js keeps them."""

from __future__ import annotations

import numpy as np
import pytest

import mano_core as mc
from environments import require
from export_support import SIDES, build_hand
from mano_core import naming
from threejs_client import load_in_threejs, three_installed

pytestmark = pytest.mark.blender


@pytest.fixture(autouse=True)
def _three():
    require(three_installed(), "three.js is not installed in .node (make node installs it)")

#: File units -> metres: FBX_UNREAL writes centimetres (its root Null scales by 100).
UNIT = {"GLTF_WEB": 1.0, "FBX_UNITY": 1.0, "FBX_UNREAL": 0.01}
#: three.js reproduces the files' frames to about 2e-7 m (float32 skinning); bound 1e-6 m.
TOL = 1e-6
PRESETS = ("GLTF_WEB", "FBX_UNITY", "FBX_UNREAL")


@pytest.mark.parametrize("side", SIDES)
@pytest.mark.parametrize("preset", PRESETS)
def test_every_frame_and_the_rest_pose(exported, side, preset):
    """Clip time k / fps is frame k (the first at t = 0), and with no clip applied the node
    transforms and default weights give the shaped hand at rest, not frame 1's pose."""
    m = exported.motion
    model = mc.default_model(side)
    view = load_in_threejs(exported.paths[(side, preset)], np.arange(m.frames) / exported.fps,
                           faces=model.faces, unit=UNIT[preset])
    assert len(view.clips) == 1
    assert view.clips[0]["duration"] == pytest.approx((m.frames - 1) / exported.fps, abs=1e-6)
    errs = np.abs(view.frames - m.reference(model)).max(axis=(1, 2))
    rest_err = np.abs(view.rest - model.shaped_vertices(m.betas)).max()
    print(f"three.js {preset} {side}: frames {errs.max():.2e} m, rest {rest_err:.2e} m")
    assert errs.max() <= TOL
    assert rest_err <= TOL


@pytest.mark.parametrize("preset", PRESETS)
def test_static_shaped_hand(clean_scene, addon, tmp_path, preset, motion):
    """A static hand with betas shows its shape in three.js: glTF through its default morph
    weights, FBX through the baked rest mesh (FBXLoader ignores stored shape-key weights)."""
    bpy = clean_scene
    arm = build_hand(bpy, addon, "right", betas=motion.betas)
    p = addon.presets.PRESETS[preset]
    path = addon.export.export_hand(arm, tmp_path / f"static{p.extension}", preset)
    model = mc.default_model("right")
    view = load_in_threejs(path, faces=model.faces, unit=UNIT[preset])
    err = np.abs(view.rest - model.forward(motion.betas, np.zeros(45)).vertices).max()
    print(f"three.js static {preset} with betas: {err:.2e} m")
    assert err <= TOL


def test_unbaked_fbx_loses_the_shape_in_threejs(clean_scene, addon, tmp_path, motion):
    """Why FBX presets bake the shape: without it the file stores the betas as shape-key
    weights (Blender's importer reads them back), but three.js shows the beta = 0 hand."""
    from fbx_readback import import_fbx

    bpy = clean_scene
    arm = build_hand(bpy, addon, "right", betas=motion.betas)
    path = addon.export.export_hand(arm, tmp_path / "unbaked.fbx", "FBX_UNITY", bake_shape=False)
    model = mc.default_model("right")
    view = load_in_threejs(path, faces=model.faces)
    assert np.abs(view.rest - model.v_template).max() <= TOL
    blocks = import_fbx(path).mesh.data.shape_keys.key_blocks
    np.testing.assert_allclose([blocks[naming.beta_key(n)].value for n in range(10)],
                               motion.betas, atol=1e-6)
    assert np.abs(model.shaped_vertices(motion.betas) - model.v_template).max() > 0.002


@pytest.mark.parametrize("side", SIDES)
def test_names_as_three_js_keeps_them(exported, side):
    """three.js drops the dot of Blender's side suffix (documented in the presets):
    ``wrist.R`` is ``wristR`` there, for bones and the mesh alike."""
    model = mc.default_model(side)
    view = load_in_threejs(exported.paths[(side, "GLTF_WEB")], faces=model.faces)
    assert view.sanitized == {"wrist.R": "wristR", "MANO_mesh.R": "MANO_meshR",
                              "index1.L": "index1L"}
    bones = [naming.bone_name(k, side).replace(".", "") for k in range(16)]
    assert view.mesh["bones"] == bones and set(bones) <= set(view.names)
    assert view.mesh["name"] == naming.mesh_name(side).replace(".", "")
    assert view.mesh["vertexCount"] == model.num_verts and view.mesh["morphTargets"] == 145
