"""The extension zip: built, validated by Blender's validator, installed, self-contained."""

import zipfile

import pytest

ADDON_PACKAGE = "bl_ext.user_default.mano_hands"


def test_zip_contents(extension_zip):
    names = set(zipfile.ZipFile(extension_zip).namelist())
    assert extension_zip.name == "mano_hands-0.1.0.zip"
    assert {"blender_manifest.toml", "__init__.py", "export.py", "mano_core/__init__.py",
            "mano_core/rig.py", "mano_core/data/default_right.npz"} <= names
    assert not any("__pycache__" in n for n in names)
    assert not any(n.startswith("mano_core/synthetic/") for n in names)  # not used in Blender


def test_installed_extension_uses_bundled_core(blender, addon):
    import sys

    assert addon.__name__ == ADDON_PACKAGE
    core = sys.modules[ADDON_PACKAGE + ".core"].mc
    assert core.__name__ == ADDON_PACKAGE + ".mano_core"
    assert "extensions" in core.__file__ and "user_default" in core.__file__
    import os
    assert core.__file__.startswith(os.environ["BLENDER_USER_RESOURCES"])  # the temp user folder
    assert ADDON_PACKAGE in blender.context.preferences.addons


def test_operators_and_panel_registered(blender):
    for name in ("MANO_OT_add_hand", "MANO_OT_update_joints", "MANO_OT_set_pose",
                 "MANO_OT_reset_pose", "MANO_OT_randomize_shape", "MANO_OT_mirror_pose",
                 "MANO_OT_toggle_correctives", "MANO_PT_hands"):
        assert hasattr(blender.types, name), name


def test_validator_rejects_a_broken_manifest(tmp_path, build_tool):
    be = build_tool
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("blender_manifest.toml", 'schema_version = "1.0.0"\nid = "x"\n')
        z.writestr("__init__.py", "")
    with pytest.raises(RuntimeError):
        be.validate(bad)


def test_build_script_command_line(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "scripts" / "build_extension.py"
    r = subprocess.run([sys.executable, str(script), "--out", str(tmp_path / "dist")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "dist" / "mano_hands-0.1.0.zip"
    assert out.is_file() and f"wrote {out}" in r.stdout
    assert "Success" in r.stdout  # Blender's validator ran on it
    again = tmp_path / "again"
    subprocess.run([sys.executable, str(script), "--out", str(again), "--no-validate"],
                   check=True, capture_output=True, timeout=120)
    assert (again / out.name).read_bytes() == out.read_bytes()  # reproducible


def test_disable_and_enable_again(clean_scene):
    bpy = clean_scene
    bpy.ops.preferences.addon_disable(module=ADDON_PACKAGE)
    try:
        assert not hasattr(bpy.types, "MANO_OT_add_hand")
        assert not hasattr(bpy.types.Object, "mano")
    finally:
        bpy.ops.preferences.addon_enable(module=ADDON_PACKAGE)
    assert hasattr(bpy.types, "MANO_OT_add_hand") and hasattr(bpy.types.Object, "mano")
    assert bpy.ops.mano.add_hand(side="RIGHT") == {"FINISHED"}
    arm = bpy.context.active_object
    assert arm["mano_side"] == "right" and len(arm.mano.betas) == 10
