"""Seeded mutations of valid model and parameter files, for the mutation run and ``make fuzz``.

``seeds()`` are small valid files in every layout the loaders read: MANO's official layout as
Python 2 wrote it (protocol 2 with chumpy and a sparse regressor; protocol 0 text), a chumpy
``Select``, our own ``.pkl`` and ``.npz``, Python 3 pickles of plain arrays (protocols 2-5), and
parameter files of one and two hands, and a dataset's pickle of torch tensors, an int-keyed
dict and an object array. ``mutants(seed, count)`` yields ``(kind, bytes)``: each a
seed with 1-4 edits (bit flips, interesting integers, inserted, deleted, repeated or spliced
bytes, truncation, swapped pickle opcodes), mostly near the structure (pickle opcodes, zip and
.npy headers) rather than inside array data.
"""

from __future__ import annotations

import functools
import io
import pickle
import pickletools
import random
from pathlib import Path

import numpy as np

import mano_core as mc
import py2pickle
from hostile import Py2TextPickler, chumpy_select
from mano_core.formats.pickle_scan import genops
from synth import make_model

_INTS = [0, 1, 2, 0x7F, 0x80, 0xFF, 0x7FFF, 0xFFFF, 2**31 - 1, 2**31, 2**32 - 1, 2**63 - 1,
         2**64 - 1, 1 << 40]
_OPCODES = [op.code.encode("latin-1") for op in pickletools.opcodes]


@functools.lru_cache(maxsize=1)
def seeds() -> tuple[tuple[str, bytes], ...]:
    m = make_model(1, verts_per_joint=1, tips=False)
    official = py2pickle.official_layout(m)
    select = {**official, "shapedirs": chumpy_select(m.shapedirs)}
    plain = py2pickle.official_layout(m, chumpy_shapedirs=False, sparse_regressor=False)
    out = [("pkl", py2pickle.dumps(official)), ("pkl", Py2TextPickler(1).dumps(official)),
           ("pkl", py2pickle.dumps(select)), ("pkl", mc.formats.mano_pkl.write(m)),
           ("npz", mc.formats.npz.write(m))]
    out += [("pkl", pickle.dumps(plain, protocol=p)) for p in (2, 4, 5)]
    buf = io.BytesIO()
    np.savez(buf, **{k: getattr(m, k) for k in mc.formats.npz._ARRAYS})
    out.append(("npz", buf.getvalue()))
    rng = np.random.default_rng(2)
    hand = mc.HandParams(rng.normal(size=10), rng.normal(size=(3, 45)), rng.normal(size=(3, 3)),
                         rng.normal(size=(3, 3)))
    two = {f"{s}_{k}": v for s, h in (("right", hand), ("left", hand.mirrored()))
           for k, v in h.arrays().items()}
    for arrays in ({**hand.arrays(), "side": np.array("right")}, two):
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        out.append(("params", buf.getvalue()))
    import torchpickle  # a dataset's pickle of torch tensors, dict and object arrays

    tensors = {"rh__pose_coeffs": torchpickle.Tensor(rng.normal(size=(1, 16, 4)).astype("f4")),
               "tsl": torchpickle.Tensor(rng.normal(size=(2, 3)), offset=1), "frames": {3: 1},
               "meta": np.array({"betas": np.zeros(10)}, dtype=object)}
    out += [("torch", torchpickle.dumps(tensors, protocol=p)) for p in (2, 4)]
    return tuple(out)


@functools.lru_cache(maxsize=None)
def _structure(index: int) -> tuple[int, ...]:
    """Offsets worth mutating in seed ``index``: pickle opcodes, zip and .npy headers."""
    kind, data = seeds()[index]
    if kind in ("pkl", "torch"):
        return tuple(pos for _, _, pos in genops(data))
    offsets = []
    for sig in (b"PK\x03\x04", b"PK\x01\x02", b"PK\x05\x06", b"\x93NUMPY"):
        start = data.find(sig)
        while start >= 0:
            offsets.extend(range(start, min(start + 128, len(data))))
            start = data.find(sig, start + 1)
    return tuple(offsets)


def mutants(seed: int, count: int):
    """``count`` mutants, the same for the same ``seed``: ``(kind, bytes)``."""
    for i in range(count):
        rng = random.Random(seed * 1_000_003 + i)
        index = rng.randrange(len(seeds()))
        kind, data = seeds()[index]
        data = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            _edit(rng, data, _structure(index))
        yield kind, bytes(data)


def _edit(rng: random.Random, data: bytearray, structure: tuple[int, ...]) -> None:
    if not data:
        data += bytes([rng.randrange(256)])
        return
    pos = rng.choice(structure) if structure and rng.random() < 0.85 else rng.randrange(len(data))
    pos = min(pos + rng.randrange(10), len(data) - 1)
    op = rng.randrange(9)
    if op == 0:
        data[pos] ^= 1 << rng.randrange(8)
    elif op == 1:
        data[pos] = rng.choice([0, 1, 0x7F, 0x80, 0xFF, rng.randrange(256)])
    elif op == 2:
        width = rng.choice([1, 2, 4, 8])
        value = rng.choice(_INTS) % (1 << (8 * width))
        data[pos:pos + width] = value.to_bytes(width, "little")
    elif op == 3:
        data[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    elif op == 4:
        del data[pos:pos + rng.randint(1, 64)]
    elif op == 5:
        n = rng.randint(1, 256)
        data[pos:pos] = data[pos:pos + n] * rng.randint(1, 64)
    elif op == 6:
        del data[pos:]
    elif op == 7:
        data[pos:pos + 1] = rng.choice(_OPCODES)
    else:
        _, other = rng.choice(seeds())
        start = rng.randrange(len(other))
        data[pos:pos + rng.randint(0, 64)] = other[start:start + rng.randint(1, 256)]


def write_corpus(folder) -> None:
    """The seeds as files, for a fuzzer's starting corpus."""
    for i, (kind, data) in enumerate(seeds()):
        (Path(folder) / f"seed{i}.{kind}").write_bytes(data)

