"""Optional dependencies of the dataset tier, with one clear error when they are missing."""

from __future__ import annotations

import importlib

EXTRA_HINT = "mano_core.dataset needs the 'dataset' extra: pip install 'mano-hands[dataset]'"


def require(module: str):
    """Import ``module``, or raise ImportError naming the ``dataset`` extra."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"{EXTRA_HINT} (cannot import {module}: {e})") from e
