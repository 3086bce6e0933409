"""``mano-hands dataset``: a synthetic training set (labels, optional renders) in Parquet shards.

Registered in :func:`mano_core.cli.build_parser` by :func:`add_parser`; the work is
:mod:`mano_core.dataset.run`. Every argument is checked before any work starts.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(sub) -> None:
    """Add the ``dataset`` subcommand to the subparsers ``sub`` of ``mano-hands``."""
    sp = sub.add_parser(
        "dataset", help="make a synthetic dataset: sampled hands, labels, renders (Ray)",
        description=__doc__.split("\n")[0])
    sp.add_argument("--n", type=int, required=True, help="number of samples")
    sp.add_argument("--out", required=True, metavar="DIR", help="dataset folder")
    sp.add_argument("--hands", choices=("right", "left", "both"), default="right",
                    help="hands in every sample (default right)")
    sp.add_argument("--render", action=argparse.BooleanOptionalAction, default=True,
                    help="render RGB, depth and mask with Blender (default); --no-render: "
                         "parameters, keypoints and (with --vertices) vertices only")
    sp.add_argument("--resolution", type=int, default=256, help="image size in pixels (square)")
    sp.add_argument("--samples", type=int, default=16, help="Cycles samples per pixel")
    sp.add_argument("--seed", type=int, default=0, help="dataset seed; (seed, index) makes a sample")
    sp.add_argument("--shard-size", type=int, default=1000, help="samples per shard")
    sp.add_argument("--workers", type=int, default=None, metavar="K",
                    help="workers (default: every CPU of the machine or cluster)")
    sp.add_argument("--address", default=None, metavar="ray://...",
                    help="an existing Ray cluster (default: Ray on this machine)")
    sp.add_argument("--model", default=None, metavar="PATH",
                    help="MANO model file; default the bundled hand")
    sp.add_argument("--poses", default=None, metavar="FILE",
                    help="canonical parameters file (.npz) whose hand poses replace the PCA prior")
    sp.add_argument("--vertices", action="store_true", help="also store each hand's vertices")
    sp.add_argument("--resume", action="store_true",
                    help="finish the dataset already in DIR (same settings); finished shards stay")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.set_defaults(func=cmd_dataset)


def cmd_dataset(a) -> int:
    from .cli import UsageError

    if a.workers is not None and a.workers <= 0:
        raise UsageError(f"--workers: must be positive, got {a.workers}")
    try:
        from .dataset import run
        from .dataset._extra import require

        require("ray")
        require("tqdm")
        require("pyarrow")
        sides = ("right", "left") if a.hands == "both" else (a.hands,)
        settings = run.make_settings(
            a.n, sides=sides, render=a.render, resolution=a.resolution, samples=a.samples,
            seed=a.seed, shard_size=a.shard_size, vertices=a.vertices, model=a.model,
            poses=a.poses)
        if a.render:
            require("PIL")
    except (ImportError, ValueError) as e:
        raise UsageError(str(e)) from None
    command = [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv else None
    try:
        summary = run.run(settings, a.out, workers=a.workers, address=a.address,
                          resume=a.resume, progress=not a.quiet, command=command)
    except run.SettingsError as e:
        raise UsageError(str(e)) from None
    except RuntimeError as e:  # a shard failed every retry; finished shards stay for --resume
        print(f"mano-hands: error: {e}", file=sys.stderr)
        return 1
    rate = summary["samples"] / summary["seconds"] if summary["seconds"] > 0 else 0.0
    print(f"wrote {summary['samples']} samples in {summary['shards']} shards to {a.out} "
          f"({summary['skipped_shards']} shards already done; {summary['seconds']:.1f} s, "
          f"{rate:.1f} samples/s)")
    return 0
