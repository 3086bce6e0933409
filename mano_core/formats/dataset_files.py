"""Reading datasets' pickle-based files safely: ``.pkl``, ``.npy`` and ``.npz`` holding dicts.

Datasets store MANO parameters as pickles (HO-3D ``meta/*.pkl``), as ``np.save`` of a dict
(ARCTIC ``*.mano.npy``: a 0-d object array, i.e. a pickle inside a ``.npy``) or as ``.npz``
members that are such object arrays (GRAB). All of them go through the allow-list unpickler
(:mod:`mano_core.formats.safe_pickle`) with object arrays enabled: numpy arrays, numbers,
strings, lists and dicts come out; any other global gives :class:`ModelFormatError` before it
runs. Numeric ``.npy``/``.npz`` members are read without pickles at all.
"""

from __future__ import annotations

import io
import os
import zipfile
import zlib

import numpy as np

from ..errors import ModelFormatError
from .arrays import MAX_ARRAY_BYTES, read_file_bytes, read_npz
from .safe_pickle import safe_load

__all__ = ["read_pickle", "read_npy", "read_npz_members"]


def read_pickle(path: str | os.PathLike, *, extra=None, what: str = "file"):
    """The content of a pickle file as plain Python/numpy objects (allow-list, object arrays
    allowed; ``extra`` stand-ins as in :func:`safe_load`)."""
    data = read_file_bytes(path, what=what)
    try:
        return safe_load(data, object_arrays=True, extra=extra)
    except ModelFormatError as e:
        raise ModelFormatError(f"{path}: {e}") from None


def read_npy(path: str | os.PathLike, *, what: str = "file"):
    """A ``.npy`` file: a numeric array, or the item(s) of an object array (``np.save(dict)``)."""
    data = read_file_bytes(path, what=what)
    try:
        return _npy_value(io.BytesIO(data), len(data))
    except ModelFormatError as e:
        raise ModelFormatError(f"{path}: {e}") from None


def read_npz_members(path: str | os.PathLike, names=None, *, what: str = "file") -> dict:
    """Members of an ``.npz`` (all, or ``names``): numeric and text arrays as arrays, object
    arrays as their items (a 0-d member as its one item)."""
    data = read_file_bytes(path, what=what)
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
        infos = {i.filename[:-4]: i for i in zf.infolist() if i.filename.endswith(".npy")}
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError) as e:
        raise ModelFormatError(f"{path}: not a readable .npz file ({e})") from None
    wanted = list(infos) if names is None else [n for n in names if n in infos]
    out, plain, left = {}, [], MAX_ARRAY_BYTES
    for key in wanted:
        info = infos[key]
        if info.file_size > left:
            raise ModelFormatError(f"{path}: member {key!r} declares {info.file_size} bytes, "
                                   f"over the {MAX_ARRAY_BYTES >> 20} MiB limit")
        try:
            with zf.open(info) as f:
                if _header(f)[2].hasobject:
                    with zf.open(info) as g:
                        out[key] = _npy_value(g, info.file_size)
                    left -= info.file_size
                else:
                    plain.append(key)
        except ModelFormatError as e:
            raise ModelFormatError(f"{path}: member {key!r}: {e}") from None
        except (zipfile.BadZipFile, zlib.error, OSError, ValueError, EOFError) as e:
            raise ModelFormatError(f"{path}: member {key!r} is corrupt ({e})") from None
    if plain:
        out.update(read_npz(data, plain, source=str(path), text=plain, budget=left))
    return out


def _header(f):
    try:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            return np.lib.format.read_array_header_1_0(f)
        if version == (2, 0):
            return np.lib.format.read_array_header_2_0(f)
    except ValueError as e:
        raise ModelFormatError(f"not a .npy array ({e})") from None
    raise ModelFormatError(f"unsupported .npy version {version}")


def _npy_value(f, size: int):
    shape, fortran, dtype = _header(f)
    if dtype.hasobject:
        if dtype != np.dtype(object):
            raise ModelFormatError(f"dtype {dtype} is not allowed")
        return safe_load(f.read(size + 1), object_arrays=True)  # a 0-d array gives its item
    if dtype.kind not in "biufU" or dtype.names is not None or dtype.subdtype is not None:
        raise ModelFormatError(f"dtype {dtype} is not allowed (numbers and text only)")
    n = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    raw = f.read(n + 1)
    if n > MAX_ARRAY_BYTES or len(raw) != n:
        raise ModelFormatError(f"shape {shape} needs {n} bytes, the file holds {len(raw)}")
    return np.frombuffer(raw, dtype).reshape(shape, order="F" if fortran else "C").copy()
