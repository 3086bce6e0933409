"""Loading and saving: official-style pickles without chumpy/scipy, hostile and corrupt files."""

import hashlib
import io
import os
import pathlib
import pickle
import subprocess
import sys
import warnings
import zipfile

import numpy as np
import pytest

import hostile
import mano_core as mc
from environments import require
import py2pickle
from mano_core.formats.arrays import npz_members, read_npz
from mano_core.formats.pickle_scan import scan_pickle
from mano_core.formats.safe_pickle import safe_load
from synth import make_model

FIELDS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "parents", "faces",
          "hands_components", "hands_mean")


def assert_same_model(a, b, exact=True):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape, f
        if exact:
            np.testing.assert_array_equal(x, y, err_msg=f)
        else:
            np.testing.assert_allclose(x, y, atol=1e-12, err_msg=f)
    assert a.side == b.side


@pytest.mark.parametrize("chumpy, sparse, module", [
    (True, True, "scipy.sparse.csc"), (True, True, "scipy.sparse._csc"), (False, False, None),
])
def test_reads_python2_chumpy_pickle_exactly(tmp_path, chumpy, sparse, module):
    m = make_model(3, tips=False)
    d = py2pickle.official_layout(m, chumpy_shapedirs=chumpy, sparse_regressor=sparse)
    if sparse:
        d["J_regressor"].module = module
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(py2pickle.dumps(d))
    loaded = mc.load(path)
    assert loaded.side == "right"  # from the skeleton: the file holds no side
    assert_same_model(loaded, m)
    assert loaded.tip_vertex_ids is None


def test_loading_needs_neither_chumpy_nor_scipy(tmp_path):
    """In a fresh interpreter where importing chumpy or scipy fails, the official layout loads."""
    m = make_model(3, tips=False)
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(py2pickle.dumps(py2pickle.official_layout(m)))
    code = ("import sys; sys.modules['chumpy'] = None; sys.modules['scipy'] = None;"
            "import mano_core as mc; m = mc.load(sys.argv[1]);"
            "print(m.side, m.J_regressor.shape, 'scipy' in sys.modules and sys.modules['scipy'])")
    r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["right", f"(16,", f"{m.num_verts})", "None"]


def test_chumpy_is_not_importable_here():
    """The loader must not need chumpy (it does not install on current Python)."""
    r = subprocess.run([sys.executable, "-c", "import chumpy"], capture_output=True)
    assert r.returncode != 0


def test_reads_chumpy_select(tmp_path):
    m = make_model(4, tips=False)
    d = py2pickle.official_layout(m)
    d["shapedirs"] = hostile.chumpy_select(m.shapedirs)
    path = tmp_path / "m.pkl"
    path.write_bytes(py2pickle.dumps(d))
    np.testing.assert_array_equal(mc.load(path).shapedirs, m.shapedirs)


def test_missing_pca_gets_identity_with_warning(tmp_path):
    m = make_model(5, tips=False)
    path = tmp_path / "nopca.pkl"
    path.write_bytes(py2pickle.dumps(py2pickle.official_layout(m, with_pca=False)))
    with pytest.warns(UserWarning, match="no pose PCA"):
        loaded = mc.load(path)
    np.testing.assert_array_equal(loaded.hands_components, np.eye(45))


@pytest.mark.parametrize("ext", [".npz", ".pkl"])
def test_save_load_round_trip(tmp_path, ext):
    for m in (make_model(0), mc.mirror(make_model(1)), make_model(2, dtype=np.float32)):
        path = tmp_path / f"model_{m.side}{ext}"
        mc.save(m, path)
        loaded = mc.load(path)
        assert_same_model(loaded, m.astype(loaded.dtype))
        np.testing.assert_array_equal(loaded.tip_vertex_ids, m.tip_vertex_ids)
        assert loaded.name == m.name


