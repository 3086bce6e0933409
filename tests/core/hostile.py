"""Hostile and odd model files, written here byte by byte (``struct``) for the hostile tier.

Each generator returns the bytes of one file. ``PICKLES`` and ``NPZS`` map a case name to a
generator; :func:`build` calls one, giving the ``exec_*`` payloads the path of a sentinel file
that they create if they ever run.
Also: ``Py2TextPickler``, a protocol-0 writer in the style of Python 2's ``cPickle`` (text
opcodes, a memo entry for each object), for files laid out like the official ones.
"""

from __future__ import annotations

import io
import struct
import warnings
import zipfile
import zlib

import numpy as np

import py2pickle
from py2pickle import Global, Reduce
from synth import make_model

# ---------------------------------------------------------------- opcode helpers
def glob(mod: str, name: str) -> bytes:
    return b"c" + mod.encode() + b"\n" + name.encode() + b"\n"


def u(s: str) -> bytes:  # BINUNICODE
    b = s.encode()
    return b"X" + struct.pack("<I", len(b)) + b


def raw_bytes(b: bytes) -> bytes:  # BINBYTES (protocol 3)
    return b"B" + struct.pack("<I", len(b)) + b


def i4(n: int) -> bytes:
    return b"J" + struct.pack("<i", n)


