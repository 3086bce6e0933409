"""Write pickles the way Python 2 wrote MANO's files: protocol 2, str as bytes, chumpy objects.

A tiny opcode emitter, so the tests need neither Python 2 nor chumpy nor scipy.
"""

from __future__ import annotations

import struct

import numpy as np


class Ch:
    """Stands for chumpy.ch.Ch: pickled as copy_reg._reconstructor + state dict with 'x'."""

    def __init__(self, x):
        self.x = np.asarray(x)


class Csc:
    """Stands for scipy.sparse.csc.csc_matrix: reconstructor + state with data/indices/indptr."""

    def __init__(self, dense, module="scipy.sparse.csc"):
        d = np.asarray(dense)
        cols = [np.flatnonzero(d[:, j]) for j in range(d.shape[1])]
        self.indices = np.concatenate(cols).astype(np.int32)
        self.data = np.concatenate([d[c, j] for j, c in enumerate(cols)])
        self.indptr = np.r_[0, np.cumsum([len(c) for c in cols])].astype(np.int32)
        self.shape = d.shape
        self.module = module


class Global:
    def __init__(self, module, name):
        self.module, self.name = module, name


class Reduce:
    """callable(*args), optionally followed by BUILD with state."""

    def __init__(self, func: Global, args: tuple, state=None):
        self.func, self.args, self.state = func, args, state


class Py2Pickler:
    def __init__(self):
        self.out = bytearray(b"\x80\x02")  # PROTO 2

    def dumps(self, obj) -> bytes:
        self.save(obj)
        self.out += b"."
        return bytes(self.out)

    def save(self, obj):
        o = self.out
        if obj is None:
            o += b"N"
        elif obj is True or obj is False:
            o += b"\x88" if obj else b"\x89"
        elif isinstance(obj, int):
            o += b"J" + struct.pack("<i", obj) if -2**31 <= obj < 2**31 else b"L%dL\n" % obj
        elif isinstance(obj, float):
            o += b"G" + struct.pack(">d", obj)
        elif isinstance(obj, (str, bytes)):  # a Python 2 str
            raw = obj.encode("latin1") if isinstance(obj, str) else obj
            o += (b"U" + bytes([len(raw)]) if len(raw) < 256 else b"T" + struct.pack("<I", len(raw)))
            o += raw
        elif isinstance(obj, tuple):
            o += b"("
            for x in obj:
                self.save(x)
            o += b"t"
        elif isinstance(obj, list):
            o += b"]("
            for x in obj:
                self.save(x)
            o += b"e"
        elif isinstance(obj, dict):
            o += b"}("
            for k, v in obj.items():
                self.save(k)
                self.save(v)
            o += b"u"
        elif isinstance(obj, Global):
            o += b"c" + obj.module.encode() + b"\n" + obj.name.encode() + b"\n"
        elif isinstance(obj, Reduce):
            self.save(obj.func)
            self.save(obj.args)
            o += b"R"
            if obj.state is not None:
                self.save(obj.state)
                o += b"b"
        elif isinstance(obj, np.ndarray):
            self.save(array_reduce(obj))
        elif isinstance(obj, Ch):
            # Ch.__getstate__ is a copy of __dict__ without _parents and _cache
            state = {"x": obj.x, "_itr": None, "_make_dense": False, "_make_sparse": False,
                     "_depends_on_deps": {}, "_dirty_vars": Reduce(Global("__builtin__", "set"),
                                                                   (["x"],))}
            self.save(reconstructor("chumpy.ch", "Ch", state))
        elif isinstance(obj, Csc):
            state = {"_shape": obj.shape, "data": obj.data, "indices": obj.indices,
                     "indptr": obj.indptr, "maxprint": 50}
            self.save(reconstructor(obj.module, "csc_matrix", state))
        else:
            raise TypeError(type(obj))


def reconstructor(module, name, state):
    return Reduce(Global("copy_reg", "_reconstructor"),
                  (Global(module, name), Global("__builtin__", "object"), None), state)


def dtype_reduce(dt: np.dtype) -> Reduce:
    code = dt.str[1:] if dt.str[0] in "<>|=" else dt.str
    order = "|" if dt.itemsize == 1 else "<"
    return Reduce(Global("numpy", "dtype"), (code, 0, 1), (3, order, None, None, None, -1, -1, 0))


def array_reduce(a: np.ndarray) -> Reduce:
    a = np.ascontiguousarray(a)
    return Reduce(Global("numpy.core.multiarray", "_reconstruct"),
                  (Global("numpy", "ndarray"), (0,), b"b"),
                  (1, tuple(a.shape), dtype_reduce(a.dtype), False, a.tobytes()))


def official_layout(model, chumpy_shapedirs=True, sparse_regressor=True, with_pca=True):
    """A dict shaped like MANO_RIGHT.pkl, for Py2Pickler."""
    kt = np.vstack([np.where(model.parents < 0, 4294967295, model.parents),
                    np.arange(16)]).astype(np.int64)
    d = {
        "v_template": Ch(model.v_template) if chumpy_shapedirs else np.array(model.v_template),
        "f": np.asarray(model.faces, np.uint32),
        "shapedirs": Ch(model.shapedirs) if chumpy_shapedirs else np.array(model.shapedirs),
        "posedirs": np.array(model.posedirs),
        "J_regressor": Csc(model.J_regressor) if sparse_regressor else np.array(model.J_regressor),
        "weights": np.array(model.weights),
        "kintree_table": kt,
        "J": np.array(model.rest_joints()),
        "bs_style": "lbs",
        "bs_type": "lrotmin",
    }
    if with_pca:
        d["hands_components"] = np.array(model.hands_components)
        d["hands_mean"] = np.array(model.hands_mean)
        d["hands_coeffs"] = np.zeros((4, 45))
    return d


def dumps(obj) -> bytes:
    return Py2Pickler().dumps(obj)
