"""The mano-hands command line, run as a subprocess like a user would."""

import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import mano_core as mc
from environments import require
from synth import make_model
from test_audit import defective_left


def run(*args):
    return subprocess.run([sys.executable, "-m", "mano_core", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture
def right_file(tmp_path):
    p = tmp_path / "right.npz"
    mc.save(make_model(0), p)
    return p


def test_info(right_file):
    r = run("info", right_file)
    assert r.returncode == 0, r.stderr
    assert "side:        right" in r.stdout and "betas:       10" in r.stdout


def test_convert_and_mirror(tmp_path, right_file):
    pkl = tmp_path / "right.pkl"
    assert run("convert", right_file, pkl).returncode == 0
    np.testing.assert_array_equal(mc.load(pkl).posedirs, mc.load(right_file).posedirs)
    left = tmp_path / "left.npz"
    r = run("mirror", pkl, left)
    assert r.returncode == 0, r.stderr
    got = mc.load(left)
    assert got.side == "left"
    np.testing.assert_array_equal(got.posedirs, mc.mirror(mc.load(pkl)).posedirs)


def test_audit_and_fix(tmp_path, right_file):
    bad = tmp_path / "MANO_LEFT.pkl"
    mc.save(defective_left(mc.load(right_file)), bad)
    r = run("audit", bad, "--right", right_file)
    assert r.returncode == 1
    assert "shapedirs" in r.stdout and "DIFFERS" in r.stdout and "MANO_LEFT" in r.stdout
    fixed = tmp_path / "fixed.pkl"
    r = run("audit", bad, "--right", right_file, "--fix", fixed)
    assert r.returncode == 0, r.stderr
    assert mc.audit(mc.load(fixed), mc.load(right_file)).ok
    assert run("audit", fixed, "--right", right_file).returncode == 0


@pytest.mark.parametrize("ext", [".obj", ".ply"])
def test_pose_writes_a_mesh(tmp_path, right_file, ext):
    out = tmp_path / ("hand" + ext)
    pose = " ".join(["0.1"] * 45)
    r = run("pose", right_file, "--pose", pose, "--betas", "1 0 0 0 0 0 0 0 0 -1",
            "--transl", "0,0,0.5", "--out", out)
    assert r.returncode == 0, r.stderr
    m = mc.load(right_file)
    expect = m.forward(np.r_[1, np.zeros(8), -1], np.full(45, 0.1), None, [0, 0, 0.5]).vertices
    text = out.read_text().splitlines()
    if ext == ".obj":
        verts = np.array([[float(x) for x in l.split()[1:]] for l in text if l.startswith("v ")])
        faces = np.array([[int(x) for x in l.split()[1:]] for l in text if l.startswith("f ")])
        np.testing.assert_array_equal(faces - 1, m.faces)
    else:
        start = text.index("end_header") + 1
        verts = np.array([[float(x) for x in l.split()] for l in text[start:start + m.num_verts]])
    np.testing.assert_allclose(verts, expect, atol=1e-8)


def test_pose_from_params_file_and_pca(tmp_path, right_file):
    params = tmp_path / "p.npz"
    np.savez(params, pca=np.array([1.0, -0.5, 0.2]))
    out = tmp_path / "pca.obj"
    assert run("pose", right_file, "--params", params, "--out", out).returncode == 0
    m = mc.load(right_file)
    expect = m.forward(None, m.pose_from_pca([1.0, -0.5, 0.2])).vertices
    verts = np.array([[float(x) for x in l.split()[1:]] for l in out.read_text().splitlines()
                      if l.startswith("v ")])
    np.testing.assert_allclose(verts, expect, atol=1e-8)


@pytest.mark.parametrize("args, code, msg", [
    (["pose", "RIGHT", "--betas", "1 2 3", "--out", "o.obj"], 2, "--betas: expected 10"),
    (["pose", "RIGHT", "--pose", "nan " * 45, "--out", "o.obj"], 2, "NaN"),
    (["pose", "RIGHT", "--out", "o.stl"], 2, "not supported"),
    (["info", "missing.pkl"], 1, "not found"),
    (["frobnicate"], 2, "invalid choice"),
    (["audit", "RIGHT"], 2, "--right"),
])
def test_usage_errors(tmp_path, right_file, args, code, msg):
    args = [str(right_file) if a == "RIGHT" else a for a in args]
    args = [str(tmp_path / a) if a.startswith("o.") else a for a in args]
    r = run(*args)
    assert r.returncode == code
    assert msg in r.stderr
    assert not (tmp_path / "o.obj").exists() and not (tmp_path / "o.stl").exists()


def test_hostile_file_gives_clean_error(tmp_path):
    p = tmp_path / "evil.pkl"
    p.write_bytes(b"cposix\nsystem\n(S'echo hi'\ntR.")
    r = run("info", p)
    assert r.returncode == 1 and "refusing to load posix.system" in r.stderr
    assert "Traceback" not in r.stderr


def test_console_script_is_installed(right_file):
    exe = pathlib.Path(sys.executable).with_name("mano-hands")
    require(exe.exists(), f"no mano-hands console script beside {sys.executable} (pip install -e .)")
    r = subprocess.run([str(exe), "info", str(right_file)], capture_output=True, text=True)
    assert r.returncode == 0 and "side:        right" in r.stdout


def _vertices(path):
    return np.array([[float(x) for x in l.split()[1:]] for l in path.read_text().splitlines()
                     if l.startswith("v ")])


def test_pose_from_canonical_params_files(tmp_path, right_file):
    """Files of mano_core.write_params_file: one hand, or two (the model's side is used)."""
    rng = np.random.default_rng(3)
    m = mc.load(right_file)
    right = mc.HandParams(rng.normal(size=10), rng.normal(scale=0.3, size=45),
                          rng.normal(size=3), rng.normal(size=3))
    for hands in (right, {"right": right, "left": right.mirrored()}):
        params = mc.write_params_file(tmp_path / "p.npz", hands)
        out = tmp_path / "hand.obj"
        r = run("pose", right_file, "--params", params, "--out", out)
        assert r.returncode == 0, r.stderr
        np.testing.assert_allclose(_vertices(out), m.forward(*right.arrays().values()).vertices[0],
                                   atol=1e-8)


@pytest.mark.parametrize("kind, code, msg", [
    ("many frames", 2, "pose writes one mesh; .* holds 200000 frames"),
    ("npy", 1, "not a readable .npz file"),
    ("truncated", 1, "not a readable .npz file"),
    ("unknown", 2, r"unknown arrays \['extra'\]"),
    ("object", 1, "'hand_pose': dtype object not allowed"),
])
def test_bad_params_files(tmp_path, right_file, kind, code, msg):
    p = tmp_path / "p.npz"
    if kind == "many frames":  # checked before any work (it took 36 s and 6 GB before)
        np.savez(p, hand_pose=np.zeros(45), transl=np.zeros((200_000, 3)))
    elif kind == "npy":
        np.save(tmp_path / "p.npy", np.zeros(45))
        (tmp_path / "p.npy").rename(p)
    elif kind == "truncated":
        np.savez_compressed(p, hand_pose=np.zeros(45))
        p.write_bytes(p.read_bytes()[:100])
    elif kind == "unknown":
        np.savez(p, hand_pose=np.zeros(45), extra=np.zeros(1))
    else:
        np.savez(p, hand_pose=np.array([None] * 45))
    out = tmp_path / "o.obj"
    r = run("pose", right_file, "--params", p, "--out", out)
    assert r.returncode == code, r.stderr
    assert re.search(msg, r.stderr.splitlines()[-1]), r.stderr
    assert "Traceback" not in r.stderr and not out.exists()
