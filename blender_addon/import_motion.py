"""Import a motion: MANO parameters of any profile (``mano_core.read_params``) keyed on hands.

``bpy.ops.mano.import_motion(filepath, profile='canonical', target='', frame_start=1,
model_path='', options='')`` reads the file, creates the hands it holds (both for two-hand data) or uses
``target``, sets beta (the joints follow), keys the bones for every frame (row ``t`` at
``frame_start + frames[t]``) and sets the scene's frame range; the correctives follow through
their drivers. Everything is read and checked before the scene changes; a failure after that
removes what was created and restores the target, so a bad file leaves the scene unchanged.
"""

from __future__ import annotations

import importlib
import os
import re

import bpy
import numpy as np
from bpy.props import EnumProperty, IntProperty, StringProperty

from . import builder, hand, keyframes, models, preferences
from .core import mc
from .errors import HandError, MANOError

_profiles = importlib.import_module(mc.__name__ + ".profiles")
#: Errors a user can cause with a file: refused with a message, the scene unchanged.
FILE_ERRORS = (MANOError, mc.ModelFormatError, OSError, ValueError, ImportError)


def _profile_items(self, context):
    return [(p, p, _profiles.summary(p)) for p in _profiles.PROFILES]


def read_hands(filepath: str, profile: str, model_path: str = "", prefs=None,
               options: str = "") -> tuple:
    """``({side: HandParams}, {side: HandModel})`` for the file, read before any change.

    options : profile options as text, ``"use_pca=false, ncomps=12"``.
    """
    if not filepath:
        raise HandError("filepath: no file given")
    right, left = models.hand_models(
        ("right", "left"), bpy.path.abspath(model_path) if model_path else "",
        *(bpy.path.abspath(p) if p else "" for p in
          ((prefs.model_path, prefs.model_path_left) if prefs else ("", ""))))[0]
    opts = _profiles.parse_options(t for t in re.split(r"[,;\s]+", options.strip()) if t)
    hands = mc.read_params(bpy.path.abspath(filepath), profile, model=right, left_model=left,
                           **opts)
    chosen = {}
    for side, p in hands.items():
        m = right if side == "right" else left
        chosen[side] = p.model_for(m)
        if np.abs(p.betas).max(initial=0.0) > builder.BETA_RANGE:
            raise HandError(f"{side} hand: betas beyond +-{builder.BETA_RANGE:g} (the shape-key "
                            "limit)")
        if p.betas.shape[-1] != m.num_betas:
            raise HandError(f"{side} hand: {p.betas.shape[-1]} betas, the model has "
                            f"{m.num_betas}")
    return hands, chosen


def import_motion(context, filepath: str, profile: str = "canonical", target: str = "",
                  frame_start: int = 1, model_path: str = "", options: str = "") -> tuple:
    """Key the file's motion on hands; returns ``(armatures, messages)``."""
    hands, chosen = read_hands(filepath, profile, model_path, preferences.get(context), options)
    notes = []
    if target:
        arm = bpy.data.objects.get(target)
        if arm is None:
            raise HandError(f"no object named {target!r}")
        arm = hand.require_hand(arm)
        side = hand.side_of(arm)
        if side not in hands:
            raise HandError(f"{os.path.basename(filepath)} holds no {side} hand "
                            f"(it has: {', '.join(hands)}) for {arm.name}")
        if hands[side].v_template is not None:
            raise HandError(f"{side} hand: the file has a subject template; import it into a "
                            "new hand (empty target) so the mesh is built from it")
        hands = {side: hands[side]}
    order = [s for s in ("right", "left") if s in hands]
    for side in order:
        if hands[side].betas.ndim == 2:
            notes.append(f"{side} hand: betas vary per frame; using their mean")
    scene = context.scene
    saved_range = (scene.frame_start, scene.frame_end, scene.frame_current)
    saved = None
    created = []
    try:
        if target:
            saved = (arm, hand.get_betas(arm),
                     arm.animation_data.action if arm.animation_data else None)
            arms = {side: arm}
        else:
            built = builder.build_hands(context, [chosen[s] for s in order],
                                        scene.cursor.location)
            created = built
            arms = dict(zip(order, built))
        end = frame_start
        for side in order:
            p, a = hands[side], arms[side]
            hand.set_betas(a, p.betas if p.betas.ndim == 1 else p.betas.mean(0))
            keyframes.keyframe_motion(a, p.hand_pose, p.global_orient, p.transl,
                                      frame_start=frame_start, frames=p.frames)
            end = max(end, frame_start + (p.num_frames - 1 if p.frames is None
                                          else int(p.frames[-1])))
        scene.frame_start, scene.frame_end = frame_start, end
        scene.frame_set(frame_start)
    except BaseException:
        for a in reversed(created):
            builder.remove_hand(a)
        if saved is not None:
            a, betas, action = saved
            new = a.animation_data.action if a.animation_data else None
            if a.animation_data:
                a.animation_data.action = action
            if new is not None and new is not action and new.users == 0:
                bpy.data.actions.remove(new)
            hand.set_betas(a, betas)
        scene.frame_start, scene.frame_end = saved_range[:2]
        scene.frame_set(saved_range[2])
        raise
    return [arms[s] for s in order], notes


class MANO_OT_import_motion(bpy.types.Operator):
    """Import MANO parameters of a dataset or library as a motion of rigged hands"""

    bl_idname = "mano.import_motion"
    bl_label = "Import MANO Motion"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="File", subtype="FILE_PATH", default="",
                             description="Parameter file (or folder of per-frame files)")
    profile: EnumProperty(name="Profile", items=_profile_items,
                          description="How the file stores MANO parameters")
    target: StringProperty(name="Hand", default="", options={"SKIP_SAVE"},
                           description="Hand to animate (empty: create the hands in the file)")
    frame_start: IntProperty(name="Start Frame", default=1,
                             description="Scene frame of the motion's first frame")
    model_path: StringProperty(name="Model File", subtype="FILE_PATH", default="",
                               description="MANO model (empty: the preferences', else bundled)")
    options: StringProperty(name="Options", default="",
                            description="Profile options, e.g. 'use_pca=false, ncomps=12' "
                                        "(see docs/conventions.md)")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        import warnings

        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                arms, notes = import_motion(context, self.filepath, self.profile, self.target,
                                            self.frame_start, self.model_path, self.options)
        except FILE_ERRORS as e:
            self.report({"ERROR"}, f"MANO: {e}")
            return {"CANCELLED"}
        for msg in notes + [str(w.message) for w in caught]:
            self.report({"WARNING"}, msg)
        self.report({"INFO"}, f"MANO: keyed {', '.join(a.name for a in arms)}")
        return {"FINISHED"}


classes = (MANO_OT_import_motion,)
