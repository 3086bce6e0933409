"""An allow-list unpickler for MANO's Python 2 pickles; no code from the file ever runs.

``safe_load`` first checks the opcode stream (:mod:`.pickle_scan`), then unpickles with
:class:`SafeUnpickler`, whose ``find_class`` maps only the names MANO files use to the inert
stand-ins of :mod:`.stand_ins` (numpy arrays, dtypes and scalars, chumpy ``Ch``/``Select``,
scipy sparse matrices, ``copy_reg._reconstructor``, ``set``); anything else raises
:class:`ModelFormatError`. Stand-ins only record their arguments, and ``BUILD`` can set nothing
but the state of a record made from this file. The records become numpy arrays afterwards
(:func:`resolve`), each object once however often it is referenced, every array charged to one
byte budget before it is made (dense sizes of sparse matrices included); only real numeric
dtypes are accepted.
"""

from __future__ import annotations

import io
import math
import pickle
import re

import numpy as np

from ..errors import ModelFormatError
from .arrays import MAX_ARRAY_BYTES, ByteBudget, clip, size_text
from .pickle_scan import MAX_NESTING, MAX_OPCODES, scan_pickle
from .stand_ins import (ALLOWED, ArrayRecord, ChumpyRecord, Deferred, DtypeRecord, Record,
                        ScalarRecord, SparseRecord, brief, inert)

__all__ = ["SafeUnpickler", "safe_load", "resolve"]

_DTYPE_CODE = re.compile(r"(b1|[iu][1248]|f[248])")  # what numpy's dtype reduce writes
_ATOMS = (str, bytes, int, float, bool, type(None))


class SafeUnpickler(pickle.Unpickler):
    """Unpickler that maps only allow-listed globals to stand-ins (Python 2 files: latin1).

    ``load`` first checks the opcode stream (:func:`scan_pickle`; the file must be seekable).
    extra : more allowed globals, ``{(module, name): stand-in}``, none of them allowed already
        (a file format's own, e.g. :data:`mano_core.formats.torch_pickle.TORCH_GLOBALS`);
        plain callables are wrapped so that ``BUILD`` cannot change them.
    Subclasses that override ``persistent_load`` may read persistent ids.
    """

    def __init__(self, file, *, extra=None, **kwargs):
        super().__init__(file, **kwargs)
        self._file = file
        clash = set(extra or {}) & set(ALLOWED)
        if clash:
            raise ValueError(f"extra: {sorted(clash)} are allowed already")
        self._extra = {k: inert(k, v) for k, v in (extra or {}).items()}

    def load(self):
        own = type(self).persistent_load is not SafeUnpickler.persistent_load
        scan_pickle(self._file, persistent_ids=own)
        return super().load()

    def find_class(self, module, name):
        try:
            return self._extra.get((module, name)) or ALLOWED[(module, name)]
        except (KeyError, TypeError):
            raise ModelFormatError(
                f"refusing to load {clip(module, 80)}.{clip(name, 80)}: "
                "not a class a MANO model file uses") from None

    def persistent_load(self, pid):
        raise ModelFormatError("refusing persistent references in a model file")


def safe_load(data: bytes, *, object_arrays: bool = False, extra=None,
              budget: int | ByteBudget = MAX_ARRAY_BYTES):
    """Unpickle ``data`` with the allow-list and return plain Python/numpy objects.

    object_arrays : for dataset files (``np.save`` of a dict pickles an object array): object
        arrays come out as their items (a 0-d array as its one item, others as nested lists),
        each still through the allow-list. extra : see :class:`SafeUnpickler`.
    Arrays are read-only views of the file's bytes. Raises :class:`ModelFormatError` for
    anything that is not such a pickle, whatever goes wrong.
    """
    try:
        obj = SafeUnpickler(io.BytesIO(data), encoding="latin1", extra=extra).load()
    except ModelFormatError:
        raise
    except Exception as e:  # the C unpickler on untrusted bytes; the scan leaves little to find
        raise ModelFormatError(f"not a readable pickle ({type(e).__name__}: {clip(e)})") from e
    return resolve(obj, budget, object_arrays=object_arrays)


def resolve(obj, budget: int | ByteBudget = MAX_ARRAY_BYTES, *, object_arrays: bool = False):
    """Turn the records of an unpickled object into numpy arrays, recursively through dicts,
    lists, tuples and sets; each object once. Raises :class:`ModelFormatError`."""
    budget = budget if isinstance(budget, ByteBudget) else ByteBudget(budget)
    try:
        return _Resolver(budget, object_arrays)(obj, 0)
    except ModelFormatError:
        raise
    except (ValueError, TypeError, OverflowError, MemoryError, RecursionError) as e:
        raise ModelFormatError(f"malformed model data ({type(e).__name__}: {clip(e)})") from e


