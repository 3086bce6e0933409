"""``mano-hands`` / ``python -m mano_core``: inspect, convert, mirror, audit and pose models."""

from __future__ import annotations

import argparse
import io
import sys
import warnings
from pathlib import Path

import numpy as np

from .audit import audit
from .default import default_model
from .errors import ModelFormatError
from .fileio import atomic_write
from .formats import load, save
from .formats.arrays import npz_members, read_file_bytes, read_npz
from .mirror import mirror
from .model import HandModel
from .naming import NUM_POSE
from .params import PARAM_KEYS, read_params_file
from .validate import float_array


class UsageError(Exception):
    """A bad command line; printed with the usage, exit code 2."""


def _model(path: str | None, side: str | None = None) -> HandModel:
    if path in (None, "", "default"):
        return default_model(side or "right")
    return load(path, side=side)


def cmd_info(a) -> int:
    m = _model(a.model, a.side)
    j = m.rest_joints()
    print(f"name:        {m.name}")
    print(f"side:        {m.side}")
    print(f"dtype:       {m.dtype}")
    print(f"vertices:    {m.num_verts}")
    print(f"faces:       {m.faces.shape[0]}")
    print(f"betas:       {m.num_betas}")
    print(f"pose feats:  {m.posedirs.shape[2]}")
    print(f"fingertips:  {'none' if m.tip_vertex_ids is None else list(map(int, m.tip_vertex_ids))}")
    lo, hi = m.v_template.min(0), m.v_template.max(0)
    print(f"bbox (m):    {np.round(lo, 4).tolist()} .. {np.round(hi, 4).tolist()}")
    print(f"wrist (m):   {np.round(j[0], 4).tolist()}")
    nnz = (m.weights > 0).sum(1)
    print(f"influences:  {int(nnz.min())}..{int(nnz.max())} per vertex")
    return 0


def cmd_convert(a) -> int:
    m = _model(a.model, a.side)
    save(m, a.out)
    print(f"wrote {a.out} ({m.side} hand)")
    return 0


def cmd_mirror(a) -> int:
    m = _model(a.model, a.side)
    out = mirror(m)
    save(out, a.out)
    print(f"wrote {a.out} ({out.side} hand, mirrored from {m.side})")
    return 0


def cmd_audit(a) -> int:
    left = load(a.model, side="left")
    right = _model(a.right, "right")
    rep = audit(left, right)
    print(rep.text())
    if a.fix:
        save(rep.fixed(), a.fix)
        print(f"wrote corrected left model to {a.fix}")
    return 0 if rep.ok or a.fix else 1


