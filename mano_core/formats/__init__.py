"""Reading and writing hand models: ``load`` and ``save`` by file extension.

Formats: ``.pkl`` (MANO's layout; read with an allow-list unpickler) and ``.npz`` (ours).
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import ModelFormatError, SideWarning
from ..fileio import atomic_write
from ..model import HandModel
from ..naming import check_side
from . import mano_pkl, npz
from .arrays import read_file_bytes

_READERS = {".pkl": mano_pkl.read, ".npz": npz.read}


def load(path: str | os.PathLike, side: str | None = None) -> HandModel:
    """Load a hand model from ``.pkl`` (official MANO or ours) or ``.npz``.

    side : 'right', 'left' or None. The side comes from this argument, else from the file's
    metadata, else from the rest skeleton (:func:`side_from_skeleton`). A file name that names
    the other side, or an argument that contradicts the geometry, gives a :class:`SideWarning`.
    Raises ``FileNotFoundError`` for a missing path and :class:`ModelFormatError` for a file
    that is corrupt, unsafe or not a hand model.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    reader = _READERS.get(p.suffix.lower())
    if reader is None:
        raise ModelFormatError(f"{p}: unknown model format {p.suffix!r} (use .pkl or .npz)")
    fields, meta = reader(read_file_bytes(p, what="model file"), str(p))
    if "hands_components" not in fields:
        warnings.warn(f"{p}: no pose PCA in the file; using the identity basis and a zero mean",
                      stacklevel=2)
        fields["hands_components"] = np.eye(45)
        fields["hands_mean"] = np.zeros(45)
    stored = fields.pop("side", None)
    fields.setdefault("name", p.name)
    try:
        geometric = side_from_skeleton(np.asarray(fields["J_regressor"], float)
                                       @ np.asarray(fields["v_template"], float))
    except (ValueError, TypeError, IndexError):
        geometric = None  # shapes are wrong: HandModel below names the field
    if side is not None:
        chosen = check_side(side)
        if geometric is not None and geometric != chosen:
            warnings.warn(f"{p}: side={chosen!r} given, but the skeleton is a {geometric} hand",
                          SideWarning, stacklevel=2)
    elif stored is not None:
        chosen = stored
    elif geometric is not None:
        chosen = geometric
    else:
        HandModel(side="right", **fields)  # raises first if a field is malformed
        raise ModelFormatError(f"{p}: cannot tell left from right from the skeleton; pass side=")
    named = side_from_filename(p.name)
    if named is not None and named != chosen:
        warnings.warn(f"{p}: the file name says {named}, but the model is a {chosen} hand",
                      SideWarning, stacklevel=2)
    return HandModel(side=chosen, **fields)


def save(model: HandModel, path: str | os.PathLike) -> Path:
    """Write ``model`` to ``.npz`` or ``.pkl`` atomically; an existing file survives a failure."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".npz":
        data = npz.write(model)
    elif ext == ".pkl":
        data = mano_pkl.write(model)
    else:
        raise ModelFormatError(f"{p}: unknown model format {p.suffix!r} (use .pkl or .npz)")
    atomic_write(p, data)
    return p


def side_from_skeleton(joints: np.ndarray) -> str:
    """Tell a right hand from a left one by the rest skeleton.

    joints : (16, 3). The triple product of wrist->index1, wrist->pinky1, wrist->thumb1 is
    positive for a right MANO hand; a reflection flips its sign. Raises ``ValueError`` when
    the skeleton is too flat to decide.
    """
    j = np.asarray(joints, dtype=float)
    if j.shape != (16, 3):
        raise ValueError(f"joints: expected shape (16, 3), got {j.shape}")
    a, b, c = j[1] - j[0], j[7] - j[0], j[13] - j[0]
    det = float(np.dot(np.cross(a, b), c))
    scale = float(np.linalg.norm(a) * np.linalg.norm(b) * np.linalg.norm(c))
    if scale == 0 or abs(det) < 1e-3 * scale:
        raise ValueError("the skeleton is degenerate: cannot tell left from right")
    return "right" if det > 0 else "left"


def side_from_filename(name: str) -> str | None:
    """'right'/'left' if the file name names exactly one side as a word, else None."""
    words = set(re.split(r"[^a-z]+", name.lower()))
    hits = {"right", "left"} & words
    return hits.pop() if len(hits) == 1 else None
