"""Keying MANO motions on a hand's bones, and F-curve access that works on Blender 4.2-5.x.

Blender 4.4 introduced slotted actions (``Action.fcurve_ensure_for_datablock``, channel bags);
5.0 added its ``group_name`` argument and removed ``Action.fcurves``. The helpers here pick what
the running Blender has, by feature rather than by version number.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import hand
from .core import mc, rig


def _ensure_takes_group() -> bool:
    fn = bpy.types.Action.bl_rna.functions.get("fcurve_ensure_for_datablock")
    return fn is not None and "group_name" in fn.parameters


def ensure_fcurve(action, obj, data_path: str, index: int, group: str):
    """The F-curve ``data_path[index]`` of ``action`` for ``obj``, created if needed, in ``group``
    where the running Blender can say so."""
    if hasattr(action, "fcurve_ensure_for_datablock"):  # Blender 4.4+ (slotted actions)
        if _ensure_takes_group():  # 5.0+
            return action.fcurve_ensure_for_datablock(obj, data_path, index=index,
                                                      group_name=group)
        return action.fcurve_ensure_for_datablock(obj, data_path, index=index)
    fc = action.fcurves.find(data_path, index=index)
    return fc or action.fcurves.new(data_path, index=index, action_group=group)


def action_fcurves(obj) -> list:
    """The F-curves animating ``obj`` through its active action (its slot's, on 4.4+)."""
    ad = obj.animation_data
    if ad is None or ad.action is None:
        return []
    if hasattr(ad, "action_slot"):  # Blender 4.4+
        from bpy_extras import anim_utils

        bag = anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
        return [] if bag is None else list(bag.fcurves)
    return list(ad.action.fcurves)


def set_linear_keys(fc, frames: np.ndarray, values: np.ndarray) -> None:
    """Replace the keys of F-curve ``fc`` by linear keys ``(frames, values)``, both (T,)."""
    kp = fc.keyframe_points
    kp.clear()
    kp.add(len(frames))
    kp.foreach_set("co", np.column_stack([frames, values]).astype(np.float32).ravel())
    linear = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value
    kp.foreach_set("interpolation", np.full(len(frames), linear, dtype=np.int32))
    fc.update()


def keyframe_motion(armature_obj, hand_pose, global_orient, transl, frame_start: int = 1,
                    frames=None):
    """Key a MANO motion on a hand: frame ``frame_start + t`` gets parameters ``t``, or
    ``frame_start + frames[t]`` with ``frames`` (T,) increasing ints (source frames without data
    left out; Blender interpolates across the gaps).

    hand_pose : (T, 45), global_orient : (T, 3), transl : (T, 3), in this hand's own MANO
    frame (mirror right-hand parameters for a left hand first: ``HandParams.mirrored``). Bone
    quaternions are ``Q_k = B_k^T R_k B_k`` with ``B_k`` read from the bones' rest matrices and
    the wrist location is ``B_0^T transl``; keys are linear, quaternion signs kept continuous.
    Sets the scene's frame range to the motion. Returns the action. Raises ValueError naming a
    bad argument before anything is changed.
    """
    hand_pose = mc.validate.float_array("hand_pose", hand_pose, (None, mc.naming.NUM_POSE))
    t = hand_pose.shape[0]
    if t == 0:
        raise ValueError("hand_pose: the motion needs at least one frame")
    global_orient = mc.validate.float_array("global_orient", global_orient, (t, 3))
    transl = mc.validate.float_array("transl", transl, (t, 3))
    names = hand.bone_names(armature_obj)
    rest = hand.rest_orientations(armature_obj)  # (16, 3, 3)
    quats = rig.pose_to_bone_quats(hand_pose, global_orient, rest)  # (T, 16, 4)
    flip = np.sum(quats[1:] * quats[:-1], axis=-1) < 0  # keep consecutive keys on one side
    signs = np.concatenate([np.ones((1, 16)), np.where(np.cumsum(flip, axis=0) % 2, -1.0, 1.0)])
    quats = quats * signs[..., None]
    loc = rig.transl_to_wrist_location(transl, rest[0])  # (T, 3)
    offsets = np.arange(t) if frames is None else np.asarray(frames)
    if offsets.shape != (t,) or offsets.dtype.kind not in "iu" or np.any(np.diff(offsets) <= 0):
        raise ValueError(f"frames: expected {t} increasing integers, got {offsets!r:.80}")
    frames = frame_start + offsets.astype(float)

    ad = armature_obj.animation_data or armature_obj.animation_data_create()
    action = bpy.data.actions.new(f"{armature_obj.name}_motion")
    ad.action = action
    for k, name in enumerate(names):
        pb = armature_obj.pose.bones[name]
        pb.rotation_mode = "QUATERNION"
        path = f'pose.bones["{name}"]'
        for i in range(4):
            set_linear_keys(ensure_fcurve(action, armature_obj, path + ".rotation_quaternion", i,
                                          name), frames, quats[:, k, i])
        if k == 0:
            for i in range(3):
                set_linear_keys(ensure_fcurve(action, armature_obj, path + ".location", i, name),
                                frames, loc[:, i])
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frame_start, int(frames[-1])
    scene.frame_set(frame_start)
    return action
