"""Export of MANO hands to glTF and FBX: presets, :func:`export_hand` and ``MANO_OT_export``.

The presets are plain data (:data:`PRESETS`); :func:`export_hand` does the work for the
operator (``bpy.ops.mano.export``) and for ``scripts/make_hands.py``. Every file is written to
a temporary name beside the target and renamed over it, so an existing file survives a failure.

Presets (scale, axes, bones, root):

``GLTF_WEB`` (.glb, web / three.js)
    Metres; +Y up, right-handed (Blender's (x, y, z) -> (x, z, -y)). Bones: the 16 joints as
    nodes, no leaf bones, one skin, 4 influences per vertex. Root: the wrist bone (the armature
    object is not written); the mesh is a sibling root node.
``FBX_UNITY`` (.fbx)
    Metres as ``UnitScaleFactor`` 100 with unit object scale ("FBX All"): Unity reports
    "1m (File)" and scale 1. -Z forward, +Y up (the axis change is a -90 deg X rotation of the
    root, which Unity's "Bake Axis Conversion" can fold in). Bones: Blender's axes (primary Y,
    secondary X), no leaf bones. Root: a Null ``MANO.R`` / ``MANO.L`` above the wrist.
``FBX_UNREAL`` (.fbx)
    Centimetres: ``UnitScaleFactor`` 1 and the x100 as the root Null's scale ("All Local"), so
    Unreal's importer needs no unit conversion. -Z forward, +Y up, turned into Unreal's Z-up
    frame by its importer. Bones as for Unity, deform bones only. Root: the Null ``MANO.R`` /
    ``MANO.L`` becomes the skeleton's root bone above the wrist.

Every preset keeps the vertex count and order of the model (smooth shading, no UVs, no
splits), the bones ``wrist.R`` ... ``thumb3.R`` (``.L`` for the left hand), the shape keys
``beta_00`` ... ``beta_09`` and the 135 correctives as morph targets / blend shapes, and with
an action the bone motion and the corrective weights baked from the drivers at every frame.
Correctives are exported unmuted, whatever the panel's toggle says. Files hold the hand in its
MANO model frame (where the armature object stands in the scene is not exported), so a file
reproduces ``mano_core`` forward as it is.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper
from mathutils import Matrix

from . import hand
from .core import rig


class ExportError(RuntimeError):
    """An export could not be done; the message says why."""


# ---------------------------------------------------------------------- presets (plain data)
@dataclass(frozen=True)
class GltfOptions:
    """Keyword arguments of ``bpy.ops.export_scene.gltf`` (same names), glTF 2.0 binary.

    Axes: glTF is +Y up, right-handed, metres; Blender's (x, y, z) becomes (x, z, -y).
    Root: the armature object is dropped (``export_armature_object_remove``), so the wrist bone
    is the scene root and the skinned mesh a sibling root node (no validator warning
    NODE_SKINNED_MESH_NON_ROOT). Rest: nodes hold the pose of the current frame, the inverse
    bind matrices the rest pose, so a posed hand without an action exports posed.
    Skin: 4 influences per vertex (what three.js and most engines read); the exporter also
    drops influences <= 1e-4 and renormalizes. Animation: one clip per action, sampled at
    every frame, frame f at time f / fps (no keyframe reduction).
    """

    export_format: str = "GLB"
    use_selection: bool = True
    export_yup: bool = True
    export_apply: bool = False
    export_texcoords: bool = False
    export_normals: bool = True
    export_tangents: bool = False
    export_materials: str = "NONE"
    export_cameras: bool = False
    export_lights: bool = False
    export_extras: bool = False
    export_skins: bool = True
    export_influence_nb: int = 4
    export_all_influences: bool = False
    export_def_bones: bool = False
    export_leaf_bone: bool = False
    export_armature_object_remove: bool = True
    export_rest_position_armature: bool = False  # node TRS = current pose; IBMs = rest
    export_morph: bool = True
    export_morph_normal: bool = True
    export_morph_tangent: bool = False
    export_morph_animation: bool = True
    export_try_sparse_sk: bool = True
    export_animations: bool = True
    export_animation_mode: str = "ACTIONS"
    export_anim_single_armature: bool = False
    export_force_sampling: bool = True
    export_frame_step: int = 1
    export_optimize_animation_size: bool = False
    export_anim_slide_to_zero: bool = False
    export_current_frame: bool = False


@dataclass(frozen=True)
class FbxOptions:
    """Keyword arguments of ``bpy.ops.export_scene.fbx`` (same names), binary FBX 7.4.

    Bones: Blender's bone axes (primary Y, secondary X), no leaf bones. Root: the armature
    object becomes a Null node named like the armature (``MANO.R``) above the wrist bone.
    Animation: the action baked at every frame of its range (no simplification), bones and
    shape-key weights (``DeformPercent``). Modifiers are not applied (the armature deforms).
    """

    use_selection: bool = True
    object_types: frozenset = frozenset({"ARMATURE", "MESH"})
    global_scale: float = 1.0
    apply_unit_scale: bool = True
    apply_scale_options: str = "FBX_SCALE_NONE"
    axis_forward: str = "-Z"
    axis_up: str = "Y"
    use_space_transform: bool = True
    bake_space_transform: bool = False
    use_mesh_modifiers: bool = False
    mesh_smooth_type: str = "FACE"
    use_triangles: bool = False
    use_tspace: bool = False
    colors_type: str = "NONE"
    use_custom_props: bool = False
    add_leaf_bones: bool = False
    primary_bone_axis: str = "Y"
    secondary_bone_axis: str = "X"
    use_armature_deform_only: bool = False
    armature_nodetype: str = "NULL"
    bake_anim: bool = True
    bake_anim_use_all_bones: bool = True
    bake_anim_use_nla_strips: bool = False
    bake_anim_use_all_actions: bool = False
    bake_anim_force_startend_keying: bool = True
    bake_anim_step: float = 1.0
    bake_anim_simplify_factor: float = 0.0
    embed_textures: bool = False


@dataclass(frozen=True)
class ExportPreset:
    """A named exporter configuration; ``options`` is a :class:`GltfOptions` or
    :class:`FbxOptions`."""

    id: str
    label: str
    extension: str
    description: str
    options: GltfOptions | FbxOptions = field(repr=False)

    @property
    def is_gltf(self) -> bool:
        return isinstance(self.options, GltfOptions)

    def kwargs(self, **overrides) -> dict:
        """The exporter's keyword arguments, with ``overrides`` applied (names checked)."""
        kw = asdict(self.options)
        unknown = set(overrides) - set(kw)
        if unknown:
            raise ValueError(f"unknown {self.id} exporter options {sorted(unknown)}")
        kw.update(overrides)
        if "object_types" in kw:
            kw["object_types"] = set(kw["object_types"])
        return kw


