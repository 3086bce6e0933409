"""Checks on a pickle's opcode stream, made before anything is unpickled.

``scan_pickle`` walks the stream as :func:`pickletools.genops` does, with pickletools' opcode
table and argument readers (which refuse unknown opcodes, truncated data and declared lengths
beyond the end of the file; only ``STRING`` is read as bytes, since Python 2 wrote binary data
there), and follows the unpickler's stack and memo without building anything. It refuses:

- opcodes that no model file uses (persistent ids, the extension registry, ``INST``/``OBJ``,
  ``NEWOBJ_EX``, out-of-band buffers) and protocols above 5;
- more than :data:`MAX_OPCODES` opcodes (an official MANO file has a few hundred), which bounds
  the objects unpickling can make;
- dict keys and set members other than strings and ints below 2^61 in size (whose hashes are
  all different: big-int, float or tuple keys can be made to collide in the hash table, making
  a dict take quadratic time, and CPython hashes a nested tuple with no recursion limit: a
  deeply nested key crashes the process), and tuples nested deeper than :data:`MAX_NESTING`;
- memo indices beyond the number of memo puts so far (the unpickler sizes its memo table by
  the largest index) and references to memo entries never stored;
- frames longer than the rest of the file, stack underflow, a missing mark.
"""

from __future__ import annotations

import codecs
import io
import pickletools

from ..errors import ModelFormatError
from .arrays import clip

__all__ = ["MAX_OPCODES", "MAX_NESTING", "MAX_PROTOCOL", "genops", "scan_pickle"]

MAX_OPCODES = 200_000
MAX_NESTING = 32
MAX_PROTOCOL = 5

_ALLOWED = frozenset("""
    MARK STOP POP POP_MARK DUP PROTO FRAME
    NONE NEWTRUE NEWFALSE INT BININT BININT1 BININT2 LONG LONG1 LONG4 FLOAT BINFLOAT
    STRING BINSTRING SHORT_BINSTRING BINBYTES SHORT_BINBYTES BINBYTES8 BYTEARRAY8
    UNICODE BINUNICODE SHORT_BINUNICODE BINUNICODE8
    EMPTY_TUPLE TUPLE TUPLE1 TUPLE2 TUPLE3 EMPTY_LIST APPEND APPENDS LIST
    EMPTY_DICT DICT SETITEM SETITEMS EMPTY_SET ADDITEMS FROZENSET
    GET BINGET LONG_BINGET PUT BINPUT LONG_BINPUT MEMOIZE
    GLOBAL STACK_GLOBAL REDUCE BUILD NEWOBJ
""".split())
_TUPLES = frozenset({"EMPTY_TUPLE", "TUPLE", "TUPLE1", "TUPLE2", "TUPLE3"})
_PUTS = frozenset({"PUT", "BINPUT", "LONG_BINPUT"})
_GETS = frozenset({"GET", "BINGET", "LONG_BINGET"})
_STRINGS = frozenset({"STRING", "BINSTRING", "SHORT_BINSTRING", "BINBYTES", "SHORT_BINBYTES",
                      "BINBYTES8", "UNICODE", "BINUNICODE", "SHORT_BINUNICODE", "BINUNICODE8"})
_INTS = frozenset({"INT", "BININT", "BININT1", "BININT2", "LONG", "LONG1", "LONG4", "NEWTRUE",
                   "NEWFALSE"})
_STR, _INT = -1, -2  # a string, a small int; other stack items are their tuple depth (>= 0)
_KEYS = (_STR, _INT)
_HASH_MODULUS = (1 << 61) - 1  # CPython hashes an int n to n mod this (on 64-bit builds)


def scan_pickle(data, *, persistent_ids: bool = False) -> None:
    """Raise :class:`ModelFormatError` unless ``data`` is a pickle within the limits above.

    data : bytes, or a seekable binary file positioned at the pickle (left where it was).
    persistent_ids : allow ``PERSID``/``BINPERSID`` (for an unpickler whose ``persistent_load``
        accepts only what its format needs).
    """
    f = data if hasattr(data, "read") else io.BytesIO(data)
    start = f.tell()
    size = f.seek(0, io.SEEK_END)
    f.seek(start)
    try:
        _Scan(size, persistent_ids).run(f)
    except ModelFormatError:
        raise
    except Exception as e:  # pickletools on untrusted bytes: ValueError, UnicodeError...
        raise ModelFormatError(f"not a readable pickle ({type(e).__name__}: {clip(e)})") from e
    finally:
        f.seek(start)


