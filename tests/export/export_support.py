"""Shared helpers of the export tests: the reference motion, the validator, building hands."""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import mano_core as mc

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
VALIDATOR_SCRIPT = HERE / "validate_gltf.mjs"
VALIDATOR_DIR = ROOT / ".node" / "node_modules" / "gltf-validator"
#: Fidelity bound of exported files read back (metres): measured errors are about 1e-7 m.
TOL = 1e-6
#: Only glTF with MANO-like dense weights loses more: the exporter drops influences <= 1e-4
#: (measured 3.5e-5 m with all influences kept).
DENSE_TOL = 5e-5
SIDES = ("right", "left")
FBX_PRESETS = ("FBX_UNITY", "FBX_UNREAL")


@dataclass(frozen=True)
class Motion:
    """Right-hand MANO parameters: betas (10,), hand_pose (T, 45), global_orient (T, 3),
    transl (T, 3)."""

    betas: np.ndarray
    hand_pose: np.ndarray
    global_orient: np.ndarray
    transl: np.ndarray

    @property
    def frames(self) -> int:
        return len(self.hand_pose)

    def for_side(self, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(hand_pose, global_orient, transl) of ``side``: the mirror image for the left."""
        if side == "right":
            return self.hand_pose, self.global_orient, self.transl
        return (mc.mirror_pose(self.hand_pose), mc.mirror_pose(self.global_orient),
                mc.mirror_points(self.transl))

    def reference(self, model: mc.HandModel) -> np.ndarray:
        """mano_core forward vertices (T, V, 3) of ``model`` performing this motion."""
        hp, go, tr = self.for_side(model.side)
        return model.forward(self.betas, hp, go, tr).vertices

    def save(self, path: Path) -> Path:
        np.savez(path, betas=self.betas, hand_pose=self.hand_pose,
                 global_orient=self.global_orient, transl=self.transl)
        return path


def make_motion(frames: int = 8, seed: int = 7) -> Motion:
    rng = np.random.default_rng(seed)
    return Motion(rng.normal(0.0, 1.0, 10), rng.normal(0.0, 0.35, (frames, 45)),
                  rng.normal(0.0, 0.6, (frames, 3)), rng.normal(0.0, 0.05, (frames, 3)))


def run_validator(path: Path) -> dict:
    """The Khronos glTF Validator's report of ``path`` as a dict."""
    r = subprocess.run(["node", str(VALIDATOR_SCRIPT), str(path), str(VALIDATOR_DIR)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def issues_text(report: dict) -> str:
    return "\n".join(f"{m['code']} {m.get('pointer', '')}: {m['message']}"
                     for m in report["issues"]["messages"])


def build_hand(bpy, addon, side: str, *, model_path: str = "", betas=None, motion=None):
    """Add a hand with the add-on's operator, set its betas and key the motion's frames."""
    res = bpy.ops.mano.add_hand(side=side.upper(), model_path=model_path)
    assert res == {"FINISHED"}, res
    arm = bpy.context.view_layer.objects.active
    assert addon.hand.is_hand(arm) and arm[mc.naming.SIDE_PROPERTY] == side
    if betas is not None:
        addon.hand.set_betas(arm, betas)
    if motion is not None:
        addon.keyframes.keyframe_motion(arm, *motion.for_side(side), frame_start=1)
    return arm


def canonical_triangles(tris) -> list[tuple[int, int, int]]:
    """Triangles ``(F, 3)`` as a sorted list, each rotated to start at its smallest index, so
    two meshes compare equal when they have the same triangles with the same winding."""
    t = np.asarray(tris)
    r = np.argmin(t, axis=1)
    rolled = np.stack([t[np.arange(len(t)), (r + i) % 3] for i in range(3)], axis=1)
    return sorted(map(tuple, rolled.tolist()))