GLTF_WEB = ExportPreset(
    "GLTF_WEB", "glTF (web / three.js)", ".glb",
    "Binary glTF 2.0 for three.js and the web: metres, +Y up, wrist bone as root, 4 influences, "
    "10 shape + 135 corrective morph targets named in mesh.extras.targetNames",
    GltfOptions(),
)
FBX_UNITY = ExportPreset(
    "FBX_UNITY", "FBX (Unity)", ".fbx",
    "FBX for Unity: metres written as UnitScaleFactor 100 with unit object scale "
    "('FBX All'), so Unity shows '1m (File)' and scale 1; -Z forward, +Y up; root Null MANO.R/L",
    FbxOptions(apply_scale_options="FBX_SCALE_ALL", axis_forward="-Z", axis_up="Y"),
)
FBX_UNREAL = ExportPreset(
    "FBX_UNREAL", "FBX (Unreal)", ".fbx",
    "FBX for Unreal: centimetres (unit scale 1, the x100 in the root transform, 'All Local'); "
    "-Z forward, +Y up, converted by Unreal's importer to its Z-up frame; one root (MANO.R/L "
    "Null above the wrist); deform bones only",
    FbxOptions(apply_scale_options="FBX_SCALE_NONE", axis_forward="-Z", axis_up="Y",
               use_armature_deform_only=True),
)

