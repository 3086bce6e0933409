"""An allow-list unpickler for MANO's Python 2 pickles; no code from the file ever runs.

Every global a pickle names goes through :meth:`SafeUnpickler.find_class`. Only the classes that
MANO files use are mapped, each to a harmless stand-in defined here (numpy arrays, dtypes and
scalars, chumpy ``Ch``/``Select``, scipy sparse matrices, ``copy_reg._reconstructor``, ``set``);
anything else raises :class:`ModelFormatError`. Stand-ins only record their arguments; arrays are
built afterwards by :func:`resolve` from raw bytes with ``np.frombuffer``. Object arrays are refused.

Dataset files (``safe_load(data, object_arrays=True, extra=...)``): ``np.save`` of a dict
pickles an object array; with ``object_arrays=True`` such arrays are read as their items (a 0-d
array as its one item, others as nested lists), each item still going through the allow-list.
``extra`` adds stand-ins for a file format's own globals (e.g. torch tensors, see
:mod:`mano_core.formats.torch_pickle`); it can add names, never replace one.
"""

from __future__ import annotations

import io
import pickle

import numpy as np

from ..errors import ModelFormatError

_MAX_BYTES = 1 << 31  # refuse absurd array sizes before allocating


class _Stub:
    """Base of the stand-ins: only ``__setstate__`` with plain data is accepted."""

    state = None

    def __setstate__(self, state):
        self.state = state


class _ArrayStub(_Stub):
    """A numpy array being rebuilt: ``_reconstruct(ndarray, shape, typecode)`` then BUILD."""


class _DtypeStub(_Stub):
    def __init__(self, code, align=False, copy=False):
        if not isinstance(code, str):
            raise ModelFormatError(f"refusing dtype {code!r}")
        try:
            dt = np.dtype(code)
        except TypeError:
            raise ModelFormatError(f"unknown dtype {code!r}") from None
        if dt.kind not in "biufc":
            raise ModelFormatError(f"refusing dtype {code!r}: only numeric arrays are allowed")
        self.dtype = dt

    def to_dtype(self) -> np.dtype:
        dt = self.dtype
        # state: (version, byteorder, subarray, names, fields, elsize, alignment, flags)
        if isinstance(self.state, tuple) and len(self.state) >= 2 and self.state[1] in "<>|=":
            if self.state[1] in "<>":
                dt = dt.newbyteorder(self.state[1])
        return dt


class _ObjectDtypeStub(_DtypeStub):
    """``numpy.dtype('O8')`` of an object array, accepted only with ``object_arrays=True``."""

    def __init__(self, code, align=False, copy=False):
        if code not in ("O", "O4", "O8"):
            _DtypeStub.__init__(self, code, align, copy)
        else:
            self.dtype = np.dtype(object)


class _ChumpyStub(_Stub):
    """A chumpy node (``Ch``, ``Select``); its value is read from its state dict."""


class _SparseStub(_Stub):
    """A scipy sparse matrix (csc or csr); ``fmt`` says which."""

    fmt = "csc"


class _CsrStub(_SparseStub):
    fmt = "csr"


def _reconstruct(cls, shape, typecode):
    if cls is not np.ndarray:
        raise ModelFormatError(f"refusing array subclass {cls!r}")
    return _ArrayStub()


def _reconstructor(cls, base, state=None):
    """``copy_reg._reconstructor`` restricted to the stand-in classes."""
    if not (isinstance(cls, type) and issubclass(cls, _Stub)) or base is not object:
        raise ModelFormatError(f"refusing to reconstruct {cls!r}")
    if state is not None:
        raise ModelFormatError("refusing a reconstructor with base state")
    return cls.__new__(cls)


def _scalar(dtype, data=None):
    if not isinstance(dtype, _DtypeStub) or not isinstance(data, (bytes, str)):
        raise ModelFormatError("refusing a numpy scalar that is not plain numeric data")
    raw = data.encode("latin1") if isinstance(data, str) else data
    dt = dtype.to_dtype()
    if len(raw) != dt.itemsize:
        raise ModelFormatError("numpy scalar has the wrong number of bytes")
    return np.frombuffer(raw, dt)[0]


def _frombuffer(buf, dtype, shape, order):
    stub = _ArrayStub()
    stub.state = (1, tuple(shape), dtype, order == "F", bytes(buf))
    return stub


def _encode(text, encoding="latin1"):
    """``_codecs.encode``, used by Python 3 protocol-2 pickles for bytes."""
    if not isinstance(text, str) or encoding not in ("latin1", "latin-1"):
        raise ModelFormatError("refusing _codecs.encode with unexpected arguments")
    return text.encode("latin1")


