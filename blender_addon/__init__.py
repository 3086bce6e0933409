"""MANO Hands: rigged MANO left and right hands in Blender.

Scripting interface (``bpy.ops.mano``): ``add_hand(side='RIGHT'|'LEFT'|'BOTH', model_path='')``,
``update_joints()``, ``set_pose(hand_pose=(15 x 3), global_orient=, transl=, values='', pca='')``,
``reset_pose()``, ``randomize_shape()``, ``reset_shape()``, ``mirror_pose()``,
``toggle_correctives(action=)``, ``export(preset=, filepath=)``; each acts on the active hand or
on ``target=<name>``. ``import_motion(filepath=, profile=, target=, frame_start=)`` keys MANO
parameters of any dataset profile on new hands or on the target.

Importing this package needs no Blender: ``bpy`` and the modules that use it are imported by
:func:`register`, so the bpy-free parts (``presets``, ``errors``) can be used and tested alone.
"""


def _classes() -> tuple:
    from . import export_operator, import_motion, operators, panel, preferences, properties

    return (*properties.classes, *preferences.classes, *operators.classes,
            *export_operator.classes, *import_motion.classes, *panel.classes)


def register():
    import bpy

    from . import properties

    for cls in _classes():
        bpy.utils.register_class(cls)
    properties.register_pointer()


def unregister():
    import bpy

    from . import properties

    properties.unregister_pointer()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
