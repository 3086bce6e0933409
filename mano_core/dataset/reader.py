"""``mc.read_dataset(DIR)``: the samples of a dataset folder, in index order."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from . import shards

__all__ = ["read_dataset", "DatasetReader"]

_PARAMS = ("betas", "hand_pose", "global_orient", "transl")


class DatasetReader:
    """The samples of a dataset folder (see :func:`read_dataset`); ``len()`` is their count."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.manifest = shards.read_manifest(self.path)
        st = self.manifest["settings"]
        self.sides = tuple(st["sides"])
        self.rendered = bool(st["render"])
        self._ranges = shards.shard_ranges(int(st["n"]), int(st["shard_size"]))
        missing = [k for k, _, _ in self._ranges
                   if not (self.path / shards.shard_name(k)).is_file()]
        if missing:
            raise ValueError(f"{self.path}: incomplete dataset, {len(missing)} of "
                             f"{len(self._ranges)} shards missing (first: "
                             f"{shards.shard_name(missing[0])}); finish it with --resume")

    def __len__(self) -> int:
        return int(self.manifest["settings"]["n"])

    def __iter__(self) -> Iterator[dict]:
        for k, start, stop in self._ranges:
            path = self.path / shards.shard_name(k)
            table = shards.pq.read_table(path)
            index = table.column("index").to_numpy()
            if not np.array_equal(index, np.arange(start, stop)):
                raise ValueError(f"{path}: holds samples {index[:1]}..., expected {start}..{stop - 1}")
            yield from sample_dicts(table, self.sides, self.rendered)


def sample_dicts(table, sides: tuple[str, ...], rendered: bool) -> Iterator[dict]:
    """The samples of a shard table as :func:`read_dataset` gives them."""
    K = shards.column_array(table, "K")
    ext = shards.column_array(table, "extrinsics")
    hands = {s: shards.hand_labels_from_table(table, s) for s in sides}
    images = {name: table.column(name).to_pylist() for name in ("image", "depth", "mask")
              if rendered}
    index = table.column("index").to_numpy()
    for r in range(len(table)):
        sample = {
            "index": int(index[r]),
            "params": {s: {p: getattr(h, p)[r] for p in _PARAMS} for s, h in hands.items()},
            "K": K[r], "extrinsics": ext[r],
            "keypoints_3d": {s: h.keypoints_3d[r] for s, h in hands.items()},
            "keypoints_2d": {s: h.keypoints_2d[r] for s, h in hands.items()},
            "visible": {s: h.in_frame[r] for s, h in hands.items()},
            "boxes": {s: h.box[r] for s, h in hands.items()},
        }
        if all(h.vertices is not None for h in hands.values()):
            sample["vertices"] = {s: h.vertices[r] for s, h in hands.items()}
        if rendered:
            sample["image"] = shards.decode_png(images["image"][r])
            sample["depth"] = shards.decode_depth(images["depth"][r])
            sample["mask"] = shards.decode_png(images["mask"][r])
        yield sample


def read_dataset(path: str | os.PathLike) -> DatasetReader:
    """The samples of dataset folder ``path`` (made by ``mano-hands dataset``), in index order.

    Each sample is a dict:

    - ``index`` int;
    - ``params`` ``{side: {"betas" (S,), "hand_pose" (45,), "global_orient" (3,),
      "transl" (3,)}}``: canonical MANO parameters in the world frame, metres,
      ``hand_pose`` flat-mean axis-angle (``model.forward(**params[side])`` poses the hand);
    - ``K`` (3, 3) intrinsics, pixels; ``extrinsics`` (4, 4) world -> camera, OpenCV axes
      (x right, y down, z forward);
    - ``keypoints_3d`` ``{side: (21, 3)}`` camera frame, metres: MANO's 16 joints, then the
      tips thumb, index, middle, ring, pinky; ``keypoints_2d`` ``{side: (21, 2)}`` pixels, the
      origin at the top-left pixel's corner; ``visible`` ``{side: (21,) bool}`` (rendered: on
      the hand's own mask pixel and not occluded in the depth; not rendered: inside the image);
      ``boxes`` ``{side: (4,)}`` x0, y0, x1, y1 pixels of the projected mesh;
    - ``vertices`` ``{side: (V, 3) float32}`` camera frame, when the dataset stored them;
    - when rendered: ``image`` (H, W, 3) uint8, ``depth`` (H, W) float metres with 0 for the
      background, ``mask`` (H, W) uint8, 0 background, 1 right hand, 2 left hand.

    Raises FileNotFoundError without a manifest, ValueError for a folder that is not a
    finished dataset of this format.
    """
    return DatasetReader(path)