def long1(n: int) -> bytes:
    b = n.to_bytes((n.bit_length() + 8) // 8, "little", signed=True)
    return b"\x8a" + bytes([len(b)]) + b


def tup(*parts: bytes) -> bytes:
    return b"(" + b"".join(parts) + b"t"


def dtype_f8(code: str = "f8", state: bytes | None = None) -> bytes:
    state = tup(i4(3), u("<"), b"NNN", i4(-1), i4(-1), i4(0)) if state is None else state
    return glob("numpy", "dtype") + tup(u(code), b"\x89\x88") + b"R" + state + b"b"


def array_record(shape: bytes, raw: bytes, dtype: bytes | None = None) -> bytes:
    """``_reconstruct(ndarray, (0,), b'b')`` then BUILD ``(1, shape, dtype, False, raw)``."""
    return (glob("numpy.core.multiarray", "_reconstruct")
            + tup(glob("numpy", "ndarray"), tup(i4(0)), raw_bytes(b"b")) + b"R"
            + tup(i4(1), shape, dtype or dtype_f8(), b"\x89", raw) + b"b")


def chumpy_select(a: np.ndarray, seed: int = 0) -> Reduce:
    """A ``chumpy.reordering.Select`` whose value is ``a``: a permuted copy and its indices."""
    flat = np.array(a).ravel()
    perm = np.random.default_rng(seed).permutation(flat.size)
    base = np.empty_like(flat)
    base[perm] = flat
    return py2pickle.reconstructor("chumpy.reordering", "Select", {
        "a": py2pickle.Ch(base), "idxs": perm, "preferred_shape": np.shape(a)})


class Raw:
    """Bytes spliced as they are into a pickle written by :class:`HostilePickler`."""

    def __init__(self, data: bytes):
        self.data = data


class HostilePickler(py2pickle.Py2Pickler):
    def save(self, obj):
        if isinstance(obj, Raw):
            self.out += obj.data
        else:
            super().save(obj)


def model_with(**fields) -> bytes:
    """The official layout of a small model with some fields replaced (values may be Raw)."""
    d = py2pickle.official_layout(make_model(0, verts_per_joint=1, tips=False))
    d.update(fields)
    return HostilePickler().dumps(d)


def p2(body: bytes) -> bytes:
    return b"\x80\x02" + body + b"."


# ---------------------------------------------------------------- a protocol-0 writer
class Py2TextPickler(py2pickle.Py2Pickler):
    """Protocol 0 as Python 2 writes it: STRING with escapes, INT/LONG/FLOAT as text, a PUT
    after each object (memo indices from ``first``: 1 for cPickle, 0 for pickle.py)."""

    def __init__(self, first: int = 1):
        self.out = bytearray()
        self.next = first

    def put(self):
        self.out += b"p%d\n" % self.next
        self.next += 1

    def save(self, obj):
        o = self.out
        if obj is True or obj is False:
            o += b"I01\n" if obj else b"I00\n"
        elif isinstance(obj, int):
            o += (b"I%d\n" if -2**31 <= obj < 2**31 else b"L%dL\n") % obj
        elif isinstance(obj, float):
            o += b"F" + repr(obj).encode() + b"\n"
        elif isinstance(obj, (str, bytes)):
            raw = obj.encode("latin1") if isinstance(obj, str) else obj
            o += b"S" + repr(raw)[1:].encode() + b"\n"
            self.put()
        elif isinstance(obj, tuple):
            o += b"("
            for x in obj:
                self.save(x)
            o += b"t"
            self.put()
        elif isinstance(obj, list):
            o += b"(l"
            self.put()
            for x in obj:
                self.save(x)
                o += b"a"
        elif isinstance(obj, dict):
            o += b"(d"
            self.put()
            for k, v in obj.items():
                self.save(k)
                self.save(v)
                o += b"s"
        elif isinstance(obj, Global):
            o += b"c" + obj.module.encode() + b"\n" + obj.name.encode() + b"\n"
            self.put()
        elif isinstance(obj, Reduce):
            self.save(obj.func)
            self.save(obj.args)
            o += b"R"
            self.put()
            if obj.state is not None:
                self.save(obj.state)
                o += b"b"
        else:
            super().save(obj)


# ---------------------------------------------------------------- hostile pickles
def deep_tuple_key() -> bytes:  # the C unpickler hashes it with no recursion limit
    return p2(b"}" + b"N" + b"\x85" * 150_000 + b"Ns")


def deep_tuple_value() -> bytes:
    return p2(b"}" + u("v_template") + b"N" + b"\x85" * 150_000 + b"s")


def colliding_int_keys() -> bytes:  # 2^61 - 1 divides every key: all hash to 0
    return p2(b"}(" + b"".join(long1(k * (2**61 - 1)) + b"N" for k in range(1, 60_000)) + b"u")


def shared_lists(levels: int = 30) -> bytes:
    """L_k = [L_(k-1), L_(k-1)]: 2^levels paths through 2 * levels list references."""
    body = b"]q\x000"
    for k in range(1, levels + 1):
        body += b"](h" + bytes([k - 1]) + b"h" + bytes([k - 1]) + b"eq" + bytes([k]) + b"0"
    return model_with(v_template=Raw(body + b"h" + bytes([levels])))


def self_list() -> bytes:
    return p2(b"]q\x00h\x00a")


def memo_index_bomb() -> bytes:  # 9 bytes: the C unpickler zero-fills a 2^31-entry memo
    return b"\x80\x02Nr\xff\xff\xff\x7f."


def memo_text_index() -> bytes:
    return b"Np99999999999\n."


def memo_get_unset() -> bytes:
    return b"\x80\x02h\x05."


def shared_raw_in_40_arrays() -> bytes:
    """One 4 MB string (memoised) behind 40 array records: 160 MB from a 4 MB file."""
    raw = raw_bytes(bytes(4 << 20)) + b"q\x00"
    arrays = [array_record(tup(i4(1 << 19)), raw if k == 0 else b"h\x00") for k in range(40)]
    return p2(b"](" + b"".join(arrays) + b"e")


def dense_sparse(rows: int, cols: int) -> bytes:
    empty_i = array_record(tup(i4(0)), raw_bytes(b""), dtype_f8("i4"))
    indptr = array_record(tup(i4(cols + 1)), raw_bytes(bytes(4 * (cols + 1))), dtype_f8("i4"))
    state = (b"}(" + u("_shape") + tup(long1(rows), long1(cols)) + u("data")
             + array_record(tup(i4(0)), raw_bytes(b"")) + u("indices") + empty_i
             + u("indptr") + indptr + b"u")
    return (glob("copy_reg", "_reconstructor") + tup(glob("scipy.sparse.csc", "csc_matrix"),
                                                     glob("__builtin__", "object"), b"N")
            + b"R" + state + b"b")


def sparse_8_tib() -> bytes:
    return model_with(J_regressor=Raw(dense_sparse(1 << 20, 1 << 20)))


def sparse_in_every_field() -> bytes:
    """One 64 MB dense sparse matrix (a few hundred bytes) referenced by every field."""
    first = dense_sparse(16, 1 << 19) + b"q\x00"
    ref = Raw(b"h\x00")
    return model_with(v_template=Raw(first), shapedirs=ref, posedirs=ref, J_regressor=ref,
                      weights=ref, f=ref, hands_components=ref, hands_mean=ref)


def frombuffer_int() -> bytes:
    return p2(glob("numpy.core.numeric", "_frombuffer")
              + tup(long1(3 << 30), dtype_f8("u1"), tup(long1(3 << 30)), u("C")) + b"R")


def ndarray_called() -> bytes:
    return p2(glob("numpy", "ndarray") + tup(tup(long1(1 << 40)), u("f8")) + b"R")


def ndarray_newobj() -> bytes:
    return p2(glob("numpy", "ndarray") + tup(tup(long1(1 << 40)),) + b"\x81")


def huge_shape_array() -> bytes:
    return model_with(posedirs=Raw(array_record(tup(long1(2**100)), raw_bytes(b""))))


def complex_array() -> bytes:
    return model_with(hands_mean=Raw(array_record(tup(i4(45)), raw_bytes(bytes(720)),
                                                  dtype_f8("c16"))))


def bad_dtype_state() -> bytes:
    state = tup(i4(3), i4(5), b"NNN", i4(-1), i4(-1), i4(0))
    return model_with(hands_mean=Raw(array_record(tup(i4(45)), raw_bytes(bytes(360)),
                                                  dtype_f8("f8", state))))


def ragged_list_field() -> bytes:
    return model_with(weights=Raw(b"](](" + b"K\x01" * 3 + b"e](" + b"K\x01" + b"ee"))


def poison_build(target: tuple[str, str], state: bytes) -> bytes:
    return p2(glob(*target) + state + b"b")


def poison_encode_defaults() -> bytes:  # 46 bytes: BUILD slot state on the _codecs.encode stand-in
    return poison_build(("_codecs", "encode"),
                        tup(b"N", b"}" + u("__defaults__") + tup(u("utf-8")) + b"s"))


def exec_via_reduce(sentinel: str) -> bytes:
    return glob("os", "system") + b"(S'touch " + sentinel.encode() + b"'\ntR."


def exec_via_chumpy_state(sentinel: str) -> bytes:  # inside an allow-listed object's state
    payload = glob("posix", "system") + tup(u("touch " + sentinel)) + b"R"
    return model_with(shapedirs=Raw(glob("copy_reg", "_reconstructor") + tup(
        glob("chumpy.ch", "Ch"), glob("__builtin__", "object"), b"N") + b"R"
        + b"}" + u("x") + payload + b"sb"))


def exec_via_reconstruct_class(sentinel: str) -> bytes:
    return p2(glob("numpy.core.multiarray", "_reconstruct")
              + tup(glob("os", "system"), tup(i4(0)), u("touch " + sentinel)) + b"R")


def exec_via_stack_global(sentinel: str) -> bytes:
    return (b"\x80\x04" + b"\x8c\x05posix\x8c\x06system\x93"
            + tup(u("touch " + sentinel)) + b"R.")


def exec_via_inst(sentinel: str) -> bytes:
    return b"(S'touch " + sentinel.encode() + b"'\nios\nsystem\n."


def exec_via_ext(sentinel: str) -> bytes:  # copyreg's extension registry names any global
    return b"\x80\x02\x82\x01" + tup(u("touch " + sentinel)) + b"R."


def exec_via_build_setstate(sentinel: str) -> bytes:  # BUILD calls a __setstate__ it finds
    return p2(glob("chumpy.ch", "Ch") + b")\x81" + glob("os", "system") + b"b"
              + tup(u("touch " + sentinel)) + b"b")


def persistent_id() -> bytes:
    return p2(u("x") + b"Q")


def protocol_6() -> bytes:
    return b"\x80\x06N."


def bytes8_declares_2_60() -> bytes:
    return b"\x80\x04\x8e" + struct.pack("<Q", 1 << 60) + b"abc."


def frame_past_end() -> bytes:
    return b"\x80\x04\x95" + struct.pack("<Q", 1 << 40) + b"N."


def many_opcodes() -> bytes:
    return p2(b"\x8f" * 300_000)  # EMPTY_SET: ~200 bytes of memory per byte of file


def stack_underflow() -> bytes:
    return p2(b"s")


def bad_utf8() -> bytes:
    return p2(b"X\x02\x00\x00\x00\xff\xfe")


def encode_non_latin1() -> bytes:
    return p2(glob("_codecs", "encode") + tup(u("\u20ac"), u("latin1")) + b"R")


def set_of_tuples() -> bytes:
    return p2(glob("__builtin__", "set") + tup(b"](" + tup(b"N") * 3 + b"e") + b"R")


def truncated_model() -> bytes:
    good = model_with()
    return good[: len(good) * 2 // 3]


PICKLES = {f.__name__: f for f in (
    deep_tuple_key, deep_tuple_value, colliding_int_keys, shared_lists, self_list,
    memo_index_bomb, memo_text_index, memo_get_unset, shared_raw_in_40_arrays, sparse_8_tib,
    sparse_in_every_field, frombuffer_int, ndarray_called, ndarray_newobj, huge_shape_array,
    complex_array, bad_dtype_state, ragged_list_field, poison_encode_defaults, exec_via_reduce,
    exec_via_chumpy_state, exec_via_reconstruct_class, exec_via_stack_global, exec_via_inst,
    exec_via_ext, exec_via_build_setstate, persistent_id, protocol_6, bytes8_declares_2_60,
    frame_past_end, many_opcodes, stack_underflow, bad_utf8, encode_non_latin1, set_of_tuples,
    truncated_model)}
PICKLES["shared_lists_50_deep"] = lambda: shared_lists(50)


def build(table: dict, name: str, sentinel: str) -> bytes:
    """The bytes of case ``name`` of ``table``; payloads would create ``sentinel``."""
    return table[name](sentinel) if name.startswith("exec_") else table[name]()


# ---------------------------------------------------------------- hostile .npz files
def npy_bytes(a: np.ndarray | None = None, header: bytes | None = None) -> bytes:
    buf = io.BytesIO()
    if header is None:
        np.lib.format.write_array(buf, a, allow_pickle=False)
        return buf.getvalue()
    pad = (-(10 + len(header) + 1)) % 64
    h = header + b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h + (b"" if a is None else
                                                                   a.tobytes())


def zip_of(members: dict[str, bytes], method=zipfile.ZIP_STORED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def model_members() -> dict[str, bytes]:
    import mano_core as mc
    buf = io.BytesIO(mc.formats.npz.write(make_model(0, verts_per_joint=1, tips=False)))
    with zipfile.ZipFile(buf) as z:
        return {n: z.read(n) for n in z.namelist()}


_BOMB_SIZE = 1 << 30


def deflated_npy_of_zeros(count: int) -> tuple[bytes, int, int]:
    """A raw deflate stream of an .npy of ``count`` float64 zeros, its size and CRC-32.

    Made from one compressed 4 MiB block of zeros repeated (each ends with a full flush, so it
    does not depend on the data before it): ~1000:1, fast to write.
    """
    header = npy_bytes(header=b"{'descr': '<f8', 'fortran_order': False, 'shape': (%d,), }"
                       % count)
    chunk = bytes(1 << 22)
    zeros = 8 * count
    assert zeros % len(chunk) == 0
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = c.compress(header) + c.flush(zlib.Z_FULL_FLUSH)
    block = c.compress(chunk) + c.flush(zlib.Z_FULL_FLUSH)
    crc = zlib.crc32(header)
    for _ in range(zeros // len(chunk)):
        crc = zlib.crc32(chunk, crc)
    stream = head + block * (zeros // len(chunk)) + c.flush()
    return stream, len(header) + zeros, crc


_BOMB: dict = {}


def bomb_zip(name: str, others: dict[str, bytes], *, declared: int | None = None) -> bytes:
    """A zip of ``others`` (stored) and ``name``: an .npy of 1 GiB of zeros in ~1 MB.

    declared : the uncompressed size the zip headers claim (default: the true one).
    """
    if not _BOMB:
        _BOMB["bomb"] = deflated_npy_of_zeros(_BOMB_SIZE // 8)
    stream, size, crc = _BOMB["bomb"]
    return _raw_zip(others, name, stream, size if declared is None else declared, crc)


def _raw_zip(stored: dict[str, bytes], name: str, stream: bytes, size: int, crc: int) -> bytes:
    """A zip with ``stored`` members, then ``name`` as a deflated member with the given
    headers (written with struct: zipfile would check the sizes)."""
    out = io.BytesIO()
    central = []
    for nm, data in stored.items():
        central.append(_member(out, nm.encode(), data, len(data), zlib.crc32(data), 0))
    central.append(_member(out, name.encode(), stream, size, crc, 8))
    start = out.tell()
    for c in central:
        out.write(c)
    end = out.tell()
    out.write(struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, len(central), len(central),
                          end - start, start, 0))
    return out.getvalue()


def _member(out, name: bytes, data: bytes, size: int, crc: int, method: int) -> bytes:
    offset = out.tell()
    out.write(struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, 0, method, 0, 0, crc, len(data),
                          size, len(name), 0) + name)
    out.write(data)
    return struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 20, 20, 0, method, 0, 0, crc, len(data),
                       size, len(name), 0, 0, 0, 0, 0, offset) + name


def npz_header_1_tib() -> bytes:  # a 72 KB file whose header declares 1 TiB
    m = model_members()
    m["posedirs.npy"] = npy_bytes(np.zeros(9000), b"{'descr': '<f8', 'fortran_order': False, "
                                                  b"'shape': (137438953472,), }")
    return zip_of(m)


def npz_bomb_needed() -> bytes:
    m = model_members()
    del m["posedirs.npy"]
    return bomb_zip("posedirs.npy", m)


def npz_bomb_lying_size() -> bytes:  # the zip headers claim 1000 bytes; it inflates to 1 GiB
    m = model_members()
    del m["posedirs.npy"]
    return bomb_zip("posedirs.npy", m, declared=1000)


def npz_bomb_unneeded() -> bytes:  # a valid model plus a bomb the loader never needs: loads
    return bomb_zip("junk.npy", model_members())


def npz_not_zip() -> bytes:  # an .npy named .npz
    return npy_bytes(np.zeros(3))


def npz_bzip2() -> bytes:
    return zip_of(model_members(), zipfile.ZIP_BZIP2)


def npz_corrupt_deflate() -> bytes:
    data = bytearray(zip_of(model_members(), zipfile.ZIP_DEFLATED))
    i = data.find(b"posedirs.npy") + len("posedirs.npy") + 40
    data[i:i + 64] = bytes(64)
    return bytes(data)


def npz_bad_header() -> bytes:  # numpy's header parser raises tokenize errors for some text
    m = model_members()
    m["posedirs.npy"] = npy_bytes(header=b"{'descr': '<f8', 'fortran_order': False, 'shape': (3,"
                                         b" \"\"\"}")
    return zip_of(m)


def npz_many_entries() -> bytes:
    return zip_of({f"a{k}.npy": b"" for k in range(20_000)})


def npz_deep_json() -> bytes:
    m = model_members()
    m["meta.npy"] = npy_bytes(np.array("[" * 50_000))
    return zip_of(m)


def npz_complex() -> bytes:
    m = model_members()
    m["hands_mean.npy"] = npy_bytes(np.zeros(45, complex))
    return zip_of(m)


def object_npy(n: int) -> bytes:
    """An .npy of ``n`` pickled Python objects (what numpy reads only with allow_pickle)."""
    buf = io.BytesIO()
    np.save(buf, np.array([None] * n, dtype=object), allow_pickle=True)
    return buf.getvalue()


def npz_object() -> bytes:
    return zip_of({**model_members(), "weights.npy": object_npy(1)})


def npz_member_without_suffix() -> bytes:
    m = model_members()
    m["weights"] = m.pop("weights.npy")
    return zip_of(m)


def npz_duplicate() -> bytes:
    m = model_members()
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns about the duplicate name
        for name, data in [*m.items(), ("weights.npy", m["weights.npy"])]:
            z.writestr(name, data)
    return out.getvalue()


NPZS = {f.__name__: f for f in (
    npz_header_1_tib, npz_bomb_needed, npz_bomb_lying_size, npz_not_zip, npz_bzip2,
    npz_corrupt_deflate, npz_bad_header, npz_many_entries, npz_deep_json, npz_complex,
    npz_object, npz_member_without_suffix, npz_duplicate)}


# ---------------------------------------------------------------- hostile parameter files
def params_members(frames: int = 3) -> dict[str, bytes]:
    rng = np.random.default_rng(5)
    arrays = dict(betas=rng.normal(size=10), hand_pose=rng.normal(size=(frames, 45)),
                  global_orient=rng.normal(size=(frames, 3)), transl=rng.normal(size=(frames, 3)))
    return {f"{k}.npy": npy_bytes(v) for k, v in arrays.items()}


def params_bomb_needed() -> bytes:
    m = params_members()
    del m["hand_pose.npy"]
    return bomb_zip("hand_pose.npy", m)


def params_bomb_lying_size() -> bytes:
    m = params_members()
    del m["hand_pose.npy"]
    return bomb_zip("hand_pose.npy", m, declared=1000)


def params_bomb_unneeded() -> bytes:  # valid parameters plus a bomb never needed: loads
    return bomb_zip("junk.npy", params_members())


def params_member_without_suffix() -> bytes:  # 'betas' instead of 'betas.npy'
    m = params_members()
    m["betas"] = m.pop("betas.npy")
    return zip_of(m)


def params_object() -> bytes:
    return zip_of({**params_members(), "transl.npy": object_npy(3)})


def params_truncated() -> bytes:
    data = zip_of(params_members(), zipfile.ZIP_DEFLATED)
    return data[: len(data) // 2]


PARAMS = {f.__name__: f for f in (
    params_bomb_needed, params_bomb_lying_size, params_member_without_suffix, params_object,
    params_truncated, npz_not_zip, npz_many_entries)}


# ---------------------------------------------------------------- hostile torch pickles
def torch_pickle(tensors: list[tuple[tuple, tuple]], flat: np.ndarray,
                 storage_bytes: bytes | None = None) -> bytes:
    """A pickle of tensors as torch writes them (``torchpickle``), all on one storage holding
    ``flat``: each ``(size, stride)`` as given, however it fits the storage."""
    import collections
    import pickle

    import torchpickle

    with torchpickle._fake_torch() as mods:
        storage = torchpickle._Storage(storage_bytes or torchpickle._legacy_storage(mods, flat))
        marks = [object() for _ in tensors]

        class _P(pickle.Pickler):
            def reducer_override(self, o):
                for m, (size, stride) in zip(marks, tensors):
                    if o is m:
                        return (mods["torch._utils"]._rebuild_tensor_v2,
                                (storage, 0, size, stride, False, collections.OrderedDict()))
                if isinstance(o, torchpickle._Storage):
                    return (mods["torch.storage"]._load_from_bytes, (o.data,))
                return NotImplemented

        f = io.BytesIO()
        _P(f, protocol=4).dump({"t": marks})
        return f.getvalue()


def torch_stride_zero() -> bytes:  # one float of storage seen as 2^30 floats: 4 GiB
    return torch_pickle([((1 << 30,), (0,))], np.zeros(1, np.float32))


def torch_one_storage_40_tensors() -> bytes:  # a 4 MiB storage copied into 40 tensors
    return torch_pickle([((1 << 20,), (1,))] * 40, np.zeros(1 << 20, np.float32))


def torch_storage_declares_more() -> bytes:  # 2^28 elements declared, 4 present
    import torchpickle

    with torchpickle._fake_torch() as mods:
        good = torchpickle._legacy_storage(mods, np.zeros(4, np.float32))
    lying = good.replace(b"\x04\x00\x00\x00\x00\x00\x00\x00", (1 << 28).to_bytes(8, "little"))
    return torch_pickle([((4,), (1,))], np.zeros(4, np.float32), lying)


TORCH = {f.__name__: f for f in (torch_stride_zero, torch_one_storage_40_tensors,
                                 torch_storage_declares_more)}
