"""three.js as an independent web client: ``threejs_eval.mjs`` loads an exported file with
three.js's own GLTFLoader / FBXLoader under node and reports the skinned, morphed vertices it
computes, which the tests compare with ``mano_core`` forward."""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from export_support import ROOT
from gltf_eval import gltf_to_blender

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "threejs_eval.mjs"
THREE_DIR = ROOT / ".node"  # node_modules/three, installed by `make node`


@dataclass(frozen=True)
class ThreeView:
    """What three.js made of a file, in Blender's Z-up frame and metres, MANO vertex order.

    names : every object name in the loaded scene; sanitized : three.js's
    ``PropertyBinding.sanitizeNodeName`` of a few Blender names; mesh : facts of the skinned
    mesh; rest : (V, 3) vertices with no clip applied; frames : (len(times), V, 3).
    """

    names: list
    sanitized: dict
    mesh: dict
    clips: list
    rest: np.ndarray
    frames: np.ndarray


def three_installed() -> bool:
    return (THREE_DIR / "node_modules" / "three" / "package.json").is_file()


def load_in_threejs(path: Path, times=(), *, faces: np.ndarray, unit: float = 1.0) -> ThreeView:
    """Run three.js on ``path``; positions scaled by ``unit`` (file units -> metres).

    FBXLoader expands vertices per face corner: corners are mapped back to MANO vertices
    through ``faces`` (F, 3), and every corner of a vertex must agree (checked here).
    """
    r = subprocess.run(["node", str(SCRIPT), str(path), *map(repr, map(float, times))],
                       capture_output=True, text=True, timeout=300,
                       env={"THREE_DIR": str(THREE_DIR), "PATH": "/usr/bin:/usr/local/bin"})
    if r.returncode != 0:
        raise RuntimeError(f"three.js on {path.name}: {r.stderr.strip()}")
    rep = json.loads(r.stdout)

    def to_mano(flat) -> np.ndarray:
        p = gltf_to_blender(np.asarray(flat, float).reshape(-1, 3)) * unit
        if rep["mesh"]["indexed"] or len(p) != 3 * len(faces):
            return p
        v = np.zeros((faces.max() + 1, 3))
        v[faces.ravel()] = p
        spread = np.abs(p - v[faces.ravel()]).max()
        if spread > 1e-9 * max(1.0, np.abs(p).max()):
            raise RuntimeError(f"three.js corners of one vertex disagree by {spread:.2e}")
        return v

    frames = [to_mano(f["positions"]) for f in rep["frames"]]
    return ThreeView(rep["names"], rep["sanitized"], rep["mesh"], rep["clips"],
                     to_mano(rep["rest"]), np.array(frames))
