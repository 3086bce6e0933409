"""Atomic writes (mano_core.fileio): a file appears whole or not at all."""

import os

import pytest

from mano_core.fileio import atomic_target, atomic_write, check_output_dir


def test_atomic_write_replaces_and_keeps_mode(tmp_path):
    p = tmp_path / "a.bin"
    p.write_bytes(b"old")
    os.chmod(p, 0o640)
    atomic_write(p, b"new")
    assert p.read_bytes() == b"new" and (p.stat().st_mode & 0o777) == 0o640
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.bin"]


def test_failed_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "hand.glb"
    p.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="exporter crashed"):
        with atomic_target(p) as tmp:
            assert tmp.suffix == ".glb" and tmp.parent == tmp_path and not tmp.exists()
            tmp.write_bytes(b"half")
            tmp.with_name(tmp.name + "1").write_bytes(b"backup")  # like Blender's .blend1
            raise RuntimeError("exporter crashed")
    assert p.read_bytes() == b"old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["hand.glb"]


def test_writer_that_writes_nothing_is_an_error(tmp_path):
    with pytest.raises(OSError, match="produced no file"):
        with atomic_target(tmp_path / "x.fbx"):
            pass
    assert list(tmp_path.iterdir()) == []


def test_check_output_dir(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(NotADirectoryError, match="is a file"):
        check_output_dir(f / "sub")
    new = check_output_dir(tmp_path / "a" / "b", create=True)
    assert new.is_dir()
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(PermissionError, match="not writable"):
            check_output_dir(ro / "out")
