"""Shared fixtures for the Blender tiers (tests/blender, tests/export).

``bpy`` is imported only inside fixtures: the core tier (tests/core) also runs without Blender.
The ``blender`` session fixture gives Blender a fresh user folder (``BLENDER_USER_RESOURCES``,
set before ``import bpy``), builds the extension zip, checks it with Blender's own validator and
installs it as a user would (``extensions.package_install_files``, enabled on install).
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ADDON_PACKAGE = "bl_ext.user_default.mano_hands"


def _build_module():
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        return importlib.import_module("build_extension")
    finally:
        sys.path.pop(0)


@pytest.fixture(scope="session")
def build_tool():
    """The module scripts/build_extension.py (build, validate, find_blender_ext)."""
    return _build_module()


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory, build_tool) -> Path:
    """The extension zip, built from the work tree and validated by Blender's validator."""
    be = build_tool
    path = be.build(tmp_path_factory.mktemp("dist"))
    be.validate(path)
    return path


@pytest.fixture(scope="session")
def blender(tmp_path_factory, extension_zip):
    """The ``bpy`` module of a Blender session with the MANO extension installed and enabled."""
    if "bpy" in sys.modules:  # too late to choose the user folder: never touch the real one
        if not os.environ.get("BLENDER_USER_RESOURCES"):
            pytest.fail("bpy was imported before the `blender` fixture set BLENDER_USER_RESOURCES")
    else:
        os.environ["BLENDER_USER_RESOURCES"] = str(tmp_path_factory.mktemp("blender_user"))
    import bpy

    res = bpy.ops.extensions.package_install_files(
        filepath=str(extension_zip), repo="user_default", enable_on_install=True)
    assert res == {"FINISHED"}, res
    assert hasattr(bpy.types, "MANO_OT_add_hand"), "the extension did not register"
    return bpy


@pytest.fixture(scope="session")
def addon(blender):
    """The installed extension's package (``bl_ext.user_default.mano_hands``)."""
    return importlib.import_module(ADDON_PACKAGE)


def _enable_addon(bpy) -> None:
    if ADDON_PACKAGE not in bpy.context.preferences.addons:
        bpy.ops.preferences.addon_enable(module=ADDON_PACKAGE)


@pytest.fixture
def clean_scene(blender):
    """An empty scene in object mode: every object, mesh, armature, action and key removed."""
    bpy = blender
    _enable_addon(bpy)
    if bpy.context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures, bpy.data.actions,
                 bpy.data.materials, bpy.data.cameras, bpy.data.lights):
        for idb in list(coll):
            coll.remove(idb)
    for c in list(bpy.data.collections):
        bpy.data.collections.remove(c)
    scene = bpy.context.scene
    scene.frame_set(1)
    bpy.context.scene.cursor.location = (0.0, 0.0, 0.0)
    yield bpy
    if bpy.context.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.scene.cursor.location = (0.0, 0.0, 0.0)


_exit_status = {}


def pytest_sessionfinish(session, exitstatus):
    _exit_status["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """After everything else (summary printed, cache written): a session that imported bpy
    ends with ``os._exit``, since the 4.2 and 4.5 wheels crash or hang at interpreter exit
    (see ``blender_addon.process``); the status is pytest's own."""
    if "bpy" in sys.modules and "status" in _exit_status:
        from blender_addon.process import exit_process

        exit_process(_exit_status["status"])
