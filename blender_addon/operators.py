"""Operators: gather settings, call the builder / hand functions, report domain errors."""

from __future__ import annotations

import re

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, \
    IntProperty, StringProperty

from . import builder, hand, models, preferences
from .core import mc
from .errors import HandError, MANOError

#: Errors a user can cause with inputs (bad files, missing paths, wrong parameters); anything
#: else is a bug and propagates with its traceback.
DOMAIN_ERRORS = (MANOError, mc.ModelFormatError, OSError)


def _target(context, name: str):
    ob = bpy.data.objects.get(name) if name else context.active_object
    if name and ob is None:
        raise HandError(f"no object named {name!r}")
    return hand.require_hand(ob)


class _HandOperator:
    """Mixin: ``target`` (a hand by name; empty = the active object) and error reporting."""

    target: StringProperty(name="Hand", description="Hand armature (empty: the active hand)",
                           default="", options={"SKIP_SAVE"})

    def execute(self, context):
        try:
            self.run(context, _target(context, self.target))
        except DOMAIN_ERRORS as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class MANO_OT_add_hand(bpy.types.Operator):
    """Add a rigged MANO hand (armature with a skinned mesh, shape keys and pose correctives)"""

    bl_idname = "mano.add_hand"
    bl_label = "Add MANO Hand"
    bl_options = {"REGISTER", "UNDO"}

    side: EnumProperty(name="Side", items=(
        ("RIGHT", "Right", "Right hand (MANO.R)"),
        ("LEFT", "Left", "Left hand (MANO.L)"),
        ("BOTH", "Both", "Right and left hands"),
    ), default="RIGHT")
    model_path: StringProperty(
        name="Model File", subtype="FILE_PATH", default="",
        description="MANO model file (.pkl or .npz); empty: the preferences' file, else the "
                    "bundled hand")

    def execute(self, context):
        prefs = preferences.get(context)
        sides = ("right", "left") if self.side == "BOTH" else (self.side.lower(),)
        try:
            chosen, notes = models.hand_models(
                sides, bpy.path.abspath(self.model_path) if self.model_path else "",
                *(bpy.path.abspath(p) if p else "" for p in
                  ((prefs.model_path, prefs.model_path_left) if prefs else ("", ""))))
            for note in notes:
                self.report({"WARNING"}, note)
            builder.build_hands(context, chosen, context.scene.cursor.location)
        except DOMAIN_ERRORS as e:
            self.report({"ERROR"}, f"MANO: {e}")
            return {"CANCELLED"}
        return {"FINISHED"}


class MANO_OT_update_joints(_HandOperator, bpy.types.Operator):
    """Move the bones to the joints J(beta) of the current beta_* shape keys"""

    bl_idname = "mano.update_joints"
    bl_label = "Update Joints"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, arm):
        hand.update_joints(arm, context, force=True)


def _numbers(text: str) -> np.ndarray:
    parts = [p for p in re.split(r"[\s,;]+", text.strip().strip("[]()")) if p]
    try:
        return np.array([float(p) for p in parts])
    except ValueError:
        raise HandError(f"not a list of numbers: {text[:60]!r}") from None


