"""Reading datasets' pickle-based files safely: ``.pkl``, ``.npy`` and ``.npz`` holding dicts.

Datasets store MANO parameters as pickles (HO-3D ``meta/*.pkl``), as ``np.save`` of a dict
(ARCTIC ``*.mano.npy``: a 0-d object array, i.e. a pickle inside a ``.npy``) or as ``.npz``
members that are such object arrays (GRAB). All of them go through the bounded readers of
:mod:`mano_core.formats.arrays` and the allow-list unpickler
(:mod:`mano_core.formats.safe_pickle`) with object arrays enabled: numpy arrays, numbers,
strings, lists and dicts come out; any other global gives :class:`ModelFormatError` before it
runs, and one byte budget bounds every array of a file. Numeric members are read without
pickles at all.
"""

from __future__ import annotations

import os

from ..errors import ModelFormatError
from .arrays import npz_members, read_file_bytes, read_npy_bytes, read_npz
from .safe_pickle import safe_load

__all__ = ["read_pickle", "read_npy", "read_npz_members"]


def read_pickle(path: str | os.PathLike, *, extra=None, what: str = "file"):
    """The content of a pickle file as plain Python/numpy objects (allow-list, object arrays
    allowed; ``extra`` stand-ins as in :func:`safe_load`)."""
    data = read_file_bytes(path, what=what)
    try:
        return safe_load(data, object_arrays=True, extra=extra)
    except ModelFormatError as e:
        raise ModelFormatError(f"{path}: {e}") from e


def read_npy(path: str | os.PathLike, *, what: str = "file"):
    """A ``.npy`` file: a numeric array, or the item(s) of an object array (``np.save(dict)``)."""
    return read_npy_bytes(read_file_bytes(path, what=what), source=str(path), objects=True)


def read_npz_members(path: str | os.PathLike, names=None, *, what: str = "file") -> dict:
    """Members of an ``.npz`` (all, or ``names``): numeric and text arrays as arrays, object
    arrays as their items (a 0-d member as its one item)."""
    data = read_file_bytes(path, what=what)
    names = npz_members(data, source=str(path)) if names is None else list(names)
    return read_npz(data, names, source=str(path), text=names, objects=names)
