"""Choosing the model of each hand: the bundled hand, a model file, or its mirror (no bpy)."""

from __future__ import annotations

import os
import warnings

from .core import mc, naming


def _load(path: str):
    """Load a model file, collecting the loader's warnings as strings."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = mc.load(path)
    return model, [str(w.message) for w in caught]


def hand_model(side: str, path: str = "", right_reference: str = ""):
    """The model for a hand of ``side`` and messages worth showing the user.

    path : model file, or '' for the bundled hand. A file of the other side is mirrored
    (``mano_core.mirror``); a left file for a left hand is used as it is, after an audit
    against ``right_reference`` (a right model file) when one is given.
    Raises FileNotFoundError / mano_core.ModelFormatError / ValueError on bad input.
    """
    side = naming.check_side(side)
    if not path:
        return mc.default_model(side), []
    path = os.path.abspath(os.path.expanduser(path))
    model, notes = _load(path)
    if model.side != side:
        return mc.mirror(model), notes + [f"{os.path.basename(path)}: {model.side} model "
                                          f"mirrored to a {side} hand"]
    if side == "left" and right_reference:
        ref_path = os.path.abspath(os.path.expanduser(right_reference))
        if ref_path != path and os.path.isfile(ref_path):
            right, more = _load(ref_path)
            notes += more
            if right.side == "right":
                report = mc.audit(model, right)
                if not report.ok:
                    notes.append(f"{os.path.basename(path)} differs from the mirror of "
                                 f"{os.path.basename(ref_path)} in: "
                                 + ", ".join(report.bad_fields()))
    return model, notes


def hand_models(sides, path: str = "", pref_right: str = "", pref_left: str = ""):
    """Models for several hands, all loaded and checked before any is built.

    sides : e.g. ('right', 'left'); path : the operator's file ('' = use the preferences);
    pref_right / pref_left : the preferences' files ('' = unset; an unset left file means the
    right one, mirrored). Returns (models, messages).
    """
    chosen, notes = [], []
    for side in sides:
        file = path or (pref_left if side == "left" and pref_left else pref_right)
        model, more = hand_model(side, file, pref_right)
        chosen.append(model)
        notes += more
    return chosen, notes
