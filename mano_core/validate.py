"""Checking numeric arguments, in one place: every bad input raises one ``ValueError`` that
names the argument (wrong shape, not numeric, complex, out of range, NaN or infinite).

Used by ``HandModel.forward``, the mirroring functions, parameter files, the CLI, the headless
exporter and the Blender add-on.
"""

from __future__ import annotations

import numpy as np

__all__ = ["float_array", "batched", "batch_size"]


def float_array(name: str, x, shape: tuple | None = None, dtype=np.float64, *,
                finite: bool = True, max_abs: float | None = None) -> np.ndarray:
    """``x`` as a float array of ``dtype`` (None: keep a float dtype, else float64), checked.

    shape : expected shape, ``None`` entries matching any size (e.g. ``(None, 45)``), or None
        for any shape. A mismatch names the expected shape with ``T`` for the free sizes.
    finite : refuse NaN and infinite values. max_abs : refuse values beyond ``±max_abs``.
    Raises ``ValueError`` naming ``name`` for anything that is not real numbers of that shape:
    strings, objects, ragged lists, complex numbers, integers too large for ``dtype``.
    """
    if isinstance(x, np.ndarray) and (x.dtype == dtype or (dtype is None and x.dtype.kind == "f")):
        a = x  # already real numbers of the dtype asked for: nothing to convert (the hot path)
    else:
        a = _converted(name, x, dtype)
    if shape is not None:
        ok = a.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, a.shape))
        if not ok:
            want = "(" + ", ".join("T" if s is None else str(s) for s in shape) + \
                   ("," if len(shape) == 1 else "") + ")"
            raise ValueError(f"{name}: expected shape {want}, got {a.shape}")
    if finite and not np.isfinite(a).all():
        raise ValueError(f"{name}: contains NaN or infinite values")
    if max_abs is not None and a.size and np.abs(a).max() > max_abs:
        raise ValueError(f"{name}: values must lie in [-{max_abs:g}, {max_abs:g}], "
                         f"got {float(np.abs(a).max()):g}")
    return a


def _converted(name: str, x, dtype) -> np.ndarray:
    """``x`` as a real array of ``dtype`` (None: keep a float dtype, else float64), or ValueError."""
    try:
        a = np.asarray(x)
        if a.dtype.kind not in "biuf":
            what = "complex numbers" if a.dtype.kind == "c" else f"dtype {a.dtype}"
            raise ValueError(f"{name}: expected real numbers, got {what}")
        if dtype is None:
            dtype = a.dtype if a.dtype.kind == "f" else np.float64
        with np.errstate(over="raise", invalid="raise"):
            return a.astype(dtype, copy=False)
    except (TypeError, ValueError, OverflowError, FloatingPointError) as e:
        if str(e).startswith(f"{name}: "):
            raise
        raise ValueError(f"{name}: not a numeric array ({type(e).__name__}: {e})") from None


def batched(name: str, x, width: int, dtype=np.float64, *,
            finite: bool = False) -> tuple[np.ndarray | None, bool]:
    """An input as ``(width,)`` or ``(B, width)`` in ``dtype`` (None stays None), and whether it
    had no batch axis. ``finite`` also refuses NaN/inf here (the engine checks them itself)."""
    if x is None:
        return None, True
    a = float_array(name, x, None, dtype, finite=finite)
    if not (a.ndim in (1, 2) and a.shape[-1] == width):
        raise ValueError(f"{name}: expected shape ({width},) or (B, {width}), got {a.shape}")
    return a, a.ndim == 1


def batch_size(arrays) -> int:
    """The common batch size of ``(B, n)`` arrays, sizes 1 broadcasting; ValueError if they differ."""
    sizes = {a.shape[0] for a in arrays} - {1}
    if len(sizes) > 1:
        raise ValueError(f"inputs have different batch sizes {sorted(sizes)}")
    return sizes.pop() if sizes else 1
