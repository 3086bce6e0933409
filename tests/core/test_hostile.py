"""The hostile tier: files written by ``hostile.py`` to crash, hang, exhaust memory, run code or
change the loader. Each is read in a fresh process limited to 1 GiB of address space; each must
give ModelFormatError naming the problem (or the CLI's one line and status 1) within 10 s and
400 MB, and no payload may create its sentinel file."""

from __future__ import annotations

import re
import resource
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import hostile
import mano_core as mc
import py2pickle
from hostile_child import Server
from mano_core.formats import stand_ins
from synth import make_model

LIMIT = 1 << 30
MAX_SECONDS = 10
MAX_PEAK_MB = 400

#: What each refusal must say (a regular expression searched in the message).
EXPECT = {
    "deep_tuple_key": "nested more than 32 deep", "deep_tuple_value": "nested more than 32 deep",
    "colliding_int_keys": "dict keys and set members must be strings or small ints",
    "shared_lists": "v_template: expected an array, got list",
    "shared_lists_50_deep": "nested more than 32 deep", "self_list": "inside itself",
    "memo_index_bomb": "memo index 2147483647 after 0", "memo_text_index": "memo index 9+ after",
    "memo_get_unset": "memo entry 5 is used but never stored",
    "shared_raw_in_40_arrays": "over the 128 MiB limit for all arrays",
    "sparse_8_tib": r"dense \(1048576, 1048576\) form of a sparse matrix needs .* GiB, over",
    "sparse_in_every_field": "would take 512 MiB as float64",
    "frombuffer_int": "_frombuffer with a int buffer",
    "ndarray_called": "refusing to call numpy.ndarray", "ndarray_newobj": "NEWOBJ",
    "huge_shape_array": "malformed numpy array shape", "complex_array": "complex numbers",
    "bad_dtype_state": "malformed numpy dtype state",
    "ragged_list_field": "weights: expected an array, got list",
    "poison_encode_defaults": "refusing to change _codecs.encode",
    "exec_via_reduce": "refusing to load os.system",
    "exec_via_chumpy_state": "refusing to load posix.system",
    "exec_via_reconstruct_class": "refusing to load os.system",
    "exec_via_stack_global": "refusing to load posix.system",
    "exec_via_inst": "refusing pickle opcode INST", "exec_via_ext": "refusing pickle opcode EXT1",
    "exec_via_build_setstate": "refusing to load os.system",
    "persistent_id": "refusing pickle opcode BINPERSID", "protocol_6": "protocol 6",
    "bytes8_declares_2_60": "expected 1152921504606846976 bytes in a bytes8, but only 4 remain",
    "frame_past_end": "frame of 1099511627776 bytes runs past the end",
    "many_opcodes": "more than 200000 pickle opcodes", "stack_underflow": "stack underflow",
    "bad_utf8": "UnicodeDecodeError", "encode_non_latin1": "UnicodeEncodeError",
    "set_of_tuples": "set of anything but strings", "truncated_model": "not a readable pickle",
    "npz_header_1_tib": r"shape \(137438953472,\) needs 1099511627776 bytes, the member holds",
    "npz_bomb_needed": "'posedirs' declares 1 GiB, over the 128 MiB limit",
    "npz_bomb_lying_size": "'posedirs' is corrupt.*Bad CRC-32",
    "npz_not_zip": "not a readable .npz file", "npz_bzip2": "compression method 12",
    "npz_corrupt_deflate": "'posedirs' is corrupt.*decompressing",
    "npz_bad_header": "'posedirs' is corrupt or not an .npy array",
    "npz_many_entries": "too many zip entries", "npz_deep_json": "metadata is not valid JSON",
    "npz_complex": "'hands_mean': complex numbers not allowed",
    "npz_object": "'weights': dtype object not allowed",
    "npz_member_without_suffix": "'weights' is not a .npy array",
    "npz_duplicate": "'weights' appears twice",
    "params_bomb_needed": "'hand_pose' declares 1 GiB", "params_bomb_lying_size": "Bad CRC-32",
    "params_member_without_suffix": "'betas' is not a .npy array",
    "params_object": "'transl': dtype object", "params_truncated": "not a readable .npz",
    "torch_stride_zero": r"torch tensor of size \(1073741824,\) needs 4 GiB, over",
    "torch_one_storage_40_tensors": "torch tensor .* over the 128 MiB limit",
    "torch_storage_declares_more": "268435456 elements counted, 4 declared, 4 present",
}
CASES = ([("load", ".pkl", n) for n in hostile.PICKLES]
         + [("load", ".npz", n) for n in hostile.NPZS]
         + [("params", ".npz", n) for n in hostile.PARAMS]
         + [("torch", ".pkl", n) for n in hostile.TORCH])
TABLES = {"load.pkl": hostile.PICKLES, "load.npz": hostile.NPZS, "params.npz": hostile.PARAMS,
          "torch.pkl": hostile.TORCH}


def test_every_case_has_an_expected_message():
    assert {n for _, _, n in CASES} == set(EXPECT)


def _limit():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))


@pytest.fixture(scope="module")
def servers():
    """Two fork servers (hostile_child.py): each file is read in a fresh forked process."""
    pair = [Server(), Server()]
    yield pair
    for s in pair:
        s.close()