_ALLOWED = {}
for _mod in ("numpy.core.multiarray", "numpy._core.multiarray"):
    _ALLOWED[(_mod, "_reconstruct")] = _reconstruct
    _ALLOWED[(_mod, "scalar")] = _scalar
for _mod in ("numpy.core.numeric", "numpy._core.numeric"):
    _ALLOWED[(_mod, "_frombuffer")] = _frombuffer
_ALLOWED.update({
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): _DtypeStub,
    ("copy_reg", "_reconstructor"): _reconstructor,
    ("copyreg", "_reconstructor"): _reconstructor,
    ("__builtin__", "object"): object,
    ("builtins", "object"): object,
    ("__builtin__", "set"): set,
    ("builtins", "set"): set,
    ("__builtin__", "frozenset"): frozenset,
    ("builtins", "frozenset"): frozenset,
    ("_codecs", "encode"): _encode,
    ("chumpy.ch", "Ch"): _ChumpyStub,
    ("chumpy.reordering", "Select"): _ChumpyStub,
    ("chumpy.reordering", "transpose"): _ChumpyStub,
    ("scipy.sparse.csc", "csc_matrix"): _SparseStub,
    ("scipy.sparse._csc", "csc_matrix"): _SparseStub,
    ("scipy.sparse.csr", "csr_matrix"): _CsrStub,
    ("scipy.sparse._csr", "csr_matrix"): _CsrStub,
})


class SafeUnpickler(pickle.Unpickler):
    """Unpickler that maps only allow-listed globals to stand-ins (Python 2 files: latin1).

    object_arrays : also accept object arrays (dataset files); extra : more allowed globals,
    ``{(module, name): stand-in}``, none of which may already be allowed.
    """

    def __init__(self, file, *, object_arrays: bool = False, extra=None, **kwargs):
        super().__init__(file, **kwargs)
        self._extra = dict(extra or {})
        clash = set(self._extra) & set(_ALLOWED)
        if clash:
            raise ValueError(f"extra: {sorted(clash)} are allowed already")
        if object_arrays:
            self._extra[("numpy", "dtype")] = _ObjectDtypeStub

    def find_class(self, module, name):
        if (module, name) in self._extra:
            return self._extra[(module, name)]
        try:
            return _ALLOWED[(module, name)]
        except KeyError:
            raise ModelFormatError(
                f"refusing to load {module}.{name}: not a class a MANO model file uses"
            ) from None

    def persistent_load(self, pid):
        raise ModelFormatError("refusing persistent references in a model file")


def safe_load(data: bytes, *, object_arrays: bool = False, extra=None):
    """Unpickle ``data`` with the allow-list and return plain Python/numpy objects.

    object_arrays, extra : for dataset files, see :class:`SafeUnpickler`.
    """
    try:
        obj = SafeUnpickler(io.BytesIO(data), encoding="latin1", object_arrays=object_arrays,
                            extra=extra).load()
    except ModelFormatError:
        raise
    except RecursionError:
        raise ModelFormatError("pickle nests too deeply") from None
    except Exception as e:  # any other failure: truncated, garbage, wrong opcodes
        raise ModelFormatError(f"not a readable pickle ({type(e).__name__}: {e})") from None
    return resolve(obj)


