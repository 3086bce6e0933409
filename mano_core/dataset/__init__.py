"""Synthetic hand datasets: sampled shapes, poses and cameras, exact labels, optional renders.

- :mod:`.sampling` and :mod:`.labels` (numpy only): what each sample holds, from ``(seed, index)``;
- :mod:`.shards` and :mod:`.reader` (the ``dataset`` extra): Parquet shards and ``manifest.json``,
  and ``mano_core.read_dataset(DIR)``;
- :mod:`.render` (Blender, imported only by render workers) and :mod:`.run` (Ray).

The command is ``mano-hands dataset`` (``mano_core.cli_dataset``).
"""

from __future__ import annotations

__all__ = ["read_dataset"]


def __getattr__(name: str):
    if name == "read_dataset":
        from .reader import read_dataset

        return read_dataset
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
