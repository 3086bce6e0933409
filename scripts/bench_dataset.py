"""Speed of ``mano-hands dataset``: prints figures (targets in brackets), asserts nothing.

- mesh-only samples/s including writing shards: one process, two plain processes, local Ray
  with two workers [>= 30k samples/s on 2 cores; Ray within 15 % of the same work without it];
- renders at 256x256, 16 samples, denoised, two hands: one Blender session re-posing the hands
  (s/image), one process per image (Blender start and scene set-up each time), and Ray with two
  workers [<= 1.2 s per image per 2 cores; >= 2x faster per image than a process per image].

Run ``python scripts/bench_dataset.py [--model PATH] [--mesh-n 200000] [--renders 8]``.
Figures vary on a shared machine.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mano_core.dataset import run, shards  # noqa: E402

_POOL_WORKER = None


def _init(settings, out):
    global _POOL_WORKER
    _POOL_WORKER = run.Worker(settings, out)


def _shard(k):
    return _POOL_WORKER.shard(k)


def mesh_only(args) -> None:
    sides = ("right",)
    st = run.make_settings(args.mesh_n, sides=sides, render=False, shard_size=args.shard_size,
                           model=args.model)
    n_shards = len(shards.shard_ranges(st["n"], st["shard_size"]))
    with tempfile.TemporaryDirectory(dir=args.tmp) as d:
        w = run.Worker(st, d)
        w.shard(0)  # warm-up
        t = time.perf_counter()
        for k in range(n_shards):
            w.shard(k)
        one = st["n"] / (time.perf_counter() - t)
    print(f"mesh-only, 1 process:            {one:9.0f} samples/s")
    with tempfile.TemporaryDirectory(dir=args.tmp) as d:
        t = time.perf_counter()
        # like Ray's workers: one BLAS thread each, fresh (spawned) interpreters
        env = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
        os.environ.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(2, mp_context=ctx, initializer=_init, initargs=(st, d)) as pool:
            list(pool.map(_shard, range(n_shards)))
        pool_rate = st["n"] / (time.perf_counter() - t)
        for k, v in env.items():
            os.environ.pop(k) if v is None else os.environ.update({k: v})
    print(f"mesh-only, 2 processes (no Ray): {pool_rate:9.0f} samples/s  [>= 30000]")
    import ray

    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    try:
        with tempfile.TemporaryDirectory(dir=args.tmp) as d:
            summary = run.run(st, d, workers=2, progress=False)
        ray_rate = st["n"] / summary["seconds"]
    finally:
        ray.shutdown()
    print(f"mesh-only, local Ray, 2 workers: {ray_rate:9.0f} samples/s  "
          f"({ray_rate / pool_rate:.2f}x the rate without Ray [>= 0.85x]; worker start-up "
          f"included in both)")


def renders(args) -> None:
    st = run.make_settings(args.renders, sides=("right", "left"), render=True, resolution=256,
                           samples=16, shard_size=args.renders, model=args.model)
    t = time.perf_counter()
    w = run.Worker(st, ".")
    lab = w.maker(range(args.renders))
    session = w.renderer()
    setup = time.perf_counter() - t
    session.render(lab, 0)
    t = time.perf_counter()
    for row in range(1, args.renders):
        session.render(lab, row)
    per = (time.perf_counter() - t) / (args.renders - 1)
    print(f"render, one session (all cores): {per:6.2f} s/image, set-up {setup:.2f} s once  "
          f"[<= 1.2 s per image per 2 cores]")
    code = ("import sys; sys.path.insert(0, %r); from mano_core.dataset import run; "
            "st = run.make_settings(%d, sides=('right', 'left'), render=True, resolution=256, "
            "samples=16, shard_size=%d, model=%r); run.regenerate(st, int(sys.argv[1]))"
            % (str(ROOT), args.renders, args.renders, args.model))
    times = []
    for i in range(min(3, args.renders)):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code, str(i)], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t)
    proc = sum(times) / len(times)
    print(f"render, one process per image:   {proc:6.2f} s/image  "
          f"(session is {proc / per:.1f}x faster per image; [>= 2x])")
    import ray

    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    try:
        st2 = dict(st, shard_size=max(1, args.renders // 2))
        with tempfile.TemporaryDirectory(dir=args.tmp) as d:
            summary = run.run(st2, d, workers=2, progress=False)
    finally:
        ray.shutdown()
    print(f"render, local Ray, 2 workers:    {summary['seconds'] / args.renders:6.2f} s/image "
          f"overall ({args.renders} images, Blender start-up and set-up included)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=None, help="model file (default: the bundled hand)")
    ap.add_argument("--mano-size", action="store_true",
                    help="a random model with MANO's sizes (778 vertices, dense weights; "
                         "bench_core.py's), in place of --model")
    ap.add_argument("--mesh-n", type=int, default=200_000)
    ap.add_argument("--shard-size", type=int, default=10_000)
    ap.add_argument("--renders", type=int, default=8)
    ap.add_argument("--skip-renders", action="store_true")
    ap.add_argument("--tmp", default=None, help="folder for the temporary datasets")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        if args.mano_size:
            sys.path.insert(0, str(ROOT / "scripts"))
            from bench_core import mano_size_model

            import mano_core as mc

            args.model = str(mc.save(mano_size_model(), Path(d) / "mano_size.npz"))
        name = "random, MANO sizes" if args.mano_size else args.model or "bundled hand"
        print(f"{os.cpu_count()} cores; model: {name}; figures vary between runs on a shared "
              "machine")
        mesh_only(args)
        if not args.skip_renders:
            renders(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
