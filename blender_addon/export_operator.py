"""``bpy.ops.mano.export``: export the active hand with a preset (a thin operator)."""

from __future__ import annotations

import os

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from . import hand
from .errors import MANOError
from .export import export_hand
from .presets import PRESETS


class MANO_OT_export(bpy.types.Operator, ExportHelper):
    """Export the active MANO hand (armature and mesh) with a preset"""

    bl_idname = "mano.export"
    bl_label = "Export MANO Hand"
    bl_options = {"REGISTER"}

    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb;*.fbx", options={"HIDDEN"})
    preset: EnumProperty(
        name="Preset",
        items=[(p.id, p.label, p.description) for p in PRESETS.values()],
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
        except MANOError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {path}")
        return {"FINISHED"}


classes = (MANO_OT_export,)
