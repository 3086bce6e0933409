"""Bounded reading of ``.npz`` files (model files and parameter files), no pickles ever.

``read_npz`` reads only the members asked for; for each it checks, before decompressing, the
zip entry's declared size and the ``.npy`` header's dtype and shape against one byte budget,
then reads exactly the bytes the header declares. Anything else (not a zip, a member that is
not ``.npy``, object or complex dtypes, sizes that disagree) is a :class:`ModelFormatError`.
"""

from __future__ import annotations

import io
import math
import os
import zipfile
import zlib
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import ModelFormatError

#: Byte budget for all arrays read from one file: 64 x the size of a MANO model (~4 MB).
MAX_ARRAY_BYTES = 256 << 20
#: Largest file read at all (a compressed .npz is smaller than its arrays).
MAX_FILE_BYTES = MAX_ARRAY_BYTES
_NUMERIC = "biuf"


def read_file_bytes(path: str | os.PathLike, *, what: str = "file",
                    max_bytes: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of ``path``; ``FileNotFoundError`` if missing, ModelFormatError if too big/empty."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} not found: {p}")
    size = p.stat().st_size
    if size > max_bytes:
        raise ModelFormatError(f"{p}: {size} bytes is too large for a {what} "
                               f"(limit {max_bytes >> 20} MiB)")
    data = p.read_bytes()
    if not data:
        raise ModelFormatError(f"{p}: empty file")
    return data


def read_npz(data: bytes, names: Iterable[str] | None = None, *, source: str = "file",
             text: Iterable[str] = (), budget: int = MAX_ARRAY_BYTES) -> dict[str, np.ndarray]:
    """Arrays of an ``.npz`` held in ``data``, keyed by member name without ``.npy``.

    names : the members to read (others are never decompressed); None reads every member.
        Missing names are simply absent from the result.
    text : members that may hold strings (unicode arrays, e.g. JSON metadata); every other
        member must be real numbers (bool, int, float).
    budget : bytes all the arrays read may take together.
    """
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
        infos = zf.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError) as e:
        raise ModelFormatError(f"{source}: not a readable .npz file ({e})") from None
    members: dict[str, zipfile.ZipInfo] = {}
    for info in infos:
        key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
        if key in members:
            raise ModelFormatError(f"{source}: member {key!r} appears twice")
        members[key] = info
    wanted = list(members) if names is None else [n for n in dict.fromkeys(names) if n in members]
    text = set(text)
    out: dict[str, np.ndarray] = {}
    left = budget
    for key in wanted:
        info = members[key]
        if not info.filename.endswith(".npy"):
            raise ModelFormatError(f"{source}: member {info.filename!r} is not a .npy array")
        if info.file_size > left + 4096:  # header + data; the header is small
            raise ModelFormatError(f"{source}: member {key!r} declares {info.file_size} bytes, "
                                   f"over the {budget >> 20} MiB limit")
        try:
            with zf.open(info) as f:
                arr = _read_npy(f, info.file_size, key in text, left)
        except ModelFormatError as e:
            raise ModelFormatError(f"{source}: member {key!r}: {e}") from None
        except (zipfile.BadZipFile, zlib.error, OSError, ValueError, EOFError, RuntimeError,
                NotImplementedError) as e:
            raise ModelFormatError(f"{source}: member {key!r} is corrupt ({e})") from None
        left -= arr.nbytes
        out[key] = arr
    return out


def _read_npy(f, declared: int, allow_text: bool, left: int) -> np.ndarray:
    """One ``.npy`` stream: header checked, then exactly its data bytes read."""
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
    else:
        raise ModelFormatError(f"unsupported .npy version {version}")
    kinds = _NUMERIC + ("U" if allow_text else "")
    if dtype.kind not in kinds or dtype.subdtype is not None or dtype.names is not None:
        raise ModelFormatError(f"dtype {dtype} is not allowed (real numbers only)")
    if not all(isinstance(n, int) and n >= 0 for n in shape):
        raise ModelFormatError(f"bad shape {shape}")
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes > left:
        raise ModelFormatError(f"shape {shape} needs {nbytes} bytes, over the byte budget")
    header = f.tell()
    if header + nbytes != declared:
        raise ModelFormatError(f"shape {shape} needs {nbytes} bytes, the member holds "
                               f"{declared - header}")
    raw = f.read(nbytes)
    if len(raw) != nbytes:
        raise ModelFormatError("truncated array data")
    return np.frombuffer(raw, dtype).reshape(shape, order="F" if fortran else "C").copy()
