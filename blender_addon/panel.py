"""Sidebar panel: View3D > Sidebar > MANO."""

import bpy

from . import hand, preferences
from .presets import PRESETS


class MANO_PT_hands(bpy.types.Panel):
    bl_idname = "MANO_PT_hands"
    bl_label = "MANO Hands"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "MANO"

    def draw(self, context):
        layout = self.layout
        prefs = preferences.get(context)
        box = layout.box()
        if prefs is not None:
            box.prop(prefs, "model_path", text="Model")
        row = box.row(align=True)
        for side, label in (("RIGHT", "Right"), ("LEFT", "Left"), ("BOTH", "Both")):
            row.operator("mano.add_hand", text=label).side = side

        arm = hand.hand_of(context.active_object)
        if arm is None:
            layout.label(text="Select a MANO hand")
            return
        layout.label(text=f"{arm.name} ({hand.side_of(arm)})")
        props = arm.mano

        col = layout.column(align=True)
        col.label(text="Shape")
        for n in range(min(len(props.betas), hand.num_betas(arm))):
            col.prop(props, "betas", index=n, text=f"beta {n}", slider=True)
        row = layout.row(align=True)
        row.operator("mano.randomize_shape", text="Random")
        row.operator("mano.reset_shape", text="Reset")
        row.operator("mano.update_joints", text="Joints")

        col = layout.column(align=True)
        col.label(text="Pose")
        col.operator("mano.set_pose", text="Set Pose...")
        col.operator("mano.reset_pose")
        col.operator("mano.mirror_pose")
        layout.prop(props, "use_correctives")

        col = layout.column(align=True)
        col.label(text="Export")
        for pid, preset in PRESETS.items():
            col.operator("mano.export", text=preset.label).preset = pid


classes = (MANO_PT_hands,)
