"""The scan tier is optional: mano_core imports without it and names the extra when used."""

import subprocess
import sys

EXTRA = ("igl", "scipy", "trimesh", "plyfile", "matplotlib")
# Blocks the extra's libraries, as if they were not installed.
BLOCK = ("import sys\n"
         "class Block:\n"
         "    def find_spec(self, name, path=None, target=None):\n"
         "        if name.split('.')[0] in ('igl', 'trimesh', 'plyfile'):\n"
         "            raise ImportError(f'No module named {name!r}', name=name)\n"
         "sys.meta_path.insert(0, Block())\n")


def _py(code: str):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)


def test_import_does_not_load_the_extra():
    r = _py("import sys, mano_core, mano_core.cli; mano_core.cli.build_parser(); "
            f"print([m for m in {EXTRA!r} if m in sys.modules])")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_scan_names_without_the_extra_name_it():
    r = _py(BLOCK + "import mano_core\n"
            "try:\n    mano_core.fit_scan\nexcept ImportError as e:\n    print(e)\n")
    assert r.returncode == 0, r.stderr
    assert "'scan' extra" in r.stdout and "pip install 'mano-hands[scan]'" in r.stdout


def test_cli_without_the_extra_exits_cleanly(tmp_path):
    (tmp_path / "a.xyz").write_text("0 0 0\n" * 200)
    r = _py(BLOCK + "import sys\nfrom mano_core.cli import main\n"
            f"sys.exit(main(['s2m', {str(tmp_path / 'a.xyz')!r}, 'b.ply']))\n")
    assert r.returncode == 1
    assert "'scan' extra" in r.stderr and "Traceback" not in r.stderr


def test_lazy_names():
    r = _py("import mano_core as mc\nprint(mc.scan.closest_points is mc.closest_points, "
            "mc.fit_scan.__module__)")
    assert r.stdout.split() == ["True", "mano_core.scan.fit"], r.stderr


def test_unknown_attribute_still_an_attribute_error():
    r = _py("import mano_core\ntry:\n    mano_core.no_such_name\n"
            "except AttributeError as e:\n    print('ok', e)\n")
    assert r.stdout.startswith("ok")
