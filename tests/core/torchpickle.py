"""Write pickles holding torch tensors the way ``pickle.dump`` does under torch, without torch.

A tensor is ``torch._utils._rebuild_tensor_v2(storage, offset, size, stride, False,
OrderedDict())``; its storage is ``torch.storage._load_from_bytes(b)`` with ``b`` torch's legacy
serialization (magic, protocol 1001, sys info, the storage's persistent id, its key list, then
int64 element count and raw elements). ``tests/compat/test_torch_pickle.py`` checks that real
torch loads these bytes into the same tensors.
"""

from __future__ import annotations

import collections
import contextlib
import io
import pickle
import sys
import types

import numpy as np

_STORAGE = {np.dtype("<f4"): "FloatStorage", np.dtype("<f8"): "DoubleStorage",
            np.dtype("<i8"): "LongStorage"}


class Tensor:
    """Pickles as a torch tensor holding ``array`` (C order; ``offset`` elements of padding in
    front of it in the storage, to exercise offsets)."""

    def __init__(self, array, offset: int = 0):
        self.array = np.ascontiguousarray(array)
        self.offset = offset


@contextlib.contextmanager
def _fake_torch():
    if "torch" in sys.modules:
        raise RuntimeError("real torch is imported: use it instead of the fake writer")
    mods = {n: types.ModuleType(n) for n in ("torch", "torch._utils", "torch.storage")}

    def _rebuild_tensor_v2(*args):
        raise AssertionError("never called")

    def _load_from_bytes(b):
        raise AssertionError("never called")

    _rebuild_tensor_v2.__module__, _load_from_bytes.__module__ = "torch._utils", "torch.storage"
    _rebuild_tensor_v2.__qualname__, _load_from_bytes.__qualname__ = \
        "_rebuild_tensor_v2", "_load_from_bytes"
    mods["torch._utils"]._rebuild_tensor_v2 = _rebuild_tensor_v2
    mods["torch.storage"]._load_from_bytes = _load_from_bytes
    for name in _STORAGE.values():
        cls = type(name, (), {"__module__": "torch", "__qualname__": name})
        setattr(mods["torch"], name, cls)
    sys.modules.update(mods)
    try:
        yield mods
    finally:
        for n in mods:
            sys.modules.pop(n, None)


def _legacy_storage(mods, flat: np.ndarray) -> bytes:
    cls = getattr(mods["torch"], _STORAGE[flat.dtype])
    key = "94000000000000"

    class _P(pickle.Pickler):
        def persistent_id(self, obj):
            return ("storage", cls, key, "cpu", flat.size, None) if obj is flat else None

    f = io.BytesIO()
    for head in (0x1950A86A20F9469CFC6C, 1001,
                 {"protocol_version": 1001, "little_endian": True,
                  "type_sizes": {"short": 2, "int": 4, "long": 4}}):
        pickle.dump(head, f, protocol=2)
    _P(f, protocol=2).dump(flat)
    pickle.dump([key], f, protocol=2)
    f.write(int(flat.size).to_bytes(8, "little"))
    f.write(flat.tobytes())
    return f.getvalue()


def dumps(obj, protocol: int = 2) -> bytes:
    """``pickle.dumps(obj)`` with every :class:`Tensor` written as torch writes a tensor."""
    with _fake_torch() as mods:
        class _P(pickle.Pickler):
            def reducer_override(self, o):
                if isinstance(o, Tensor):
                    a = o.array
                    flat = np.concatenate([np.zeros(o.offset, a.dtype), a.ravel()])
                    stride = tuple(s // a.itemsize for s in a.strides) if a.size else (1,) * a.ndim
                    storage = _Storage(_legacy_storage(mods, flat))
                    return (mods["torch._utils"]._rebuild_tensor_v2,
                            (storage, o.offset, tuple(a.shape), stride, False,
                             collections.OrderedDict()))
                if isinstance(o, _Storage):
                    return (mods["torch.storage"]._load_from_bytes, (o.data,))
                return NotImplemented

        f = io.BytesIO()
        _P(f, protocol=protocol).dump(obj)
        return f.getvalue()


class _Storage:
    def __init__(self, data: bytes):
        self.data = data
