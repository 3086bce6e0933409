"""``mano-hands import-params`` and ``mano-hands fit-keypoints``: users' hand data in, canonical
parameter files out. Registered in :func:`mano_core.cli.build_parser` by :func:`add_commands`."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from .errors import ModelFormatError
from .formats.arrays import read_file_bytes
from .naming import NUM_KEYPOINTS
from .params import write_params_file
from .validate import float_array


def _usage(msg: str):
    from .cli import UsageError
    return UsageError(msg)


def _model(path: str | None, side: str):
    from .cli import _model as load_model
    from .mirror import mirror
    m = load_model(path, None)
    return m if m.side == side else mirror(m)


def _options(pairs) -> dict:
    from .profiles import parse_options
    try:
        return parse_options(pairs)
    except ValueError as e:
        raise _usage(f"--option: {e}") from None


def _templates(items, side) -> dict:
    out = {}
    for item in items or ():
        s, sep, path = item.partition("=")
        if sep and s in ("right", "left"):
            out[s] = path
        else:
            out[side or "right"] = item
    return out


def cmd_import_params(a) -> int:
    from .profiles import import_params
    options = _options(a.option)
    for name in ("side", "camera", "camera_id", "sequence"):
        if getattr(a, name) is not None:
            options[name] = getattr(a, name)
    if a.betas_file:
        options["betas"] = a.betas_file
    if a.template:
        options["templates"] = _templates(a.template, a.side)
    if a.left_model:
        options["left_model"] = a.left_model
    model = None if a.model in (None, "", "default") else a.model
    try:
        imp = import_params(a.file, a.profile, model=model, **options)
    except ImportError as e:  # an extra is missing: one clear line
        raise ValueError(str(e)) from None
    out = write_params_file(a.out, imp.hands)
    for side, h in imp.hands.items():
        extra = " with template" if h.v_template is not None else ""
        print(f"{side} hand: {h.num_frames} frames{extra}")
    for note in imp.notes:
        print(f"  {note}")
    print(f"wrote {out} ({a.profile} -> canonical: flat-mean axis-angle, metres; "
          f"{' and '.join(imp.hands)} hand{'s' if len(imp.hands) > 1 else ''})")
    return 0


def read_keypoints(path: str | Path) -> np.ndarray:
    """Keypoints from ``.npy`` ((21, 3) or (T, 21, 3)), ``.json`` (nested lists, or per frame
    a list of ``{x, y, z}`` landmarks, optionally under ``world_landmarks``/``landmarks``) or
    ``.csv`` (one frame per row, 63 numbers; a header row is skipped)."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".npy":
        from .formats.dataset_files import read_npy
        data = read_npy(p, what="keypoint file")
    elif ext == ".json":
        try:
            data = _landmarks(json.loads(read_file_bytes(p, what="keypoint file")))
        except (ValueError, UnicodeDecodeError) as e:
            raise ModelFormatError(f"{p}: not a readable keypoint JSON file ({e})") from None
    elif ext == ".csv":
        text = read_file_bytes(p, what="keypoint file").decode("utf-8", "replace").splitlines()
        rows = [r for r in (line.strip() for line in text) if r]
        if rows and not _numeric(rows[0]):
            rows = rows[1:]
        try:
            data = np.array([[float(v) for v in r.split(",")] for r in rows])
        except ValueError:
            raise ModelFormatError(f"{p}: expected rows of 63 numbers") from None
        data = data.reshape(len(data), NUM_KEYPOINTS, 3) if data.ndim == 2 and \
            data.shape[1] == 3 * NUM_KEYPOINTS else data
    else:
        raise _usage(f"{p}: keypoints are .npy, .json or .csv")
    try:
        kp = float_array("keypoints", data, finite=False)
    except ValueError as e:
        raise ModelFormatError(f"{p}: {e}") from None
    if kp.shape[-2:] != (NUM_KEYPOINTS, 3) or kp.ndim not in (2, 3):
        raise ModelFormatError(f"{p}: expected (21, 3) or (T, 21, 3) keypoints, got {kp.shape}")
    return kp


def _numeric(row: str) -> bool:
    try:
        [float(v) for v in row.split(",")]
        return True
    except ValueError:
        return False


