"""Benchmark the synthetic-hand generator (``mano_core.synthetic``).

Usage: python scripts/bench_generator.py [--repeat N]

Prints the time of ``build()`` (the whole bundled hand; the project's limit is 60 s) over N
runs, and of the parts a synthetic-data user calls: the template, subject meshes and the
reference deformation.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from mano_core import synthetic  # noqa: E402

BUILD_LIMIT_S = 60.0


def timed(fn):
    """``fn()`` and its wall time in seconds."""
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of build()")
    a = ap.parse_args()
    print(f"numpy {np.__version__}, python {platform.python_version()}, {os.cpu_count()} cores")
    runs = [timed(synthetic.build)[1] for _ in range(a.repeat)]
    print(f"build(): best {min(runs):.2f} s, median {statistics.median(runs):.2f} s over "
          f"{a.repeat} runs (limit {BUILD_LIMIT_S:.0f} s: "
          f"{'met' if max(runs) <= BUILD_LIMIT_S else 'MISSED'})")
    tpl, t = timed(synthetic.make_template)
    print(f"make_template(): {t:.2f} s ({len(tpl.vertices)} vertices)")
    rng = np.random.default_rng(0)
    sk = synthetic.skeleton(synthetic.sample_params(rng, 16))
    verts, t = timed(lambda: synthetic.hand_vertices(sk, tpl))
    print(f"hand_vertices(), 16 subjects: {t:.2f} s")
    poses = synthetic.sample_poses(rng, 64, synthetic.joint_axes(sk.joints[0], sk.tips[0]))
    bulge, t = timed(lambda: synthetic.bulge_basis(verts[0], sk.joints[0], tpl.weights,
                                                   tpl.faces, tpl.tip_vertex_ids))
    print(f"bulge_basis(), one subject: {t * 1e3:.1f} ms")
    _, t = timed(lambda: synthetic.reference_deform(verts[0], sk.joints[0], poses, tpl, bulge))
    print(f"reference_deform(), 64 poses: {t * 1e3:.1f} ms ({64 / t:.0f} poses/s)")


if __name__ == "__main__":
    main()