#: Presets by id, in menu order.
PRESETS: dict[str, ExportPreset] = {p.id: p for p in (GLTF_WEB, FBX_UNITY, FBX_UNREAL)}


# ---------------------------------------------------------------------- motion
def _fcurve(action, obj, data_path: str, index: int, group: str):
    if hasattr(action, "fcurve_ensure_for_datablock"):  # Blender 4.4+ (slotted actions)
        return action.fcurve_ensure_for_datablock(obj, data_path, index=index, group_name=group)
    fc = action.fcurves.find(data_path, index=index)
    return fc or action.fcurves.new(data_path, index=index, action_group=group)


def _set_keys(fc, frames: np.ndarray, values: np.ndarray) -> None:
    """Replace the keys of F-curve ``fc`` by linear keys ``(frames, values)``, both (T,)."""
    kp = fc.keyframe_points
    kp.clear()
    kp.add(len(frames))
    kp.foreach_set("co", np.column_stack([frames, values]).astype(np.float32).ravel())
    linear = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value
    kp.foreach_set("interpolation", np.full(len(frames), linear, dtype=np.int32))
    fc.update()


def keyframe_motion(armature_obj, hand_pose, global_orient, transl, frame_start: int = 1):
    """Key a MANO motion on a hand: frame ``frame_start + t`` gets parameters ``t``.

    hand_pose : (T, 45), global_orient : (T, 3), transl : (T, 3), in this hand's own MANO
    frame (mirror right-hand parameters for a left hand first). Bone quaternions are
    ``Q_k = B_k^T R_k B_k`` with ``B_k`` read from the bones' rest matrices and the wrist
    location is ``B_0^T transl``; keys are linear, quaternion signs kept continuous. Sets the
    scene's frame range to the motion. Returns the action.
    """
    hand_pose = np.asarray(hand_pose, dtype=float)
    global_orient = np.asarray(global_orient, dtype=float)
    transl = np.asarray(transl, dtype=float)
    t = hand_pose.shape[0]
    if hand_pose.shape != (t, 45) or global_orient.shape != (t, 3) or transl.shape != (t, 3):
        raise ValueError(f"expected hand_pose (T, 45), global_orient (T, 3), transl (T, 3); got "
                         f"{hand_pose.shape}, {global_orient.shape}, {transl.shape}")
    if t == 0 or not all(np.isfinite(a).all() for a in (hand_pose, global_orient, transl)):
        raise ValueError("the motion needs at least one frame of finite numbers")
    names = hand.bone_names(armature_obj)
    rest = hand.rest_orientations(armature_obj)  # (16, 3, 3)
    quats = rig.pose_to_bone_quats(hand_pose, global_orient, rest)  # (T, 16, 4)
    flip = np.sum(quats[1:] * quats[:-1], axis=-1) < 0  # keep consecutive keys on one side
    signs = np.concatenate([np.ones((1, 16)), np.where(np.cumsum(flip, axis=0) % 2, -1.0, 1.0)])
    quats = quats * signs[..., None]
    loc = rig.transl_to_wrist_location(transl, rest[0])  # (T, 3)
    frames = np.arange(frame_start, frame_start + t, dtype=float)

    ad = armature_obj.animation_data or armature_obj.animation_data_create()
    action = bpy.data.actions.new(f"{armature_obj.name}_motion")
    ad.action = action
    for k, name in enumerate(names):
        pb = armature_obj.pose.bones[name]
        pb.rotation_mode = "QUATERNION"
        path = f'pose.bones["{name}"]'
        for i in range(4):
            _set_keys(_fcurve(action, armature_obj, path + ".rotation_quaternion", i, name),
                      frames, quats[:, k, i])
        if k == 0:
            for i in range(3):
                _set_keys(_fcurve(action, armature_obj, path + ".location", i, name),
                          frames, loc[:, i])
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frame_start, frame_start + t - 1
    scene.frame_set(frame_start)
    return action


