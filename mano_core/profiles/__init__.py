"""Dataset and library profiles: read MANO parameters as each source stores them.

A profile states everything its source's own loader assumes (pose form, PCA and mean
convention, units, frame, which hands) and reads its file layout; the result is canonical
:class:`~mano_core.params.HandParams` per hand that reproduce the source's meshes with
``forward``. ``docs/conventions.md`` lists, per profile, the layout, the conventions, the left-hand
model the dataset was annotated with, and where each fact was checked.

Use :func:`mano_core.read_params` (the hands) or :func:`import_params` (also the notes on what
was applied). Each profile is a module with ``SUMMARY``, ``USES`` (the common options it
reads), ``OPTIONS`` (its own options and their defaults) and ``read(path, ctx)``.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..params import HandParams
from ._common import Context

__all__ = ["PROFILES", "Imported", "import_params", "parse_options", "summary"]

#: Public profile names (module names in this package).
PROFILES = ("canonical", "freihand", "ho3d", "dexycb", "interhand", "arctic", "grab", "h2o",
            "contactpose", "oakink", "oakink2", "smplx", "manopth", "manotorch")


@dataclass
class Imported:
    """What :func:`import_params` read: ``hands`` (``{'right': HandParams, ...}``) and ``notes``
    (one line per convention applied or frame left out)."""

    hands: dict[str, HandParams]
    notes: list[str] = field(default_factory=list)


def parse_options(pairs) -> dict:
    """Profile options from ``KEY=VALUE`` strings (command lines, UI fields): ``true``/``false``,
    ``none``, integers and floats are converted, anything else stays text."""
    out = {}
    for p in pairs or ():
        key, sep, val = p.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValueError(f"options: expected KEY=VALUE, got {p!r}")
        out[key] = _value(val.strip())
    return out


def _value(text: str):
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low == "none":
        return None
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def _module(profile: str):
    if profile not in PROFILES:
        raise ValueError(f"profile: expected one of {', '.join(PROFILES)}, got {profile!r}")
    return importlib.import_module(f"{__name__}.{profile}")


def summary(profile: str) -> str:
    """One line on what ``profile`` reads."""
    return _module(profile).SUMMARY


def import_params(path: str | os.PathLike, profile: str = "canonical", *, model=None,
                  **options) -> Imported:
    """Canonical parameters of the hands in ``path``, read the way ``profile``'s source does.

    model : right or left model (HandModel or path; None: the bundled hand), supplying
    ``hands_mean``, ``hands_components`` and ``J0(betas)`` where the convention needs them; the
    other side is its mirror unless ``left_model`` is given. Common options: ``side`` (formats
    that do not say which hand), ``betas`` (numbers or a file: DexYCB's ``mano.yml``),
    ``camera`` and ``camera_id`` (frame changes a profile offers), ``sequence`` (which capture),
    ``templates`` (``{'right': path or (V, 3)}``, GRAB). Profile-specific options are listed in
    ``docs/conventions.md``; an option the profile does not use is a ``ValueError``.
    Raises ``FileNotFoundError`` for a missing path and ``ModelFormatError`` for a file that is
    not in the profile's layout (hostile pickles included: nothing from the file runs).
    """
    mod = _module(profile)
    ctx = Context(profile, mod.USES, mod.OPTIONS, model=model, **options)
    hands = mod.read(Path(path), ctx)
    return Imported(hands, ctx.notes)
