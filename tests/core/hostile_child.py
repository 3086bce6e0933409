"""Child process of the hostile tier: read one file under a memory limit and report as JSON.

Usage: python hostile_child.py LOADER PATH  (LOADER: load | params | safe_load)
Prints {"error": exception type or null, "message": ..., "peak_mb": ..., "seconds": ...}.
"""

import json
import resource
import sys
import time

LIMIT = 1 << 30  # address space: 1 GiB
resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))

import mano_core as mc  # noqa: E402
from mano_core.formats.safe_pickle import safe_load  # noqa: E402

loader, path = sys.argv[1], sys.argv[2]
read = {"load": mc.load, "params": mc.read_params_file,
        "safe_load": lambda p: safe_load(open(p, "rb").read())}[loader]
t0 = time.perf_counter()
try:
    read(path)
    error, message = None, ""
except Exception as e:  # the parent checks which
    error, message = type(e).__name__, str(e)
seconds = time.perf_counter() - t0
with open("/proc/self/status") as f:  # VmHWM: peak resident memory of this process image
    peak = next(int(line.split()[1]) for line in f if line.startswith("VmHWM")) / 1024
print(json.dumps({"error": error, "message": message[:500], "peak_mb": round(peak, 1),
                  "seconds": round(seconds, 3)}))
