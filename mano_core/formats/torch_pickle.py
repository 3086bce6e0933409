"""Torch tensors inside plain pickles (OakInk, OakInk2 annotations), read as numpy arrays.

``pickle.dump`` of a ``torch.Tensor`` writes ``torch._utils._rebuild_tensor_v2(storage, offset,
size, stride, requires_grad, OrderedDict())`` whose storage is
``torch.storage._load_from_bytes(b)``, ``b`` being torch's legacy serialization of the storage:
five pickles (magic number, protocol 1001, system info, a persistent id
``('storage', torch.FloatStorage, key, 'cpu', numel, None)``, the list of storage keys) and then,
per key, the element count (int64) and the raw little-endian elements.

:data:`TORCH_GLOBALS` are stand-ins for those three globals, to pass as ``extra`` to
:func:`mano_core.formats.safe_pickle.safe_load`; torch is never imported and nothing else from
the file is allowed. The tensor comes out as a numpy array (a copy).
"""

from __future__ import annotations

import io

import numpy as np

from ..errors import ModelFormatError
from .safe_pickle import SafeUnpickler

__all__ = ["TORCH_GLOBALS"]

_MAGIC = 0x1950A86A20F9469CFC6C
_PROTOCOL = 1001
#: Storage classes and their element types (little-endian, as torch writes them here).
_STORAGES = {
    "FloatStorage": "<f4", "DoubleStorage": "<f8", "HalfStorage": "<f2", "LongStorage": "<i8",
    "IntStorage": "<i4", "ShortStorage": "<i2", "CharStorage": "i1", "ByteStorage": "u1",
    "BoolStorage": "?",
}
_MAX_ELEMENTS = 1 << 28


class _StorageType:
    def __init__(self, name: str):
        self.dtype = np.dtype(_STORAGES[name])


class _StorageRef:
    def __init__(self, key: str, dtype: np.dtype, numel: int):
        self.key, self.dtype, self.numel = key, dtype, numel


class _LegacyUnpickler(SafeUnpickler):
    """One of the pickles of a legacy storage stream: storage classes as markers, persistent ids
    as :class:`_StorageRef`."""

    def __init__(self, file):
        super().__init__(file, extra={("torch", n): _StorageType(n) for n in _STORAGES},
                         encoding="latin1")

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 6 and pid[0] == "storage"
                and isinstance(pid[1], _StorageType) and isinstance(pid[2], str)
                and isinstance(pid[4], int) and 0 <= pid[4] <= _MAX_ELEMENTS and pid[5] is None):
            raise ModelFormatError("torch storage: unexpected persistent id")
        return _StorageRef(pid[2], pid[1].dtype, pid[4])


def _load_from_bytes(data) -> np.ndarray:
    """A storage (torch legacy format) as a 1-D numpy array."""
    if not isinstance(data, (bytes, bytearray)):
        raise ModelFormatError("torch storage: expected bytes")
    f = io.BytesIO(data)
    try:
        head = [_LegacyUnpickler(f).load() for _ in range(3)]
        ref = _LegacyUnpickler(f).load()
        keys = _LegacyUnpickler(f).load()
    except ModelFormatError:
        raise
    except Exception as e:
        raise ModelFormatError(f"torch storage: not readable ({type(e).__name__}: {e})") from None
    if head[0] != _MAGIC or head[1] != _PROTOCOL or not isinstance(head[2], dict):
        raise ModelFormatError("torch storage: not torch's legacy serialization")
    if not head[2].get("little_endian", False):
        raise ModelFormatError("torch storage: big-endian data is not supported")
    if not isinstance(ref, _StorageRef) or keys != [ref.key]:
        raise ModelFormatError("torch storage: expected exactly one storage")
    count = int.from_bytes(f.read(8), "little")
    raw = f.read(count * ref.dtype.itemsize)
    if count != ref.numel or len(raw) != count * ref.dtype.itemsize:
        raise ModelFormatError(f"torch storage: {ref.numel} elements declared, "
                               f"{len(raw) // ref.dtype.itemsize} present")
    return np.frombuffer(raw, ref.dtype)


def _rebuild_tensor(storage, offset, size, stride, requires_grad=False, hooks=None,
                    metadata=None) -> np.ndarray:
    """``torch._utils._rebuild_tensor_v2`` as a strided view of the storage, copied."""
    if not isinstance(storage, np.ndarray) or storage.ndim != 1:
        raise ModelFormatError("torch tensor: storage is not a torch storage")
    ok = (isinstance(offset, int) and isinstance(size, tuple) and isinstance(stride, tuple)
          and len(size) == len(stride)
          and all(isinstance(n, int) and n >= 0 for n in size + stride) and offset >= 0)
    if not ok or hooks not in (None, {}) or metadata not in (None, {}):
        raise ModelFormatError("torch tensor: unexpected size, stride or hooks")
    if 0 not in size:
        last = offset + sum((n - 1) * s for n, s in zip(size, stride))
        if last >= storage.size:
            raise ModelFormatError("torch tensor: reaches past its storage")
    else:
        return np.zeros(size, storage.dtype)
    item = storage.itemsize
    view = np.lib.stride_tricks.as_strided(storage[offset:], size, [s * item for s in stride])
    return np.array(view)


#: Stand-ins for the globals a pickled CPU tensor names (``extra`` for ``safe_load``).
TORCH_GLOBALS = {
    ("torch._utils", "_rebuild_tensor_v2"): _rebuild_tensor,
    ("torch.storage", "_load_from_bytes"): _load_from_bytes,
    ("collections", "OrderedDict"): dict,
}
