"""Compare a left model with the mirror of a right one, field by field."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mirror import mirror
from .model import HandModel

_FIELDS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "parents", "faces",
           "hands_components", "hands_mean")


@dataclass(frozen=True)
class FieldReport:
    """How one field of the left model differs from ``mirror(right)``.

    max_abs : largest absolute difference (nan when shapes differ); scale : largest absolute
    value of the mirrored field; ok : within tolerance; note : what the difference looks like.
    """

    field: str
    ok: bool
    max_abs: float
    scale: float
    note: str = ""


@dataclass(frozen=True)
class AuditReport:
    """Field reports of :func:`audit`; ``ok`` when every field matches."""

    fields: tuple[FieldReport, ...]
    expected: HandModel  # mirror(right)
    left: HandModel

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.fields)

    def bad_fields(self) -> list[str]:
        return [f.field for f in self.fields if not f.ok]

    def fixed(self) -> HandModel:
        """The left model with every field that differs replaced by the mirror's."""
        return self.left.replace(**{f: getattr(self.expected, f) for f in self.bad_fields()})

    def text(self) -> str:
        lines = [f"{'field':18s} {'status':8s} {'max |diff|':>12s} {'scale':>10s}  note"]
        for f in self.fields:
            lines.append(f"{f.field:18s} {'ok' if f.ok else 'DIFFERS':8s} {f.max_abs:12.3e} "
                         f"{f.scale:10.3e}  {f.note}")
        lines.append("result: " + ("left == mirror(right)" if self.ok else
                                   "differs in " + ", ".join(self.bad_fields())))
        return "\n".join(lines)


def audit(left: HandModel, right: HandModel, rtol: float = 1e-6) -> AuditReport:
    """Report how ``left`` differs from ``mirror(right)`` (the seed's construction).

    A field matches when its largest difference is at most ``rtol`` times its largest value.
    Faces match when they are the same oriented triangles, in any order and rotation.
    Recognizes the known defect of the official MANO_LEFT.pkl: shape blend shapes whose
    x-components were not mirrored.
    """
    if left.side != "left" or right.side != "right":
        raise ValueError(f"audit(left, right) needs a left and a right model, got "
                         f"{left.side} and {right.side}")
    expected = mirror(right)
    reports = []
    for name in _FIELDS:
        a = np.asarray(getattr(left, name))
        e = np.asarray(getattr(expected, name))
        if name == "faces":
            reports.append(_faces_report(a, e, np.asarray(right.faces)))
            continue
        if a.shape != e.shape:
            reports.append(FieldReport(name, False, float("nan"), float(np.abs(e).max()),
                                       f"shape {a.shape} != {e.shape}"))
            continue
        diff = float(np.abs(a - e).max()) if a.size else 0.0
        scale = float(np.abs(e).max()) if e.size else 0.0
        ok = diff <= rtol * max(scale, 1e-12)
        note = "" if ok else _diagnose(name, a, e, rtol * max(scale, 1e-12))
        reports.append(FieldReport(name, ok, diff, scale, note))
    return AuditReport(tuple(reports), expected, left)


def _diagnose(name: str, a: np.ndarray, e: np.ndarray, tol: float) -> str:
    if name in ("v_template", "shapedirs", "posedirs") and a.ndim >= 2 and a.shape[1] == 3:
        per_axis = [float(np.abs(a[:, c] - e[:, c]).max()) for c in range(3)]
        bad = [c for c in range(3) if per_axis[c] > tol]
        if bad == [0] and float(np.abs(a[:, 0] + e[:, 0]).max()) <= tol:
            if name == "shapedirs":
                return ("x-components not mirrored (equal to the right hand's): the known "
                        "MANO_LEFT.pkl shape blend shape defect")
            return "x-components not mirrored"
        return "differs along " + "".join("xyz"[c] for c in bad)
    return "values differ"


def _canonical(faces: np.ndarray) -> np.ndarray:
    """Rotate each triangle to start at its smallest index (orientation kept), sort rows."""
    f = np.asarray(faces, dtype=np.int64)
    r = np.argmin(f, axis=1)
    idx = (r[:, None] + np.arange(3)[None]) % 3
    rot = np.take_along_axis(f, idx, axis=1)
    return rot[np.lexsort(rot.T[::-1])]


def _faces_report(a: np.ndarray, e: np.ndarray, right_faces: np.ndarray) -> FieldReport:
    if a.shape != e.shape:
        return FieldReport("faces", False, float("nan"), 0.0, f"shape {a.shape} != {e.shape}")
    if np.array_equal(a, e):
        return FieldReport("faces", True, 0.0, 0.0)
    if np.array_equal(_canonical(a), _canonical(e)):
        return FieldReport("faces", True, 0.0, 0.0, "same oriented triangles, other order")
    if np.array_equal(_canonical(a), _canonical(right_faces)):
        return FieldReport("faces", False, 0.0, 0.0, "winding not reversed (inward normals)")
    return FieldReport("faces", False, 0.0, 0.0, "different triangles")
