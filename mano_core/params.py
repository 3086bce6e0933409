"""Canonical MANO parameters of a hand over T frames, and the files that hold them.

Canonical form (smplx's MANO with ``use_pca=False, flat_hand_mean=True``), metres and radians:

- ``betas`` : (S,) or (T, S) float, shape coefficients;
- ``hand_pose`` : (T, 45) float, axis-angle of joints 1..15, no mean pose added;
- ``global_orient`` : (T, 3) float, axis-angle about the wrist joint ``J0(betas)``;
- ``transl`` : (T, 3) float, added to every posed point;
- ``side`` : 'right' or 'left' (the model the parameters are meant for);
- optional ``v_template`` : (V, 3) float, a personal rest mesh replacing the model's (smplx's
  ``v_template=``, e.g. GRAB's subject hands); joints follow it;
- optional ``frames`` : (T,) int, increasing, the frame of the source sequence each row belongs
  to (frames without an annotation left out); None means 0, 1, ..., T - 1.

Files (``.npz``, plain arrays): one hand as the keys ``betas, hand_pose, global_orient,
transl`` and optional ``side`` (a string; without it the hand is a right hand), ``v_template``
and ``frames``, or two hands as the same keys prefixed ``right_`` and ``left_``. One-frame
arrays may omit the T axis. :func:`read_params` reads other conventions and datasets' files.
"""

from __future__ import annotations

import dataclasses
import io
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ModelFormatError
from .fileio import atomic_write
from .formats.arrays import read_file_bytes, read_npz
from .mirror import mirror_points, mirror_pose
from .naming import NUM_POSE, SIDES, check_side, other_side
from .validate import float_array

__all__ = ["HandParams", "PARAM_KEYS", "MAX_FRAMES", "read_params", "read_params_file",
           "write_params_file"]

PARAM_KEYS = ("betas", "hand_pose", "global_orient", "transl")
#: Optional per-hand arrays of a parameter file.
OPTIONAL_KEYS = ("v_template", "frames")
#: Frames a parameter file may hold (about 1.2 hours at 24 fps; ~1 s of forward per 55k frames).
MAX_FRAMES = 100_000


@dataclass(frozen=True, eq=False)
class HandParams:
    """Canonical parameters of one hand over ``T >= 1`` frames (see the module docstring).

    Construction checks shapes and values and raises ``ValueError`` naming the bad field.
    """

    betas: np.ndarray
    hand_pose: np.ndarray
    global_orient: np.ndarray
    transl: np.ndarray
    side: str = "right"
    v_template: np.ndarray | None = None
    frames: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "side", check_side(self.side))
        pose = float_array("hand_pose", self.hand_pose)
        if pose.ndim == 1:
            pose = pose[None]
        pose = float_array("hand_pose", pose, (None, NUM_POSE))
        t = pose.shape[0]
        if t == 0:
            raise ValueError("hand_pose: needs at least one frame")
        set_(self, "hand_pose", pose)
        for name in ("global_orient", "transl"):
            a = float_array(name, getattr(self, name))
            set_(self, name, float_array(name, a[None] if a.ndim == 1 else a, (t, 3)))
        b = float_array("betas", self.betas)
        if b.ndim == 2 and b.shape[0] not in (1, t):
            raise ValueError(f"betas: expected shape (S,) or ({t}, S), got {b.shape}")
        if b.ndim not in (1, 2):
            raise ValueError(f"betas: expected shape (S,) or (T, S), got {b.shape}")
        set_(self, "betas", b[0] if b.ndim == 2 and b.shape[0] == 1 else b)
        if self.v_template is not None:
            set_(self, "v_template", float_array("v_template", self.v_template, (None, 3)))
        if self.frames is not None:
            set_(self, "frames", _frame_numbers(self.frames, t))
        for name in PARAM_KEYS + OPTIONAL_KEYS:
            if getattr(self, name) is not None:
                getattr(self, name).setflags(write=False)

    @property
    def num_frames(self) -> int:
        return int(self.hand_pose.shape[0])

    @classmethod
    def rest(cls, num_frames: int = 1, num_betas: int = 10, side: str = "right") -> "HandParams":
        """The flat hand at the origin for ``num_frames`` frames."""
        return cls(np.zeros(num_betas), np.zeros((num_frames, NUM_POSE)),
                   np.zeros((num_frames, 3)), np.zeros((num_frames, 3)), side)

    def mirrored(self) -> "HandParams":
        """The other hand performing the mirror image: pose y, z negated per joint, x of transl.

        ``mirror(model).forward(*p.mirrored())`` is ``model.forward(*p)`` with x negated.
        """
        return self.replace(hand_pose=mirror_pose(self.hand_pose),
                            global_orient=mirror_pose(self.global_orient),
                            transl=mirror_points(self.transl), side=other_side(self.side),
                            v_template=None if self.v_template is None
                            else mirror_points(self.v_template))

    def arrays(self) -> dict[str, np.ndarray]:
        """``{'betas': ..., 'hand_pose': ..., 'global_orient': ..., 'transl': ...}`` plus
        ``v_template`` and ``frames`` when set."""
        out = {k: getattr(self, k) for k in PARAM_KEYS}
        out.update({k: getattr(self, k) for k in OPTIONAL_KEYS if getattr(self, k) is not None})
        return out

    def replace(self, **changes) -> "HandParams":
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def model_for(self, model):
        """``model`` with ``v_template`` replaced when these parameters carry one (else
        ``model`` itself): ``p.model_for(m).forward(p.betas, p.hand_pose, ...)``."""
        if self.v_template is None:
            return model
        if self.v_template.shape != model.v_template.shape:
            raise ValueError(f"v_template: {self.v_template.shape[0]} vertices, the model has "
                             f"{model.num_verts}")
        return model.replace(v_template=self.v_template)