def test_our_pkl_loads_with_plain_pickle_like_smplx(tmp_path):
    """smplx and manopth read MANO files with pickle.load(encoding='latin1')."""
    m = make_model(0)
    path = tmp_path / "MANO_RIGHT.pkl"
    mc.save(m, path)
    with open(path, "rb") as f:
        d = pickle.load(f, encoding="latin1")
    for k in ("v_template", "f", "shapedirs", "posedirs", "J_regressor", "weights",
              "kintree_table", "J", "hands_components", "hands_mean"):
        assert isinstance(d[k], np.ndarray), k
    assert d["kintree_table"].shape == (2, 16) and d["kintree_table"][0, 0] == 4294967295
    np.testing.assert_array_equal(d["kintree_table"][0, 1:], m.parents[1:])
    np.testing.assert_array_equal(d["f"], m.faces)
    np.testing.assert_array_equal(d["shapedirs"], m.shapedirs)
    np.testing.assert_array_equal(d["J"], m.rest_joints())
    assert d["bs_style"] == "lbs" and d["bs_type"] == "lrotmin"
    raw = path.read_bytes()
    assert b"numpy._core" not in raw  # importable by numpy 1.x and 2.x alike


def _other_numpy_python():
    """The project venv with the other numpy major version (``make test`` builds both)."""
    root = pathlib.Path(__file__).resolve().parents[2]
    name = ".venv" if np.__version__.startswith("2.") else ".venv-np2"
    py = root / name / "bin" / "python"
    require(py.exists(), f"{py} missing (the venv with the other numpy major version)")
    return py


