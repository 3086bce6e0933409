"""Storage of a dataset: Parquet shards and ``manifest.json`` (needs pyarrow and Pillow).

``DIR/shard-000000.parquet`` holds samples ``0 .. shard_size - 1``, and so on: one row per
sample, one column per label (fixed-size lists of float64, so pandas, polars, DuckDB and
Hugging Face ``datasets`` read them as they are), images as PNG bytes in binary columns (the
way ``datasets`` stores images). A shard is written to a hidden temporary name beside it and
renamed when whole, so a shard under its final name is always complete.

Columns: ``index`` int64; ``K`` (3, 3); ``extrinsics`` (4, 4); per hand ``<side>_betas`` (S,),
``<side>_hand_pose`` (45,), ``<side>_global_orient`` (3,), ``<side>_transl`` (3,),
``<side>_keypoints_3d`` (21, 3), ``<side>_keypoints_2d`` (21, 2), ``<side>_visible`` (21,) bool,
``<side>_box`` (4,), optionally ``<side>_vertices`` (V, 3) float32; when rendered ``image``
(8-bit RGB PNG), ``depth`` (16-bit grey PNG, metres = value * DEPTH_SCALE, 0 = background) and
``mask`` (8-bit grey PNG: 0 background, 1 right hand, 2 left hand).
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np

from ._extra import require

pa = require("pyarrow")
pq = require("pyarrow.parquet")
Image = require("PIL.Image")

from ..fileio import atomic_target, atomic_write  # noqa: E402
from .labels import HandLabels, Labels  # noqa: E402

__all__ = ["DEPTH_SCALE", "MANIFEST", "FORMAT", "VERSION", "shard_name", "shard_ranges",
           "labels_table", "write_shard", "read_manifest", "write_manifest", "encode_png",
           "decode_png", "encode_depth", "decode_depth", "HAND_COLUMNS", "stale_temporaries"]

MANIFEST = "manifest.json"
FORMAT = "mano-hands-dataset"
VERSION = 1
#: Metres per unit of the 16-bit depth PNG (0.1 mm; the largest depth is 6.5535 m).
DEPTH_SCALE = 1e-4
HAND_COLUMNS = ("betas", "hand_pose", "global_orient", "transl", "keypoints_3d",
                "keypoints_2d", "visible", "box", "vertices")
_SHARD = re.compile(r"^shard-(\d{6})\.parquet$")


def shard_name(k: int) -> str:
    """``'shard-000042.parquet'``."""
    return f"shard-{k:06d}.parquet"


def shard_ranges(n: int, shard_size: int) -> list[tuple[int, int, int]]:
    """``[(shard, first index, stop index), ...]`` covering samples ``0 .. n - 1``."""
    return [(k, a, min(a + shard_size, n)) for k, a in enumerate(range(0, n, shard_size))]


def stale_temporaries(out: Path) -> list[Path]:
    """Temporary files of shards a killed run left behind (hidden ``.shard-*`` files)."""
    return sorted(p for p in Path(out).glob(".shard-*.parquet") if p.is_file())


def _fixed(a: np.ndarray, dims: tuple[int, ...]):
    """A fixed-size list array of rows of ``a`` (B, *dims), nested per dimension."""
    arr = pa.array(np.ascontiguousarray(a).reshape(-1))
    for d in reversed(dims):
        arr = pa.FixedSizeListArray.from_arrays(arr, d)
    return arr


def labels_table(lab: Labels, visible: dict, images: dict | None = None):
    """The shard table of a batch. visible : {side: (B, 21) bool}; images : None, or
    {'image', 'depth', 'mask'}: lists of PNG bytes, one per sample."""
    cols = {"index": pa.array(lab.index.astype(np.int64)),
            "K": _fixed(lab.K, (3, 3)), "extrinsics": _fixed(lab.extrinsics, (4, 4))}
    for side, h in lab.hands.items():
        arrays = {"betas": h.betas, "hand_pose": h.hand_pose, "global_orient": h.global_orient,
                  "transl": h.transl, "keypoints_3d": h.keypoints_3d,
                  "keypoints_2d": h.keypoints_2d, "visible": visible[side], "box": h.box}
        if h.vertices is not None:
            arrays["vertices"] = h.vertices
        for name, a in arrays.items():
            cols[f"{side}_{name}"] = _fixed(a, a.shape[1:])
    if images is not None:
        for name in ("image", "depth", "mask"):
            cols[name] = pa.array(images[name], type=pa.binary())
    return pa.table(cols)


def write_shard(path: Path, table) -> None:
    """Write a shard atomically (temporary file beside it, renamed when complete)."""
    with atomic_target(path) as tmp:
        # no dictionary pages: they cost 3x the time of the rest of the write for float labels
        pq.write_table(table, tmp, compression="zstd", compression_level=1, use_dictionary=False,
                       write_statistics=["index"], row_group_size=max(1, min(table.num_rows, 4096)))


def hand_labels_from_table(table, side: str) -> HandLabels:
    """Arrays of one side's columns (the inverse of :func:`labels_table`, without images)."""
    names = [c for c in HAND_COLUMNS if f"{side}_{c}" in table.column_names]
    got = {c: column_array(table, f"{side}_{c}") for c in names}
    # the stored visibility takes the place of in_frame (it is in_frame when not rendered)
    return HandLabels(got["betas"], got["hand_pose"], got["global_orient"], got["transl"],
                      got["keypoints_3d"], got["keypoints_2d"], got["visible"], got["box"],
                      got.get("vertices"))


