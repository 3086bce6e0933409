"""``python -m mano_core``: the mano-hands command line."""

from .cli import main

raise SystemExit(main())
