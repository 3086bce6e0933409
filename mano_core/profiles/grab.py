"""GRAB (``grab/sN/<object>_<action>_<k>.npz``), as ``grab/save_grab_vertices.py`` of
otaheri/GRAB poses it.

Members are pickled dicts (read with the allow-list unpickler): ``rhand``/``lhand`` =
``{params: {global_orient (T, 3), hand_pose (T, n_comps) PCA, transl (T, 3), fullpose},
vtemp: path of the subject's hand mesh}``, and ``n_comps`` (24), for ``smplx.create('mano',
v_template=vtemp, num_pca_comps=n_comps, flat_hand_mean=True)``: the pose is
``coeffs @ hands_components[:n]`` with no mean, betas are zero and the subject's template
replaces the model's (``v_template`` in the result). Templates are found from ``vtemp``
(relative to the folder above ``grab/``) or given as ``templates={'right': ...}`` (``.ply``,
``.npy`` or a (V, 3) array). Mocap world frame, metres, 120 fps.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from ..errors import ConventionWarning, ModelFormatError
from ..formats.dataset_files import read_npy, read_npz_members
from ..model import pose_from_pca
from ._common import as_array, zero_betas

SUMMARY = "GRAB sN/*.npz (pickled dicts): rhand/lhand global_orient, 24 PCA hand_pose, transl; vtemp"
USES = ("templates",)
OPTIONS: dict = {}
_MEMBERS = {"right": "rhand", "left": "lhand"}


def read(path, ctx):
    data = read_npz_members(path, ["rhand", "lhand", "n_comps"], what="GRAB sequence")
    if "n_comps" not in data or not ({"rhand", "lhand"} & set(data)):
        raise ModelFormatError(f"{path}: not a GRAB sequence (needs rhand/lhand and n_comps)")
    n = int(as_array(data["n_comps"], "n_comps", path, ()))
    hands = {}
    for side, key in _MEMBERS.items():
        h = data.get(key)
        if h is None:
            continue
        src = f"{path} {key}"
        try:
            prm = h["params"]
            orient, coeffs, transl = prm["global_orient"], prm["hand_pose"], prm["transl"]
        except (TypeError, KeyError):
            raise ModelFormatError(f"{src}: expected params with global_orient, hand_pose, "
                                   "transl") from None
        coeffs = as_array(coeffs, "hand_pose", src, (None, n))
        model = ctx.model(side)
        if n == 45:  # smplx turns use_pca off for 45 components: axis-angle
            pose = coeffs
            ctx.note(f"{side} hand: n_comps = 45, read as axis-angle (smplx ignores PCA then)")
        else:
            pose = pose_from_pca(coeffs, model.hands_components, None)
        template = _template(side, h.get("vtemp"), path, ctx, model)
        hands[side] = ctx.hand(side, src, betas=zero_betas(model.num_betas), hand_pose=pose,
                               global_orient=as_array(orient, "global_orient", src),
                               transl=as_array(transl, "transl", src), v_template=template)
        ctx.note(f"{side} hand: {len(coeffs)} frames; {n} PCA coefficients, no mean "
                 f"(flat_hand_mean=True); template {'given' if template is not None else 'none'}")
    return hands


def _template(side, vtemp, path: Path, ctx, model):
    given = ctx.templates.get(side)
    if given is None and isinstance(vtemp, str):
        found = path.resolve().parent.parent.parent / vtemp  # grab/sN/x.npz; vtemp from grab/..
        given = found if found.is_file() else None
    if given is None:
        warnings.warn(f"{path}: no {side} template (GRAB's vtemp {vtemp!r} not found; give "
                      "templates=); using the model's own, so the hand will not be the subject's",
                      ConventionWarning, stacklevel=3)
        return None
    v = read_template(given)
    if v.shape != model.v_template.shape:
        raise ModelFormatError(f"{given}: template has {len(v)} vertices, the model "
                               f"{model.num_verts}")
    return v


def read_template(template) -> np.ndarray:
    """A rest mesh (V, 3): an array, a ``.npy`` file or a ``.ply`` file (the 'profiles' extra)."""
    if not isinstance(template, (str, os.PathLike)):
        return as_array(template, "template", "templates", (None, 3))
    p = Path(template)
    if p.suffix.lower() == ".npy":
        return as_array(read_npy(p, what="template"), "template", p, (None, 3))
    if p.suffix.lower() != ".ply":
        raise ValueError(f"{p}: templates are .ply or .npy files")
    try:
        from plyfile import PlyData
    except ImportError:
        raise ImportError("reading .ply templates needs the 'profiles' extra: "
                          "pip install 'mano-hands[profiles]'") from None
    if not p.is_file():
        raise FileNotFoundError(f"template not found: {p}")
    try:
        v = PlyData.read(str(p))["vertex"]
        return np.stack([np.asarray(v[c], dtype=np.float64) for c in "xyz"], axis=1)
    except Exception as e:  # plyfile raises many kinds on a bad file
        raise ModelFormatError(f"{p}: not a readable PLY mesh ({type(e).__name__}: {e})") from None
