"""The project's own ``.npz`` format: one array per HandModel field, plus JSON metadata."""

from __future__ import annotations

import io
import json

import numpy as np

from ..errors import ModelFormatError
from ..model import HandModel
from .arrays import read_npz

FORMAT = "mano_hands.model"
VERSION = 1
_ARRAYS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "parents", "faces",
           "hands_components", "hands_mean")


def read(data: bytes, source: str) -> tuple[dict, dict]:
    """Decode an ``.npz`` model into HandModel keyword arguments and its metadata dict."""
    arrays = read_npz(data, _ARRAYS + ("tip_vertex_ids", "meta"), source=source, text=("meta",))
    missing = [k for k in _ARRAYS if k not in arrays]
    if missing:
        raise ModelFormatError(f"{source}: not a MANO Hands model, missing {', '.join(missing)}")
    meta = {}
    if "meta" in arrays:
        try:
            meta = json.loads(str(arrays["meta"][()]))
        except (ValueError, TypeError) as e:
            raise ModelFormatError(f"{source}: metadata is not valid JSON ({e})") from None
        if not isinstance(meta, dict):
            raise ModelFormatError(f"{source}: metadata must be a JSON object")
    fields = {k: arrays[k] for k in _ARRAYS}
    if "tip_vertex_ids" in arrays:
        fields["tip_vertex_ids"] = arrays["tip_vertex_ids"]
    if "side" in meta:
        fields["side"] = meta["side"]
    if "name" in meta:
        fields["name"] = meta["name"]
    return fields, meta


def write(model: HandModel, extra_meta: dict | None = None) -> bytes:
    """Serialize ``model`` as compressed ``.npz`` bytes (no pickled objects inside)."""
    meta = {"format": FORMAT, "version": VERSION, "side": model.side, "name": model.name}
    meta.update(extra_meta or {})
    arrays = {k: getattr(model, k) for k in _ARRAYS}
    if model.tip_vertex_ids is not None:
        arrays["tip_vertex_ids"] = model.tip_vertex_ids
    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    return buf.getvalue()