# ---------------------------------------------------------------------- export
def _file_mode(path: Path) -> int:
    """Permissions for a new file at ``path``: the existing file's, else 0o666 minus umask."""
    if path.exists():
        return path.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


#: Object transform channels and their identity values.
_TRANSFORM_CHANNELS = {
    "location": (0.0, 0.0, 0.0), "rotation_euler": (0.0, 0.0, 0.0),
    "rotation_quaternion": (1.0, 0.0, 0.0, 0.0), "rotation_axis_angle": (0.0, 0.0, 1.0, 0.0),
    "scale": (1.0, 1.0, 1.0), "delta_location": (0.0, 0.0, 0.0),
    "delta_rotation_euler": (0.0, 0.0, 0.0), "delta_rotation_quaternion": (1.0, 0.0, 0.0, 0.0),
    "delta_scale": (1.0, 1.0, 1.0),
}


class _ExportState:
    """Selection, frame range, corrective mutes and the armature's placement, set for an
    export and restored after. The hand is exported in its MANO model frame: the armature
    object's transform (where the hand stands in the scene) is the identity meanwhile."""

    def __init__(self, context, armature_obj, mesh_obj):
        self.context = context
        self.arm, self.mesh = armature_obj, mesh_obj

    def __enter__(self):
        ctx, vl = self.context, self.context.view_layer
        self.mode = ctx.mode  # e.g. 'POSE', 'EDIT_MESH'; exporters want object mode
        if self.mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        self.selected = [o for o in vl.objects if o.select_get()]
        self.active = vl.objects.active
        self.hidden = [o for o in (self.arm, self.mesh) if o.hide_get()]
        scene = ctx.scene
        self.frames = (scene.frame_start, scene.frame_end, scene.frame_current)
        for o in self.selected:
            o.select_set(False)
        for o in (self.arm, self.mesh):
            o.hide_set(False)
            o.select_set(True)
        vl.objects.active = self.arm
        self.placement = {k: tuple(getattr(self.arm, k)) for k in _TRANSFORM_CHANNELS}
        for k, identity in _TRANSFORM_CHANNELS.items():
            setattr(self.arm, k, identity)
        if self.arm.parent is not None:
            self.arm.matrix_world = Matrix.Identity(4)
        keys = self.mesh.data.shape_keys
        self.key_mutes, self.driver_mutes = [], []
        if keys is not None:
            for kb in keys.key_blocks:
                if kb.mute:
                    self.key_mutes.append((kb, kb.value))
                    kb.mute = False
            if keys.animation_data is not None:
                for fc in keys.animation_data.drivers:
                    if fc.mute:
                        self.driver_mutes.append(fc)
                        fc.mute = False
        ad = self.arm.animation_data
        if ad is not None and ad.action is not None:
            start, end = ad.action.frame_range
            scene.frame_start, scene.frame_end = int(round(start)), int(round(end))
        scene.frame_set(scene.frame_current)  # re-evaluate drivers that were muted
        return self

    def __exit__(self, *exc):
        for k, value in self.placement.items():  # exactly the values there were
            setattr(self.arm, k, value)
        for kb, value in self.key_mutes:
            kb.mute, kb.value = True, value
        for fc in self.driver_mutes:
            fc.mute = True
        scene = self.context.scene
        scene.frame_start, scene.frame_end = self.frames[0], self.frames[1]
        scene.frame_set(self.frames[2])
        vl = self.context.view_layer
        for o in self.hidden:
            o.hide_set(True)
        for o in vl.objects:
            o.select_set(o in self.selected)
        vl.objects.active = self.active
        mode = "POSE" if self.mode == "POSE" else "EDIT" if self.mode.startswith("EDIT") else None
        if mode is not None and self.active is not None:
            bpy.ops.object.mode_set(mode=mode)
        return False