class _Resolver:
    """``resolver(obj, depth)``: obj with its records converted; each object once (by id),
    cycles and nesting deeper than MAX_NESTING refused, every array charged to the budget."""

    def __init__(self, budget: ByteBudget, object_arrays: bool = False):
        self.budget = budget
        self.object_arrays = object_arrays
        self.done: dict[int, object] = {}
        self.active: set[int] = set()

    def __call__(self, obj, depth: int):
        if isinstance(obj, _ATOMS):
            return obj
        key = id(obj)
        if key in self.done:
            return self.done[key]
        if key in self.active:
            raise ModelFormatError("the pickle refers to an object inside itself")
        if depth > MAX_NESTING:
            raise ModelFormatError(f"objects nested more than {MAX_NESTING} deep")
        self.active.add(key)
        try:
            value = self._convert(obj, depth + 1)
        finally:
            self.active.discard(key)
        self.done[key] = value
        return value

    def _convert(self, obj, d: int):
        if isinstance(obj, Deferred):
            return obj.convert(self, d)
        if isinstance(obj, np.ndarray):  # made by an extra stand-in
            if obj.dtype.kind not in "biufU":
                raise ModelFormatError(f"refusing an array of dtype {obj.dtype}")
            self.budget.charge(obj.nbytes, f"an array of shape {obj.shape}")
            return obj
        if isinstance(obj, ArrayRecord):
            return self._array(obj, d)
        if isinstance(obj, ScalarRecord):
            return self._scalar(obj, d)
        if isinstance(obj, SparseRecord):
            return self._sparse(obj, d)
        if isinstance(obj, ChumpyRecord):
            return self._chumpy(obj, d)
        if isinstance(obj, dict):
            return {self(k, d): self(v, d) for k, v in obj.items()}
        if isinstance(obj, (list, tuple, set, frozenset)):
            return type(obj)(self(v, d) for v in obj)
        if isinstance(obj, bytearray):
            return bytes(obj)
        raise ModelFormatError(f"unexpected {brief(obj)} in the model file")

    # -- arrays
    def _dtype(self, rec, d: int) -> np.dtype:
        if not isinstance(rec, DtypeRecord) or not isinstance(getattr(rec, "args", None), tuple):
            raise ModelFormatError(f"malformed numpy dtype ({brief(rec)})")
        code = rec.args[0] if rec.args else None
        if not (isinstance(code, str) and _DTYPE_CODE.fullmatch(code)):
            what = "complex numbers" if isinstance(code, str) and code[:1] == "c" else \
                f"dtype {clip(code, 20) if isinstance(code, str) else brief(code)}"
            raise ModelFormatError(f"refusing {what}: only real numeric arrays are allowed")
        dt = np.dtype(code)
        state = getattr(rec, "state", None)  # (version, byteorder, subarray, names, fields, ...)
        if state is not None:
            if not (isinstance(state, tuple) and len(state) in (8, 9) and isinstance(state[1], str)
                    and state[1] in ("<", ">", "|", "=") and state[2:5] == (None, None, None)):
                raise ModelFormatError("malformed numpy dtype state")
            if state[1] in "<>":
                dt = dt.newbyteorder(state[1])
        return dt

    def _array(self, rec: ArrayRecord, d: int) -> np.ndarray:
        st = getattr(rec, "state", None)
        if isinstance(st, tuple) and len(st) == 5 and type(st[0]) is int and st[0] in (0, 1):
            st = st[1:]  # drop the version number
        if not (isinstance(st, tuple) and len(st) == 4):
            raise ModelFormatError("malformed numpy array in the model file")
        shape, dtype, fortran, raw = st
        shape = _shape(shape, "numpy array shape")
        if self.object_arrays and _is_object_dtype(dtype):
            return self._object_items(shape, raw, d)
        dt = self._dtype(dtype, d)
        if not isinstance(fortran, (bool, int)) or fortran not in (0, 1):
            raise ModelFormatError("malformed numpy array order")
        if isinstance(raw, str):
            raw = raw.encode("latin1")  # a Python 2 str, read with encoding='latin1'
        if not isinstance(raw, (bytes, bytearray)):
            raise ModelFormatError(f"refusing a numpy array made of {brief(raw)}")
        n = math.prod(shape) * dt.itemsize
        if len(raw) != n:
            raise ModelFormatError(f"numpy array of shape {shape} needs {size_text(n)}, the "
                                   f"file holds {size_text(len(raw))}")
        self.budget.charge(n, f"an array of shape {shape}")
        return np.frombuffer(raw, dt).reshape(shape, order="F" if fortran else "C")

    def _object_items(self, shape: tuple, items, d: int):
        """An object array as its items: a 0-d array as its one item, others as nested lists."""
        if not (isinstance(items, list) and len(items) == math.prod(shape)
                and math.prod(shape[:-1]) <= MAX_OPCODES):
            raise ModelFormatError("malformed object array in the file")
        values = [self(v, d) for v in items]
        return values[0] if shape == () else _nest(values, shape)

    def _scalar(self, rec: ScalarRecord, d: int):
        dtype, raw = rec.state
        dt = self._dtype(dtype, d)
        if isinstance(raw, str):
            raw = raw.encode("latin1")
        if not isinstance(raw, (bytes, bytearray)) or len(raw) != dt.itemsize:
            raise ModelFormatError("refusing a numpy scalar that is not plain numeric data")
        return np.frombuffer(raw, dt)[0]

    def _value(self, state: dict, key: str, d: int, what: str, kinds: str = "biuf") -> np.ndarray:
        """``state[key]`` resolved: a numeric array (of ``kinds``)."""
        if key not in state:
            raise ModelFormatError(f"{what} without {key!r}")
        a = self(state[key], d)
        if not isinstance(a, np.ndarray) or a.dtype.kind not in kinds:
            raise ModelFormatError(f"{what}: {key!r} is {brief(a)}, not a numeric array")
        return a

    def _chumpy(self, rec: ChumpyRecord, d: int) -> np.ndarray:
        st = _state_dict(rec, "chumpy object")
        if "x" in st:
            return self._value(st, "x", d, "chumpy Ch")
        if "a" in st and "idxs" in st:  # chumpy.reordering.Select: a.ravel()[idxs]
            a = self._value(st, "a", d, "chumpy Select")
            idxs = self._value(st, "idxs", d, "chumpy Select", "iu").ravel()
            if idxs.size and (idxs.min() < -a.size or idxs.max() >= a.size):
                raise ModelFormatError("chumpy Select indexes out of range")
            self.budget.charge(idxs.size * a.itemsize + (0 if a.flags.c_contiguous else a.nbytes),
                               "a chumpy Select")
            out = a.ravel()[idxs]
            shape = st.get("preferred_shape")
            return out if shape is None else out.reshape(_shape(self(shape, d), "preferred_shape"))
        raise ModelFormatError("chumpy object without a value ('x') in the model file")

    def _sparse(self, rec: SparseRecord, d: int) -> np.ndarray:
        st = _state_dict(rec, "sparse matrix")
        data = self._value(st, "data", d, "sparse matrix")
        indices = self._value(st, "indices", d, "sparse matrix", "iu")
        indptr = self._value(st, "indptr", d, "sparse matrix", "iu")
        self.budget.charge(8 * (data.size + indices.size + indptr.size), "a sparse matrix")
        data, indices, indptr = (data.astype(np.float64, copy=False), indices.astype(np.int64),
                                 indptr.astype(np.int64))
        shape = _shape(self(st.get("_shape", st.get("shape")), d), "sparse matrix shape")
        if len(shape) != 2:
            raise ModelFormatError("sparse matrix is not 2-D")
        self.budget.charge(math.prod(shape) * 8, f"the dense {shape} form of a sparse matrix")
        major, minor = (shape[1], shape[0]) if rec.fmt == "csc" else shape
        if (indptr.shape != (major + 1,) or indptr[0] != 0 or np.any(np.diff(indptr) < 0)
                or indptr[-1] != data.size or indices.shape != data.shape or data.ndim != 1
                or (indices.size and (indices.min() < 0 or indices.max() >= minor))):
            raise ModelFormatError("inconsistent sparse matrix in the model file")
        dense = np.zeros(shape)
        majors = np.repeat(np.arange(major), np.diff(indptr))
        np.add.at(dense, (indices, majors) if rec.fmt == "csc" else (majors, indices), data)
        return dense


def _nest(values: list, shape: tuple) -> list:
    if len(shape) <= 1:
        return values
    step = len(values) // shape[0] if shape[0] else 0
    return [_nest(values[i * step:(i + 1) * step], shape[1:]) for i in range(shape[0])]


def _is_object_dtype(rec) -> bool:
    args = getattr(rec, "args", None) if isinstance(rec, DtypeRecord) else None
    return isinstance(args, tuple) and bool(args) and args[0] in ("O", "O4", "O8")


def _state_dict(rec: Record, what: str) -> dict:
    st = getattr(rec, "state", None)
    if isinstance(st, tuple) and len(st) == 2 and isinstance(st[1], dict) and \
            isinstance(st[0], (dict, type(None))):
        st = {**(st[0] or {}), **st[1]}  # (dict state, slot state)
    if not isinstance(st, dict):
        raise ModelFormatError(f"malformed {what} in the model file")
    return st


def _shape(shape, what: str) -> tuple[int, ...]:
    if not (isinstance(shape, (tuple, list)) and len(shape) <= MAX_NESTING
            and all(type(n) is int and 0 <= n < 1 << 48 for n in shape)):
        raise ModelFormatError(f"malformed {what} ({brief(shape)})")
    return tuple(shape)
