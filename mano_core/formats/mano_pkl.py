"""MANO's own pickle layout: read official files safely, write plain-numpy equivalents."""

from __future__ import annotations

import io
import pickle

import numpy as np

from ..errors import ModelFormatError
from ..model import HandModel
from .safe_pickle import safe_load

_ROOT = 4294967295  # the root's parent in MANO's kintree_table (uint32 -1)
_REQUIRED = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f")
_FIELDS = {"v_template": "v_template", "shapedirs": "shapedirs", "posedirs": "posedirs",
           "J_regressor": "J_regressor", "weights": "weights", "f": "faces"}


def read(data: bytes, source: str) -> tuple[dict, dict]:
    """Decode a MANO pickle into HandModel keyword arguments and metadata.

    Returns ``(fields, meta)``; ``fields`` lacks ``side`` unless the file stores one. Every
    field is a numeric numpy array or a string (the model's own checks follow).
    """
    obj = safe_load(data)
    if not isinstance(obj, dict):
        raise ModelFormatError(f"{source}: not a MANO model (top level is {type(obj).__name__})")
    missing = [k for k in _REQUIRED if k not in obj]
    if missing:
        raise ModelFormatError(f"{source}: not a MANO model, missing {', '.join(missing)}")
    kt = _array(obj, "kintree_table")
    if kt.ndim != 2 or kt.shape[0] != 2 or kt.dtype.kind not in "iu":
        raise ModelFormatError(f"kintree_table: expected integers of shape (2, 16), got "
                               f"{kt.dtype} {kt.shape}")
    ids = kt[1].astype(np.int64)
    if not np.array_equal(ids, np.arange(kt.shape[1])):
        raise ModelFormatError("kintree_table: joint ids must be 0..15 in order")
    parents = kt[0].astype(np.int64)
    parents[(kt[0] == _ROOT) | (parents < 0)] = -1
    fields = {field: _array(obj, key) for key, field in _FIELDS.items()}
    fields["parents"] = parents
    meta = {}
    if "hands_components" in obj and "hands_mean" in obj:
        fields["hands_components"] = _array(obj, "hands_components")
        fields["hands_mean"] = _array(obj, "hands_mean")
    else:
        meta["no_pca"] = True
    for key in ("side", "name"):
        if key in obj:
            if not isinstance(obj[key], str) or len(obj[key]) > 1000:
                raise ModelFormatError(f"{key}: expected a string of at most 1000 characters, "
                                       f"got {type(obj[key]).__name__}")
            fields[key] = obj[key]
    if "tip_vertex_ids" in obj:
        fields["tip_vertex_ids"] = _array(obj, "tip_vertex_ids")
    return fields, meta


def _array(obj: dict, key: str) -> np.ndarray:
    """``obj[key]``, which must be an array (official files hold arrays, chumpy or sparse)."""
    a = obj[key]
    if not isinstance(a, np.ndarray):
        raise ModelFormatError(f"{key}: expected an array, got {type(a).__name__}")
    return a


class _CompatPickler(pickle._Pickler):
    """Pure-Python pickler that names numpy's modules as every numpy version can import them.

    numpy 2 reduces arrays to ``numpy._core.multiarray._reconstruct``, which numpy < 1.26 cannot
    import; ``numpy.core.multiarray`` is understood by all versions.
    """

    def save_global(self, obj, name=None):
        mod = getattr(obj, "__module__", "") or ""
        if mod.startswith("numpy._core"):
            qual = name or obj.__qualname__
            self.write(pickle.GLOBAL + b"numpy.core" + mod[len("numpy._core"):].encode()
                       + b"\n" + qual.encode() + b"\n")
            self.memoize(obj)
            return
        super().save_global(obj, name)


def write(model: HandModel) -> bytes:
    """Serialize ``model`` in MANO's layout (plain numpy arrays, protocol 2).

    Keys as in the official files (``v_template``, ``f``, ``shapedirs``, ``posedirs``,
    ``J_regressor`` (dense), ``weights``, ``kintree_table``, ``J``, ``hands_components``,
    ``hands_mean``, ``bs_style``, ``bs_type``), plus ``side``, ``name`` and ``tip_vertex_ids``,
    which loaders of the official files ignore.
    """
    kt = np.empty((2, len(model.parents)), dtype=np.uint32)
    kt[0] = np.where(model.parents < 0, _ROOT, model.parents)
    kt[1] = np.arange(len(model.parents))
    d = {
        "v_template": np.asarray(model.v_template, np.float64),
        "f": np.asarray(model.faces, np.uint32),
        "shapedirs": np.asarray(model.shapedirs, np.float64),
        "posedirs": np.asarray(model.posedirs, np.float64),
        "J_regressor": np.asarray(model.J_regressor, np.float64),
        "weights": np.asarray(model.weights, np.float64),
        "kintree_table": kt,
        "J": model.rest_joints().astype(np.float64),
        "hands_components": np.asarray(model.hands_components, np.float64),
        "hands_mean": np.asarray(model.hands_mean, np.float64),
        "bs_style": "lbs",
        "bs_type": "lrotmin",
        "side": model.side,
        "name": model.name,
    }
    if model.tip_vertex_ids is not None:
        d["tip_vertex_ids"] = np.asarray(model.tip_vertex_ids, np.int64)
    buf = io.BytesIO()
    _CompatPickler(buf, protocol=2).dump(d)
    return buf.getvalue()
