"""What every profile shares: the context (models, options, notes) and small file helpers."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..checks import warn_implausible
from ..errors import ModelFormatError
from ..formats import load
from ..formats.arrays import read_file_bytes
from ..model import HandModel
from ..naming import MANOPTH_TIP_VERTEX_IDS, NUM_BETAS, check_side
from ..params import MAX_FRAMES, HandParams
from ..validate import float_array

#: Largest JSON annotation file read (InterHand2.6M's per-split MANO file is the biggest).
MAX_JSON_BYTES = 2 << 30
#: manopth's / manotorch's 21 joints: wrist, then per finger (thumb, index, middle, ring,
#: pinky) three MANO joints and the tip (index 16 + finger). Tips are vertices.
LIBRARY_JOINT_ORDER = (0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20)


class Context:
    """A profile's inputs besides the file: the models, the user's options, and the notes
    it writes about what it did.

    model : right or left :class:`HandModel`, a path, or None for the bundled hand; the other
    side is its mirror unless ``left_model`` is given. ``uses`` names the common options the
    profile reads (side, betas, camera, camera_id, sequence, templates) and ``defaults`` its own
    options; anything else given is a ``ValueError`` before any file is read.
    """

    COMMON = ("side", "betas", "camera", "camera_id", "sequence", "templates")

    def __init__(self, profile: str, uses=(), defaults=None, *, model=None, left_model=None,
                 **options):
        self.profile = profile
        defaults = dict(defaults or {})
        unknown = sorted(k for k, v in options.items() if v is not None
                         and k not in defaults and k not in uses)
        if unknown:
            raise ValueError(f"profile {profile!r} takes no option(s) {', '.join(unknown)}")
        self._given = {"right": None, "left": None}
        m = _as_model(model, None)
        if m is not None:
            self._given[m.side] = m
        if left_model is not None:
            self._given["left"] = _as_model(left_model, "left")
        self._models: dict[str, HandModel] = {}
        side, betas = options.get("side"), options.get("betas")
        self.side = None if side is None else check_side(side)
        self.betas = None if betas is None else read_betas(betas)
        self.camera = options.get("camera")
        cid, seq = options.get("camera_id"), options.get("sequence")
        self.camera_id = None if cid is None else str(cid)
        self.sequence = None if seq is None else str(seq)
        self.templates = {check_side(s): v for s, v in (options.get("templates") or {}).items()}
        self._options = {k: (options[k] if options.get(k) is not None else d)
                         for k, d in defaults.items()}
        self.notes: list[str] = []

    def model(self, side: str) -> HandModel:
        """The model for ``side``: given, or the mirror of the other given one, or bundled."""
        side = check_side(side)
        if side not in self._models:
            from ..default import default_model
            from ..mirror import mirror
            other = "left" if side == "right" else "right"
            if self._given[side] is not None:
                self._models[side] = self._given[side]
            elif self._given[other] is not None:
                self._models[side] = mirror(self._given[other])
            else:
                self._models[side] = default_model(side)
        return self._models[side]

    def option(self, name: str):
        """A profile-specific option (e.g. ``use_pca``): the user's value or the default."""
        return self._options[name]

    def note(self, text: str) -> None:
        self.notes.append(text)

    def hand(self, side: str, source, *, betas, hand_pose, global_orient, transl,
             frames=None, v_template=None) -> HandParams:
        """Canonical parameters, checked (ModelFormatError naming ``source``) and warned about."""
        side = check_side(side)
        betas = np.asarray(betas, float)
        if betas.ndim == 2 and len(betas) and np.all(betas == betas[:1]):
            betas = betas[0]  # one shape for the whole sequence
        try:
            p = HandParams(betas, hand_pose, global_orient, transl, side,
                           v_template=v_template, frames=frames)
        except ValueError as e:
            raise ModelFormatError(f"{source}: {side} hand: {e}") from None
        if p.num_frames > MAX_FRAMES:
            raise ModelFormatError(f"{source}: {p.num_frames} frames, more than the limit of "
                                   f"{MAX_FRAMES}")
        warn_implausible(p, str(source))
        return p


def _as_model(model, side: str | None) -> HandModel | None:
    if model is None or isinstance(model, HandModel):
        return model
    if str(model) in ("", "default"):
        return None
    return load(model, side=side)


# ---------------------------------------------------------------------- files
def files_in(path: Path, pattern: str, what: str) -> list[Path]:
    """``[path]`` for a file, else the files of folder ``path`` matching ``pattern``, by name."""
    if path.is_file():
        return [path]
    if not path.exists():
        raise FileNotFoundError(f"{what} not found: {path}")
    files = sorted(p for p in path.glob(pattern) if p.is_file())
    if not files:
        raise ModelFormatError(f"{path}: no {what} ({pattern}) in this folder")
    if len(files) > MAX_FRAMES:
        raise ModelFormatError(f"{path}: {len(files)} files, more than the limit of {MAX_FRAMES}")
    return files


def read_json(path: Path, what: str = "annotation file"):
    data = read_file_bytes(path, what=what, max_bytes=MAX_JSON_BYTES)
    try:
        return json.loads(data)
    except (ValueError, UnicodeDecodeError, RecursionError) as e:
        raise ModelFormatError(f"{path}: not a readable JSON file ({e})") from None


