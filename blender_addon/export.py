"""Export of one MANO hand to glTF or FBX with a preset (:mod:`.presets`), atomically.

:func:`export_hand` does the work for the operator (``bpy.ops.mano.export``) and for
``scripts/make_hands.py``. Every file is written to a temporary name beside the target and
renamed over it, so an existing file survives a failure.

Every preset keeps the vertex count and order of the model (smooth shading, no UVs, no
splits), the bones ``wrist.R`` ... ``thumb3.R`` (``.L`` for the left hand), the shape keys
``beta_00`` ... ``beta_09`` and the 135 correctives as morph targets / blend shapes, and with
an action the bone motion and the corrective weights baked from the drivers at every frame,
the first frame at t = 0 and frame k at k / fps, over node transforms that hold the rest
pose. Correctives are exported unmuted, whatever the panel's toggle says. Files hold the hand
in its MANO model frame (where the armature object stands in the scene is not exported), so a
file reproduces ``mano_core`` forward as it is.
"""

from __future__ import annotations

import os
from pathlib import Path

import bpy

from . import hand
from .core import fileio
from .errors import ExportError, HandError
from .export_state import ExportState
from .presets import PRESETS, ExportPreset


def export_hand(armature_obj, filepath, preset: str | ExportPreset = "GLTF_WEB", *,
                all_influences: bool | None = None, bake_shape: bool | None = None,
                context=None) -> Path:
    """Export one MANO hand (armature and its mesh) atomically; returns the path written.

    armature_obj : the hand's armature (``MANO.R`` / ``MANO.L``) or its mesh.
    filepath : target file; its extension must be the preset's (.glb / .fbx).
    preset : a :data:`PRESETS` id or an :class:`ExportPreset`.
    all_influences : glTF only; True writes every skin influence (JOINTS_1, ...) instead of 4.
    bake_shape : write the shaped hand (current betas) as the rest mesh and skeleton, the beta
        shape keys kept as deltas with weight 0; None: the preset's default (on for FBX).
    Raises :class:`ExportError` on bad input or when the exporter fails; the target is then
    left as it was and the scene as it was.
    """
    context = context or bpy.context
    p = PRESETS.get(preset) if isinstance(preset, str) else preset
    if p is None:
        raise ExportError(f"unknown preset {preset!r}; choose from {', '.join(PRESETS)}")
    try:
        arm = hand.require_hand(armature_obj)
        mesh = hand.mesh_of(arm)
    except HandError as e:
        raise ExportError(str(e)) from None
    path = Path(filepath)
    if path.suffix.lower() != p.extension:
        raise ExportError(f"{path.name}: preset {p.id} writes {p.extension} files")
    if not path.parent.is_dir():
        raise ExportError(f"folder {path.parent} does not exist")
    overrides = {}
    ad = arm.animation_data
    animated = ad is not None and ad.action is not None
    if not p.is_gltf and not animated:
        overrides["bake_anim"] = False  # else the scene's whole frame range is baked

    if all_influences is not None:
        if not p.is_gltf:
            raise ExportError("all_influences applies to glTF presets only")
        overrides["export_all_influences"] = bool(all_influences)
    bake = p.bake_shape if bake_shape is None else bool(bake_shape)
    try:
        with fileio.atomic_target(path) as tmp:
            with ExportState(context, arm, mesh, bake_shape=bake):
                op = bpy.ops.export_scene.gltf if p.is_gltf else bpy.ops.export_scene.fbx
                result = op(filepath=str(tmp), **p.kwargs(**overrides))
            if "FINISHED" not in result or not tmp.is_file() or os.path.getsize(tmp) == 0:
                raise ExportError(f"the {'glTF' if p.is_gltf else 'FBX'} exporter failed "
                                  f"({result})")
    except (RuntimeError, TypeError, OSError) as e:  # bpy.ops raise RuntimeError / TypeError
        raise ExportError(f"exporting {arm.name} to {path.name}: {e}") from None
    return path
