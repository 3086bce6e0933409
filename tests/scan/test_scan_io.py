"""Scan files: every format read back, units, mirroring twice, bad files refused clearly."""

import time

import numpy as np
import pytest

import mano_core as mc
from mano_core.scan import (Scan, ScanFormatError, mirror_scan, mirror_scan_file, read_scan,
                            write_scan)


@pytest.fixture(scope="module")
def mesh_scan():
    m = mc.default_model()
    return Scan(m.v_template, m.faces)


@pytest.mark.parametrize("name, binary", [("s.ply", True), ("s.ply", False), ("s.obj", True),
                                          ("s.stl", True), ("s.stl", False)])
def test_mesh_formats_round_trip(tmp_path, mesh_scan, name, binary):
    p = write_scan(tmp_path / name, mesh_scan, binary=binary)
    back = read_scan(p)
    if name.endswith(".stl"):  # STL stores triangle corners (a soup), in face order
        assert np.allclose(back.points, mesh_scan.points[mesh_scan.faces.ravel()], atol=1e-7)
    else:
        assert np.allclose(back.points, mesh_scan.points, atol=1e-7)  # order kept
        assert np.array_equal(back.faces, mesh_scan.faces)


@pytest.mark.parametrize("name", ["c.npy", "c.xyz", "c.ply", "c.obj"])
def test_point_clouds(tmp_path, name):
    pts = np.random.default_rng(0).normal(size=(200, 3))
    back = read_scan(write_scan(tmp_path / name, Scan(pts)))
    assert back.faces is None and np.allclose(back.points, pts, atol=1e-6)


def test_units(tmp_path):
    pts = np.random.default_rng(1).normal(size=(150, 3))
    p = write_scan(tmp_path / "mm.xyz", Scan(pts), units="mm")
    assert np.allclose(np.loadtxt(p), pts * 1000)
    assert np.allclose(read_scan(p, "mm").points, pts)
    assert np.allclose(read_scan(p, "cm").points, pts * 10)
    with pytest.raises(ValueError, match="units"):
        read_scan(p, "inch")


def test_mirror_scan(mesh_scan):
    mir = mirror_scan(mesh_scan)
    assert np.array_equal(mir.points[:, 0], -mesh_scan.points[:, 0])
    assert np.array_equal(mir.points[:, 1:], mesh_scan.points[:, 1:])
    twice = mirror_scan(mir)
    assert np.array_equal(twice.points, mesh_scan.points)
    assert np.array_equal(twice.faces, mesh_scan.faces)

    def normals(s):
        v = s.points[s.faces]
        return np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])

    # re-wound: the mirrored mesh's normals are the mirrored normals (still outward)
    assert np.allclose(normals(mir), normals(mesh_scan) * [-1, 1, 1])


@pytest.mark.parametrize("name, binary", [("a.ply", True), ("a.ply", False), ("a.obj", True),
                                          ("a.stl", True), ("a.stl", False), ("a.npy", True),
                                          ("a.xyz", True)])
def test_mirror_file_twice_gives_it_back(tmp_path, mesh_scan, name, binary):
    scan = mesh_scan if name[-3:] in ("ply", "obj", "stl") else Scan(mesh_scan.points)
    src = write_scan(tmp_path / name, scan, binary=binary)
    once = mirror_scan_file(src, tmp_path / ("m" + name))
    m1 = read_scan(once)
    ref = read_scan(src)
    want = ref.points * [-1, 1, 1]
    if name.endswith(".stl"):  # a triangle soup: triangle order kept, corners re-wound
        want = want.reshape(-1, 3, 3)[:, [0, 2, 1]].reshape(-1, 3)
    assert np.allclose(m1.points, want, atol=1e-7)  # vertex order kept
    back = mirror_scan_file(once, tmp_path / ("b" + name))
    if name.endswith((".ply", ".npy")):
        assert back.read_bytes() == src.read_bytes()
    b = read_scan(back)
    assert np.allclose(b.points, ref.points, atol=1e-7)
    if ref.faces is not None:
        assert np.array_equal(b.faces, ref.faces)
    if name.endswith(".stl"):  # binary stays binary, ASCII stays ASCII
        assert back.read_bytes().startswith(b"solid") == (not binary)