@pytest.mark.parametrize("ext", [".pkl", ".npz"])
def test_files_written_here_load_under_the_other_numpy(tmp_path, ext):
    m = make_model(0)
    path = tmp_path / ("m" + ext)
    mc.save(m, path)
    code = ("import sys, hashlib, pickle, numpy as np, mano_core as mc; p = sys.argv[1];"
            "d = pickle.load(open(p, 'rb'), encoding='latin1') if p.endswith('.pkl') else None;"
            "m = mc.load(p);"
            "print(np.__version__, m.posedirs.shape, hashlib.sha256(m.posedirs.tobytes()).hexdigest())")
    r = subprocess.run([str(_other_numpy_python()), "-c", code, str(path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    version, rest = r.stdout.split(" ", 1)
    assert version.split(".")[0] != np.__version__.split(".")[0]
    assert f"({m.num_verts}, 3, 135)" in rest
    assert hashlib.sha256(m.posedirs.tobytes()).hexdigest() in rest


HOSTILE = {
    "os.system": b"cposix\nsystem\n(S'touch %(marker)s'\ntR.",
    "builtins.exec": b"cbuiltins\nexec\n(S'open(%(marker)r, \"w\").close()'\ntR.",
    "subprocess in dict": b"\x80\x02}(U\x01xcsubprocess\ncall\n(]S'touch'\naS'%(marker)s'\natRu.",
    "reconstructor of a foreign class": (
        b"ccopy_reg\n_reconstructor\n(cos\n_wrap_close\nc__builtin__\nobject\nNtR."),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_pickles_are_refused_and_nothing_runs(tmp_path, name):
    marker = tmp_path / "pwned"
    payload = HOSTILE[name].replace(b"%(marker)s", str(marker).encode()).replace(
        b"%(marker)r", repr(str(marker)).encode())
    path = tmp_path / "evil.pkl"
    path.write_bytes(payload)
    with pytest.raises(mc.ModelFormatError, match="refusing"):
        mc.load(path)
    assert not marker.exists()


@pytest.mark.parametrize("name", ["os.system", "builtins.exec", "subprocess in dict"])
def test_the_refused_payloads_are_live(tmp_path, name):
    """Proof that the refused payloads are real ones: the standard unpickler runs them."""
    marker = tmp_path / "ran"
    payload = HOSTILE[name].replace(b"%(marker)s", str(marker).encode()).replace(
        b"%(marker)r", repr(str(marker)).encode())
    code = "import pickle,sys; pickle.loads(sys.stdin.buffer.read())"
    subprocess.run([sys.executable, "-c", code], input=payload, capture_output=True)
    assert marker.exists()


def test_object_arrays_and_bad_classes_refused(tmp_path):
    m = make_model(0, tips=False)
    d = py2pickle.official_layout(m, chumpy_shapedirs=False, sparse_regressor=False)
    bad = py2pickle.array_reduce(np.zeros(3))
    bad.state = (1, (3,), py2pickle.Reduce(py2pickle.Global("numpy", "dtype"), ("O8", 0, 1),
                                           (3, "|", None, None, None, -1, -1, 63)), False, [1, 2, 3])
    d["weights"] = bad
    path = tmp_path / "obj.pkl"
    path.write_bytes(py2pickle.dumps(d))
    with pytest.raises(mc.ModelFormatError, match="dtype"):
        mc.load(path)
    d["weights"] = py2pickle.Reduce(py2pickle.Global("numpy.core.multiarray", "_reconstruct"),
                                    (py2pickle.Global("__builtin__", "set"), (0,), b"b"))
    path.write_bytes(py2pickle.dumps(d))
    with pytest.raises(mc.ModelFormatError, match="refusing"):
        mc.load(path)


def test_corrupt_files(tmp_path):
    m = make_model(0, tips=False)
    good = py2pickle.dumps(py2pickle.official_layout(m))
    cases = {
        "empty.pkl": (b"", "empty"),
        "garbage.pkl": (b"this is not a pickle, just text\n",
                        "pickle opcode needs a mark, there is none \\(opcode TUPLE at byte 0\\)"),
        "binary.pkl": (b"\x80\x02" + b"\xff" * 40, "unknown pickle opcode b'\\\\xff' at byte 2"),
        "truncated.pkl": (good[: len(good) // 2], "pickle"),
        "list.pkl": (pickle.dumps([1, 2, 3], protocol=2), "not a MANO model"),
        "nokeys.pkl": (pickle.dumps({"v_template": 1}, protocol=2), "missing"),
        "bad.npz": (b"PK\x03\x04 not really a zip", "npz"),
        "model.obj": (b"v 0 0 0", "unknown model format"),
    }
    for name, (data, match) in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(mc.ModelFormatError, match=match):
            mc.load(p)
    with pytest.raises(FileNotFoundError, match="not found"):
        mc.load(tmp_path / "missing.pkl")


def test_wrong_shapes_in_file_name_the_field(tmp_path):
    m = make_model(0, tips=False)
    d = py2pickle.official_layout(m)
    d["posedirs"] = np.zeros((m.num_verts, 3, 100))
    p = tmp_path / "shape.pkl"
    p.write_bytes(py2pickle.dumps(d))
    with pytest.raises(mc.ModelFormatError, match="posedirs"):
        mc.load(p)
    d = py2pickle.official_layout(m)
    d["weights"] = np.full((m.num_verts, 16), np.nan)
    p.write_bytes(py2pickle.dumps(d))
    with pytest.raises(mc.ModelFormatError, match="weights"):
        mc.load(p)


def test_npz_with_object_arrays_refused(tmp_path):
    p = tmp_path / "evil.npz"
    np.savez(p, v_template=np.array([object()], dtype=object))
    with pytest.raises(mc.ModelFormatError,
                       match=r"member 'v_template': dtype object not allowed"):
        mc.load(p)


def test_side_resolution_and_warnings(tmp_path):
    right = make_model(0)
    left = mc.mirror(right)
    # the geometry decides when nothing else does; a contradicting file name is reported
    p = tmp_path / "MANO_LEFT.pkl"
    p.write_bytes(py2pickle.dumps(py2pickle.official_layout(right)))
    with pytest.warns(mc.SideWarning, match="file name says left"):
        assert mc.load(p).side == "right"
    # an explicit side wins, with a warning when the skeleton disagrees
    with pytest.warns(mc.SideWarning, match="skeleton is a right hand"):
        assert mc.load(p, side="left").side == "left"
    # stored metadata
    q = tmp_path / "hand.npz"
    mc.save(left, q)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert mc.load(q).side == "left"


def test_save_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "model.npz"
    mc.save(make_model(0), path)
    before = path.read_bytes()

    def fail(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        mc.save(make_model(1), path)
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["model.npz"]  # no temporary file left
    with pytest.raises(mc.ModelFormatError, match="format"):
        mc.save(make_model(0), tmp_path / "x.txt")


def test_saved_files_get_normal_permissions(tmp_path):
    p = tmp_path / "m.npz"
    mc.save(make_model(0), p)
    mask = os.umask(0)
    os.umask(mask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~mask
    os.chmod(p, 0o640)
    mc.save(make_model(1), p)  # replacing keeps the existing mode
    assert p.stat().st_mode & 0o777 == 0o640


def test_npz_is_a_plain_zip_of_arrays(tmp_path):
    p = tmp_path / "m.npz"
    mc.save(make_model(0), p)
    with zipfile.ZipFile(p) as z:
        names = sorted(z.namelist())
    assert "meta.npy" in names and "posedirs.npy" in names
    with np.load(p, allow_pickle=False) as z:
        assert z["posedirs"].dtype == np.float64


@pytest.mark.parametrize("first", [0, 1])
def test_reads_python2_text_pickle_exactly(tmp_path, first):
    """Protocol 0 as Python 2 wrote it: binary data in escaped STRING lines, text memo indices
    from 0 (pickle.py) or 1 (cPickle)."""
    m = make_model(4, tips=False)
    data = hostile.Py2TextPickler(first).dumps(py2pickle.official_layout(m))
    assert data.startswith(b"(dp%d\nS'" % first) and b"\\x" in data
    path = tmp_path / "MANO_RIGHT.pkl"
    path.write_bytes(data)
    assert_same_model(mc.load(path), m)


@pytest.mark.parametrize("protocol", range(6))
def test_reads_python3_pickles_of_plain_arrays_exactly(tmp_path, protocol):
    """MANO's layout re-saved without chumpy by Python 3 (e.g. smplx's clean-up script), with
    every protocol: bytes via _codecs.encode, BINBYTES, frames, _frombuffer with bytearrays."""
    m = make_model(5, tips=False)
    d = py2pickle.official_layout(m, chumpy_shapedirs=False, sparse_regressor=False)
    d["posedirs"] = np.asfortranarray(d["posedirs"])
    d["weights"] = d["weights"].astype(">f8")
    path = tmp_path / "clean.pkl"
    path.write_bytes(pickle.dumps(d, protocol=protocol))
    assert_same_model(mc.load(path), m)


def test_one_byte_budget_for_all_arrays_of_a_file():
    a, b = np.arange(100.0), np.ones((10, 10), np.int64)  # 800 bytes each
    data = pickle.dumps({"a": a, "b": b, "again": a}, protocol=2)
    out = safe_load(data, budget=1600)  # 'again' is the same array: converted once
    np.testing.assert_array_equal(out["a"], a)
    assert out["again"] is out["a"]
    with pytest.raises(mc.ModelFormatError, match="over the 1.56 KiB limit for all arrays"):
        safe_load(data, budget=1599)
    buf = io.BytesIO()
    np.savez_compressed(buf, a=a, b=b)
    assert sorted(read_npz(buf.getvalue(), budget=1600)) == ["a", "b"]
    with pytest.raises(mc.ModelFormatError, match="'b'.*over the"):
        read_npz(buf.getvalue(), budget=1599)


@pytest.mark.parametrize("body, ok", [
    (b"\x80\x02]q\x00h\x00.", True),    # memo index 0 after no put
    (b"\x80\x02]q\x01h\x01.", True),    # one index skipped, as Python 2's pickle.py did
    (b"\x80\x02]q\x02h\x02.", False),   # two
    (b"\x80\x02(0N.", True),            # POP right after MARK drops the mark, as CPython does
    (b"\x80\x02N(\x85.", False),       # TUPLE1 reaching below a mark
    (b"\x80\x02}(U\x01aNu.", True),     # SETITEMS with a string key
    (b"\x80\x02}(K\x01Nu.", True),      # a small int key
    (b"\x80\x02}(\x8a\x09" + bytes(8) + b"\x01Nu.", False),  # 2^64: its hash is not itself
    (b"\x80\x02}(G" + bytes(8) + b"Nu.", False),  # a float key
])
def test_opcode_scan(body, ok):
    if ok:
        scan_pickle(body)
        pickle.loads(body)  # and the standard unpickler agrees it is well formed
    else:
        with pytest.raises(mc.ModelFormatError):
            scan_pickle(body)


def test_npz_members_without_reading():
    buf = io.BytesIO()
    np.savez(buf, betas=np.zeros(10), pca=np.zeros(3))
    assert sorted(npz_members(buf.getvalue())) == ["betas", "pca"]
    with pytest.raises(mc.ModelFormatError, match="not a readable .npz"):
        npz_members(b"\x93NUMPY not a zip")
