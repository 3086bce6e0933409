"""Scans: reading and mirroring scans, scan-to-mesh distance, fitting, training, benchmarks.

Needs the optional ``scan`` extra (libigl, scipy, trimesh, plyfile, matplotlib):
``pip install 'mano-hands[scan]'``. ``import mano_core`` never imports this package; its
public names are also reachable as ``mano_core.scan_to_mesh``, ``mano_core.fit_scan``, ...
(loaded on first use).

==========================  ===================================================================
:func:`read_scan`           ``.ply`` (ASCII, binary), ``.obj``, ``.stl``, ``.npy``, ``.xyz`` -> :class:`Scan`
:func:`write_scan`          a :class:`Scan` to any of those formats (atomic)
:func:`mirror_scan`         ``p' = p M``, faces re-wound
:func:`mirror_scan_file`    the same on a file, written in its own format, vertex order kept
:func:`scan_to_mesh`        exact point-to-triangle distances (N,)
:func:`closest_points`      distances, closest points and triangle ids
:func:`fit_scan`            a model fitted to a scan -> :class:`FitResult`
:func:`mirror_augment`      left registrations as right ones
:func:`train_model`         pose blend shapes, pose PCA, shape space from registrations
==========================  ===================================================================
"""

from __future__ import annotations

_EXTRA = "mano_core.scan needs the 'scan' extra: pip install 'mano-hands[scan]'"

try:  # the extra's libraries, checked once with one clear message
    import igl  # noqa: F401
    import plyfile  # noqa: F401
    import scipy.spatial  # noqa: F401
    import trimesh  # noqa: F401
except ImportError as e:  # pragma: no cover - exercised in a subprocess test
    raise ImportError(f"{_EXTRA} (missing: {e.name})", name=e.name) from e

from .distance import Closest, MeshDistance, closest_points, distance_stats, scan_to_mesh
from .fit import FitResult, fit_scan
from .io import SCAN_FORMATS, UNITS, Scan, ScanFormatError, read_scan, write_scan
from .mirror import mirror_scan, mirror_scan_file
from .train import Registrations, fit_registrations, mirror_augment, train_model

__all__ = [
    "Closest", "FitResult", "MeshDistance", "Registrations", "SCAN_FORMATS", "Scan",
    "ScanFormatError", "UNITS", "closest_points", "distance_stats", "fit_registrations",
    "fit_scan", "mirror_augment", "mirror_scan", "mirror_scan_file", "read_scan",
    "scan_to_mesh", "train_model", "write_scan",
]
