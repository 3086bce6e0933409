"""Generate the bundled synthetic right hand, ``mano_core/data/default_right.npz``.

A thin command line over :func:`mano_core.synthetic.build` (the generator and its stages are
documented there). Run ``python scripts/make_default_hand.py [--out PATH]``; it prints each
stage's time and figures, among them the held-out errors of LBS alone and of LBS plus
correctives against the reference deformation.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import mano_core as mc  # noqa: E402
from mano_core import synthetic  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=mc.DEFAULT_RIGHT_PATH, help="output .npz path")
    args = ap.parse_args(argv)
    model, fig = synthetic.build(verbose=True)
    mc.save(model, args.out)
    size = args.out.stat().st_size
    print(f"wrote {args.out} ({size / 1e6:.2f} MB) in {fig['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
