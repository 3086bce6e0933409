"""Ending a process that imported ``bpy`` (no bpy needed here).

The bpy wheels 4.2 LTS and 4.5 LTS crash (segfault, status 139) or hang at interpreter exit
after a glTF export or while classes are registered, even when everything succeeded. Scripts
and the test session therefore flush their output and leave with ``os._exit(status)``, which
skips that teardown; their files are complete by then (every write is atomic).
"""

from __future__ import annotations

import os
import sys


def exit_process(status: int) -> None:
    """Flush stdout and stderr, then end the process at once with ``status``."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed or broken pipe: nothing left to say
            pass
    os._exit(int(status))
