"""Build a rigged MANO hand in stages: rig data (numpy) -> mesh -> armature -> vertex groups ->
shape keys -> drivers -> parent.

Everything numeric is computed and checked before the first datablock is created; if a later
stage fails, every datablock made so far is removed, so the scene is left unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from .core import mc, naming, rig

#: Custom properties on the armature data (ID properties, float64).
PROP_JOINT_BASIS = "mano_joint_basis"  # (1 + S) x 16 x 3: J(beta) = b[0] + sum_n beta_n b[1+n]
PROP_JOINT_BETAS = "mano_joint_betas"  # (S,) betas the bone heads were last placed for
PROP_COMPONENTS = "mano_hands_components"  # 45 x 45 pose PCA basis (rows)
PROP_MEAN = "mano_hands_mean"  # (45,)
PROP_MODEL = "mano_model"  # model name / source

BETA_RANGE = naming.MAX_ABS_BETA  # Blender's hard cap of shape-key sliders
CORRECTIVE_RANGE = 2.0  # entries of Q - I lie in [-2, 2]


@dataclass(frozen=True)
class RigData:
    """Everything a hand needs, computed from a model without Blender.

    model : the HandModel; frames : rig.BoneFrames at beta = 0;
    joint_basis : (1 + S, 16, 3); bone_names : 16 names in joint order.
    """

    model: "mc.HandModel"
    frames: "rig.BoneFrames"
    joint_basis: np.ndarray
    bone_names: tuple[str, ...]


def prepare(model) -> RigData:
    """Stage 1: rig data of ``model`` (numpy only); raises ``ValueError`` on a degenerate rig."""
    if not isinstance(model, mc.HandModel):
        raise TypeError(f"expected a mano_core.HandModel, got {type(model).__name__}")
    if model.num_betas > 99:
        raise ValueError(f"too many shape components ({model.num_betas})")
    tips = None if model.tip_vertex_ids is None else model.v_template[model.tip_vertex_ids]
    frames = rig.bone_frames(model.rest_joints(), model.parents, model.side, tips)
    names = tuple(naming.bone_name(k, model.side) for k in range(len(naming.JOINT_NAMES)))
    return RigData(model, frames, model.joint_basis(), names)


def build_hands(context, models, location=(0.0, 0.0, 0.0)) -> list:
    """Build several hands (:func:`build_hand`); if one fails, remove the others too.

    The first hand ends up active. Returns the armature objects.
    """
    vl = context.view_layer
    selected, active = list(vl.objects.selected), vl.objects.active
    built = []
    try:
        for model in models:
            built.append(build_hand(context, model, location))
    except BaseException:
        for arm in reversed(built):
            remove_hand(arm)
        for ob in selected:
            ob.select_set(True)
        vl.objects.active = active
        raise
    if built:
        vl.objects.active = built[0]
    return built


def build_hand(context, model, location=(0.0, 0.0, 0.0)):
    """Build the hand of ``model`` in the active collection; return the armature object.

    The armature object is placed at ``location``; the child mesh has the identity transform
    relative to it, and mesh and armature data are in model coordinates (metres).
    """
    data = prepare(model)
    created: list = []
    selected = list(context.view_layer.objects.selected)
    active = context.view_layer.objects.active
    try:
        return _build(context, data, location, created)
    except BaseException:
        _remove(context, created)
        for ob in selected:
            ob.select_set(True)
        context.view_layer.objects.active = active
        raise


def _build(context, data: RigData, location, created: list):
    m, side = data.model, data.model.side
    collection = context.collection or context.scene.collection
    if context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")

    mesh = _make_mesh(m, naming.mesh_name(side), created)
    arm_data = bpy.data.armatures.new(naming.armature_name(side))
    created.append(arm_data)
    arm = bpy.data.objects.new(naming.armature_name(side), arm_data)
    created.append(arm)
    mesh_obj = bpy.data.objects.new(naming.mesh_name(side), mesh)
    created.append(mesh_obj)
    collection.objects.link(arm)
    collection.objects.link(mesh_obj)
    arm.location = location

    for ob in context.view_layer.objects.selected:  # edit mode should hold only this armature
        ob.select_set(False)
    rest = _make_bones(context, arm, data)
    _make_vertex_groups(mesh_obj, m.weights, data.bone_names)
    _make_shape_keys(mesh_obj, m, rig.rebase_posedirs(m.posedirs, rest))
    _make_drivers(mesh_obj, arm, data.bone_names)

    mesh_obj.parent = arm
    mod = mesh_obj.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
    mod.use_vertex_groups = True
    mod.use_bone_envelopes = False
    mod.use_deform_preserve_volume = False

    for ob in (arm, mesh_obj):
        ob[naming.SIDE_PROPERTY] = side
    arm_data[PROP_JOINT_BASIS] = data.joint_basis.ravel().tolist()
    arm_data[PROP_JOINT_BETAS] = [0.0] * m.num_betas
    arm_data[PROP_COMPONENTS] = np.asarray(m.hands_components, float).ravel().tolist()
    arm_data[PROP_MEAN] = np.asarray(m.hands_mean, float).ravel().tolist()
    arm[PROP_MODEL] = m.name
    arm.select_set(True)
    context.view_layer.objects.active = arm
    return arm


# ---------------------------------------------------------------------- stages
def _make_mesh(m, name: str, created: list):
    """Mesh with the model's vertices and triangles in model order, smooth shaded."""
    mesh = bpy.data.meshes.new(name)
    created.append(mesh)
    nv, nf = m.num_verts, len(m.faces)
    mesh.vertices.add(nv)
    mesh.vertices.foreach_set("co", np.asarray(m.v_template, np.float32).ravel())
    mesh.loops.add(3 * nf)
    mesh.loops.foreach_set("vertex_index", np.asarray(m.faces, np.int32).ravel())
    mesh.polygons.add(nf)
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * nf, 3, dtype=np.int32))
    if bpy.app.version < (4, 0, 0):  # older meshes store each polygon's size too
        mesh.polygons.foreach_set("loop_total", np.full(nf, 3, dtype=np.int32))
    mesh.polygons.foreach_set("use_smooth", np.ones(nf, dtype=bool))
    mesh.update(calc_edges=True)
    return mesh