class MANO_OT_set_pose(_HandOperator, bpy.types.Operator):
    """Pose the hand from MANO parameters (axis-angle, or PCA coefficients)"""

    bl_idname = "mano.set_pose"
    bl_label = "Set MANO Pose"
    bl_options = {"REGISTER", "UNDO"}

    hand_pose: FloatVectorProperty(
        name="Hand Pose", size=(15, 3), default=[[0.0] * 3] * 15,
        description="Axis-angle of joints 1..15 in MANO order (15 x 3), radians")
    global_orient: FloatVectorProperty(name="Global Orientation", size=3,
                                       description="Axis-angle of the wrist, radians")
    transl: FloatVectorProperty(name="Translation", size=3, subtype="TRANSLATION",
                                description="MANO translation, metres")
    values: StringProperty(
        name="Values", default="",
        description="Instead of Hand Pose: 45 axis-angle numbers, or 48 with the global "
                    "orientation first (separated by spaces or commas)")
    pca: StringProperty(
        name="PCA Coefficients", default="",
        description="Instead of Hand Pose: 1 to 45 PCA coefficients; hand pose = "
                    "coeffs @ hands_components[:n] + hands_mean (smplx, flat_hand_mean=False)")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self, width=420)

    def draw(self, context):
        col = self.layout.column()
        for name in ("values", "pca", "global_orient", "transl", "hand_pose"):
            col.prop(self, name)

    def run(self, context, arm):
        go = np.array(self.global_orient)
        if self.pca.strip():
            if self.values.strip():
                raise HandError("give either PCA coefficients or values, not both")
            pose = hand.pose_from_pca(arm, _numbers(self.pca))
        elif self.values.strip():
            pose = _numbers(self.values)
            if pose.size == 48:
                if np.any(go):
                    raise HandError("48 values include the global orientation; "
                                         "do not give global_orient too")
                pose, go = pose[3:], pose[:3]
        else:
            pose = np.array(self.hand_pose).ravel()
        hand.set_pose(arm, pose, go, np.array(self.transl))


class MANO_OT_reset_pose(_HandOperator, bpy.types.Operator):
    """Put the hand back in its rest pose (flat hand, no translation)"""

    bl_idname = "mano.reset_pose"
    bl_label = "Reset Pose"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, arm):
        hand.reset_pose(arm)


class MANO_OT_randomize_shape(_HandOperator, bpy.types.Operator):
    """Give the hand random shape parameters (normal, times Scale) and move the joints"""

    bl_idname = "mano.randomize_shape"
    bl_label = "Randomize Shape"
    bl_options = {"REGISTER", "UNDO"}

    scale: FloatProperty(name="Scale", default=1.0, min=0.0, max=5.0)
    seed: IntProperty(name="Seed", default=-1, min=-1, description="-1: a new random shape")

    def run(self, context, arm):
        hand.randomize_shape(arm, self.scale, None if self.seed < 0 else self.seed)


class MANO_OT_reset_shape(_HandOperator, bpy.types.Operator):
    """Set all shape parameters to zero (the mean hand)"""

    bl_idname = "mano.reset_shape"
    bl_label = "Reset Shape"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context, arm):
        hand.set_betas(arm, np.zeros(hand.num_betas(arm)))


class MANO_OT_mirror_pose(_HandOperator, bpy.types.Operator):
    """Give the other hand the mirror image of this hand's pose"""

    bl_idname = "mano.mirror_pose"
    bl_label = "Mirror Pose to Other Hand"
    bl_options = {"REGISTER", "UNDO"}

    shape: BoolProperty(name="Copy Shape", default=True,
                        description="Also copy the shape parameters")

    def run(self, context, arm):
        hand.mirror_pose_to(arm, hand.other_hand(arm, context.scene), shape=self.shape)


class MANO_OT_toggle_correctives(_HandOperator, bpy.types.Operator):
    """Mute or unmute the pose-corrective drivers of the hand"""

    bl_idname = "mano.toggle_correctives"
    bl_label = "Toggle Pose Correctives"
    bl_options = {"REGISTER", "UNDO"}

    action: EnumProperty(name="Action", items=(
        ("TOGGLE", "Toggle", ""), ("ENABLE", "Enable", ""), ("DISABLE", "Disable", "")),
        default="TOGGLE")

    def run(self, context, arm):
        on = {"ENABLE": True, "DISABLE": False}.get(self.action,
                                                   not hand.correctives_enabled(arm))
        props = getattr(arm, "mano", None)
        if props is not None and props.use_correctives != on:
            props.use_correctives = on  # its update callback applies it
        else:
            hand.set_correctives(arm, on)


classes = (
    MANO_OT_add_hand,
    MANO_OT_update_joints,
    MANO_OT_set_pose,
    MANO_OT_reset_pose,
    MANO_OT_randomize_shape,
    MANO_OT_reset_shape,
    MANO_OT_mirror_pose,
    MANO_OT_toggle_correctives,
)
