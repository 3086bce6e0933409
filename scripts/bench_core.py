"""Benchmark ``HandModel.forward``: throughput, GFLOP/s and the ratio to a plain matrix product.

Usage: python scripts/bench_core.py [--model PATH | --mano-size] [--repeat N]

For B = 1, 64 and 1024 hands in float32 and float64 it prints the time per call, hands per
second, the achieved GFLOP/s (model FLOPs counted below) and the ratio of the forward time to a
plain numpy matrix product ``(B, S + 135) @ (S + 135, n)`` with the same number of FLOPs.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

import mano_core as mc


def model_flops(m: mc.HandModel) -> int:
    """Floating-point operations of one hand (multiply and add counted separately)."""
    v, s, p = m.num_verts, m.num_betas, 135
    blend = 2 * (s + p) * 3 * v  # shape + pose blend shapes
    joints = 2 * s * 48  # rest joints from betas
    skin = 2 * 12 * 16 * v + 18 * v  # blended 3x4 transforms, then applied
    chain = 16 * 40 + 15 * 128 + 16 * 24  # Rodrigues, 4x4 products, A translation
    return blend + joints + skin + chain


def mano_size_model(seed: int = 0) -> mc.HandModel:
    """A random model with MANO's sizes (778 vertices, dense weights), for timing only."""
    rng = np.random.default_rng(seed)
    base = mc.default_model()
    v = 778
    idx = rng.choice(base.num_verts, v, replace=False)
    reg = np.abs(rng.normal(size=(16, v)))
    return base.replace(
        v_template=base.v_template[idx], shapedirs=base.shapedirs[idx],
        posedirs=base.posedirs[idx], J_regressor=reg / reg.sum(1, keepdims=True),
        weights=rng.dirichlet(np.full(16, 0.5), size=v),
        faces=np.concatenate([(np.arange(v)[:, None] + [0, 1, 2]) % v,  # every vertex used
                              rng.integers(0, v, size=(1538 - v, 3))]), tip_vertex_ids=None,
        name="random, MANO sizes")


def best_time(fn, repeat: int, number: int) -> float:
    fn()
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t) / number)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="model file (default: the bundled hand)")
    ap.add_argument("--mano-size", action="store_true",
                    help="a random model with MANO's 778 vertices and dense weights")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    if a.mano_size:
        base = mano_size_model()
    else:
        base = mc.load(a.model) if a.model else mc.default_model()
    flops = model_flops(base)
    print(f"model: {base.name} ({base.num_verts} vertices, {base.num_betas} betas), "
          f"{flops / 1e6:.3f} MFLOP per hand")
    print(f"numpy {np.__version__}, python {platform.python_version()}, {os.cpu_count()} cores")
    print(f"{'dtype':8s} {'B':>5s} {'time/call':>12s} {'hands/s':>10s} {'GFLOP/s':>8s} "
          f"{'matmul GFLOP/s':>15s} {'ratio':>6s}")
    rng = np.random.default_rng(0)
    for dtype in (np.float32, np.float64):
        m = base.astype(dtype)
        k = m.num_betas + 135
        for b in (1, 64, 1024):
            betas = rng.normal(size=(b, m.num_betas)).astype(dtype)
            pose = rng.normal(scale=0.5, size=(b, 45)).astype(dtype)
            orient = rng.normal(size=(b, 3)).astype(dtype)
            number = max(3, 2000 // b)
            t = best_time(lambda: m.forward(betas, pose, orient), a.repeat, number)
            # a plain product with the same FLOPs: (B, K) @ (K, n), 2 B K n = B * flops
            n = max(1, round(flops / (2 * k)))
            x = rng.normal(size=(b, k)).astype(dtype)
            y = rng.normal(size=(k, n)).astype(dtype)
            tm = best_time(lambda: x @ y, a.repeat, number)
            gf = b * flops / t / 1e9
            gm = 2 * b * k * n / tm / 1e9
            print(f"{np.dtype(dtype).name:8s} {b:5d} {t * 1e6:10.1f}us {b / t:10.0f} {gf:8.2f} "
                  f"{gm:15.2f} {t / tm:6.2f}")


if __name__ == "__main__":
    main()