def _make_bones(context, arm, data: RigData) -> np.ndarray:
    """Edit-mode bones at the rest joints; returns Blender's rest orientations (16, 3, 3)."""
    f = data.frames
    view_layer = context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        ebones = arm.data.edit_bones
        for k, name in enumerate(data.bone_names):
            eb = ebones.new(name)
            eb.head, eb.tail, eb.roll = f.heads[k], f.tails[k], f.rolls[k]
            eb.use_connect = False
            eb.use_deform = True
        for k, name in enumerate(data.bone_names):
            p = int(data.model.parents[k])
            if p >= 0:
                ebones[name].parent = ebones[data.bone_names[p]]
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous
    for pb in arm.pose.bones:
        pb.rotation_mode = "QUATERNION"
    return bone_rest_matrices(arm, data.bone_names)


def bone_rest_matrices(arm, bone_names) -> np.ndarray:
    """Rest orientations B_k as Blender stores them: (16, 3, 3), armature space."""
    out = np.empty((len(bone_names), 3, 3))
    for k, name in enumerate(bone_names):
        out[k] = np.array(arm.data.bones[name].matrix_local, dtype=float)[:3, :3]
    return out


def _make_vertex_groups(mesh_obj, weights: np.ndarray, bone_names) -> None:
    """One vertex group per bone; every non-zero weight of the model is kept."""
    for k, name in enumerate(bone_names):
        vg = mesh_obj.vertex_groups.new(name=name)
        col = weights[:, k]
        for i in np.flatnonzero(col > 0.0).tolist():
            vg.add((i,), float(col[i]), "REPLACE")


def _make_shape_keys(mesh_obj, m, rebased: np.ndarray) -> None:
    """Basis, beta_00.. (value = beta_n), then the 135 correctives rebased into bone frames."""
    base = np.asarray(m.v_template, float)
    mesh_obj.shape_key_add(name="Basis", from_mix=False)
    blocks = [(naming.beta_key(n), m.shapedirs[:, :, n], BETA_RANGE) for n in range(m.num_betas)]
    blocks += [(naming.corrective_key(f), rebased[:, :, f], CORRECTIVE_RANGE) for f in range(135)]
    for name, offset, limit in blocks:
        kb = mesh_obj.shape_key_add(name=name, from_mix=False)
        kb.data.foreach_set("co", (base + offset).astype(np.float32).ravel())
        kb.slider_min, kb.slider_max = -limit, limit
        kb.value = 0.0
    mesh_obj.data.shape_keys.use_relative = True


def _make_drivers(mesh_obj, arm, bone_names) -> None:
    """Drive each corrective by its bone's local quaternion, ``(Q - I)[i, j]``, as simple expressions."""
    blocks = mesh_obj.data.shape_keys.key_blocks
    channels = {"w": "ROT_W", "x": "ROT_X", "y": "ROT_Y", "z": "ROT_Z"}
    for f in range(135):
        k, e = divmod(f, 9)
        expr, names = rig.QUAT_MINUS_I_EXPRESSIONS[e]
        fc = blocks[naming.corrective_key(f)].driver_add("value")
        for mod in list(fc.modifiers):
            fc.modifiers.remove(mod)
        fc.keyframe_points.clear()
        drv = fc.driver
        drv.type = "SCRIPTED"
        for n in names:
            var = drv.variables.new()
            var.name, var.type = n, "TRANSFORMS"
            t = var.targets[0]
            t.id = arm
            t.bone_target = bone_names[k + 1]
            t.transform_type = channels[n]
            t.rotation_mode = "QUATERNION"
            t.transform_space = "LOCAL_SPACE"
        drv.expression = expr


def _remove(context, created: list) -> None:
    """Delete datablocks made by a failed build, newest first."""
    if context.mode != "OBJECT":
        try:
            bpy.ops.object.mode_set(mode="OBJECT")
        except RuntimeError:
            pass
    for idb in reversed(created):
        try:
            name = idb.name
        except ReferenceError:
            continue
        for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures):
            if coll.get(name) == idb:
                coll.remove(idb)
                break


def remove_hand(arm) -> None:
    """Delete a hand: its child meshes (and their data) and the armature."""
    for ch in list(arm.children):
        mesh = ch.data if ch.type == "MESH" else None
        bpy.data.objects.remove(ch)
        if mesh is not None and mesh.users == 0:
            bpy.data.meshes.remove(mesh)
    data = arm.data
    bpy.data.objects.remove(arm)
    if data.users == 0:
        bpy.data.armatures.remove(data)
