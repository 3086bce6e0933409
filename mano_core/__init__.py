"""mano_core: MANO hand models in numpy — loading, forward evaluation and mirroring.

Quick use::

    import mano_core as mc
    right = mc.load("MANO_RIGHT.pkl", side="right")
    left = mc.mirror(right)
    out = right.forward(betas, hand_pose)        # out.vertices (B, V, 3), out.joints (B, 16, 3)
"""

from . import lbs, naming
from .audit import AuditReport, FieldReport, audit
from .default import DEFAULT_RIGHT_PATH, default_model
from .errors import ConventionWarning, ModelFormatError, SideWarning
from .formats import load, save, side_from_skeleton
from .mirror import M, mirror, mirror_points, mirror_pose
from .model import ForwardOutput, HandModel
from .params import HandParams, read_params, read_params_file, write_params_file
from .frames import OPENGL_TO_OPENCV, change_frame
from .keypoints import KeypointFit, fit_keypoints
from .weights import prune_weights

__version__ = "0.1.0"


__all__ = [
    "AuditReport", "ConventionWarning", "DEFAULT_RIGHT_PATH", "FieldReport", "ForwardOutput",
    "HandModel", "HandParams", "KeypointFit", "M", "ModelFormatError", "OPENGL_TO_OPENCV",
    "SideWarning", "audit", "change_frame", "default_model", "fit_keypoints", "lbs", "load",
    "mirror", "mirror_points", "mirror_pose", "naming", "prune_weights",
    "read_params", "read_params_file", "save", "side_from_skeleton", "write_params_file",
    "__version__",
]

#: Names of the optional tiers, loaded on first use so that ``import mano_core`` needs numpy
#: only: the scan tier (``mano_core.scan``, the ``scan`` extra) and the dataset reader (the
#: ``dataset`` extra). Used without its extra, each raises an ImportError naming the extra.
_SCAN_NAMES = frozenset({
    "FitResult", "Registrations", "Scan", "closest_points", "fit_registrations", "fit_scan",
    "mirror_augment", "mirror_scan", "mirror_scan_file", "read_scan", "scan_to_mesh",
    "train_model", "write_scan",
})


def __getattr__(name: str):
    import importlib

    if name in _SCAN_NAMES or name == "scan":
        scan = importlib.import_module(".scan", __name__)  # ImportError naming the extra
        return scan if name == "scan" else getattr(scan, name)
    if name == "read_dataset":
        extra = importlib.import_module(".dataset._extra", __name__)
        extra.require("pyarrow")
        extra.require("PIL")
        return importlib.import_module(".dataset.reader", __name__).read_dataset
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
