"""MANO Hands: rigged MANO left and right hands in Blender.

Scripting interface (``bpy.ops.mano``): ``add_hand(side='RIGHT'|'LEFT'|'BOTH', model_path='')``,
``update_joints()``, ``set_pose(hand_pose=(15 x 3), global_orient=, transl=, values='', pca='')``,
``reset_pose()``, ``randomize_shape()``, ``reset_shape()``, ``mirror_pose()``,
``toggle_correctives(action=)``; each acts on the active hand or on ``target=<name>``.
"""

import bpy

from . import export, operators, panel, preferences, properties

_classes = (
    *properties.classes,
    *preferences.classes,
    *operators.classes,
    *export.classes,
    *panel.classes,
)


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    properties.register_pointer()


def unregister():
    properties.unregister_pointer()
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