class _Scan:
    """The unpickler's stack and memo, one number per object: :data:`_STR` for a string,
    :data:`_INT` for an int whose hash is itself, else how deeply tuples nest in it."""

    def __init__(self, size: int, persistent_ids: bool):
        self.size = size
        self.allowed = _ALLOWED | ({"PERSID", "BINPERSID"} if persistent_ids else set())
        self.stack: list[int] = []
        self.marks: list[int] = []
        self.memo: dict[int, int] = {}
        self.puts = 0

    def run(self, f) -> None:
        for count, (op, arg, pos) in enumerate(genops(f), 1):
            if count > MAX_OPCODES:
                raise ModelFormatError(f"more than {MAX_OPCODES} pickle opcodes: not a model file")
            if op.name not in self.allowed:
                raise ModelFormatError(f"refusing pickle opcode {op.name} at byte {pos}: "
                                       "model files do not use it")
            try:
                self.step(op, arg, pos)
            except ModelFormatError as e:
                raise ModelFormatError(f"{e} (opcode {op.name} at byte {pos})") from None

    def step(self, op, arg, pos: int) -> None:
        name = op.name
        if name == "PROTO":
            if arg > MAX_PROTOCOL:
                raise ModelFormatError(f"unsupported pickle protocol {arg}")
            return
        if name == "FRAME":
            if arg > self.size - pos - 9:
                raise ModelFormatError(f"frame of {arg} bytes runs past the end of the file")
            return
        if name == "MARK":
            self.marks.append(len(self.stack))
            return
        if name == "POP" and self.marks and self.marks[-1] == len(self.stack):
            self.marks.pop()  # as CPython does: POP right after MARK drops the mark
            return
        if name in _PUTS:
            if not 0 <= arg <= self.puts + 1:
                raise ModelFormatError(f"memo index {clip(arg, 20)} after {self.puts} memo "
                                       "entries")
            self.memo[arg] = self._take(1)[0]
            self.stack.append(self.memo[arg])
            self.puts += 1
            return
        if name in _GETS:
            if arg not in self.memo:
                raise ModelFormatError(f"memo entry {clip(arg, 20)} is used but never stored")
            self.stack.append(self.memo[arg])
            return
        before = op.stack_before
        sliced: list[int] = []
        if pickletools.markobject in before:
            if not self.marks:
                raise ModelFormatError("pickle opcode needs a mark, there is none")
            mark = self.marks.pop()
            sliced = self.stack[mark:]
            del self.stack[mark:]
            before = before[:before.index(pickletools.markobject)]
        items = self._take(len(before))
        keys = {"SETITEM": items[1:2], "SETITEMS": sliced[::2], "DICT": sliced[::2],
                "ADDITEMS": sliced, "FROZENSET": sliced}.get(name, ())
        if any(k not in _KEYS for k in keys):
            raise ModelFormatError("dict keys and set members must be strings or small ints")
        if name == "MEMOIZE":
            self.memo[len(self.memo)] = items[0]
            self.puts += 1
        if name in _STRINGS:
            self.stack.append(_STR)
        elif name in _INTS:
            small = arg is None or (isinstance(arg, int) and abs(arg) < _HASH_MODULUS)
            self.stack.append(_INT if small else 0)
        elif name in _TUPLES:
            depth = 1 + max(items + sliced + [0])
            if depth > MAX_NESTING:
                raise ModelFormatError(f"tuples nested more than {MAX_NESTING} deep")
            self.stack.append(depth)
        elif name == "DUP" or name == "MEMOIZE":
            self.stack.extend(items * (2 if name == "DUP" else 1))
        elif op.stack_after and op.stack_after == before[:1]:
            self.stack.append(items[0])  # APPEND(S), SETITEM(S), ADDITEMS: the container stays
        else:
            self.stack.extend(0 for _ in op.stack_after)  # a new, non-tuple object

    def _take(self, n: int) -> list[int]:
        """Pop ``n`` items; like CPython, never below the innermost mark."""
        fence = self.marks[-1] if self.marks else 0
        if len(self.stack) - n < fence:
            raise ModelFormatError("pickle stack underflow")
        if n == 0:
            return []
        items = self.stack[-n:]
        del self.stack[-n:]
        return items


def genops(data):
    """``pickletools.genops`` of bytes or a binary file, but ``STRING`` arguments are bytes
    (pickletools decodes them as ASCII, which fails on the binary data of Python 2 files)."""
    f = data if hasattr(data, "read") else io.BytesIO(data)
    while True:
        pos = f.tell()
        code = f.read(1)
        op = pickletools.code2op.get(code.decode("latin-1"))
        if op is None:
            raise ModelFormatError("pickle ends before STOP" if not code else
                                   f"unknown pickle opcode {code!r} at byte {pos}")
        if op.arg is None:
            arg = None
        elif op.name == "STRING":
            arg = _read_string(f)
        else:
            arg = op.arg.reader(f)
        yield op, arg, pos
        if op.name == "STOP":
            return


def _read_string(f) -> bytes:
    """A protocol-0 ``STRING`` argument: a quoted, escaped line, as the unpickler reads it."""
    line = f.readline()
    if not line.endswith(b"\n"):
        raise ModelFormatError("STRING without a newline")
    s = line[:-1]
    if len(s) < 2 or s[:1] not in (b"'", b'"') or s[-1:] != s[:1]:
        raise ModelFormatError("STRING without matching quotes")
    return codecs.escape_decode(s[1:-1])[0]
