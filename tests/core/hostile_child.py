"""A fork server for the hostile tier: each file is read in a fresh forked process under a
1 GiB address-space limit, so that a crash, hang or memory blow-up is seen and isolated.

The server imports mano_core once and reads JSON requests, one per line, on stdin:
``{"loader": "load" | "params" | "safe_load" | "torch", "path": ...}`` reads one file;
``{"mutate": seed, "count": n, "dir": ...}`` reads n mutants of the seed files (``mutate.py``).
For each it forks a child, waits at most ``TIMEOUT`` seconds and prints one JSON line:
the child's report, or ``{"error": "died", "status": ...}`` when it crashed or timed out.
:class:`Server` is the tests' side of it.
"""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

LIMIT = 1 << 30
TIMEOUT = 60.0


class Server:
    """Start the fork server; :meth:`ask` sends one request and returns its report."""

    def __init__(self):
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        self.proc = subprocess.Popen([sys.executable, __file__], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env)

    def ask(self, **request) -> dict:
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, "the fork server died"
        return json.loads(line)

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def _peak_mb() -> float:
    """VmHWM: the peak resident memory of this process (from its fork on)."""
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmHWM")) / 1024


def _read(loader: str, path: str) -> dict:
    import mano_core as mc
    from mano_core.formats.dataset_files import read_pickle
    from mano_core.formats.safe_pickle import safe_load
    from mano_core.formats.torch_pickle import TORCH_GLOBALS

    read = {"load": mc.load, "params": mc.read_params_file,
            "safe_load": lambda p: safe_load(Path(p).read_bytes()),
            "torch": lambda p: read_pickle(p, extra=TORCH_GLOBALS)}[loader]
    t0 = time.perf_counter()
    try:
        read(path)
        error, message = None, ""
    except Exception as e:  # the test checks which
        error, message = type(e).__name__, str(e)
    return {"error": error, "message": message[:500], "seconds": time.perf_counter() - t0}


def _mutate(seed: int, count: int, folder: str) -> dict:
    import mano_core as mc
    import mutate
    from mano_core.formats.dataset_files import read_pickle
    from mano_core.formats.torch_pickle import TORCH_GLOBALS

    readers = {"pkl": mc.load, "npz": mc.load, "params": mc.read_params_file,
               "torch": lambda p: read_pickle(p, extra=TORCH_GLOBALS)}

    failures, slowest, loaded, reasons = [], 0.0, 0, set()
    for i, (kind, data) in enumerate(mutate.mutants(seed, count)):
        path = Path(folder) / f"mutant.{'npz' if kind in ('npz', 'params') else 'pkl'}"
        path.write_bytes(data)
        t0 = time.perf_counter()
        try:
            readers[kind](path)
            loaded += 1
        except mc.ModelFormatError as e:
            reasons.add(re.sub(r"[0-9]+", "N", str(e).replace(str(path), ""))[:40])
        except Exception as e:  # a bad file must give ModelFormatError, nothing else
            if len(failures) < 20:
                failures.append(f"mutant {i} ({kind}): {type(e).__name__}: {str(e)[:200]}")
        slowest = max(slowest, time.perf_counter() - t0)
    return {"failures": failures, "slowest": slowest, "loaded": loaded, "count": count,
            "reasons": len(reasons)}


def _in_child(request: dict) -> dict:
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))
    warnings.simplefilter("ignore")
    if "mutate" in request:
        out = _mutate(request["mutate"], request["count"], request["dir"])
    else:
        out = _read(request["loader"], request["path"])
    out["peak_mb"] = _peak_mb()
    return out


def serve() -> None:
    sys.path.insert(0, str(Path(__file__).parent))
    import mano_core  # noqa: F401  (imported once, before forking)
    import mutate  # noqa: F401

    for line in sys.stdin:
        request = json.loads(line)
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:
            os.close(r)
            try:
                out = _in_child(request)
            except BaseException as e:  # report anything, even MemoryError, as data
                out = {"error": f"child failed: {type(e).__name__}: {str(e)[:300]}"}
            os.write(w, json.dumps(out).encode())
            os._exit(0)
        os.close(w)
        status = _wait(pid)
        with os.fdopen(r, "rb") as f:
            data = f.read()
        out = json.loads(data) if data else {"error": "died", "status": status}
        print(json.dumps(out), flush=True)


def _wait(pid: int) -> str:
    deadline = time.monotonic() + TIMEOUT
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return (f"signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status)
                    else f"exit {os.WEXITSTATUS(status)}")
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return f"killed after {TIMEOUT:g} s"
        time.sleep(0.002)


if __name__ == "__main__":
    serve()
