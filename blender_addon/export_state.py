"""The scene state an export needs, set for the export and restored exactly after.

- selection: the hand's armature and mesh only, object mode, both visible;
- placement: the armature object at the identity (files hold the hand in its MANO model frame);
- correctives: unmuted whatever the panel's toggle says;
- animation: the action shifted so its first frame is frame 0 (t = 0 in every file), the scene
  range set to it, and a rest key at frame -1 where the scene stands while exporting, so node
  transforms (and glTF's default morph weights) hold the rest pose and the motion is only in
  the clip;
- bake_shape: the shaped hand (current beta values) as the Basis and every key moved with it,
  beta values 0, so the beta keys stay deltas and files show the shaped hand at rest.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix

from . import keyframes
from .core import naming

#: Object transform channels and their identity values.
_TRANSFORM_CHANNELS = {
    "location": (0.0, 0.0, 0.0), "rotation_euler": (0.0, 0.0, 0.0),
    "rotation_quaternion": (1.0, 0.0, 0.0, 0.0), "rotation_axis_angle": (0.0, 0.0, 1.0, 0.0),
    "scale": (1.0, 1.0, 1.0), "delta_location": (0.0, 0.0, 0.0),
    "delta_rotation_euler": (0.0, 0.0, 0.0), "delta_rotation_quaternion": (1.0, 0.0, 0.0, 0.0),
    "delta_scale": (1.0, 1.0, 1.0),
}
#: Frame the scene stands on during an animated export: the rest key's.
REST_FRAME = -1
_KEY_PROPS = ("co", "handle_left", "handle_right")


def _rest_value(data_path: str, index: int) -> float | None:
    """The rest value of an animated pose channel, or None for channels with no rest."""
    prop = data_path.rsplit(".", 1)[-1]
    if prop in ("rotation_quaternion", "rotation_axis_angle"):
        return 1.0 if index == (0 if prop == "rotation_quaternion" else 2) else 0.0
    return {"location": 0.0, "rotation_euler": 0.0, "scale": 1.0}.get(prop)


class ExportState:
    """Context manager: ``with ExportState(context, arm, mesh, bake_shape=True): export(...)``."""

    def __init__(self, context, armature_obj, mesh_obj, *, bake_shape: bool = False):
        self.context = context
        self.arm, self.mesh = armature_obj, mesh_obj
        self.bake_shape = bake_shape

    # ------------------------------------------------------------------ enter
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
        self._unmute_correctives()
        self.saved_keys, self.saved_range, self.saved_shape = [], None, None
        try:
            self._rest_frame_animation(scene)
            self.saved_shape = self._bake_shape() if self.bake_shape else None
        except BaseException:
            self.__exit__(None, None, None)
            raise
        # stand on the rest frame when animated (frame_set, since frame_current is clamped to
        # the range); else re-evaluate the current frame for the drivers that were muted
        scene.frame_set(REST_FRAME if self.saved_range is not None else scene.frame_current)
        return self

    def _unmute_correctives(self) -> None:
        keys = self.mesh.data.shape_keys
        self.key_mutes, self.driver_mutes = [], []
        if keys is None:
            return
        for kb in keys.key_blocks:
            if kb.mute:
                self.key_mutes.append((kb, kb.value))
                kb.mute = False
        if keys.animation_data is not None:
            for fc in keys.animation_data.drivers:
                if fc.mute:
                    self.driver_mutes.append(fc)
                    fc.mute = False

    def _rest_frame_animation(self, scene) -> None:
        """Shift the action to start at frame 0 and add rest keys at REST_FRAME (saved first)."""
        ad = self.arm.animation_data
        fcurves = keyframes.action_fcurves(self.arm)
        if not fcurves:
            return
        action = ad.action
        start, end = (float(f) for f in action.frame_range)
        self.saved_range = (action.use_frame_range, action.frame_start, action.frame_end)
        for fc in fcurves:
            kp = fc.keyframe_points
            saved = {}
            for prop in _KEY_PROPS:
                buf = np.empty(2 * len(kp), np.float32)
                kp.foreach_get(prop, buf)
                saved[prop] = buf
            for prop, buf in saved.items():
                shifted = buf.copy()
                shifted[0::2] -= start
                kp.foreach_set(prop, shifted)
            rest = _rest_value(fc.data_path, fc.array_index)
            if rest is not None:
                kp.insert(REST_FRAME, rest, options={"FAST"})
            self.saved_keys.append((fc, saved, rest is not None))
            fc.update()
        action.use_frame_range = True
        action.frame_start, action.frame_end = 0.0, end - start
        scene.frame_start, scene.frame_end = 0, int(round(end - start))

    def _bake_shape(self):
        """Move every shape key (and the mesh) by the current beta offset; returns what to restore."""
        keys = self.mesh.data.shape_keys
        if keys is None:
            return None
        blocks = keys.key_blocks
        betas = [blocks[n] for n in (naming.beta_key(i) for i in range(naming.NUM_BETAS))
                 if n in blocks]
        values = np.array([kb.value for kb in betas])
        if not values.any():
            return None
        nv = len(self.mesh.data.vertices)

        def co_of(data):
            buf = np.empty(3 * nv, np.float32)
            data.foreach_get("co", buf)
            return buf

        saved = {kb.name: co_of(kb.data) for kb in blocks}
        saved_mesh = co_of(self.mesh.data.vertices)
        basis = saved[keys.reference_key.name].astype(float)
        offset = sum(v * (saved[kb.name] - basis) for v, kb in zip(values, betas))
        for kb in blocks:
            kb.data.foreach_set("co", (saved[kb.name] + offset).astype(np.float32))
        self.mesh.data.vertices.foreach_set("co", (basis + offset).astype(np.float32))
        self.mesh.data.update()
        for kb in betas:
            kb.value = 0.0
        return saved, saved_mesh, list(zip(betas, values))

    # ------------------------------------------------------------------ exit
    def __exit__(self, *exc):
        if self.saved_shape is not None:
            saved, saved_mesh, values = self.saved_shape
            for kb in self.mesh.data.shape_keys.key_blocks:
                kb.data.foreach_set("co", saved[kb.name])
            self.mesh.data.vertices.foreach_set("co", saved_mesh)
            self.mesh.data.update()
            for kb, v in values:
                kb.value = float(v)
        for fc, saved, inserted in self.saved_keys:
            kp = fc.keyframe_points
            if inserted:  # the rest key is the only one before frame 0
                kp.remove(kp[0])
            for prop, buf in saved.items():
                kp.foreach_set(prop, buf)
            fc.update()
        if self.saved_range is not None:
            action = self.arm.animation_data.action
            action.use_frame_range = self.saved_range[0]
            action.frame_start, action.frame_end = self.saved_range[1], self.saved_range[2]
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
