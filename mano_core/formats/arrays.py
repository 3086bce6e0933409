"""Bounded reading of model and parameter files: one byte budget, ``.npz`` without pickles.

Every array built from one file (``.npz`` members, arrays and dense sparse matrices of a pickle)
is charged to one :class:`ByteBudget` of :data:`MAX_ARRAY_BYTES` before it is allocated.

``read_npz`` reads only the members asked for; for each it checks, before decompressing, the
zip entry's declared size and the ``.npy`` header's dtype and shape against the budget, then
reads exactly the bytes the header declares into the array. Anything else (not a zip, too many
entries, a compression numpy does not write, a member that is not ``.npy``, object or complex
dtypes, sizes that disagree) is a :class:`ModelFormatError`.
"""

from __future__ import annotations

import io
import math
import os
import zipfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import ModelFormatError

__all__ = ["MAX_ARRAY_BYTES", "MAX_FILE_BYTES", "MAX_NPZ_MEMBERS", "ByteBudget",
           "read_file_bytes", "read_npz", "read_npy_bytes", "npz_members", "size_text", "clip"]

#: Bytes all arrays built from one file may take together: 32 x the ~4 MB of an official MANO
#: file's arrays (posedirs alone is 2.5 MB), e.g. a hand mesh of up to ~40,000 vertices.
#: Loading holds the arrays and the model's copies of them, so it stays under ~2.5 x this.
MAX_ARRAY_BYTES = 128 << 20
#: Largest file read at all (a compressed .npz is smaller than its arrays).
MAX_FILE_BYTES = MAX_ARRAY_BYTES
#: Zip entries an .npz may have (a model has 11, a parameter file at most 10).
MAX_NPZ_MEMBERS = 64
_NUMERIC = "biuf"
_CHUNK = 1 << 20
_ZIP_METHODS = (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)  # what numpy.savez(_compressed) writes


def size_text(n: int) -> str:
    """``n`` bytes as text: '128 MiB', '3.2 KiB' or '12 bytes'."""
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift:
            return f"{n / (1 << shift):.3g} {unit}"
    return f"{n} bytes"


class ByteBudget:
    """Bytes the arrays built from one file may still take; :meth:`charge` refuses going over."""

    def __init__(self, limit: int = MAX_ARRAY_BYTES):
        self.limit = self.left = int(limit)

    def charge(self, nbytes: int, what: str) -> None:
        """Take ``nbytes`` (a Python int, any size) for ``what``, or raise ModelFormatError."""
        if nbytes > self.left:
            raise ModelFormatError(
                f"{what} needs {size_text(nbytes)}, over the {size_text(self.limit)} limit for "
                f"all arrays of one file ({size_text(self.left)} left)")
        self.left -= nbytes


def read_file_bytes(path: str | os.PathLike, *, what: str = "file",
                    max_bytes: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of ``path``: ``FileNotFoundError`` if missing, ModelFormatError if too big or
    empty (never more than ``max_bytes + 1`` bytes are read)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} not found: {p}")
    with open(p, "rb") as f:
        data = f.read(max_bytes + 1)  # never more, even if the file grows meanwhile
    if len(data) > max_bytes:
        raise ModelFormatError(f"{p}: too large for a {what} (limit {size_text(max_bytes)})")
    if not data:
        raise ModelFormatError(f"{p}: empty file")
    return data


def npz_members(data: bytes, *, source: str = "file") -> list[str]:
    """Member names of an ``.npz`` held in ``data`` (``.npy`` dropped), nothing decompressed."""
    return list(_open_npz(data, source)[1])


def read_npz(data: bytes, names: Iterable[str] | None = None, *, source: str = "file",
             text: Iterable[str] = (), objects: Iterable[str] = (),
             budget: int | ByteBudget = MAX_ARRAY_BYTES) -> dict[str, np.ndarray]:
    """Arrays of an ``.npz`` held in ``data``, keyed by member name without ``.npy``.

    names : the members to read (others are never decompressed); None reads every member.
        Missing names are simply absent from the result.
    text : members that may hold strings (unicode arrays, e.g. JSON metadata); every other
        member must be real numbers (bool, int, float).
    objects : members that may be object arrays (datasets' files): read with the allow-list
        unpickler, they come out as their items (a 0-d member as its one item).
    budget : bytes all the arrays read may take together (or a :class:`ByteBudget` to share).
    """
    zf, members = _open_npz(data, source)
    budget = budget if isinstance(budget, ByteBudget) else ByteBudget(budget)
    wanted = list(members) if names is None else [n for n in dict.fromkeys(names) if n in members]
    text, objects = set(text), set(objects)
    out: dict[str, np.ndarray] = {}
    for key in wanted:
        info = members[key]
        if not info.filename.endswith(".npy"):
            raise ModelFormatError(f"{source}: member {info.filename!r} is not a .npy array")
        if info.compress_type not in _ZIP_METHODS:
            raise ModelFormatError(f"{source}: member {key!r} uses zip compression method "
                                   f"{info.compress_type}; numpy writes only stored or deflated")
        if info.file_size > budget.left + 65536:  # data + header (numpy's header limit)
            raise ModelFormatError(f"{source}: member {key!r} declares "
                                   f"{size_text(info.file_size)}, over the "
                                   f"{size_text(budget.limit)} limit for all arrays of a file")
        try:
            with zf.open(info) as f:
                out[key] = _read_npy(f, info.file_size, key in text, key in objects, budget)
        except ModelFormatError as e:
            raise ModelFormatError(f"{source}: member {key!r}: {e}") from e
        except Exception as e:  # zipfile, zlib and numpy's header parser on untrusted bytes
            raise ModelFormatError(f"{source}: member {key!r} is corrupt or not an .npy array "
                                   f"({type(e).__name__}: {clip(e)})") from e
    return out


