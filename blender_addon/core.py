"""Access to ``mano_core``: the copy bundled inside the extension, else the installed package.

The extension zip carries ``mano_core`` as the sub-package ``<extension>.mano_core``; running the
add-on from a source checkout falls back to the ``mano_core`` on ``sys.path``.
"""

import importlib
import importlib.util


def _load():
    bundled = f"{__package__}.mano_core"
    if importlib.util.find_spec(bundled) is not None:
        return importlib.import_module(bundled)
    return importlib.import_module("mano_core")


mc = _load()
rig = importlib.import_module(mc.__name__ + ".rig")
naming = mc.naming
validate = importlib.import_module(mc.__name__ + ".validate")
fileio = importlib.import_module(mc.__name__ + ".fileio")
