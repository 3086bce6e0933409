"""Add-on preferences: the model files (empty = the bundled synthetic hand)."""

import bpy
from bpy.props import StringProperty


class MANO_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    model_path: StringProperty(
        name="Model File", subtype="FILE_PATH", default="",
        description="MANO model (.pkl or .npz), usually MANO_RIGHT.pkl; empty: the bundled hand. "
                    "A right model gives the left hand by mirroring",
    )
    model_path_left: StringProperty(
        name="Left Model File", subtype="FILE_PATH", default="",
        description="Optional left model (e.g. MANO_LEFT.pkl), used as it is for left hands "
                    "after an audit against the right model; empty: mirror the right model",
    )

    def draw(self, context):
        col = self.layout.column()
        col.prop(self, "model_path")
        col.prop(self, "model_path_left")


def get(context):
    """The preferences, or None when the add-on is registered outside the add-on system."""
    addon = context.preferences.addons.get(__package__)
    return None if addon is None else addon.preferences


classes = (MANO_AP_preferences,)
