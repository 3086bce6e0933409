"""Read an FBX file back with Blender's own importer into an emptied scene and play it.

Independent of the add-on: only ``bpy.ops.import_scene.fbx`` and the depsgraph are used.
``bpy`` is imported when used, after the session fixture has set up Blender.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def empty_scene() -> None:
    """Remove every object, mesh, armature and action."""
    import bpy

    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures, bpy.data.actions):
        for idb in list(coll):
            coll.remove(idb)


@dataclass
class FbxHand:
    """What the importer made of a hand file.

    bones : bone names in file order; shape_keys : key names after 'Basis';
    num_verts : V; frame_range : (first, last) keyed frame, or None without animation;
    shape_key_animated : whether the shape keys carry an action.
    """

    armature: object
    mesh: object
    bones: list[str]
    shape_keys: list[str]
    num_verts: int
    frame_range: tuple[int, int] | None
    shape_key_animated: bool

    def world_vertices(self) -> np.ndarray:
        """Evaluated mesh vertices ``(V, 3)`` in world space at the current frame."""
        import bpy

        dg = bpy.context.evaluated_depsgraph_get()
        ev = self.mesh.evaluated_get(dg)
        me = ev.to_mesh()
        try:
            co = np.empty(3 * len(me.vertices))
            me.vertices.foreach_get("co", co)
        finally:
            ev.to_mesh_clear()
        m = np.array(ev.matrix_world)
        return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]

    def play(self, frames) -> np.ndarray:
        """World vertices at each frame: ``(len(frames), V, 3)``."""
        import bpy

        scene = bpy.context.scene
        out = []
        for f in frames:
            scene.frame_set(int(f))
            out.append(self.world_vertices())
        return np.stack(out)


def import_fbx(path, **import_options) -> FbxHand:
    """Empty the scene, import ``path`` and describe the one armature and mesh it holds."""
    import bpy

    empty_scene()
    res = bpy.ops.import_scene.fbx(filepath=str(path), **import_options)
    if "FINISHED" not in res:
        raise RuntimeError(f"FBX import of {path} failed: {res}")
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    if len(arms) != 1 or len(meshes) != 1:
        raise RuntimeError(f"expected one armature and one mesh, got {len(arms)} and {len(meshes)}")
    arm, mesh = arms[0], meshes[0]
    keys = mesh.data.shape_keys
    names = [kb.name for kb in keys.key_blocks][1:] if keys else []
    action = arm.animation_data.action if arm.animation_data else None
    frame_range = None
    if action is not None:
        a, b = action.frame_range
        frame_range = (int(round(a)), int(round(b)))
    sk_anim = bool(keys and keys.animation_data and keys.animation_data.action)
    return FbxHand(arm, mesh, [b.name for b in arm.data.bones], names, len(mesh.data.vertices),
                   frame_range, sk_anim)


def fbx_summary(path) -> dict:
    """Header facts of an FBX file from Blender's bundled binary parser (no importer).

    Returns ``{'version', 'global': {name: value}, 'objects': {(type, subtype): count},
    'limb_names': [...], 'shape_names': [...], 'nulls': {name: {property: value}}}`` where
    ``nulls`` holds the Lcl Translation / Rotation / Scaling of each Null model.
    """
    from io_scene_fbx import parse_fbx

    root, version = parse_fbx.parse(str(path))
    top = {e.id: e for e in root.elems}
    p70 = next(e for e in top[b"GlobalSettings"].elems if e.id == b"Properties70")
    settings = {p.props[0].decode(): (p.props[4] if len(p.props) == 5 else p.props[4:])
                for p in p70.elems}
    counts: dict = {}
    limbs, shapes, nulls = [], [], {}
    for e in top[b"Objects"].elems:
        kind = (e.id.decode(), e.props[2].decode() if len(e.props) > 2 else "")
        counts[kind] = counts.get(kind, 0) + 1
        name = e.props[1].split(b"\x00\x01")[0].decode() if len(e.props) > 1 else ""
        if kind == ("Model", "LimbNode"):
            limbs.append(name)
        elif kind == ("Deformer", "BlendShapeChannel"):
            shapes.append(name)
        elif kind == ("Model", "Null"):
            props = next((x for x in e.elems if x.id == b"Properties70"), None)
            nulls[name] = {p.props[0].decode(): list(p.props[4:])
                           for p in (props.elems if props is not None else ())
                           if p.props[0].startswith(b"Lcl ")}
    return {"version": version, "global": settings, "objects": counts,
            "limb_names": limbs, "shape_names": shapes, "nulls": nulls}
