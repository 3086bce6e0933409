"""The seed's two generalization plots, on synthetic scans, in one command.

    python scripts/seed_experiment.py --out DIR [--quick] [--seed S]

Generates the synthetic scan benchmark (``mano_core.scan.benchmark``), trains a right-only
and a mirroring-augmented model, fits the initial and both trained models to every held-out
scan for each number of pose components, and writes ``DIR/results.json``,
``DIR/fig2_mirroring.png``, ``DIR/fig3_training.png`` and the three models
(``DIR/initial.npz``, ``right_only.npz``, ``augmented.npz``). Deterministic for a given seed.
``--quick``: fewer subjects, scans and k values (under 3 minutes on a 2-core machine).
Needs the ``scan`` extra.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _ks(text: str) -> tuple:
    try:
        ks = tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}")
    if not ks or any(not 0 <= k <= 45 for k in ks):
        raise argparse.ArgumentTypeError("k values must lie in 0..45 (0 = full space)")
    return ks


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="output folder")
    ap.add_argument("--quick", action="store_true", help="small run (< 3 min)")
    ap.add_argument("--seed", type=int, default=0, help="dataset seed (default 0)")
    ap.add_argument("--k", type=_ks, help="override the k values, e.g. 0,2,6")
    ap.add_argument("--test-subjects", type=int, help="override the number of test subjects")
    ap.add_argument("--train-subjects", type=int, help="override the training subjects")
    a = ap.parse_args(argv)
    try:
        from mano_core.fileio import atomic_write, check_output_dir
        from mano_core.scan import experiment
        from mano_core.scan.plots import write_plots
    except ImportError as e:
        print(f"seed_experiment: error: {e}", file=sys.stderr)
        return 1
    try:
        out = check_output_dir(a.out, create=True)
    except OSError as e:
        print(f"seed_experiment: error: {e}", file=sys.stderr)
        return 2
    exp = experiment.QUICK if a.quick else experiment.FULL
    data = dataclasses.replace(exp.data, seed=a.seed)
    for flag, name in ((a.test_subjects, "test_subjects"), (a.train_subjects, "train_subjects")):
        if flag is not None:
            if flag < 1:
                ap.error(f"--{name.replace('_', '-')} must be at least 1")
            data = dataclasses.replace(data, **{name: flag})
    exp = dataclasses.replace(exp, data=data, ks=a.k or exp.ks)
    t0 = time.perf_counter()
    results = experiment.run(exp, log=lambda s: print(s, flush=True), save_models=out)
    atomic_write(out / "results.json", json.dumps(results, indent=1).encode())
    for p in write_plots(results, out):
        print(f"wrote {p}")
    print(f"wrote {out / 'results.json'} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