@pytest.fixture(scope="module")
def results(tmp_path_factory, servers):
    """Every case read in its own process, two at a time."""
    tmp = tmp_path_factory.mktemp("hostile")

    def one(job):
        server, cases = job
        out = {}
        for loader, ext, name in cases:
            table = TABLES[loader + ext]
            sentinel = tmp / f"{name}.ran"
            path = tmp / f"{loader}_{name}{ext}"
            path.write_bytes(hostile.build(table, name, str(sentinel)))
            out[(loader, ext, name)] = (server.ask(loader=loader, path=str(path)),
                                        sentinel.exists(), path.stat().st_size)
        return out

    with ThreadPoolExecutor(2) as pool:
        halves = pool.map(one, [(servers[0], CASES[0::2]), (servers[1], CASES[1::2])])
        return {k: v for half in halves for k, v in half.items()}


@pytest.mark.parametrize("case", CASES, ids=[f"{l}-{n}" for l, _, n in CASES])
def test_hostile_file_is_refused_within_bounds(results, case):
    out, ran, size = results[case]
    print(f"{case[2]}: {size} bytes, {out['seconds']:.3f} s, peak {out['peak_mb']} MB: "
          f"{out['message'][:150]}")
    assert not ran, "a payload ran"
    assert out["error"] == "ModelFormatError", out
    assert out["seconds"] < MAX_SECONDS and out["peak_mb"] < MAX_PEAK_MB, out
    assert re.search(EXPECT[case[2]], out["message"]), out["message"]


@pytest.mark.parametrize("loader, name, table", [
    ("load", "npz_bomb_unneeded", hostile.npz_bomb_unneeded),
    ("params", "params_bomb_unneeded", hostile.params_bomb_unneeded),
])
def test_a_bomb_in_a_member_never_needed_is_never_inflated(servers, tmp_path, loader, name,
                                                          table):
    path = tmp_path / f"{name}.npz"
    path.write_bytes(table())
    out = servers[0].ask(loader=loader, path=str(path))
    print(f"{name}: {path.stat().st_size} bytes, {out['seconds']:.3f} s, peak {out['peak_mb']} MB")
    assert out["error"] is None, out  # reading the bomb would have been refused (1 GiB declared)
    assert out["peak_mb"] < 100


CLI_CASES = ["deep_tuple_key", "shared_lists", "memo_index_bomb", "exec_via_chumpy_state",
             "npz_bad_header", "npz_bomb_needed"]


@pytest.mark.parametrize("name", CLI_CASES)
def test_cli_prints_one_line_and_exits_1(tmp_path, name):
    table = hostile.PICKLES if name in hostile.PICKLES else hostile.NPZS
    ext = ".pkl" if table is hostile.PICKLES else ".npz"
    path = tmp_path / f"{name}{ext}"
    sentinel = tmp_path / "ran"
    path.write_bytes(hostile.build(table, name, str(sentinel)))
    r = subprocess.run([sys.executable, "-m", "mano_core", "info", str(path)], capture_output=True,
                       text=True, timeout=60, preexec_fn=_limit)
    assert r.returncode == 1, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"mano-hands: error: {path}: "), r.stderr
    assert not sentinel.exists()


# ------------------------------------------------------------------ the loader stays the same
def _snapshot() -> dict:
    """Everything BUILD could try to change: the stand-ins, their functions and record classes."""
    snap = {}
    for key, v in stand_ins.ALLOWED.items():
        if isinstance(v, stand_ins.StandIn):
            f = v.func
            snap[key] = (v.name, f, f and (f.__defaults__, f.__kwdefaults__, f.__code__,
                                           dict(f.__dict__)))
        else:
            snap[key] = (v, dict(vars(v)))
    return snap


def _builds() -> dict[str, bytes]:
    """BUILD with dict and slot state on every allow-listed name, and on what they return."""
    t, u, p2 = hostile.tup, hostile.u, hostile.p2
    cases = {}
    for mod, name in stand_ins.ALLOWED:
        g = hostile.glob(mod, name)
        slot = t(b"N", b"}(" + u("__defaults__") + t(u("utf-8")) + u("func") + b"Nu")
        cases[f"{mod}.{name} slot"] = p2(g + slot + b"b")
        cases[f"{mod}.{name} dict"] = p2(g + b"}" + u("__code__") + b"N" + b"sb")
        cases[f"{mod}.{name} setstate"] = p2(g + u("x") + b"b")
    rec = hostile.glob("copy_reg", "_reconstructor") + t(
        hostile.glob("chumpy.ch", "Ch"), hostile.glob("__builtin__", "object"), b"N") + b"R"
    cases["record built twice"] = p2(rec + b"}" + u("x") + b"K\x01sb}" + u("x") + b"K\x02sb")
    cases["set built"] = p2(hostile.glob("__builtin__", "set") + t(b"]") + b"R" + t(
        b"N", b"}" + u("add") + b"Nu") + b"b")
    return cases


def test_refused_build_files_leave_the_loader_unchanged(tmp_path):
    good = tmp_path / "good.pkl"
    good.write_bytes(py2pickle.dumps(py2pickle.official_layout(make_model(2, tips=False))))
    before_model, before = mc.load(good), _snapshot()
    bad = tmp_path / "bad.pkl"
    for label, data in _builds().items():
        bad.write_bytes(data)
        with pytest.raises(mc.ModelFormatError):
            mc.load(bad)
        assert _snapshot() == before, f"{label} changed the loader"
    after = mc.load(good)
    for f in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "faces",
              "hands_components", "hands_mean", "parents"):
        np.testing.assert_array_equal(getattr(after, f), getattr(before_model, f), err_msg=f)
    assert stand_ins.ALLOWED[("_codecs", "encode")].func.__defaults__ == ("latin1",)
