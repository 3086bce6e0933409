"""Speed and accuracy of the scan tier: scan_to_mesh vs libigl, fit_scan blind and from init.

    python scripts/bench_scans.py [--scans N] [--points N]

Prints:
- ``scan_to_mesh`` of 100k points against the bundled hand (1203 vertices) and a 778-vertex
  mesh (MANO's size), side by side with libigl's ``point_mesh_squared_distance`` on the same
  input (best of 5 each, interleaved);
- ``fit_scan`` on scans made by the bundled model itself (random shape, synergy pose, any
  placement; 10k points): wall time from an unknown placement and from a nearby ``init``,
  the mean vertex error without noise, and the mean s2m with 0.5 mm noise against the noise
  level ``0.5 mm * sqrt(2 / pi)`` (the mean distance of noisy points to their surface).
Timings vary on a shared machine; run it on a quiet one.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import mano_core as mc  # noqa: E402


def best_of(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench_s2m(n: int = 100_000) -> None:
    import igl
    import trimesh

    from mano_core.scan import scan_to_mesh

    m = mc.default_model()
    cap = trimesh.creation.capsule(height=0.1, radius=0.02, count=[28, 28])
    meshes = {"bundled hand (1203 vertices)": (m.v_template, m.faces),
              f"capsule ({len(cap.vertices)} vertices)": (np.asarray(cap.vertices),
                                                        np.asarray(cap.faces))}
    rng = np.random.default_rng(0)
    for name, (v, f) in meshes.items():
        v = np.ascontiguousarray(v, dtype=np.float64)
        f = np.ascontiguousarray(f, dtype=np.int64)
        lo, hi = v.min(0) - 0.01, v.max(0) + 0.01
        pts = np.ascontiguousarray(lo + (hi - lo) * rng.random((n, 3)))
        ours, theirs = [], []
        for _ in range(5):
            ours.append(best_of(lambda: scan_to_mesh(pts, v, f), 1))
            theirs.append(best_of(lambda: igl.point_mesh_squared_distance(pts, v, f), 1))
        d_ours = scan_to_mesh(pts, v, f)
        d_igl = np.sqrt(igl.point_mesh_squared_distance(pts, v, f)[0])
        print(f"s2m {n} points vs {name}: scan_to_mesh {min(ours) * 1e3:.0f} ms, "
              f"igl.point_mesh_squared_distance {min(theirs) * 1e3:.0f} ms "
              f"(best of 5); max difference {np.abs(d_ours - d_igl).max():.1e} m")


def bench_fit(scans: int, n: int) -> None:
    from mano_core.scan import fit_scan
    from mano_core.scan.benchmark import model_scan

    m = mc.default_model()
    blind_t, init_t, errs, ratios = [], [], [], []
    sigma = 0.0005
    for seed in range(scans):
        params, verts, pts = model_scan(m, seed, n)
        res = fit_scan(m, pts)
        blind_t.append(res.seconds)
        errs.append(np.linalg.norm(res.vertices - verts, axis=1).mean())
        near = mc.HandParams(params.betas + 0.3, params.hand_pose + 0.01,
                             params.global_orient + 0.01, params.transl + 0.002)
        _, _, noisy = model_scan(m, seed, n, sigma)
        res = fit_scan(m, noisy, init=near)
        init_t.append(res.seconds)
        ratios.append(res.s2m.mean() / (sigma * np.sqrt(2 / np.pi)))
        print(f"  scan {seed}: blind {blind_t[-1]:.2f} s, vertex error {errs[-1] * 1e3:.3f} mm;"
              f" init {init_t[-1]:.2f} s, s2m / noise level {ratios[-1]:.3f}", flush=True)
    errs = np.array(errs) * 1e3
    print(f"fit_scan {n} points, full pose and shape, {scans} scans:")
    print(f"  unknown placement: median {np.median(blind_t):.2f} s, max {max(blind_t):.2f} s; "
          f"vertex error (no noise) median {np.median(errs):.3f} mm, <= 0.1 mm in "
          f"{(errs <= 0.1).sum()}/{scans}, <= 1 mm in {(errs <= 1).sum()}/{scans}")
    print(f"  from init: median {np.median(init_t):.2f} s, max {max(init_t):.2f} s; "
          f"s2m / noise level (0.5 mm noise) median {np.median(ratios):.3f}, "
          f"max {max(ratios):.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scans", type=int, default=10, help="scans fitted (default 10)")
    ap.add_argument("--points", type=int, default=10_000, help="points per scan")
    a = ap.parse_args(argv)
    import scipy
    import trimesh

    print(f"numpy {np.__version__}, scipy {scipy.__version__}, libigl "
          f"{importlib.metadata.version('libigl')}, trimesh {trimesh.__version__}")
    bench_s2m()
    bench_fit(a.scans, a.points)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
