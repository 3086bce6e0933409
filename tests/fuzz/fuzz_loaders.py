"""Coverage-guided fuzzing of the loaders with atheris (``make fuzz``; not part of ``make test``).

Targets: ``pkl`` (``mano_core.load`` of a ``.pkl``: the opcode scan, the allow-list unpickler,
the resolver and MANO's layout), ``npz`` (``mano_core.load`` of an ``.npz``), ``params``
(``mano_core.read_params_file``) and ``torch`` (a dataset's pickle of torch tensors and object
arrays, ``dataset_files.read_pickle`` with the torch stand-ins). Each runs in its own process
for ``--seconds``, starting from the seed files of ``tests/core/mutate.py``, under libFuzzer's
``-rss_limit_mb`` and ``-timeout`` (per input). Any exception but ModelFormatError, a crash, an input slower than the
timeout or memory over the limit stops the run with status 1 and leaves the input in
``--out``/crashes. Usage::

    python tests/fuzz/fuzz_loaders.py [--seconds 90] [--targets pkl,npz,params,torch] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "core"))
SUFFIX = {"pkl": ".pkl", "npz": ".npz", "params": ".npz", "torch": ".pkl"}
RSS_LIMIT_MB = 1024  # libFuzzer's own process included (~150 MB)
TIMEOUT_S = 10


def run_target(target: str, corpus: Path, crashes: Path, seconds: int) -> None:
    """Inside the child process: fuzz one target with atheris (never returns)."""
    import atheris

    with atheris.instrument_imports():
        import mano_core as mc
        from mano_core.formats.dataset_files import read_pickle
        from mano_core.formats.torch_pickle import TORCH_GLOBALS
    warnings.simplefilter("ignore")
    path = Path(tempfile.mkdtemp(dir="/dev/shm" if os.path.isdir("/dev/shm") else None)) / (
        "input" + SUFFIX[target])
    read = {"pkl": mc.load, "npz": mc.load, "params": mc.read_params_file,
            "torch": lambda p: read_pickle(p, extra=TORCH_GLOBALS)}[target]

    def one_input(data: bytes) -> None:
        path.write_bytes(data)
        try:
            read(path)
        except mc.ModelFormatError:
            pass

    atheris.Setup([sys.argv[0], str(corpus), f"-max_total_time={seconds}",
                   f"-rss_limit_mb={RSS_LIMIT_MB}", f"-timeout={TIMEOUT_S}",
                   f"-artifact_prefix={crashes}/{target}-", "-print_final_stats=1"], one_input)
    atheris.Fuzz()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=int, default=90, help="per target")
    p.add_argument("--targets", default="pkl,npz,params,torch")
    p.add_argument("--out", default="fuzz-out", help="corpus and crashes")
    p.add_argument("--child", help=argparse.SUPPRESS)
    a = p.parse_args()
    out = Path(a.out)
    if a.child:
        run_target(a.child, out / f"corpus-{a.child}", out / "crashes", a.seconds)
    import mutate

    status = 0
    (out / "crashes").mkdir(parents=True, exist_ok=True)
    for target in a.targets.split(","):
        corpus = out / f"corpus-{target}"
        corpus.mkdir(exist_ok=True)
        for i, (kind, data) in enumerate(mutate.seeds()):
            if kind == target:
                (corpus / f"seed{i}").write_bytes(data)
        print(f"fuzz {target}: {a.seconds} s from {len(list(corpus.iterdir()))} inputs",
              flush=True)
        r = subprocess.run([sys.executable, __file__, "--child", target, "--seconds",
                            str(a.seconds), "--out", str(out)])
        print(f"fuzz {target}: exit {r.returncode}", flush=True)
        status = status or int(r.returncode != 0)
    crashes = sorted((out / "crashes").iterdir())
    print(f"fuzz: {len(crashes)} crash inputs in {out / 'crashes'}")
    return 1 if status or crashes else 0


if __name__ == "__main__":
    raise SystemExit(main())
