"""Torch tensors inside plain pickles (OakInk, OakInk2 annotations), read as numpy arrays.

``pickle.dump`` of a ``torch.Tensor`` writes ``torch._utils._rebuild_tensor_v2(storage, offset,
size, stride, requires_grad, OrderedDict())`` whose storage is
``torch.storage._load_from_bytes(b)``, ``b`` being torch's legacy serialization of the storage:
five pickles (magic number, protocol 1001, system info, a persistent id
``('storage', torch.FloatStorage, key, 'cpu', numel, None)``, the list of storage keys) and then,
per key, the element count (int64) and the raw little-endian elements.

:data:`TORCH_GLOBALS` are stand-ins for those three globals, to pass as ``extra`` to
:func:`mano_core.formats.safe_pickle.safe_load`; torch is never imported and nothing else from
the file is allowed. The stand-ins only record their arguments; the resolver turns them into
numpy arrays (a copy per tensor), each charged to the file's byte budget before it is made, so
a tensor of stride 0 or a storage declaring more elements than it holds cannot take memory.
"""

from __future__ import annotations

import io
import math

import numpy as np

from ..errors import ModelFormatError
from .safe_pickle import SafeUnpickler
from .stand_ins import Deferred, StandIn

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


_STORAGE_TYPES = {StandIn(f"torch.{n}"): np.dtype(t) for n, t in _STORAGES.items()}


class _StorageRef:
    def __init__(self, key: str, dtype: np.dtype, numel: int):
        self.key, self.dtype, self.numel = key, dtype, numel


class _LegacyUnpickler(SafeUnpickler):
    """One of the pickles of a legacy storage stream: storage classes as markers, persistent ids
    as :class:`_StorageRef` (the opcode scan of :class:`SafeUnpickler` runs first)."""

    def __init__(self, file):
        super().__init__(file, extra={("torch", m.name[6:]): m for m in _STORAGE_TYPES},
                         encoding="latin1")

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 6 and pid[0] == "storage"
                and isinstance(pid[1], StandIn) and pid[1] in _STORAGE_TYPES
                and isinstance(pid[2], str) and type(pid[4]) is int
                and 0 <= pid[4] <= _MAX_ELEMENTS and pid[5] is None):
            raise ModelFormatError("torch storage: unexpected persistent id")
        return _StorageRef(pid[2], _STORAGE_TYPES[pid[1]], pid[4])


class _Storage(Deferred):
    """``torch.storage._load_from_bytes(data)``: becomes a 1-D numpy array (a view of data)."""

    __slots__ = ()

    def convert(self, resolver, depth: int) -> np.ndarray:
        data = self.state
        f = io.BytesIO(data)
        try:
            head = [_LegacyUnpickler(f).load() for _ in range(3)]
            ref = _LegacyUnpickler(f).load()
            keys = _LegacyUnpickler(f).load()
        except ModelFormatError as e:
            raise ModelFormatError(f"torch storage: {e}") from e
        except Exception as e:  # the C unpickler on untrusted bytes, after the opcode scan
            raise ModelFormatError(f"torch storage: not readable ({type(e).__name__}: {e})"
                                   ) from e
        if head[0] != _MAGIC or head[1] != _PROTOCOL or not isinstance(head[2], dict):
            raise ModelFormatError("torch storage: not torch's legacy serialization")
        if head[2].get("little_endian", False) is not True:
            raise ModelFormatError("torch storage: big-endian data is not supported")
        if not isinstance(ref, _StorageRef) or keys != [ref.key]:
            raise ModelFormatError("torch storage: expected exactly one storage")
        count = int.from_bytes(f.read(8), "little")
        nbytes = count * ref.dtype.itemsize
        present = (len(data) - f.tell()) // ref.dtype.itemsize
        if count != ref.numel or present < count:
            raise ModelFormatError(f"torch storage: {count} elements counted, {ref.numel} "
                                   f"declared, {present} present")
        resolver.budget.charge(nbytes, "a torch storage")
        return np.frombuffer(data, ref.dtype, count, f.tell())


def _load_from_bytes(data) -> _Storage:
    if not isinstance(data, (bytes, bytearray)):
        raise ModelFormatError("torch storage: expected bytes")
    rec = _Storage()
    rec.state = bytes(data)
    return rec


class _Tensor(Deferred):
    """``torch._utils._rebuild_tensor_v2``: a strided view of its storage, copied."""

    __slots__ = ()

    def convert(self, resolver, depth: int) -> np.ndarray:
        storage, offset, size, stride = self.state
        storage = resolver(storage, depth)
        if not isinstance(storage, np.ndarray) or storage.ndim != 1:
            raise ModelFormatError("torch tensor: storage is not a torch storage")
        resolver.budget.charge(math.prod(size) * storage.itemsize,
                               f"a torch tensor of size {size}")
        if 0 in size:
            return np.zeros(size, storage.dtype)
        last = offset + sum((n - 1) * s for n, s in zip(size, stride))
        if last >= storage.size:
            raise ModelFormatError("torch tensor: reaches past its storage")
        item = storage.itemsize
        view = np.lib.stride_tricks.as_strided(storage[offset:], size, [s * item for s in stride])
        return np.array(view)


def _rebuild_tensor(storage, offset, size, stride, requires_grad=False, hooks=None,
                    metadata=None) -> _Tensor:
    """``torch._utils._rebuild_tensor_v2``: checked arguments, recorded."""
    ints = (offset,) + (size if isinstance(size, tuple) else ()) + \
        (stride if isinstance(stride, tuple) else ())
    ok = (isinstance(size, tuple) and isinstance(stride, tuple) and len(size) == len(stride)
          and len(size) <= 32 and all(type(n) is int and 0 <= n < 1 << 48 for n in ints))
    if not ok or hooks not in (None, {}) or metadata not in (None, {}):
        raise ModelFormatError("torch tensor: unexpected size, stride or hooks")
    rec = _Tensor()
    rec.state = (storage, offset, size, stride)
    return rec


def _ordered_dict(items=()):
    """``collections.OrderedDict`` (torch writes an empty one for the tensor's hooks)."""
    if not (isinstance(items, (list, tuple)) and all(
            isinstance(i, tuple) and len(i) == 2 and isinstance(i[0], str) for i in items)):
        raise ModelFormatError("refusing an OrderedDict of anything but string keys")
    return dict(items)


#: Stand-ins for the globals a pickled CPU tensor names (``extra`` for ``safe_load``).
TORCH_GLOBALS = {
    ("torch._utils", "_rebuild_tensor_v2"): StandIn("torch._utils._rebuild_tensor_v2",
                                                    _rebuild_tensor),
    ("torch.storage", "_load_from_bytes"): StandIn("torch.storage._load_from_bytes",
                                                   _load_from_bytes),
    ("collections", "OrderedDict"): StandIn("collections.OrderedDict", _ordered_dict),
}