def read_yaml(path: Path, what: str = "file"):
    """A YAML file (PyYAML's safe loader: plain data only)."""
    try:
        import yaml
    except ImportError:
        raise ImportError("reading .yml files needs the 'profiles' extra: "
                          "pip install 'mano-hands[profiles]'") from None
    data = read_file_bytes(path, what=what)
    try:
        return yaml.safe_load(data)
    except yaml.YAMLError as e:
        raise ModelFormatError(f"{path}: not a readable YAML file ({e})") from None


def numbers(path: Path, what: str) -> np.ndarray:
    """Whitespace- or comma-separated numbers of a text file, as a flat float array."""
    text = read_file_bytes(path, what=what).decode("utf-8", "replace")
    try:
        return np.array([float(t) for t in text.replace(",", " ").split()])
    except ValueError:
        raise ModelFormatError(f"{path}: expected numbers only") from None


def read_betas(betas) -> np.ndarray:
    """Betas given as numbers, or a file: ``.yml``/``.yaml`` (key ``betas``, DexYCB's
    ``mano.yml``), ``.json`` (a list or ``{"betas": [...]}``), ``.npy`` or text."""
    if not isinstance(betas, (str, os.PathLike)):
        return float_array("betas", betas)
    p = Path(betas)
    ext = p.suffix.lower()
    if ext in (".yml", ".yaml", ".json"):
        d = read_yaml(p, "betas file") if ext != ".json" else read_json(p, "betas file")
        d = d.get("betas") if isinstance(d, dict) else d
        if d is None:
            raise ModelFormatError(f"{p}: no 'betas' in this file")
    elif ext == ".npy":
        from ..formats.dataset_files import read_npy
        d = read_npy(p, what="betas file")
    else:
        d = numbers(p, "betas file")
    try:
        b = float_array("betas", d)
    except ValueError as e:
        raise ModelFormatError(f"{p}: {e}") from None
    if b.ndim != 1 or b.size < 1:
        raise ModelFormatError(f"{p}: expected a list of betas, got shape {b.shape}")
    return b


def as_array(value, name: str, source, shape=None) -> np.ndarray:
    """A value from a dataset file as a float array of ``shape`` (ModelFormatError otherwise)."""
    try:
        return float_array(name, value, shape)
    except ValueError as e:
        raise ModelFormatError(f"{source}: {e}") from None


def zero_betas(num: int = NUM_BETAS) -> np.ndarray:
    return np.zeros(num)


# ---------------------------------------------------------------------- library joints
def library_joints(model: HandModel, verts: np.ndarray, joints: np.ndarray,
                   side: str) -> np.ndarray:
    """manopth's / manotorch's 21 joints (T, 21, 3) from forward's vertices and joints; tips are
    manopth's vertices for MANO's topology, else the model's ``tip_vertex_ids``."""
    if model.num_verts == 778:
        tips = list(MANOPTH_TIP_VERTEX_IDS)
        if side == "left":
            tips[2] = 445  # manopth and manotorch use 445 for the left middle tip
    elif model.tip_vertex_ids is not None:
        tips = list(model.tip_vertex_ids)
    else:
        raise ValueError("this model names no fingertip vertices (tip_vertex_ids)")
    all21 = np.concatenate([joints, verts[:, tips]], axis=1)  # MANO joints then 5 tips
    return all21[:, LIBRARY_JOINT_ORDER]


def read_arrays(path: Path, names, what: str) -> dict[str, np.ndarray]:
    """Numeric arrays of an ``.npz`` (no pickles), the first of each group of aliases found:
    ``names`` maps a name to its aliases, e.g. ``{'betas': ('betas', 'th_betas')}``."""
    from ..formats.arrays import read_npz
    wanted = [a for aliases in names.values() for a in aliases]
    arrays = read_npz(read_file_bytes(path, what=what), wanted, source=str(path))
    out = {}
    for name, aliases in names.items():
        for a in aliases:
            if a in arrays:
                out[name] = arrays[a]
                break
    return out


def batch(x: np.ndarray, width: int | None = None) -> np.ndarray:
    """(n,) -> (1, n); (T, ...) unchanged."""
    return x[None] if x.ndim == 1 else x


def centred_transl(ctx, side: str, params: HandParams, centre: int | None,
                   extra=None) -> HandParams:
    """``params`` (with zero ``transl``) moved as manopth/manotorch move their output: joint
    ``centre`` of their 21-joint order to the origin (None: not moved), then ``extra`` (T, 3)
    added."""
    t = np.zeros_like(params.transl)
    if centre is not None:
        if not 0 <= int(centre) < len(LIBRARY_JOINT_ORDER):
            raise ValueError(f"center_idx: expected 0..20 or None, got {centre}")
        model = params.model_for(ctx.model(side))
        out = model.forward(params.betas, params.hand_pose, params.global_orient)
        t = t - library_joints(model, out.vertices, out.joints, side)[:, int(centre)]
    if extra is not None:
        t = t + extra
    return params.replace(transl=t)
