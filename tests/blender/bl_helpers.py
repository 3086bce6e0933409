"""Helpers for Blender tests: evaluated vertices, datablock counts, independent pose conversion."""

from __future__ import annotations

import numpy as np


def evaluated_vertices(bpy, mesh_obj) -> np.ndarray:
    """Vertices (V, 3) of the depsgraph-evaluated mesh, in the mesh object's space."""
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    ev = mesh_obj.evaluated_get(dg)
    buf = np.empty(len(ev.data.vertices) * 3, np.float32)
    ev.data.vertices.foreach_get("co", buf)
    return buf.reshape(-1, 3).astype(float)


def datablock_counts(bpy) -> dict:
    d = bpy.data
    return {name: len(getattr(d, name)) for name in
            ("objects", "meshes", "armatures", "actions", "shape_keys", "collections")}


def hand_objects(bpy, side: str):
    suffix = ".R" if side == "right" else ".L"
    return bpy.data.objects["MANO" + suffix], bpy.data.objects["MANO_mesh" + suffix]


def set_pose_independently(arm, side, hand_pose, global_orient, transl):
    """Write pose-bone quaternions Q = B^T R B with scipy's rotations (not mano_core.rig)."""
    from scipy.spatial.transform import Rotation

    from mano_core.naming import bone_name

    aa = np.concatenate([global_orient, hand_pose]).reshape(16, 3)
    for k in range(16):
        pb = arm.pose.bones[bone_name(k, side)]
        b = np.array(arm.data.bones[pb.name].matrix_local)[:3, :3]
        q = Rotation.from_matrix(b.T @ Rotation.from_rotvec(aa[k]).as_matrix() @ b).as_quat()
        pb.rotation_mode = "QUATERNION"
        pb.rotation_quaternion = (q[3], q[0], q[1], q[2])
        pb.location = b.T @ transl if k == 0 else (0.0, 0.0, 0.0)


def random_params(rng, beta_scale=1.0, pose_scale=0.5):
    return (rng.normal(size=10) * beta_scale, rng.normal(size=45) * pose_scale,
            rng.normal(size=3) * 0.8, rng.normal(size=3) * 0.05)


class RecordingLayout:
    """A stand-in for ``bpy.types.UILayout`` that records what a ``draw()`` asks for.

    Every call lands in the shared ``log`` as ``(method, args, kwargs, returned)``; ``operator``
    returns a namespace whose attributes the draw code sets (the operator's properties).
    """

    def __init__(self, log: list | None = None):
        self.log = [] if log is None else log

    def _record(self, method, args, kwargs, returned=None):
        self.log.append((method, args, kwargs, returned))
        return returned

    def box(self):
        return self._record("box", (), {}, RecordingLayout(self.log))

    def row(self, **kwargs):
        return self._record("row", (), kwargs, RecordingLayout(self.log))

    def column(self, **kwargs):
        return self._record("column", (), kwargs, RecordingLayout(self.log))

    def label(self, **kwargs):
        self._record("label", (), kwargs)

    def prop(self, data, prop, **kwargs):
        self._record("prop", (data, prop), kwargs)

    def operator(self, idname, **kwargs):
        import types

        return self._record("operator", (idname,), kwargs, types.SimpleNamespace())

    def calls(self, method):
        return [entry for entry in self.log if entry[0] == method]