def read_npy_bytes(data: bytes, *, source: str = "file", text: bool = True,
                   objects: bool = False, budget: int | ByteBudget = MAX_ARRAY_BYTES):
    """The array of a ``.npy`` held in ``data`` (checked as the members of :func:`read_npz`);
    with ``objects``, an object array comes out as its items."""
    budget = budget if isinstance(budget, ByteBudget) else ByteBudget(budget)
    try:
        return _read_npy(io.BytesIO(data), len(data), text, objects, budget)
    except ModelFormatError as e:
        raise ModelFormatError(f"{source}: {e}") from e
    except Exception as e:  # numpy's header parser on untrusted bytes
        raise ModelFormatError(f"{source}: not a readable .npy file "
                               f"({type(e).__name__}: {clip(e)})") from e


def _open_npz(data: bytes, source: str) -> tuple[zipfile.ZipFile, dict[str, zipfile.ZipInfo]]:
    # zipfile builds one object per central-directory record, each of which starts with this
    # signature: counting it bounds that work before it is done.
    if data.count(b"PK\x01\x02") > 4 * MAX_NPZ_MEMBERS:
        raise ModelFormatError(f"{source}: not an .npz file of this project "
                               "(too many zip entries)")
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
        infos = zf.infolist()
    except Exception as e:  # zipfile on untrusted bytes: BadZipFile, ValueError, struct.error...
        raise ModelFormatError(f"{source}: not a readable .npz file "
                               f"({type(e).__name__}: {clip(e)})") from e
    if len(infos) > MAX_NPZ_MEMBERS:
        raise ModelFormatError(f"{source}: {len(infos)} zip entries, more than the "
                               f"{MAX_NPZ_MEMBERS} an .npz of this project has")
    members: dict[str, zipfile.ZipInfo] = {}
    for info in infos:
        key = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
        if key in members:
            raise ModelFormatError(f"{source}: member {key!r} appears twice")
        members[key] = info
    return zf, members


def _read_npy(f, declared: int, allow_text: bool, allow_objects: bool, budget: ByteBudget):
    """One ``.npy`` stream: header checked, then exactly its data bytes read into the array
    (an object array's pickle through the allow-list unpickler, when allowed)."""
    version = np.lib.format.read_magic(f)  # numpy's parser; errors are caught by read_npz
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
    else:
        raise ModelFormatError(f"unsupported .npy version {version}")
    if allow_objects and dtype == np.dtype(object):
        from .safe_pickle import safe_load  # safe_pickle imports this module

        return safe_load(f.read(declared - f.tell()), object_arrays=True, budget=budget)
    kinds = _NUMERIC + ("U" if allow_text else "")
    if dtype.kind not in kinds or dtype.subdtype is not None or dtype.names is not None:
        what = "complex numbers" if dtype.kind == "c" else f"dtype {dtype}"
        raise ModelFormatError(f"{what} not allowed (real numbers only)")
    if not all(isinstance(n, int) and n >= 0 for n in shape):
        raise ModelFormatError(f"bad shape {shape}")
    nbytes = math.prod(shape) * dtype.itemsize
    header = f.tell()
    if header + nbytes != declared:
        raise ModelFormatError(f"shape {shape} needs {nbytes} bytes, the member holds "
                               f"{declared - header}")
    budget.charge(nbytes, f"an array of shape {shape}")
    arr = np.empty(shape, dtype, order="F" if fortran else "C")
    raw = arr.reshape(-1, order="F" if fortran else "C").view(np.uint8)  # a view: no copy
    filled = 0
    while filled < nbytes:
        chunk = f.read(min(_CHUNK, nbytes - filled))
        if not chunk:
            raise ModelFormatError("truncated array data")
        raw[filled:filled + len(chunk)] = np.frombuffer(chunk, np.uint8)
        filled += len(chunk)
    if f.read(1):
        raise ModelFormatError("more data than the header declares")
    return arr


def clip(text, n: int = 200) -> str:
    """``str(text)`` (e.g. an exception's message) cut to ``n`` characters: messages may quote
    file contents."""
    s = str(text)
    return s if len(s) <= n else s[:n] + "..."
