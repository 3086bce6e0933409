"""Plausibility warnings: parameters that cannot be what their convention claims.

Each check warns with :class:`ConventionWarning` (the data is still returned): a wrong
convention gives a hand that looks broken, never an error, so the warning is what tells the user.
"""

from __future__ import annotations

import warnings

import numpy as np

from .errors import ConventionWarning
from .naming import NUM_POSE

__all__ = ["MAX_ABS_BETA", "MAX_JOINT_ANGLE", "MAX_TRANSL", "warn_implausible",
           "warn_if_axis_angle"]

#: Shape coefficients are unit-variance; |beta| > 5 is five standard deviations out.
MAX_ABS_BETA = 5.0
#: Finger joints bend up to about 110 degrees; 2.5 rad (143 degrees) is far outside.
MAX_JOINT_ANGLE = 2.5
#: A hand more than 20 m from the origin is almost surely in millimetres or centimetres.
MAX_TRANSL = 20.0
#: Fraction of the coefficients' energy beyond the first 15 components above which 45 "PCA"
#: coefficients look like axis-angle (PCA coefficients of real poses decay quickly).
PCA_TAIL_ENERGY = 0.4


def warn_implausible(params, source: str) -> None:
    """Warn about out-of-range angles, betas and translations of a :class:`HandParams`."""
    t = params.num_frames
    angles = np.linalg.norm(params.hand_pose.reshape(t, -1, 3), axis=-1)
    if angles.max() > MAX_JOINT_ANGLE:
        f, j = np.unravel_index(np.argmax(angles), angles.shape)
        _warn(f"{source}: {params.side} hand joint {j + 1} turns by {angles[f, j]:.2f} rad in "
              f"frame {f}, far outside the pose distribution (> {MAX_JOINT_ANGLE} rad); is the "
              "pose in another convention (PCA, degrees, a mean pose added twice)?")
    if params.betas.size and np.abs(params.betas).max() > MAX_ABS_BETA:
        _warn(f"{source}: {params.side} hand betas reach {np.abs(params.betas).max():.3g} "
              f"(beyond +-{MAX_ABS_BETA:g}); are they MANO shape coefficients?")
    dist = np.linalg.norm(params.transl, axis=-1).max()
    if dist > MAX_TRANSL:
        _warn(f"{source}: {params.side} hand translation reaches {dist:.4g} m; is it in "
              "millimetres or centimetres?")


def warn_if_axis_angle(coeffs: np.ndarray, source: str) -> None:
    """Warn when 45 coefficients said to be PCA look like an axis-angle pose instead.

    coeffs : (T, n). PCA coefficients of real hand poses put most of their energy in the first
    components; an axis-angle pose read as coefficients spreads it over all 45.
    """
    c = np.asarray(coeffs, dtype=np.float64).reshape(-1, coeffs.shape[-1])
    if c.shape[1] != NUM_POSE:
        return
    total = float((c * c).sum())
    if total < 1e-6:
        return
    tail = float((c[:, 15:] ** 2).sum()) / total
    if tail > PCA_TAIL_ENERGY:
        _warn(f"{source}: 45 'PCA' coefficients with {tail:.0%} of their energy beyond the 15th "
              "component look like an axis-angle pose; check use_pca / the profile")


def _warn(msg: str) -> None:
    warnings.warn(msg, ConventionWarning, stacklevel=3)
