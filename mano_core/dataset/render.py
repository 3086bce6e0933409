"""Rendering samples in Blender (the ``bpy`` wheel): RGB, depth and a hand mask per sample.

The only module of ``mano_core`` that imports Blender; render workers import it, ``import
mano_core`` never does. One :class:`RenderSession` per worker builds the hands once with the
add-on's builder, then renders many samples by changing betas, pose, camera, lights and skin in
place (no scene rebuild per image).

- RGB: Cycles on the CPU, ``samples`` per pixel, denoised (OpenImageDenoise, fast prefilter
  of its albedo and normal guides), "Standard" view
  transform, written by Blender as an 8-bit PNG (its bytes are stored as they are).
- Depth: Cycles' depth pass (distance along the optical axis, metres); background 0.
- Mask: the object-index pass, each hand mesh's ``pass_index`` set to 1 (right) or 2 (left).
- Lights: three point lights placed around the camera, random colour of the world
  background, skin tone between a light and a dark albedo; no downloaded assets.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..naming import SIDES
from .labels import Labels

__all__ = ["RenderSession", "blender_camera_matrix", "import_bpy"]

SKIN_LIGHT = np.array([0.85, 0.62, 0.50])  # linear albedo of light and dark skin
SKIN_DARK = np.array([0.20, 0.10, 0.06])
_BACKGROUND_DEPTH = 1e9  # Cycles writes 1e10 where no surface is hit


def import_bpy():
    """``bpy``, with a private user folder (``BLENDER_USER_RESOURCES``) unless one is set."""
    if "bpy" not in sys.modules and not os.environ.get("BLENDER_USER_RESOURCES"):
        os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="mano_blender_")
    import bpy

    return bpy


def import_addon():
    """The MANO add-on's package: an enabled installed copy, else this source tree's
    ``blender_addon`` (as ``scripts/make_hands.py`` does; nothing is registered here)."""
    for name, mod in list(sys.modules.items()):
        if name.startswith("bl_ext.") and name.endswith(".mano_hands") and hasattr(mod, "builder"):
            return mod
    root = Path(__file__).resolve().parents[2]
    if (root / "blender_addon").is_dir() and str(root) not in sys.path:
        sys.path.insert(0, str(root))
    pkg = importlib.import_module("blender_addon")
    importlib.import_module("blender_addon.builder")
    importlib.import_module("blender_addon.hand")
    return pkg


def _addon_model(addon, model):
    """``model`` as the add-on's own ``HandModel`` (an installed extension bundles its own copy
    of mano_core, whose class is not this one)."""
    cls = addon.builder.mc.HandModel
    if isinstance(model, cls):
        return model
    return cls(**{f.name: getattr(model, f.name) for f in dataclasses.fields(model)})


def blender_camera_matrix(extrinsics: np.ndarray) -> np.ndarray:
    """Blender camera object's world matrix (4, 4) for OpenCV extrinsics (world -> camera).

    Blender's camera looks down its -z with y up; OpenCV's down +z with y down.
    """
    return np.linalg.inv(extrinsics) @ np.diag([1.0, -1.0, -1.0, 1.0])


def _clear_scene(bpy) -> None:
    """Remove every object and the data this module makes (one session per process)."""
    if bpy.context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures, bpy.data.materials,
                 bpy.data.cameras, bpy.data.lights, bpy.data.worlds, bpy.data.node_groups,
                 bpy.data.actions):
        for idb in list(coll):
            coll.remove(idb)


class RenderSession:
    """A Blender scene with the hands of ``models`` ({side: HandModel}) that renders samples.

    resolution : image width = height; samples : Cycles samples per pixel; threads : CPU
    threads for Cycles (0: all).
    """

    def __init__(self, models: dict, resolution: int, samples: int, threads: int = 0) -> None:
        bpy = self.bpy = import_bpy()
        addon = self.addon = import_addon()
        _clear_scene(bpy)
        self.sides = tuple(s for s in SIDES if s in models)
        self.res = int(resolution)
        self.tmp = Path(tempfile.mkdtemp(prefix="mano_render_"))
        ctx = bpy.context
        scene = self.scene = ctx.scene
        arms = addon.builder.build_hands(ctx, [_addon_model(addon, models[s])
                                               for s in self.sides])
        self.arms = dict(zip(self.sides, arms))
        self.materials = {}
        for side, arm in self.arms.items():
            mesh = addon.hand.mesh_of(arm)
            mesh.pass_index = SIDES.index(side) + 1
            self.materials[side] = self._skin_material(mesh, f"skin_{side}")
        cam_data = bpy.data.cameras.new("camera")
        cam_data.sensor_fit = "HORIZONTAL"
        cam_data.sensor_width = 36.0
        cam_data.clip_start, cam_data.clip_end = 0.01, 100.0
        self.camera = bpy.data.objects.new("camera", cam_data)
        scene.collection.objects.link(self.camera)
        scene.camera = self.camera
        self.lights = []
        for i in range(3):
            light = bpy.data.lights.new(f"light{i}", "POINT")
            light.shadow_soft_size = 0.15
            ob = bpy.data.objects.new(f"light{i}", light)
            scene.collection.objects.link(ob)
            self.lights.append(ob)
        world = bpy.data.worlds.new("world")  # node-based, like every new world since 5.0
        if world.node_tree is None:
            world.use_nodes = True
        scene.world = world
        self.background = world.node_tree.nodes["Background"]
        self._settings(samples, threads)
        self._outputs()

    # ------------------------------------------------------------------ set-up
    def _skin_material(self, mesh_obj, name):
        mat = self.bpy.data.materials.new(name)
        if mat.node_tree is None:  # Blender before 5.0
            mat.use_nodes = True
        bsdf = mat.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Roughness"].default_value = 0.55
        mesh_obj.data.materials.clear()
        mesh_obj.data.materials.append(mat)
        return bsdf

    def _settings(self, samples: int, threads: int) -> None:
        scene, r = self.scene, self.scene.render
        r.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = int(samples)
        scene.cycles.use_adaptive_sampling = False
        scene.cycles.use_denoising = True
        scene.cycles.denoiser = "OPENIMAGEDENOISE"
        # the ACCURATE prefilter of the albedo and normal passes took ~1 s of a 1.4 s image
        # at 256^2 and 16 samples; FAST brings the whole image to ~0.4 s
        scene.cycles.denoising_prefilter = "FAST"
        scene.cycles.max_bounces = 4
        r.resolution_x = r.resolution_y = self.res
        r.resolution_percentage = 100
        r.pixel_aspect_x = r.pixel_aspect_y = 1.0
        r.film_transparent = False
        r.threads_mode = "FIXED" if threads else "AUTO"
        if threads:
            r.threads = int(threads)
        scene.view_settings.view_transform = "Standard"
        scene.view_settings.look = "None"
        scene.view_settings.exposure = 0.0
        scene.view_settings.gamma = 1.0
        img = r.image_settings
        img.file_format, img.color_mode, img.color_depth = "PNG", "RGB", "8"
        img.compression = 15
        r.filepath = str(self.tmp / "rgb.png")
        vl = scene.view_layers[0]
        vl.use_pass_z = True
        vl.use_pass_object_index = True

    def _outputs(self) -> None:
        """Compositor: depth and object index to single-layer float EXR files in ``tmp``."""
        bpy = self.bpy
        tree = bpy.data.node_groups.new("outputs", "CompositorNodeTree")
        self.scene.compositing_node_group = tree
        layers = tree.nodes.new("CompositorNodeRLayers")
        out = tree.nodes.new("CompositorNodeOutputFile")
        out.directory = str(self.tmp)
        out.file_name = "pass_"
        out.format.media_type = "IMAGE"
        out.format.file_format = "OPEN_EXR"
        out.format.color_depth = "32"
        out.format.exr_codec = "NONE"
        out.file_output_items.clear()
        for item, socket in (("Depth", "Depth"), ("Index", "Object Index")):
            out.file_output_items.new("FLOAT", item)
            tree.links.new(layers.outputs[socket], out.inputs[item])
        self.pass_files = {"depth": self.tmp / "pass_Depth.exr",
                           "index": self.tmp / "pass_Index.exr"}

    # ------------------------------------------------------------------ per sample
    def pose(self, lab: Labels, row: int) -> None:
        """Put the scene in the state of sample ``row`` of ``lab`` (hands, camera, look)."""
        hand = self.addon.hand
        for side, arm in self.arms.items():
            h = lab.hands[side]
            hand.set_betas(arm, h.betas[row])
            hand.set_pose(arm, h.hand_pose[row], h.global_orient[row], h.transl[row])
        cam = self.camera
        cam.matrix_world = self._matrix(blender_camera_matrix(lab.extrinsics[row]))
        k = lab.K[row]
        cam.data.lens = k[0, 0] * cam.data.sensor_width / self.res
        cam.data.shift_x = (self.res / 2 - k[0, 2]) / self.res
        cam.data.shift_y = (k[1, 2] - self.res / 2) / self.res
        look = {name: v[row] for name, v in lab.look.items()}
        cam_to_world = np.linalg.inv(lab.extrinsics[row])
        centre = np.mean([lab.hands[s].transl[row] for s in self.sides], 0)
        eye = cam_to_world[:3, 3]
        reach = np.linalg.norm(eye - centre)
        for ob, (az, el, power) in zip(self.lights, look["lights"]):
            d = np.array([np.cos(el) * np.sin(az), -np.sin(el), -np.cos(el) * np.cos(az)])
            ob.location = eye + cam_to_world[:3, :3] @ d * (0.6 * reach) + \
                cam_to_world[:3, :3] @ np.array([0.0, 0.0, 0.4 * reach])
            ob.data.energy = float(10.0 + 90.0 * power) * reach ** 2
        tone = SKIN_LIGHT + (SKIN_DARK - SKIN_LIGHT) * float(look["skin"])
        for bsdf in self.materials.values():
            bsdf.inputs["Base Color"].default_value = (*tone, 1.0)
        self.background.inputs["Color"].default_value = (*(0.05 + 0.5 * look["world"]), 1.0)
        self.background.inputs["Strength"].default_value = 1.0
        self.scene.cycles.seed = int(look["seed"])

    def render(self, lab: Labels, row: int) -> dict:
        """Render sample ``row``: ``{'image_png': bytes, 'image' (H, W, 3) uint8, 'depth' (H, W)
        float32 metres (0 background), 'mask' (H, W) uint8}``."""
        bpy = self.bpy
        self.pose(lab, row)
        for p in (*self.pass_files.values(), Path(self.scene.render.filepath)):
            p.unlink(missing_ok=True)
        bpy.ops.render.render(write_still=True)
        png = Path(self.scene.render.filepath).read_bytes()
        depth = self._read_exr(self.pass_files["depth"])
        index = self._read_exr(self.pass_files["index"])
        depth = np.where(depth < _BACKGROUND_DEPTH, depth, 0.0).astype(np.float32)
        mask = np.rint(index).astype(np.uint8)
        return {"image_png": png, "depth": depth, "mask": mask}

    def _read_exr(self, path: Path) -> np.ndarray:
        """First channel (H, W) of a float EXR, top row first."""
        img = self.bpy.data.images.load(str(path), check_existing=False)
        try:
            w, h = img.size
            a = np.empty(w * h * img.channels, np.float32)
            img.pixels.foreach_get(a)
        finally:
            self.bpy.data.images.remove(img)
        return a.reshape(h, w, -1)[::-1, :, 0].copy()

    def _matrix(self, m: np.ndarray):
        from mathutils import Matrix

        return Matrix(m.tolist())

    def close(self) -> None:
        for p in self.tmp.iterdir():
            p.unlink()
        self.tmp.rmdir()
