"""FBX export of both hands with the Unity and Unreal presets, re-imported by Blender's own FBX
importer into an emptied scene, played frame by frame and compared with mano_core forward."""

from __future__ import annotations

import numpy as np
import pytest

import mano_core as mc
from export_support import FBX_PRESETS, SIDES, TOL, canonical_triangles
from mano_core import naming

pytestmark = pytest.mark.blender

CASES = [(side, preset) for preset in FBX_PRESETS for side in SIDES]


def _import(exported, side, preset):
    from fbx_readback import import_fbx

    # Blender's importer shifts animation by one frame by default (anim_offset=1): keep the
    # file's times, so file time k / fps is frame k.
    return import_fbx(exported.paths[(side, preset)], anim_offset=0.0)


@pytest.mark.parametrize("side,preset", CASES)
def test_structure_bones_shape_keys_animation(blender, exported, side, preset):
    h = _import(exported, side, preset)
    assert h.bones == [naming.bone_name(k, side) for k in range(16)]  # no leaf bones
    assert h.shape_keys == [naming.beta_key(n) for n in range(10)] + list(naming.corrective_keys())
    assert h.frame_range == (0, exported.motion.frames - 1)  # first frame at t = 0
    assert h.shape_key_animated
    model = mc.default_model(side)
    assert h.num_verts == model.num_verts
    # vertex order: the Basis key holds the shaped template (FBX presets bake the betas),
    # vertex for vertex (in metres); beta keys stay the shape blend shapes, with weight 0
    blocks = h.mesh.data.shape_keys.key_blocks
    m = np.array(h.mesh.matrix_world)

    def world_co(kb):
        co = np.empty(3 * h.num_verts)
        kb.data.foreach_get("co", co)
        return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]

    rest = world_co(blocks[0])
    np.testing.assert_allclose(rest, model.shaped_vertices(exported.motion.betas), atol=1e-6,
                               rtol=0)
    assert np.abs(rest - model.v_template).max() > 1e-3  # the betas really are baked in
    for n in (0, 9):
        np.testing.assert_allclose(world_co(blocks[naming.beta_key(n)]) - rest,
                                   model.shapedirs[:, :, n], atol=1e-6, rtol=0)
        assert blocks[naming.beta_key(n)].value == 0.0
    me = h.mesh.data
    assert len(me.polygons) == len(model.faces) and len(me.loops) == 3 * len(model.faces)
    loops = np.empty(len(me.loops), dtype=np.int32)
    me.loops.foreach_get("vertex_index", loops)
    # the same triangles with the same winding
    assert canonical_triangles(loops.reshape(-1, 3)) == canonical_triangles(model.faces)


@pytest.mark.parametrize("side,preset", CASES)
def test_reimported_animation_matches_forward(blender, exported, side, preset):
    h = _import(exported, side, preset)
    m = exported.motion
    ref = m.reference(mc.default_model(side))
    got = h.play(range(m.frames))
    errs = np.abs(got - ref).max(axis=(1, 2))
    print(f"FBX {preset} {side}: max error {errs.max():.2e} m over {m.frames} frames")
    assert errs.max() <= TOL


#: What each preset promises: unit scale (cm per file unit), axes, scale of the root node.
ROOT_SCALE = {"FBX_UNITY": 1.0, "FBX_UNREAL": 100.0}
HEADER = {
    "FBX_UNITY": {"UnitScaleFactor": 100.0, "UpAxis": 1, "UpAxisSign": 1, "FrontAxis": 2,
                  "FrontAxisSign": 1, "CoordAxis": 0, "CoordAxisSign": 1},
    "FBX_UNREAL": {"UnitScaleFactor": 1.0, "UpAxis": 1, "UpAxisSign": 1, "FrontAxis": 2,
                   "FrontAxisSign": 1, "CoordAxis": 0, "CoordAxisSign": 1},
}


@pytest.mark.parametrize("side,preset", CASES)
def test_file_header_units_axes_and_nodes(blender, exported, side, preset):
    from fbx_readback import fbx_summary

    s = fbx_summary(exported.paths[(side, preset)])
    assert s["version"] == 7400
    for key, value in HEADER[preset].items():
        assert s["global"][key] == value, key
    assert s["limb_names"] == [naming.bone_name(k, side) for k in range(16)]
    want = [naming.beta_key(n) for n in range(10)] + list(naming.corrective_keys())
    assert s["shape_names"] == want
    assert list(s["nulls"]) == [mc.naming.armature_name(side)]  # the root: the armature
    scale = s["nulls"][mc.naming.armature_name(side)].get("Lcl Scaling", [1.0, 1.0, 1.0])
    np.testing.assert_allclose(scale, [ROOT_SCALE[preset]] * 3, rtol=1e-6)
    assert s["objects"][("Model", "Mesh")] == 1
    assert s["objects"][("AnimationStack", "")] == 1