def _frame_numbers(frames, t: int) -> np.ndarray:
    f = np.asarray(frames)
    if f.dtype.kind not in "iu" or f.shape != (t,):
        raise ValueError(f"frames: expected {t} integers, got {f.dtype} of shape {f.shape}")
    if t and (f.min() < 0 or np.any(np.diff(f) <= 0)):
        raise ValueError("frames: must be non-negative and increasing")
    return f.astype(np.int64)


def read_params_file(path: str | os.PathLike, *,
                     max_frames: int = MAX_FRAMES) -> dict[str, HandParams]:
    """Hands of a canonical parameter file: ``{'right': HandParams}``, ``{'left': ...}`` or both.

    Raises ``FileNotFoundError`` for a missing path and :class:`ModelFormatError` (a
    ``ValueError``) naming the problem for anything else: not an ``.npz``, missing or badly
    shaped arrays, NaN, more than ``max_frames`` frames.
    """
    p = Path(path)
    data = read_file_bytes(p, what="parameter file")
    names = [pre + k for pre in ("", "right_", "left_")
             for k in PARAM_KEYS + OPTIONAL_KEYS + ("side",)]
    arrays = read_npz(data, names, source=str(p), text=("side",))
    two = any(k.startswith(("right_", "left_")) for k in arrays)
    if two:
        if any(k in arrays for k in PARAM_KEYS):
            raise ModelFormatError(f"{p}: mixes one-hand keys with right_/left_ keys")
        groups = {s: {k: arrays.get(f"{s}_{k}") for k in PARAM_KEYS + OPTIONAL_KEYS}
                  for s in SIDES}
        groups = {s: g for s, g in groups.items()
                  if any(g[k] is not None for k in PARAM_KEYS)}
    else:
        side = "right"
        if "side" in arrays:
            try:
                side = check_side(str(arrays["side"][()]))
            except (ValueError, IndexError) as e:
                raise ModelFormatError(f"{p}: side: {e}") from None
        groups = {side: {k: arrays.get(k) for k in PARAM_KEYS + OPTIONAL_KEYS}}
        if not any(k in arrays for k in PARAM_KEYS):
            groups = {}
    hands = {}
    for side, g in groups.items():
        prefix = f"{side}_" if two else ""
        missing = [prefix + k for k in PARAM_KEYS if g[k] is None]
        if missing:
            raise ModelFormatError(f"{p}: missing arrays {missing} (has {sorted(arrays)})")
        try:
            h = HandParams(**g, side=side)
        except ValueError as e:
            raise ModelFormatError(f"{p}: {prefix}{e}") from None
        if h.num_frames > max_frames:
            raise ModelFormatError(f"{p}: {h.num_frames} frames, more than the limit of "
                                   f"{max_frames}")
        hands[side] = h
    if not hands:
        raise ModelFormatError(f"{p}: no MANO parameters (expected {', '.join(PARAM_KEYS)})")
    return hands


def read_params(path: str | os.PathLike, profile: str = "canonical", model=None,
                **options) -> dict[str, HandParams]:
    """Canonical parameters of the hands in ``path`` (``{'right': HandParams, 'left': ...}``),
    read the way ``profile``'s dataset or library stores them.

    profile : one of :data:`mano_core.profiles.PROFILES` ('canonical' is this module's files).
    model : right or left model, HandModel or path (None: the bundled hand), for the conventions
    that need ``hands_mean``, ``hands_components`` or ``J0(betas)``; the other side is its
    mirror unless ``left_model=`` is given. Other options (``side``, ``betas``, ``camera``,
    ``camera_id``, ``sequence``, ``templates`` and each profile's own) are described in
    :func:`mano_core.profiles.import_params`, which also returns notes on what was applied.
    """
    from .profiles import import_params
    return import_params(path, profile, model=model, **options).hands


def write_params_file(path: str | os.PathLike,
                      hands: HandParams | Mapping[str, HandParams]) -> Path:
    """Write one hand (plain keys and ``side``) or several (``right_``/``left_`` keys), atomically."""
    if isinstance(hands, HandParams):
        arrays = {**hands.arrays(), "side": np.array(hands.side)}
    else:
        arrays = {}
        for side, h in hands.items():
            if check_side(side) != h.side:
                raise ValueError(f"hands[{side!r}] holds {h.side} hand parameters")
            arrays.update({f"{side}_{k}": v for k, v in h.arrays().items()})
        if not arrays:
            raise ValueError("hands: nothing to write")
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    p = Path(path)
    atomic_write(p, buf.getvalue())
    return p
