"""Fixtures of the export tier: the reference motion and hands exported once per session.
The ``blender`` / ``addon`` / ``clean_scene`` fixtures come from ``tests/conftest.py``; helpers
live in ``export_support``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # gltf_eval, fbx_readback, ...

from export_support import FBX_PRESETS, SIDES, Motion, build_hand, make_motion  # noqa: E402


@pytest.fixture(scope="session")
def motion() -> Motion:
    return make_motion()


@dataclass(frozen=True)
class Exported:
    """Files of both bundled hands performing ``motion``: ``paths[(side, preset)]``."""

    motion: Motion
    paths: dict
    fps: float


@pytest.fixture(scope="session")
def exported(blender, addon, motion, tmp_path_factory) -> Exported:
    """Both bundled hands with the reference motion, exported with every preset."""
    from fbx_readback import empty_scene

    bpy = blender
    empty_scene()
    out = tmp_path_factory.mktemp("exported")
    arms = {side: build_hand(bpy, addon, side, betas=motion.betas, motion=motion)
            for side in SIDES}
    paths = {}
    for side, arm in arms.items():
        for preset in ("GLTF_WEB",) + FBX_PRESETS:
            ext = addon.presets.PRESETS[preset].extension
            paths[(side, preset)] = addon.export.export_hand(
                arm, out / f"hand_{side}_{preset.lower()}{ext}", preset)
    return Exported(motion, paths, bpy.context.scene.render.fps / bpy.context.scene.render.fps_base)
