"""Wall time of ``scripts/make_hands.py``: both hands to glb and fbx, Blender start included.

    python scripts/bench_export.py [--runs 3] [--frames 100]

Runs the ``make demo`` command (rest pose) and the same with a random poses file of
``--frames`` frames, each ``--runs`` times in a fresh process, into a temporary folder, and
prints the best and median wall time of each. The target is at most 5 s for both hands at rest (`make demo`).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().with_name("make_hands.py")
LIMIT_S = 5.0


def _time_run(args: list[str], workdir: Path) -> float:
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(workdir / "blender_user"))
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                       env=env, cwd=workdir)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"make_hands.py failed ({r.returncode}):\n{r.stderr}")
    return wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--frames", type=int, default=100)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        rng = np.random.default_rng(0)
        poses = work / "poses.npz"
        np.savez(poses, betas=rng.normal(size=10),
                 hand_pose=rng.normal(0, 0.3, (a.frames, 45)),
                 global_orient=rng.normal(0, 0.5, (a.frames, 3)),
                 transl=rng.normal(0, 0.05, (a.frames, 3)))
        base = ["--hands", "both", "--formats", "glb,fbx", "--out", str(work / "out")]
        cases = [("both hands, glb+fbx, rest pose (make demo)", base),
                 (f"both hands, glb+fbx, {a.frames} frames", base + ["--poses", str(poses)])]
        ok = True
        for label, args in cases:
            walls = [_time_run(args, work) for _ in range(a.runs)]
            best, med = min(walls), statistics.median(walls)
            print(f"{label}: best {best:.2f} s, median {med:.2f} s over {a.runs} runs")
            if label.endswith("(make demo)"):
                ok = best <= LIMIT_S
                print(f"  limit {LIMIT_S:.1f} s: {'ok' if ok else 'EXCEEDED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
