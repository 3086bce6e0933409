"""The numpy glTF evaluator itself, checked on a small rig built directly in bpy (not MANO):
Blender's depsgraph and the evaluator must agree on every frame, with the armature object
moved (its node kept), rolled bones, static and driven shape keys, and sparse morph targets."""

from __future__ import annotations

import numpy as np
import pytest

from gltf_eval import GltfAsset, gltf_to_blender, quat_to_matrix, trs_matrix

pytestmark = pytest.mark.blender

RING, LEVELS, FRAMES = 8, 6, 5


def _tube(rng):
    a = np.linspace(0, 2 * np.pi, RING, endpoint=False)
    verts = np.array([(0.02 * np.cos(t), 0.02 * np.sin(t), 0.3 * lv / (LEVELS - 1))
                      for lv in range(LEVELS) for t in a])
    faces = []
    for lv in range(LEVELS - 1):
        for i in range(RING):
            i0, i1 = lv * RING + i, lv * RING + (i + 1) % RING
            faces += [(i0, i1, i1 + RING), (i0, i1 + RING, i0 + RING)]
    return verts, faces


def _build_rig(bpy, rng):
    arm = bpy.data.armatures.new("Rig")
    ob = bpy.data.objects.new("Rig", arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    bpy.ops.object.mode_set(mode="EDIT")
    heads = [(0, 0, 0), (0.0, 0.0, 0.1), (0.02, 0.01, 0.2)]
    tails = [(0, 0, 0.1), (0.02, 0.01, 0.2), (0.03, 0.0, 0.3)]
    prev = None
    for name, h, t in zip("abc", heads, tails):
        b = arm.edit_bones.new(name)
        b.head, b.tail, b.roll = h, t, rng.uniform(-1, 1)
        b.parent = prev
        prev = b
    bpy.ops.object.mode_set(mode="OBJECT")

    verts, faces = _tube(rng)
    me = bpy.data.meshes.new("Tube")
    me.from_pydata(verts.tolist(), [], faces)
    me.shade_smooth()
    mo = bpy.data.objects.new("Tube", me)
    bpy.context.scene.collection.objects.link(mo)
    mo.parent = ob
    w = rng.uniform(0.01, 1, (len(verts), 3))
    w /= w.sum(1, keepdims=True)
    for j, name in enumerate("abc"):
        vg = mo.vertex_groups.new(name=name)
        for v in range(len(verts)):
            vg.add([v], float(w[v, j]), "REPLACE")
    mo.modifiers.new("Armature", "ARMATURE").object = ob
    mo.shape_key_add(name="Basis")
    static = mo.shape_key_add(name="static")
    driven = mo.shape_key_add(name="driven")
    sparse = rng.normal(0, 0.01, (len(verts), 3))
    sparse[5:] = 0.0  # few moved vertices: written as a sparse accessor
    for kb, d in ((static, rng.normal(0, 0.01, (len(verts), 3))), (driven, sparse)):
        kb.data.foreach_set("co", (verts + d).ravel())
        kb.slider_min, kb.slider_max = -2, 2
    static.value, driven.value = 0.7, 0.0
    drv = driven.driver_add("value").driver
    drv.type = "SCRIPTED"
    var = drv.variables.new()
    var.name, var.type = "w", "TRANSFORMS"
    t = var.targets[0]
    t.id, t.bone_target, t.transform_type = ob, "b", "ROT_W"
    t.rotation_mode, t.transform_space = "QUATERNION", "LOCAL_SPACE"
    drv.expression = "2*(1-w)"
    for pb in ob.pose.bones:
        pb.rotation_mode = "QUATERNION"
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, FRAMES
    for f in range(1, FRAMES + 1):
        for pb in ob.pose.bones:
            q = rng.normal(size=4)
            pb.rotation_quaternion = (q / np.linalg.norm(q)).tolist()
            pb.keyframe_insert("rotation_quaternion", frame=f)
        ob.pose.bones["a"].location = rng.normal(0, 0.05, 3).tolist()
        ob.pose.bones["a"].keyframe_insert("location", frame=f)
    ob.location, ob.rotation_euler = (0.1, 0.2, 0.3), (0.3, 0.2, 0.1)
    return ob, mo


def _world_vertices(bpy, obj):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    me = ev.to_mesh()
    co = np.empty(3 * len(me.vertices))
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    m = np.array(ev.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def test_matrix_helpers():
    q = np.array([0.2, -0.4, 0.1, 0.9])
    r = quat_to_matrix(q)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    m = trs_matrix([1, 2, 3], q, [2, 2, 2])
    np.testing.assert_allclose(m[:3, :3], 2 * r, atol=1e-12)
    np.testing.assert_allclose(m[:3, 3], [1, 2, 3])
    np.testing.assert_allclose(gltf_to_blender(np.array([1.0, 2.0, 3.0])), [1.0, -3.0, 2.0])


def test_evaluator_matches_blender_on_a_small_rig(clean_scene, tmp_path):
    bpy = clean_scene
    rng = np.random.default_rng(3)
    ob, mo = _build_rig(bpy, rng)
    path = tmp_path / "rig.glb"
    res = bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB",
                                    export_optimize_animation_size=False, export_yup=True)
    assert res == {"FINISHED"}
    a = GltfAsset(path)
    g = a.gltf
    prim = a.primitive()
    assert any(g.accessors[t["POSITION"]].sparse is not None for t in prim.targets)
    assert a.target_names() == ["static", "driven"]
    fps = bpy.context.scene.render.fps
    errs = []
    for f in range(1, FRAMES + 1):
        bpy.context.scene.frame_set(f)
        want = _world_vertices(bpy, mo)
        errs.append(np.abs(gltf_to_blender(a.evaluate(f / fps)) - want).max())
        assert a.morph_weights(f / fps)[1] == pytest.approx(
            mo.data.shape_keys.key_blocks["driven"].value, abs=1e-6)
    assert max(errs) < 1e-6, errs
    # the sampling time matters: half a frame later the shape differs
    bpy.context.scene.frame_set(2)
    mid = np.abs(gltf_to_blender(a.evaluate(2.5 / fps)) - _world_vertices(bpy, mo)).max()
    assert mid > 1e-4  # a different time gives a different shape: the time really is used