def test_mirror_ply_keeps_other_properties(tmp_path):
    from plyfile import PlyData, PlyElement

    v = np.array([(0.1, 0.2, 0.3, 0.0, 0.0, 1.0, 200), (0.4, 0.5, 0.6, 1.0, 0.0, 0.0, 10),
                  (0.7, 0.8, 0.9, 0.0, 1.0, 0.0, 30)],
                 dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("nx", "f4"), ("ny", "f4"),
                        ("nz", "f4"), ("red", "u1")])
    f = np.array([([0, 1, 2],)], dtype=[("vertex_indices", "i4", (3,))])
    src = tmp_path / "c.ply"
    PlyData([PlyElement.describe(v, "vertex"), PlyElement.describe(f, "face")],
            text=True).write(str(src))
    out = PlyData.read(str(mirror_scan_file(src, tmp_path / "m.ply")))
    assert out.text
    assert np.array_equal(out["vertex"]["x"], -v["x"])
    assert np.array_equal(out["vertex"]["nx"], -v["nx"])
    assert np.array_equal(out["vertex"]["red"], v["red"])
    assert list(out["face"]["vertex_indices"][0]) == [0, 2, 1]


def test_mirror_needs_same_format(tmp_path, mesh_scan):
    src = write_scan(tmp_path / "a.ply", mesh_scan)
    with pytest.raises(ScanFormatError, match="same|input's format"):
        mirror_scan_file(src, tmp_path / "a.obj")
    assert not (tmp_path / "a.obj").exists()


def _write(tmp_path, name, data: bytes):
    p = tmp_path / name
    p.write_bytes(data)
    return p


@pytest.mark.parametrize("name, data, match", [
    ("e.ply", b"", "empty"),
    ("g.ply", b"\x00garbage" * 10, "no PLY header"),
    ("t.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\n"
              b"property float x\nproperty float y\nproperty float z\nend_header\n" + b"\0" * 24,
     "declares rows"),
    ("h.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
              b"property float y\nproperty float z\nelement face 1000000000\n"
              b"property list uint int vertex_indices\nend_header\n" + b"\0" * 40,
     "declares rows"),
    ("a.ply", b"ply\nformat ascii 1.0\nelement vertex 100000000\nproperty float x\n"
              b"property float y\nproperty float z\nend_header\n0 0 0\n", "declares rows"),
    ("l.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
              b"property float y\nproperty float z\nelement face 1\n"
              b"property list uint int vertex_indices\nend_header\n" + b"\0" * 36
              + b"\x00\x28\x6b\xee", "not a readable PLY"),
    ("n.xyz", b"1 2 3\nnan 0 0\n", "NaN"),
    ("i.xyz", b"1 2 3\n4 5 inf\n", "NaN or infinite"),
    ("c.xyz", b"1 2\n3 4\n", "3 numbers"),
    ("w.xyz", b"1 2 3\nhello world x\n", "not a readable XYZ"),
    ("s.obj", b"o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\no b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 4 5 6\n",
     None),
    ("x.ply", b"ply\nformat ascii 1.0\nelement point 1\nproperty float a\nend_header\n1\n",
     "no 'vertex' element"),
])
def test_bad_files(tmp_path, name, data, match):
    """Each refused quickly (hostile headers never reach an allocation: one took 55 s)."""
    p = _write(tmp_path, name, data)
    t0 = time.perf_counter()
    if match is None:  # two objects in one OBJ: read as one mesh, or refused clearly
        try:
            s = read_scan(p)
            assert s.num_points == 6
        except ScanFormatError as e:
            assert "objects" in str(e)
        return
    with pytest.raises(ScanFormatError, match=match):
        read_scan(p)
    assert time.perf_counter() - t0 < 5.0


def test_npy_refuses_pickles_and_wrong_shapes(tmp_path):
    p = tmp_path / "o.npy"
    np.save(p, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(ScanFormatError, match="object arrays"):
        read_scan(p)
    big = tmp_path / "big.npy"
    np.save(big, np.zeros((4, 3)))
    raw = big.read_bytes().replace(b"(4, 3)", b"(4000000000, 3)")
    big.write_bytes(raw)
    with pytest.raises(ScanFormatError, match="declares shape"):
        read_scan(big)
    np.save(tmp_path / "s.npy", np.zeros((4, 2)))
    with pytest.raises(ScanFormatError, match=r"\(N, 3\)"):
        read_scan(tmp_path / "s.npy")


def test_missing_unknown_and_too_large(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_scan(tmp_path / "none.ply")
    with pytest.raises(ScanFormatError, match="unknown scan format"):
        read_scan(_write(tmp_path, "a.vtk", b"x"))
    p = write_scan(tmp_path / "big.xyz", Scan(np.zeros((300, 3))))
    with pytest.raises(ScanFormatError, match="too large"):
        read_scan(p, max_bytes=100)


def test_stl_point_cloud_refused(tmp_path):
    with pytest.raises(ScanFormatError, match="point cloud"):
        write_scan(tmp_path / "p.stl", Scan(np.zeros((5, 3))))
    assert list(tmp_path.iterdir()) == []
