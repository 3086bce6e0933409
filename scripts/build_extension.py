#!/usr/bin/env python3
"""Build the Blender extension zip: ``python scripts/build_extension.py --out DIR``.

Writes ``DIR/mano_hands-<version>.zip`` holding ``blender_addon/`` at the top level and a copy
of ``mano_core`` (sources and bundled data) as its sub-package, so the extension runs in a stock
Blender. When Blender's extension tool (``bl_pkg/cli/blender_ext.py``, shipped with Blender and
inside the ``bpy`` wheel) can be found, the zip is checked with its ``validate`` command.
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ADDON = ROOT / "blender_addon"
CORE = ROOT / "mano_core"
_SKIP_DIRS = {"__pycache__"}
_STAMP = (2024, 1, 1, 0, 0, 0)  # fixed timestamps: the same sources give the same zip


def manifest_version() -> str:
    with open(ADDON / "blender_manifest.toml", "rb") as f:
        return tomllib.load(f)["version"]


def _files(base: Path, suffixes: tuple[str, ...]) -> list[Path]:
    out = []
    for p in sorted(base.rglob("*")):
        rel = p.relative_to(base)
        if p.is_file() and p.suffix in suffixes and not (_SKIP_DIRS & set(rel.parts)) \
                and not any(part.startswith(".") for part in rel.parts):
            out.append(p)
    return out


def _imports_itself_absolutely(source: str) -> bool:
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] == "mano_core":
            return True
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "mano_core"
                                                for a in node.names):
            return True
    return False


class BuildError(RuntimeError):
    """The extension cannot be built from this tree; the message says why."""


#: Sub-packages of mano_core Blender never uses (numpy-only tools and optional tiers).
NOT_BUNDLED = ("synthetic", "scan", "dataset")


def _bundled(p: Path) -> bool:
    return p.relative_to(CORE).parts[0] not in NOT_BUNDLED


def check_core_imports() -> None:
    """The bundled copy lives at ``<extension>.mano_core``: it must import itself relatively."""
    bad = [str(p.relative_to(ROOT)) for p in _files(CORE, (".py",))
           if _bundled(p) and _imports_itself_absolutely(p.read_text(encoding="utf-8"))]
    if bad:
        raise BuildError(f"mano_core must use relative imports to be bundled; absolute in: {bad}")


def build(out_dir: str | Path) -> Path:
    """Write the extension zip into ``out_dir`` and return its path."""
    check_core_imports()
    if not (CORE / "data" / "default_right.npz").is_file():
        raise BuildError("mano_core/data/default_right.npz is missing (the bundled hand)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"mano_hands-{manifest_version()}.zip"
    tmp = path.with_name(path.name + ".tmp")
    entries = [(p, p.relative_to(ADDON).as_posix()) for p in _files(ADDON, (".py", ".toml"))]
    entries += [(p, "mano_core/" + p.relative_to(CORE).as_posix())
                for p in _files(CORE, (".py", ".npz")) if _bundled(p)]
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for src, name in entries:
            info = zipfile.ZipInfo(name, _STAMP)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, src.read_bytes())
    tmp.replace(path)
    return path


def find_blender_ext() -> Path | None:
    """Path of Blender's ``blender_ext.py`` inside the installed ``bpy`` wheel, or None."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        return None
    for base in spec.submodule_search_locations:
        hits = sorted(Path(base).glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
        if hits:
            return hits[-1]
    return None


def validate(zip_path: str | Path, tool: Path | None = None) -> str:
    """Run Blender's extension validator on the zip; return its output, raise on failure."""
    tool = tool or find_blender_ext()
    if tool is None:
        raise FileNotFoundError("Blender's blender_ext.py not found (install the bpy wheel)")
    r = subprocess.run([sys.executable, str(tool), "validate", str(zip_path)],
                       capture_output=True, text=True)
    text = (r.stdout + r.stderr).strip()
    if r.returncode != 0 or "error" in text.lower():
        raise RuntimeError(f"extension validation failed:\n{text}")
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--no-validate", action="store_true", help="skip Blender's validator")
    args = ap.parse_args(argv)
    try:
        path = build(args.out)
    except BuildError as e:
        print(f"build_extension: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {path} ({path.stat().st_size} bytes)")
    if not args.no_validate:
        tool = find_blender_ext()
        if tool is None:
            print("note: Blender's blender_ext.py not found; zip not validated")
        else:
            print(validate(path, tool))
    return 0


if __name__ == "__main__":
    sys.exit(main())
