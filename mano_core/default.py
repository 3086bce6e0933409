"""The bundled synthetic hand (a stand-in in MANO's layout, not MANO itself)."""

from __future__ import annotations

from pathlib import Path

from .mirror import mirror
from .model import HandModel
from .naming import check_side

DEFAULT_RIGHT_PATH = Path(__file__).with_name("data") / "default_right.npz"


def default_model(side: str = "right") -> HandModel:
    """The bundled right hand, or its mirror (``mirror``) for ``side='left'``."""
    from .formats import load

    side = check_side(side)
    right = load(DEFAULT_RIGHT_PATH, side="right")
    return right if side == "right" else mirror(right)