def export_hand(armature_obj, filepath, preset: str | ExportPreset = "GLTF_WEB", *,
                all_influences: bool | None = None, context=None) -> Path:
    """Export one MANO hand (armature and its mesh) atomically; returns the path written.

    armature_obj : the hand's armature (``MANO.R`` / ``MANO.L``) or its mesh.
    filepath : target file; its extension must be the preset's (.glb / .fbx).
    preset : a :data:`PRESETS` id or an :class:`ExportPreset`.
    all_influences : glTF only; True writes every skin influence (JOINTS_1, ...) instead of 4.
    Raises :class:`ExportError` on bad input or when the exporter fails; the target is then
    left as it was.
    """
    context = context or bpy.context
    p = PRESETS.get(preset) if isinstance(preset, str) else preset
    if p is None:
        raise ExportError(f"unknown preset {preset!r}; choose from {', '.join(PRESETS)}")
    try:
        arm = hand.require_hand(armature_obj)
        mesh = hand.mesh_of(arm)
    except hand.HandError as e:
        raise ExportError(str(e)) from None
    path = Path(filepath)
    if path.suffix.lower() != p.extension:
        raise ExportError(f"{path.name}: preset {p.id} writes {p.extension} files")
    if not path.parent.is_dir():
        raise ExportError(f"folder {path.parent} does not exist")
    overrides = {}
    ad = arm.animation_data
    if not p.is_gltf and (ad is None or ad.action is None):
        overrides["bake_anim"] = False  # else the scene's whole frame range is baked
    if all_influences is not None:
        if not p.is_gltf:
            raise ExportError("all_influences applies to glTF presets only")
        overrides["export_all_influences"] = bool(all_influences)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=p.extension)
        os.close(fd)
        with _ExportState(context, arm, mesh):
            op = bpy.ops.export_scene.gltf if p.is_gltf else bpy.ops.export_scene.fbx
            result = op(filepath=tmp, **p.kwargs(**overrides))
        if "FINISHED" not in result or os.path.getsize(tmp) == 0:
            raise ExportError(f"the {'glTF' if p.is_gltf else 'FBX'} exporter failed ({result})")
        os.chmod(tmp, _file_mode(path))  # mkstemp makes 0o600 files
        os.replace(tmp, path)
    except ExportError:
        raise
    except (RuntimeError, TypeError, OSError) as e:  # bpy.ops raise RuntimeError / TypeError
        raise ExportError(f"exporting {arm.name} to {path.name}: {e}") from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.remove(tmp)
    return path


# ---------------------------------------------------------------------- operator
class MANO_OT_export(bpy.types.Operator, ExportHelper):
    """Export the active MANO hand (armature and mesh) with a preset"""

    bl_idname = "mano.export"
    bl_label = "Export MANO Hand"
    bl_options = {"REGISTER"}

    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb;*.fbx", options={"HIDDEN"})
    preset: EnumProperty(
        name="Preset",
        items=[(p.id, p.label, p.description) for p in (GLTF_WEB, FBX_UNITY, FBX_UNREAL)],
        default="GLTF_WEB",
    )
    all_influences: BoolProperty(
        name="All Influences (glTF)",
        description="Write every skin influence instead of 4 per vertex (many viewers read 4)",
        default=False,
    )

    @classmethod
    def poll(cls, context):
        return hand.hand_of(context.active_object) is not None

    def check(self, context):
        ext = PRESETS[self.preset].extension
        if self.filepath and not self.filepath.lower().endswith(ext):
            self.filepath = bpy.path.ensure_ext(os.path.splitext(self.filepath)[0], ext)
            return True
        return False

    def invoke(self, context, event):
        if not self.filepath:  # e.g. hand_right.glb beside the .blend file
            arm = hand.hand_of(context.active_object)
            folder = os.path.dirname(bpy.data.filepath) if bpy.data.filepath else ""
            name = f"hand_{hand.side_of(arm)}{PRESETS[self.preset].extension}"
            self.filepath = os.path.join(folder, name)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        arm = hand.hand_of(context.active_object)
        p = PRESETS[self.preset]
        try:
            path = export_hand(arm, self.filepath, p,
                               all_influences=self.all_influences if p.is_gltf else None,
                               context=context)
        except ExportError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {path}")
        return {"FINISHED"}


classes = (MANO_OT_export,)
