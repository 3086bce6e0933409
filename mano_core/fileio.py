"""Atomic file writes, in one place: a file appears under its final name whole or not at all.

``atomic_write(path, data)`` for bytes made in memory; ``atomic_target(path)`` for writers that
need a file name (Blender's exporters, ``save_as_mainfile``): they write a temporary file beside
the target, which is renamed over it only when the block succeeds. An existing file survives any
failure, and no temporary file is left behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_write", "atomic_target", "new_file_mode", "check_output_dir"]


def new_file_mode(path: str | os.PathLike) -> int:
    """Permissions for a file written at ``path``: the existing file's, else 0o666 minus the umask.

    (``mkstemp`` makes 0o600 files; a saved file should look like one ``open`` made.)
    """
    try:
        return Path(path).stat().st_mode & 0o777
    except FileNotFoundError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


@contextlib.contextmanager
def atomic_target(path: str | os.PathLike, *, create: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); rename it over ``path`` on success.

    create : make the (empty) temporary file; otherwise the name is reserved and removed, so the
        writer creates the file itself (some writers refuse or back up an existing file).
    The renamed file gets :func:`new_file_mode`. If the block raises, or leaves no file, the
    temporary file (and a ``.blend1``-style backup ``<tmp>1``) is removed and ``path`` is untouched.
    """
    p = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=p.suffix, dir=p.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    if not create:
        tmp.unlink()
    try:
        yield tmp
        if not tmp.is_file():
            raise OSError(f"{p.name}: the writer produced no file")
        os.chmod(tmp, new_file_mode(p))
        os.replace(tmp, p)
    finally:
        for leftover in (tmp, tmp.with_name(tmp.name + "1")):
            with contextlib.suppress(FileNotFoundError):
                leftover.unlink()


def atomic_write(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file beside it, flushed, then renamed)."""
    with atomic_target(path, create=True) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def check_output_dir(path: str | os.PathLike, *, create: bool = False) -> Path:
    """Check that ``path`` is (or, with ``create``, can become) a writable folder; return it.

    Raises ``NotADirectoryError`` when it or a parent is a file, ``PermissionError`` when the
    folder (or the nearest existing parent, for a folder still to create) is not writable.
    Nothing is created unless ``create`` is given.
    """
    p = Path(path)
    existing = p
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        raise NotADirectoryError(f"{p}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise PermissionError(f"{p}: folder {existing} is not writable")
    if create:
        p.mkdir(parents=True, exist_ok=True)
    return p