def resolve(obj, _depth: int = 0):
    """Turn stand-ins into numpy arrays, recursively through dicts, lists and tuples."""
    if _depth > 50:
        raise ModelFormatError("pickle nests too deeply")
    d = _depth + 1
    if isinstance(obj, _ArrayStub):
        items = _object_items(obj.state)
        if items is not None:
            values, shape = [resolve(v, d) for v in items[0]], items[1]
            return values[0] if shape == () else _nested(values, shape)
        return _array_from_state(obj.state)
    if isinstance(obj, _SparseStub):
        return _dense_from_sparse(obj, d)
    if isinstance(obj, _ChumpyStub):
        return _chumpy_value(obj, d)
    if isinstance(obj, _Stub):
        raise ModelFormatError(f"unexpected {type(obj).__name__} in the model file")
    if isinstance(obj, dict):
        return {resolve(k, d): resolve(v, d) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(resolve(v, d) for v in obj)
    return obj


def _object_items(state):
    """``(items, shape)`` of an object array's state, or None for any other array."""
    if not (isinstance(state, tuple) and len(state) in (4, 5)
            and isinstance(state[-3], _ObjectDtypeStub) and state[-3].dtype == object):
        return None
    shape, items = state[-4], state[-1]
    if not (isinstance(shape, tuple) and all(isinstance(n, int) and n >= 0 for n in shape)
            and isinstance(items, list) and len(items) == int(np.prod(shape, dtype=np.int64))):
        raise ModelFormatError("malformed object array in the file")
    return items, shape


def _nested(values: list, shape: tuple) -> list:
    if len(shape) == 1:
        return values
    step = len(values) // shape[0] if shape[0] else 0
    return [_nested(values[i * step:(i + 1) * step], shape[1:]) for i in range(shape[0])]


def _array_from_state(state) -> np.ndarray:
    if not isinstance(state, tuple):
        raise ModelFormatError("malformed numpy array in the model file")
    if len(state) == 5:
        state = state[1:]  # drop the version number
    if len(state) != 4:
        raise ModelFormatError("malformed numpy array in the model file")
    shape, dtype, fortran, raw = state
    if not isinstance(dtype, _DtypeStub):
        raise ModelFormatError("malformed numpy array dtype in the model file")
    if not (isinstance(shape, tuple) and all(isinstance(n, int) and n >= 0 for n in shape)):
        raise ModelFormatError(f"malformed numpy array shape {shape!r}")
    if isinstance(raw, str):
        raw = raw.encode("latin1")  # Python 2 str read with encoding='latin1'
    if not isinstance(raw, (bytes, bytearray)):
        raise ModelFormatError("refusing a numpy array that is not plain numeric data")
    dt = dtype.to_dtype()
    n = int(np.prod(shape, dtype=np.int64)) * dt.itemsize
    if n > _MAX_BYTES or len(raw) != n:
        raise ModelFormatError(
            f"numpy array of shape {shape} needs {n} bytes, the file holds {len(raw)}"
        )
    return np.frombuffer(bytes(raw), dt).reshape(shape, order="F" if fortran else "C").copy()


def _state_dict(stub: _Stub, what: str) -> dict:
    st = stub.state
    if isinstance(st, tuple) and len(st) == 2 and isinstance(st[1], dict):
        st = {**(st[0] or {}), **st[1]}  # (dict state, slot state)
    if not isinstance(st, dict):
        raise ModelFormatError(f"malformed {what} in the model file")
    return st


def _chumpy_value(stub: _ChumpyStub, depth: int) -> np.ndarray:
    st = _state_dict(stub, "chumpy object")
    if "x" in st:
        return np.asarray(resolve(st["x"], depth))
    if "a" in st and "idxs" in st:  # chumpy.reordering.Select: a.ravel()[idxs]
        a = np.asarray(resolve(st["a"], depth))
        idxs = np.asarray(resolve(st["idxs"], depth)).astype(np.int64).ravel()
        if idxs.size and (idxs.min() < -a.size or idxs.max() >= a.size):
            raise ModelFormatError("chumpy Select indexes out of range")
        out = a.ravel()[idxs]
        shape = st.get("preferred_shape")
        return out.reshape(tuple(shape)) if shape is not None else out
    raise ModelFormatError("chumpy object without a value ('x') in the model file")


def _dense_from_sparse(stub: _SparseStub, depth: int) -> np.ndarray:
    st = _state_dict(stub, "sparse matrix")
    try:
        data = np.asarray(resolve(st["data"], depth), dtype=np.float64)
        indices = np.asarray(resolve(st["indices"], depth)).astype(np.int64)
        indptr = np.asarray(resolve(st["indptr"], depth)).astype(np.int64)
        shape = tuple(int(n) for n in st.get("_shape", st.get("shape")))
    except (KeyError, TypeError, ValueError) as e:
        raise ModelFormatError(f"malformed sparse matrix in the model file ({e})") from None
    if len(shape) != 2:
        raise ModelFormatError("sparse matrix is not 2-D")
    major, minor = (shape[1], shape[0]) if stub.fmt == "csc" else shape
    if (indptr.shape != (major + 1,) or indptr[0] != 0 or np.any(np.diff(indptr) < 0)
            or indptr[-1] != data.size or indices.size != data.size
            or (indices.size and (indices.min() < 0 or indices.max() >= minor))):
        raise ModelFormatError("inconsistent sparse matrix in the model file")
    dense = np.zeros((major, minor))
    rows = np.repeat(np.arange(major), np.diff(indptr))
    np.add.at(dense, (rows, indices), data)
    return dense.T.copy() if stub.fmt == "csc" else dense
