"""Export presets as plain data (no bpy): what ``export.export_hand`` passes to Blender's glTF
and FBX exporters, so the core tier can test them without Blender.

Presets (scale, axes, bones, root):

``GLTF_WEB`` (.glb, web / three.js)
    Metres; +Y up, right-handed (Blender's (x, y, z) -> (x, z, -y)). Bones: the 16 joints as
    nodes, no leaf bones, one skin, 4 influences per vertex. Root: the wrist bone (the armature
    object is not written); the mesh is a sibling root node. Node names are Blender's
    (``wrist.R``); three.js's loader sanitises them (``PropertyBinding.sanitizeNodeName`` drops
    ``.``): look bones up as ``wristR`` and the mesh as ``MANO_meshR`` there.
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
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

@dataclass(frozen=True)
class GltfOptions:
    """Keyword arguments of ``bpy.ops.export_scene.gltf`` (same names), glTF 2.0 binary.

    Axes: glTF is +Y up, right-handed, metres; Blender's (x, y, z) becomes (x, z, -y).
    Root: the armature object is dropped (``export_armature_object_remove``), so the wrist bone
    is the scene root and the skinned mesh a sibling root node (no validator warning
    NODE_SKINNED_MESH_NON_ROOT). Nodes hold the pose of the frame being exported from: the
    current pose for a hand without an action (a posed hand exports posed), the rest pose for
    an animated hand (the export puts the scene on a rest frame). Skin: 4 influences per vertex
    (what three.js and most engines read); the exporter also drops influences <= 1e-4 and
    renormalizes. Animation: one clip per action, sampled at every frame of the action's range
    (no keyframe reduction); the export shifts the action so its first frame is at t = 0.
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
    export_frame_range: bool = True  # the scene range, which the export sets to the action's
    export_frame_step: int = 1
    export_optimize_animation_size: bool = False
    export_anim_slide_to_zero: bool = False
    export_current_frame: bool = True  # nodes and default weights from the frame exported from


@dataclass(frozen=True)
class FbxOptions:
    """Keyword arguments of ``bpy.ops.export_scene.fbx`` (same names), binary FBX 7.4.

    Bones: Blender's bone axes (primary Y, secondary X), no leaf bones. Root: the armature
    object becomes a Null node named like the armature (``MANO.R``) above the wrist bone.
    Animation: the action baked at every frame of its range (no simplification), bones and
    shape-key weights (``DeformPercent``), the first frame at t = 0. Node transforms hold the
    rest pose for animated hands, as for glTF. Modifiers are not applied (the armature deforms).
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
    :class:`FbxOptions`.

    bake_shape : the default of ``export_hand(bake_shape=)``: write the shaped hand (the current
        beta values) as the rest mesh and skeleton, beta shape keys kept as deltas with weight 0.
        On for FBX, whose stored shape-key weights (``DeformPercent``) some engines never apply
        (three.js's FBXLoader reads but ignores them); off for glTF, whose default morph weights
        (``mesh.weights``) three.js, Babylon.js and Blender apply.
    """

    id: str
    label: str
    extension: str
    description: str
    options: GltfOptions | FbxOptions = field(repr=False)
    bake_shape: bool = False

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
    bake_shape=True,
)
FBX_UNREAL = ExportPreset(
    "FBX_UNREAL", "FBX (Unreal)", ".fbx",
    "FBX for Unreal: centimetres (unit scale 1, the x100 in the root transform, 'All Local'); "
    "-Z forward, +Y up, converted by Unreal's importer to its Z-up frame; one root (MANO.R/L "
    "Null above the wrist); deform bones only",
    FbxOptions(apply_scale_options="FBX_SCALE_NONE", axis_forward="-Z", axis_up="Y",
               use_armature_deform_only=True),
    bake_shape=True,
)

#: Presets by id, in menu order.
PRESETS: dict[str, ExportPreset] = {p.id: p for p in (GLTF_WEB, FBX_UNITY, FBX_UNREAL)}
