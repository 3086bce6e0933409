"""mano-hands mirror-scan / s2m / fit as a user runs them (subprocesses)."""

import subprocess
import sys

import numpy as np
import pytest

import mano_core as mc
from mano_core.scan import Scan, read_scan, write_scan
from mano_core.scan.benchmark import model_scan


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mano_core", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=120)


@pytest.fixture(scope="module")
def files(tmp_path_factory, model):
    d = tmp_path_factory.mktemp("cli")
    params, verts, pts = model_scan(model, 1, n=2000)
    write_scan(d / "scan.ply", Scan(pts), units="mm")
    write_scan(d / "mesh.obj", Scan(verts, model.faces))
    return d, params, verts, pts


def test_s2m(files):
    d, _, verts, pts = files
    r = run("s2m", d / "scan.ply", d / "mesh.obj", "--units", "mm")
    assert r.returncode == 0, r.stderr
    # the mesh file is read in mm too: the scan lies 1000x off it
    assert "mean" in r.stdout and "max" in r.stdout
    write_scan(d / "mesh_mm.obj", Scan(verts, mc.default_model().faces), units="mm")
    r = run("s2m", d / "scan.ply", d / "mesh_mm.obj", "--units", "mm")
    mean = float(r.stdout.split("mean ")[1].split(",")[0])
    assert mean < 1e-3  # the points lie on the mesh (float32 PLY: < 1 um)


def test_fit_writes_the_canonical_params_file(files, model):
    d, params, verts, pts = files
    out, mesh = d / "params.npz", d / "fitted.ply"
    r = run("fit", "default", d / "scan.ply", "--units", "mm", "--out", out, "--mesh", mesh)
    assert r.returncode == 0, r.stderr
    assert "s2m over 2000 points" in r.stdout
    hand = mc.read_params_file(out)["right"]
    assert hand.hand_pose.shape == (1, 45) and hand.transl.shape == (1, 3)
    fitted = model.forward(hand.betas, hand.hand_pose, hand.global_orient, hand.transl)
    assert np.linalg.norm(fitted.vertices[0] - verts, axis=1).mean() < 1e-4
    assert np.allclose(read_scan(mesh, "mm").points, fitted.vertices[0], atol=1e-6)
    r = run("pose", "default", "--params", out, "--out", d / "posed.obj")
    assert r.returncode == 0, r.stderr
    assert np.allclose(read_scan(d / "posed.obj").points, fitted.vertices[0], atol=1e-8)


def test_fit_warns_when_the_scan_is_not_a_hand(files, model):
    d, _, _, pts = files
    rng = np.random.default_rng(0)
    u = rng.normal(size=(2000, 3))
    write_scan(d / "sphere.xyz", Scan(0.05 * u / np.linalg.norm(u, axis=1, keepdims=True)))
    r = run("fit", "default", d / "sphere.xyz", "--out", d / "sphere.npz")
    assert r.returncode == 0, r.stderr
    assert "warning: mean s2m above 2.0 mm: the scan may not be a right hand" in r.stderr
    r = run("fit", "default", d / "scan.ply", "--units", "mm", "--out", d / "hand.npz")
    assert r.returncode == 0 and "warning" not in r.stderr


def test_mirror_scan_twice(files):
    d = files[0]
    assert run("mirror-scan", d / "scan.ply", d / "m.ply").returncode == 0
    assert run("mirror-scan", d / "m.ply", d / "b.ply").returncode == 0
    assert (d / "b.ply").read_bytes() == (d / "scan.ply").read_bytes()


@pytest.mark.parametrize("args, code, message", [
    (("s2m", "missing.ply", "mesh.obj"), 1, "not found"),
    (("s2m", "scan.ply", "scan.ply"), 1, "point cloud"),
    (("s2m", "scan.ply", "mesh.obj", "--units", "inch"), 2, "invalid choice"),
    (("fit", "default", "bad.xyz", "--out", "p.npz"), 1, "NaN"),
    (("fit", "default", "few.xyz", "--out", "p.npz"), 1, "at least 100"),
    (("fit", "default", "scan.ply", "--out", "p.txt"), 2, ".npz"),
    (("fit", "default", "scan.ply", "--out", "nodir/p.npz"), 2, "no such folder"),
    (("fit", "default", "scan.ply", "--components", "50", "--out", "p.npz"), 2, "1..45"),
    (("mirror-scan", "scan.ply", "x.obj"), 1, "format"),
    (("mirror-scan", "garbage.ply", "g2.ply"), 1, "no PLY header"),
])
def test_errors_are_one_line(files, args, code, message):
    d = files[0]
    (d / "bad.xyz").write_text("0 0 0\n" * 200 + "nan 1 2\n")
    (d / "few.xyz").write_text("0 0 1\n" * 50)
    (d / "garbage.ply").write_bytes(b"ply\nnonsense\x00\xff")
    before = set(d.iterdir())
    r = run(*args, cwd=d)
    assert r.returncode == code, (r.stdout, r.stderr)
    assert message in r.stderr and "Traceback" not in r.stderr
    assert set(d.iterdir()) == before  # nothing written, no temporary file left
