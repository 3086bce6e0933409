"""``mano-hands mirror-scan | s2m | fit``: the scan commands (need the ``scan`` extra).

Registered by :func:`add_commands` from :func:`mano_core.cli.build_parser`. ``mano_core.scan``
is imported only when a command runs, so the other commands work without the extra; without
it these exit with status 1 and a message naming the extra.
"""

from __future__ import annotations

import sys

from pathlib import Path

from .fileio import atomic_write

# A fit whose mean distance is larger than this is probably not of a hand (or in wrong units).
SUSPECT_MEAN_MM = 2.0  # a hand scan with 0.5 mm noise fits to ~0.4 mm; a 10 cm sphere to 2.3 mm


def _stats_lines(distances) -> str:
    from .scan import distance_stats

    st = distance_stats(distances)
    return (f"s2m over {len(distances)} points (mm): mean {st['mean'] * 1e3:.3f}, median "
            f"{st['median'] * 1e3:.3f}, p90 {st['p90'] * 1e3:.3f}, max {st['max'] * 1e3:.3f}")


def cmd_mirror_scan(a) -> int:
    from .scan import mirror_scan_file

    out = mirror_scan_file(a.scan, a.out)
    print(f"wrote {out} (mirrored in x, faces re-wound)")
    return 0


def cmd_s2m(a) -> int:
    from .scan import read_scan, scan_to_mesh

    scan = read_scan(a.scan, a.units)
    mesh = read_scan(a.mesh, a.units)
    if mesh.faces is None:
        raise ValueError(f"{a.mesh}: a point cloud; s2m needs a triangle mesh")
    print(_stats_lines(scan_to_mesh(scan.points, mesh.points, mesh.faces)))
    return 0


def cmd_fit(a) -> int:
    from .cli import UsageError, _model, write_mesh
    from .params import write_params_file
    from .scan import fit_scan, read_scan

    if a.components is not None and not 1 <= a.components <= 45:
        raise UsageError(f"--components: expected 1..45, got {a.components}")
    for out in (a.out, a.mesh):
        if out is not None and not Path(out).parent.is_dir():
            raise UsageError(f"no such folder for {out}")
    if Path(a.out).suffix.lower() != ".npz":
        raise UsageError(f"--out: expected a .npz file, got {a.out}")
    mesh_ext = Path(a.mesh).suffix.lower() if a.mesh else None
    if mesh_ext not in (None, ".obj", ".ply"):
        raise UsageError(f"--mesh: expected .obj or .ply, got {a.mesh}")
    model = _model(a.model, a.side)
    scan = read_scan(a.scan, a.units)
    res = fit_scan(model, scan.points, n_components=a.components, shape=not a.no_shape,
                   seed=a.seed)
    write_params_file(a.out, res.params())
    print(f"wrote {a.out} ({model.side} hand, {res.iterations} iterations, "
          f"{res.seconds:.2f} s)")
    if a.mesh:
        atomic_write(a.mesh, write_mesh(res.vertices / _unit(a.units), model.faces, mesh_ext))
        print(f"wrote {a.mesh} (in {a.units})")
    print(_stats_lines(res.s2m))
    if res.stats()["mean"] * 1e3 > SUSPECT_MEAN_MM:
        print(f"mano-hands: warning: mean s2m above {SUSPECT_MEAN_MM} mm: the scan may not "
              f"be a {model.side} hand, or its units are not {a.units!r} (--units)",
              file=sys.stderr)
    return 0


def _unit(units: str) -> float:
    from .scan import UNITS

    return UNITS[units]


def add_commands(sub, model_args) -> None:
    """Add ``mirror-scan``, ``s2m`` and ``fit`` to the ``mano-hands`` subparsers ``sub``."""
    units = dict(choices=("m", "cm", "mm"), default="m",
                 help="length unit of the scan (and mesh) files; default m")
    sp = sub.add_parser("mirror-scan", help="mirror a scan (x negated, faces re-wound)")
    sp.add_argument("scan", help="scan file (.ply, .obj, .stl, .npy, .xyz)")
    sp.add_argument("out", help="output, same format")
    sp.set_defaults(func=cmd_mirror_scan)

    sp = sub.add_parser("s2m", help="scan-to-mesh distances (mm): mean, median, p90, max")
    sp.add_argument("scan", help="scan file (.ply, .obj, .stl, .npy, .xyz)")
    sp.add_argument("mesh", help="triangle mesh (.ply, .obj, .stl)")
    sp.add_argument("--units", **units)
    sp.set_defaults(func=cmd_s2m)

    sp = sub.add_parser("fit", help="fit a model to a scan; write its parameters")
    model_args(sp)
    sp.add_argument("scan", help="scan file (.ply, .obj, .stl, .npy, .xyz), any placement")
    sp.add_argument("--components", type=int, help="fit K pose PCA components (default: "
                    "the full 45-D pose)")
    sp.add_argument("--no-shape", action="store_true", help="keep betas at zero")
    sp.add_argument("--units", **units)
    sp.add_argument("--seed", type=int, default=0, help="subsampling seed (default 0)")
    sp.add_argument("--out", required=True, help="parameter file (.npz): betas, hand_pose, "
                    "global_orient, transl (T = 1), side")
    sp.add_argument("--mesh", help="also write the fitted mesh (.obj or .ply)")
    sp.set_defaults(func=cmd_fit)
