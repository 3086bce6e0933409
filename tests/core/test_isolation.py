"""mano_core stays numpy-only: no Blender modules, no chumpy, no scipy, no torch."""

import pathlib
import re
import subprocess
import sys

import mano_core

FORBIDDEN = ("bpy", "mathutils", "bmesh", "chumpy", "scipy", "torch")


def test_import_pulls_in_no_forbidden_module():
    code = ("import sys, mano_core, mano_core.cli, mano_core.rig, mano_core.synthetic; "
            f"print([m for m in {FORBIDDEN!r} if m in sys.modules])")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


#: The Blender side of the dataset job: imported only by render workers, never by mano_core.
BLENDER_MODULES = ("dataset/render.py",)


def test_source_never_imports_blender():
    root = pathlib.Path(mano_core.__file__).parent
    pat = re.compile(r"^\s*(import|from)\s+(bpy|mathutils|bmesh)\b", re.M)
    offenders = [p.relative_to(root).as_posix() for p in root.rglob("*.py")
                 if pat.search(p.read_text())]
    assert sorted(offenders) == sorted(BLENDER_MODULES)


def test_no_module_imports_the_blender_side_of_the_dataset_job():
    root = pathlib.Path(mano_core.__file__).parent
    pat = re.compile(r"^\s*(from\s+\.+render\s+import|from\s+[\w.]*dataset\.render\s+import|"
                     r"import\s+[\w.]*dataset\.render)", re.M)
    users = [p.relative_to(root).as_posix() for p in root.rglob("*.py")
             if pat.search(p.read_text())]
    assert users == ["dataset/run.py"]  # inside Worker.renderer, which only render workers call
