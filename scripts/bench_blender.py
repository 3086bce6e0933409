#!/usr/bin/env python3
"""Benchmark the Blender extension (``python scripts/bench_blender.py``, needs the bpy wheel).

Prints the time to add one hand (``bpy.ops.mano.add_hand``) and the time of one posed
depsgraph update of a hand, with its 135 corrective drivers and with them muted. The extension
is built, installed into a temporary Blender user folder and enabled, as a user would.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _setup(tmp: Path):
    os.environ["BLENDER_USER_RESOURCES"] = str(tmp / "user")
    sys.path.insert(0, str(ROOT / "scripts"))
    import build_extension as be

    zip_path = be.build(tmp / "dist")
    import bpy

    bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo="user_default",
                                             enable_on_install=True)
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob)
    return bpy


def _time_add(bpy, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        bpy.ops.mano.add_hand(side="RIGHT")
        times.append(time.perf_counter() - t)
        arm = bpy.data.objects["MANO.R"]
        mesh = arm.children[0]
        me, ad = mesh.data, arm.data
        bpy.data.objects.remove(mesh)
        bpy.data.objects.remove(arm)
        bpy.data.meshes.remove(me)
        bpy.data.armatures.remove(ad)
    return times


def _time_updates(bpy, arm, frames: int, rng) -> list[float]:
    """Time view-layer updates after a new pose on every bone (pose written beforehand)."""
    pbones = list(arm.pose.bones)
    times = []
    for _ in range(frames):
        q = rng.normal(size=(len(pbones), 4)) * [1, 0.2, 0.2, 0.2] + [3, 0, 0, 0]
        for pb, qq in zip(pbones, q):
            pb.rotation_quaternion = qq / np.linalg.norm(qq)
        t = time.perf_counter()
        bpy.context.view_layer.update()
        times.append(time.perf_counter() - t)
    return times


def _check_moves(bpy, arm, rng) -> bool:
    """True if a timed-style update really re-evaluates the skinned mesh."""
    mesh = arm.children[0]

    def verts():
        ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
        buf = np.empty(3 * len(ev.data.vertices), np.float32)
        ev.data.vertices.foreach_get("co", buf)
        return buf

    a = verts()
    _time_updates(bpy, arm, 1, rng)
    return bool(np.abs(verts() - a).max() > 1e-4)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=10, help="hands added")
    ap.add_argument("--frames", type=int, default=300, help="depsgraph updates timed")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        bpy = _setup(Path(tmp))
        add = _time_add(bpy, args.repeats)
        bpy.ops.mano.add_hand(side="RIGHT")
        arm = bpy.data.objects["MANO.R"]
        nv = len(arm.children[0].data.vertices)
        rng = np.random.default_rng(0)
        _time_updates(bpy, arm, 20, rng)  # warm up
        with_drivers = _time_updates(bpy, arm, args.frames, rng)
        moved = _check_moves(bpy, arm, rng)
        drivers = arm.children[0].data.shape_keys.animation_data.drivers
        for fc in drivers:  # drivers off, the 145 shape keys still mixed
            fc.mute = True
        _time_updates(bpy, arm, 20, rng)
        no_drivers = _time_updates(bpy, arm, args.frames, rng)
        moved = moved and _check_moves(bpy, arm, rng)
        for fc in drivers:
            fc.mute = False
        bpy.ops.mano.toggle_correctives(action="DISABLE")  # drivers and corrective keys muted
        _time_updates(bpy, arm, 20, rng)
        muted = _time_updates(bpy, arm, args.frames, rng)
        moved = moved and _check_moves(bpy, arm, rng)
    med = statistics.median
    print(f"hand: {nv} vertices, 16 bones, 145 shape keys, 135 corrective drivers")
    print(f"add one hand (bpy.ops.mano.add_hand): median {med(add):.3f} s, "
          f"max {max(add):.3f} s over {len(add)} (target <= 0.3 s)")
    print(f"posed depsgraph update with correctives: median {med(with_drivers) * 1e3:.2f} ms "
          f"(target <= 2 ms)")
    print(f"posed depsgraph update without drivers (shape keys mixed): "
          f"median {med(no_drivers) * 1e3:.2f} ms")
    print(f"posed depsgraph update, correctives toggled off (drivers and keys muted): "
          f"median {med(muted) * 1e3:.2f} ms")
    if not moved:
        print("ERROR: the evaluated mesh did not follow the pose")
        return 1
    return 0


if __name__ == "__main__":
    _status = main()
    sys.path.insert(0, str(ROOT))
    from blender_addon.process import exit_process  # bpy wheels can crash at teardown

    exit_process(_status)