def _landmarks(d):
    if isinstance(d, dict):
        for key in ("world_landmarks", "landmarks", "keypoints"):
            if key in d:
                return _landmarks(d[key])
        raise ValueError("expected world_landmarks, landmarks or keypoints")
    if isinstance(d, list) and d and isinstance(d[0], dict) and "x" in d[0]:
        return [[p["x"], p["y"], p["z"]] for p in d]
    if isinstance(d, list):
        return [_landmarks(x) if isinstance(x, (list, dict)) else x for x in d]
    return d


def cmd_fit_keypoints(a) -> int:
    from .keypoints import fit_keypoints
    model = _model(a.model, a.side)
    if model.tip_vertex_ids is None and model.num_verts == 778:
        from .naming import SMPLX_TIP_VERTEX_IDS
        model = model.replace(tip_vertex_ids=SMPLX_TIP_VERTEX_IDS)
        print(f"fingertips: smplx's vertices {list(SMPLX_TIP_VERTEX_IDS)} (MANO's topology)")
    kp = read_keypoints(a.keypoints)
    t0 = time.perf_counter()
    fit = fit_keypoints(model, kp, order=a.order, scale=a.scale, shape=not a.no_shape,
                        smoothness=a.smoothness)
    dt = time.perf_counter() - t0
    out = write_params_file(a.out, fit.params)
    n = fit.params.num_frames
    print(f"{model.side} hand: {n} frames fitted ({a.order} order, scale {a.scale:g}) in "
          f"{dt:.2f} s ({n / dt:.0f} frames/s)")
    print(f"  keypoint residual: mean {fit.mean_error * 1e3:.2f} mm, "
          f"max {np.nanmax(fit.residuals) * 1e3:.2f} mm")
    print(f"wrote {out}")
    return 0


def add_commands(sub) -> None:
    """Add ``import-params`` and ``fit-keypoints`` to the ``mano-hands`` subparsers."""
    from .profiles import PROFILES
    sp = sub.add_parser("import-params", help="read MANO parameters of a dataset or library "
                        "convention and write canonical parameters",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.add_argument("file", help="the dataset's file (or folder, for per-frame files)")
    sp.add_argument("--profile", required=True, choices=PROFILES)
    sp.add_argument("--model", help="right or left model for hands_mean/components and J0 "
                    "(default: the bundled hand; mirrored for the other side)")
    sp.add_argument("--left-model", help="left model to use as is (e.g. the official "
                    "MANO_LEFT.pkl a dataset was annotated with)")
    sp.add_argument("--side", choices=("right", "left"), help="for files that do not say")
    sp.add_argument("--betas-file", help="betas kept elsewhere (DexYCB mano.yml, .json, .npy, .txt)")
    sp.add_argument("--camera", help="frame change the profile offers (opencv, world, a camera "
                    "file or name; see docs/conventions.md)")
    sp.add_argument("--camera-id", help="camera in --camera's file (InterHand2.6M)")
    sp.add_argument("--sequence", help="capture / sequence in a file holding several")
    sp.add_argument("--template", action="append", metavar="[SIDE=]PATH",
                    help="subject template mesh (GRAB), .ply or .npy")
    sp.add_argument("--option", action="append", metavar="KEY=VALUE",
                    help="profile option, e.g. use_pca=false, ncomps=12, center_idx=9")
    sp.add_argument("--out", required=True, help="output .npz (canonical parameters)")
    sp.set_defaults(func=cmd_import_params)

    sp = sub.add_parser("fit-keypoints", help="fit MANO to 21 keypoints per frame")
    sp.add_argument("keypoints", help=".npy (21, 3) or (T, 21, 3), .json or .csv; metres")
    sp.add_argument("--model", help="model (default: the bundled hand)")
    sp.add_argument("--side", choices=("right", "left"), default="right",
                    help="hand to fit (the model is mirrored if needed)")
    sp.add_argument("--order", choices=("mano", "mediapipe", "openpose"), default="mano")
    sp.add_argument("--scale", type=float, default=1.0, help="metres per input unit")
    sp.add_argument("--no-shape", action="store_true", help="keep betas at zero")
    sp.add_argument("--smoothness", type=float, default=0.0, help="temporal smoothness weight")
    sp.add_argument("--out", required=True, help="output .npz (canonical parameters)")
    sp.set_defaults(func=cmd_fit_keypoints)
