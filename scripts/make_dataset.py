"""Make a synthetic hand dataset: ``python scripts/make_dataset.py --n N --out DIR [...]``.

The same as ``mano-hands dataset ...`` (see ``mano-hands dataset --help`` and the README).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mano_core.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["dataset", *sys.argv[1:]]))