def column_array(table, name: str) -> np.ndarray:
    """A fixed-size list column as an array (B, *dims)."""
    col = table.column(name).combine_chunks()
    dims = []
    while pa.types.is_fixed_size_list(col.type):
        dims.append(col.type.list_size)
        col = col.flatten()
    return col.to_numpy(zero_copy_only=False).reshape(len(table), *dims)


# ---------------------------------------------------------------------- images
def encode_png(a: np.ndarray) -> bytes:
    """PNG bytes of (H, W, 3) uint8, (H, W) uint8 or (H, W) uint16."""
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def decode_png(data: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(data)) as im:
        return np.asarray(im)


def encode_depth(depth: np.ndarray) -> bytes:
    """16-bit PNG of depth (H, W) metres; background (inf, NaN or <= 0) becomes 0."""
    d = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0)
    units = np.rint(d / DEPTH_SCALE)
    if units.max(initial=0) > 65535:
        raise ValueError(f"depth: {units.max() * DEPTH_SCALE:.3f} m is beyond the 16-bit PNG's "
                         f"{65535 * DEPTH_SCALE:.4f} m")
    return encode_png(units.astype(np.uint16))


def decode_depth(data: bytes) -> np.ndarray:
    """(H, W) float metres, 0 for background."""
    return decode_png(data).astype(np.float64) * DEPTH_SCALE


# ---------------------------------------------------------------------- manifest
def write_manifest(out: Path, manifest: dict) -> None:
    atomic_write(Path(out) / MANIFEST, (json.dumps(manifest, indent=2) + "\n").encode())


def read_manifest(out: Path) -> dict:
    """The manifest of dataset folder ``out``; ValueError if it is not one of ours."""
    p = Path(out) / MANIFEST
    try:
        m = json.loads(p.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{out}: no {MANIFEST}; not a dataset folder") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{p}: not a readable manifest ({e})") from None
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        raise ValueError(f"{p}: not a {FORMAT} manifest")
    if m.get("version") != VERSION:
        raise ValueError(f"{p}: format version {m.get('version')!r}, this reader reads {VERSION}")
    return m


def finished_shards(out: Path) -> set[int]:
    """Shard numbers present under their final names in ``out``."""
    return {int(mt.group(1)) for p in Path(out).iterdir() if (mt := _SHARD.match(p.name))}
