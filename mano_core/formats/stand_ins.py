"""The inert stand-ins of :mod:`.safe_pickle`: what each allow-listed name of a model file maps to.

Names MANO files use (numpy arrays, dtypes and scalars, chumpy ``Ch``/``Select``, scipy sparse
matrices, ``copy_reg._reconstructor``, ``set``) map to a :class:`StandIn` (calling it only
makes a :class:`Record` of its arguments; it has no attributes to set and refuses ``BUILD``) or
to a record class (for ``copy_reg._reconstructor`` and ``NEWOBJ``). ``numpy.ndarray`` is an
inert marker that only ``_reconstruct`` accepts; ``_frombuffer`` takes only the file's bytes.
A record's state is set once and read later by the resolver.
"""

from __future__ import annotations

from ..errors import ModelFormatError

__all__ = ["ALLOWED", "Record", "Deferred", "ArrayRecord", "DtypeRecord", "ScalarRecord",
           "ChumpyRecord", "SparseRecord", "CsrRecord", "StandIn", "brief", "inert"]


class Record:
    """A record made by a stand-in: its state is set once, by ``BUILD`` or by the stand-in."""

    __slots__ = ("state",)

    def __setstate__(self, state):
        if getattr(self, "state", None) is not None:
            raise ModelFormatError(f"{type(self).__name__} is built twice")
        self.state = state


class Deferred(Record):
    """A record of a file format's own (e.g. torch tensors): :meth:`convert` makes its value
    when the resolver meets it, charging what it allocates to ``resolver.budget``."""

    __slots__ = ()

    def convert(self, resolver, depth: int):
        raise NotImplementedError


class ArrayRecord(Record):
    """A numpy array: state ``(version, shape, dtype, fortran, raw bytes)``."""

    __slots__ = ()


class DtypeRecord(Record):
    """A numpy dtype: ``args`` as given to ``numpy.dtype`` and the BUILD state."""

    __slots__ = ("args",)


class ScalarRecord(Record):
    """A numpy scalar: state ``(dtype, raw bytes)``."""

    __slots__ = ()


class ChumpyRecord(Record):
    """A chumpy node (``Ch``, ``Select``); its value is read from its state dict."""

    __slots__ = ()


class SparseRecord(Record):
    """A scipy sparse matrix (csc or csr); ``fmt`` says which."""

    __slots__ = ()
    fmt = "csc"


class CsrRecord(SparseRecord):
    __slots__ = ()
    fmt = "csr"


_RECORD_CLASSES = (ChumpyRecord, SparseRecord, CsrRecord)  # what _reconstructor may make


class StandIn:
    """What ``find_class`` gives for an allow-listed name: calling it runs ``func`` on the
    recorded arguments; it has no attributes to set and refuses ``BUILD``."""

    __slots__ = ("name", "func")

    def __init__(self, name: str, func=None):
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "func", func)

    def __call__(self, *args):
        if self.func is None:
            raise ModelFormatError(f"refusing to call {self.name}")
        return self.func(*args)

    def __setattr__(self, key, value):
        raise ModelFormatError(f"refusing to change {self.name}")

    def __setstate__(self, state):
        raise ModelFormatError(f"refusing to change {self.name}")

    def __repr__(self):
        return f"<stand-in for {self.name}>"


_NDARRAY = StandIn("numpy.ndarray")
_OBJECT = StandIn("object")


def _reconstruct(cls, shape, typecode):
    if cls is not _NDARRAY:
        raise ModelFormatError(f"refusing _reconstruct of {brief(cls)}: only numpy.ndarray")
    return ArrayRecord()


def _reconstructor(cls, base, state=None):
    """``copy_reg._reconstructor`` restricted to the chumpy and sparse records."""
    if not any(cls is c for c in _RECORD_CLASSES) or base is not _OBJECT:
        raise ModelFormatError(f"refusing to reconstruct {brief(cls)}")
    if state is not None:
        raise ModelFormatError("refusing a reconstructor with base state")
    return cls()


