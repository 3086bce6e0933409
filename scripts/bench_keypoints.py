"""Speed of mano_core.fit_keypoints on one sequence, single core.

    python scripts/bench_keypoints.py [--frames 300] [--model PATH] [--repeats 3]

Keypoints come from the model itself (a smooth motion of natural poses, random betas); prints
frames/s with the shape fit and with the true betas given, and the keypoint errors. The project's target is
at least 200 frames/s. BLAS is limited to one thread before numpy is imported: for a 51 x 51
solve, extra BLAS threads only add start-up latency.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import mano_core as mc  # noqa: E402


def sequence(model, frames: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    keys = rng.normal(size=(4, 45)) * (0.9 * 0.85 ** np.arange(45))
    s = np.linspace(0, 3, frames)
    i = np.minimum(s.astype(int), 2)
    f = (s - i)[:, None]
    coeffs = (1 - f) * keys[i] + f * keys[i + 1]
    orient = np.linspace(rng.normal(size=3), rng.normal(size=3), frames)
    transl = np.linspace([0.0, 0.0, 0.5], rng.normal(scale=0.1, size=3) + [0, 0, 0.5], frames)
    betas = rng.normal(size=model.num_betas)
    return model.forward(betas, model.pose_from_pca(coeffs), orient, transl).keypoints, betas


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--model", default="default")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    model = mc.default_model() if a.model == "default" else mc.load(a.model)
    if model.tip_vertex_ids is None:
        model = model.replace(tip_vertex_ids=mc.naming.SMPLX_TIP_VERTEX_IDS)
    kp, betas = sequence(model, a.frames)
    print(f"model: {model.name or a.model} ({model.num_verts} vertices), {a.frames} frames, "
          f"numpy {np.__version__}, best of {a.repeats}")
    for shape in (False, True):
        times, fit = [], None
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            fit = mc.fit_keypoints(model, kp, shape=shape, betas=None if shape else betas)
            times.append(time.perf_counter() - t0)
        best = min(times)
        print(f"shape={shape!s:5}  {a.frames / best:7.0f} frames/s  (median "
              f"{a.frames / float(np.median(times)):.0f})  mean error "
              f"{fit.mean_error * 1e3:.3f} mm, max {np.nanmax(fit.residuals) * 1e3:.3f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