def _floats(text: str | None, n: int | None, what: str) -> np.ndarray | None:
    if text is None:
        return None
    try:
        vals = [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise UsageError(f"{what}: expected numbers, got {text!r}") from None
    if n is not None and len(vals) != n:
        raise UsageError(f"{what}: expected {n} numbers, got {len(vals)}")
    try:
        return float_array(what, vals)
    except ValueError as e:
        raise UsageError(str(e)) from None


_LEGACY_KEYS = ("betas", "hand_pose", "pca", "global_orient", "transl")


def _params_file(path: str, side: str) -> dict[str, np.ndarray]:
    """The arrays of a ``pose --params`` file, one frame, checked before any work.

    Canonical parameter files (:func:`read_params_file`: one hand, or ``right_``/``left_``
    keys, the model's side chosen) and files with ``pca`` or without ``global_orient`` /
    ``transl`` (read by the same bounded reader) are both accepted.
    """
    data = read_file_bytes(path, what="parameter file")
    names = set(npz_members(data, source=path))
    canonical = {pre + k for pre in ("", "right_", "left_") for k in PARAM_KEYS + ("side",)}
    unknown = names - canonical - {"pca"}
    if unknown:
        raise UsageError(f"{path}: unknown arrays {sorted(unknown)}")
    prefixed = any(n.startswith(("right_", "left_")) for n in names)
    if "pca" in names or not (prefixed or set(PARAM_KEYS) <= names):
        arrays = read_npz(data, _LEGACY_KEYS, source=path)
    else:
        hands = read_params_file(path)
        hand = hands.get(side, next(iter(hands.values())) if len(hands) == 1 else None)
        if hand is None:
            raise ModelFormatError(f"{path}: holds no {side} hand (has {', '.join(hands)})")
        arrays = hand.arrays()
    frames = {int(v.shape[0]) for v in arrays.values() if v.ndim == 2} - {1}
    if frames:
        raise UsageError(f"pose writes one mesh; {path} holds {max(frames)} frames")
    return arrays


def cmd_pose(a) -> int:
    m = _model(a.model, a.side)
    params = _params_file(a.params, m.side) if a.params else {}
    betas = _floats(a.betas, m.num_betas, "--betas")
    pose = _floats(a.pose, NUM_POSE, "--pose")
    pca = _floats(a.pca, None, "--pca")
    orient = _floats(a.global_orient, 3, "--global-orient")
    transl = _floats(a.transl, 3, "--transl")
    betas = params.get("betas") if betas is None else betas
    orient = params.get("global_orient") if orient is None else orient
    transl = params.get("transl") if transl is None else transl
    if pca is None and "pca" in params:
        pca = params["pca"]
    if pose is None:
        pose = params.get("hand_pose")
    if pose is not None and pca is not None:
        raise UsageError("give either a pose or PCA coefficients, not both")
    if pca is not None:
        pose = m.pose_from_pca(pca)
    if pose is None:
        pose = np.zeros(NUM_POSE)
    verts = m.forward(betas, pose, orient, transl).vertices
    if verts.ndim == 3:
        verts = verts[0]  # one frame: _params_file refused more
    data = write_mesh(verts, m.faces, Path(a.out).suffix.lower())
    atomic_write(a.out, data)
    print(f"wrote {a.out}: {len(verts)} vertices, {len(m.faces)} faces")
    return 0


def write_mesh(verts: np.ndarray, faces: np.ndarray, ext: str) -> bytes:
    """OBJ or ASCII PLY bytes of a mesh. verts : (V, 3) float, faces : (F, 3) int."""
    buf = io.StringIO()
    if ext == ".obj":
        buf.write("# written by mano-hands\n")
        np.savetxt(buf, verts, fmt="v %.9g %.9g %.9g")
        np.savetxt(buf, np.asarray(faces) + 1, fmt="f %d %d %d")
    elif ext == ".ply":
        buf.write(f"ply\nformat ascii 1.0\nelement vertex {len(verts)}\n"
                  "property float x\nproperty float y\nproperty float z\n"
                  f"element face {len(faces)}\nproperty list uchar int vertex_indices\n"
                  "end_header\n")
        np.savetxt(buf, verts, fmt="%.9g %.9g %.9g")
        np.savetxt(buf, np.asarray(faces), fmt="3 %d %d %d")
    else:
        raise UsageError(f"mesh format {ext!r} not supported (use .obj or .ply)")
    return buf.getvalue().encode()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mano-hands", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    def model_args(sp, default_ok=True):
        help_ = "model file (.pkl or .npz)" + ("; 'default' for the bundled hand" if default_ok else "")
        sp.add_argument("model", help=help_)
        sp.add_argument("--side", choices=("right", "left"), help="override the model's side")

    sp = sub.add_parser("info", help="print a summary of a model")
    model_args(sp)
    sp.set_defaults(func=cmd_info)

    sp = sub.add_parser("convert", help="convert between .pkl and .npz")
    model_args(sp)
    sp.add_argument("out", help="output file (.pkl or .npz)")
    sp.set_defaults(func=cmd_convert)

    sp = sub.add_parser("mirror", help="write the other hand, by the MANO mirroring")
    model_args(sp)
    sp.add_argument("out", help="output file (.pkl or .npz)")
    sp.set_defaults(func=cmd_mirror)

    sp = sub.add_parser("audit", help="compare a left model with the mirror of a right one")
    sp.add_argument("model", help="left model file")
    sp.add_argument("--right", required=True, help="right model file ('default' for the bundled)")
    sp.add_argument("--fix", metavar="OUT", help="write the corrected left model to OUT")
    sp.set_defaults(func=cmd_audit)

    sp = sub.add_parser("pose", help="write a posed mesh (OBJ or PLY)")
    model_args(sp)
    sp.add_argument("--betas", help="shape coefficients, space or comma separated")
    sp.add_argument("--pose", help="45 axis-angle numbers of joints 1..15")
    sp.add_argument("--pca", help="pose PCA coefficients (hands_mean is added)")
    sp.add_argument("--global-orient", help="3 axis-angle numbers about the wrist")
    sp.add_argument("--transl", help="3 numbers, metres")
    sp.add_argument("--params", help=".npz with betas, hand_pose or pca, global_orient, transl")
    sp.add_argument("--out", required=True, help="output mesh (.obj or .ply)")
    sp.set_defaults(func=cmd_pose)

    from .cli_dataset import add_parser as add_dataset_parser
    add_dataset_parser(sub)
    from .cli_params import add_commands  # import-params, fit-keypoints
    add_commands(sub)
    from .cli_scan import add_commands as add_scan_commands  # mirror-scan, s2m, fit
    add_scan_commands(sub, model_args)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    a = parser.parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = _show_warning
            return a.func(a)
    except UsageError as e:
        parser.print_usage(sys.stderr)
        print(f"mano-hands: error: {one_line(e)}", file=sys.stderr)
        return 2
    except (ModelFormatError, FileNotFoundError, ValueError, OSError, ImportError) as e:
        print(f"mano-hands: error: {one_line(e)}", file=sys.stderr)
        return 1


def one_line(message) -> str:
    """``str(message)`` as one printable line of at most 1000 characters (messages may quote
    a file's contents)."""
    s = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(message))
    return s if len(s) <= 1000 else s[:1000] + "..."


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"mano-hands: warning: {one_line(message)}", file=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