def _make_dtype(*args):
    rec = DtypeRecord()
    rec.args = args
    return rec


def _scalar(dtype, data=None):
    rec = ScalarRecord()
    rec.state = (dtype, data)
    return rec


def _frombuffer(buf, dtype, shape, order):
    """numpy's protocol-5 array reduce; the buffer must be the file's own bytes."""
    if not isinstance(buf, (bytes, bytearray)):
        raise ModelFormatError(f"refusing _frombuffer with a {type(buf).__name__} buffer")
    if order not in ("C", "F"):
        raise ModelFormatError("refusing _frombuffer with an unknown order")
    rec = ArrayRecord()
    rec.state = (shape, dtype, order == "F", buf)
    return rec


def _encode(text, encoding="latin1"):
    """``_codecs.encode``, used by Python 3 protocol-2 pickles for bytes."""
    if not isinstance(text, str) or encoding not in ("latin1", "latin-1"):
        raise ModelFormatError("refusing _codecs.encode with unexpected arguments")
    return text.encode("latin1")


def _set(items=()):
    if not isinstance(items, (list, tuple)) or not all(isinstance(i, (str, bytes)) for i in items):
        raise ModelFormatError("refusing a set of anything but strings")
    return set(items)


def _allow_list() -> dict:
    table = {}
    for mod in ("numpy.core.multiarray", "numpy._core.multiarray"):
        table[(mod, "_reconstruct")] = StandIn("numpy _reconstruct", _reconstruct)
        table[(mod, "scalar")] = StandIn("numpy scalar", _scalar)
    for mod in ("numpy.core.numeric", "numpy._core.numeric"):
        table[(mod, "_frombuffer")] = StandIn("numpy _frombuffer", _frombuffer)
    rec = StandIn("copy_reg._reconstructor", _reconstructor)
    table.update({
        ("numpy", "ndarray"): _NDARRAY,
        ("numpy", "dtype"): StandIn("numpy.dtype", _make_dtype),
        ("copy_reg", "_reconstructor"): rec,
        ("copyreg", "_reconstructor"): rec,
        ("_codecs", "encode"): StandIn("_codecs.encode", _encode),
        ("chumpy.ch", "Ch"): ChumpyRecord,
        ("chumpy.reordering", "Select"): ChumpyRecord,
        ("chumpy.reordering", "transpose"): ChumpyRecord,
        ("scipy.sparse.csc", "csc_matrix"): SparseRecord,
        ("scipy.sparse._csc", "csc_matrix"): SparseRecord,
        ("scipy.sparse.csr", "csr_matrix"): CsrRecord,
        ("scipy.sparse._csr", "csr_matrix"): CsrRecord,
    })
    for builtins in ("__builtin__", "builtins"):
        table[(builtins, "object")] = _OBJECT
        table[(builtins, "set")] = StandIn("set", _set)
        table[(builtins, "frozenset")] = StandIn("frozenset", lambda *a: frozenset(_set(*a)))
    return table


ALLOWED = _allow_list()


def inert(key: tuple[str, str], value):
    """An extra allow-listed value made safe from ``BUILD``: stand-ins, record classes and
    non-callable markers as they are, any other callable wrapped in a :class:`StandIn`."""
    if isinstance(value, StandIn) or (isinstance(value, type) and issubclass(value, Record)):
        return value
    if callable(value):
        return StandIn(".".join(key), value)
    return value


def brief(obj) -> str:
    """A short description of an untrusted object (never its full repr)."""
    if isinstance(obj, (float, bool, type(None))) or (type(obj) is int and abs(obj) < 10 ** 12):
        return repr(obj)
    if isinstance(obj, (str, bytes)) and len(obj) <= 40:
        return repr(obj)
    if isinstance(obj, tuple) and len(obj) <= 8 and all(
            type(x) is int and abs(x) < 10 ** 12 for x in obj):
        return repr(obj)
    if isinstance(obj, StandIn):
        return obj.name
    return f"a {type(obj).__name__.lstrip('_')}"
