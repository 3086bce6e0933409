"""A subject's proportions and the skeleton and limb sizes they give.

A subject's proportions are six factors around 1 (:class:`SubjectParams`); :func:`skeleton`
scales the tables of :mod:`.dimensions` by them. The mean hand (:func:`mean_params`) is the
template.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .dimensions import (DIGITS, FINGERS, PALM_HY, PALM_HZ, PALM_U1, THUMB_CMC, THUMB_DIRS,
                         THUMB_LEN, THUMB_RAD, WRIST, to_mano, unit)


@dataclass(frozen=True)
class SubjectParams:
    """Proportions of B hands, each a factor around 1 (not MANO's betas or poses).

    scale : (B,) float, overall size
    palm_len : (B,) float, palm length
    palm_wid : (B,) float, palm width
    thick : (B,) float, palm and finger thickness
    finger_wid : (B,) float, finger radii
    finger_len : (B, 5) float, digit lengths in DIGITS order (index, middle, pinky, ring, thumb)
    """

    scale: np.ndarray
    palm_len: np.ndarray
    palm_wid: np.ndarray
    thick: np.ndarray
    finger_wid: np.ndarray
    finger_len: np.ndarray

    @property
    def batch(self) -> int:
        """Number of hands B."""
        return self.scale.shape[0]


def mean_params(batch: int = 1) -> SubjectParams:
    """The mean hand (every factor 1), ``batch`` times: the template's parameters."""
    one = np.ones(batch)
    return SubjectParams(one, one, one, one, one, np.ones((batch, 5)))


def sample_params(rng: np.random.Generator, n: int) -> SubjectParams:
    """Proportions of ``n`` random subjects.

    Factors are ``1 + x`` with ``x`` normal, clipped at 2.5 standard deviations (scale 5 %,
    palm length 4 %, palm width 5 %, thickness 8 %, finger width 5 %; digit lengths a common
    4.5 % plus 3 % each). Hands come in antithetic pairs ``1 + x``, ``1 - x`` (the first half,
    then the second), so for even ``n`` the sample mean is exactly the mean hand; an odd ``n``
    drops the last hand of the second half.

    rng : numpy Generator, the only source of randomness; n : int >= 0 -> SubjectParams of
    batch n.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    h = (n + 1) // 2

    def g(sd, shape=()):
        x = np.clip(rng.standard_normal((h,) + shape), -2.5, 2.5) * sd
        return np.concatenate([1 + x, 1 - x])

    common = np.clip(rng.standard_normal(h), -2.5, 2.5) * 0.045
    own = np.clip(rng.standard_normal((h, 5)), -2.5, 2.5) * 0.03
    fl = np.concatenate([1 + common[:, None] + own, 1 - common[:, None] - own])
    p = SubjectParams(scale=g(0.05), palm_len=g(0.04), palm_wid=g(0.05), thick=g(0.08),
                      finger_wid=g(0.05), finger_len=fl)
    if 2 * h == n:
        return p
    return SubjectParams(*(getattr(p, f.name)[:n] for f in fields(SubjectParams)))


@dataclass(frozen=True)
class Skeleton:
    """Joints and limb sizes of B hands (MANO right-hand frame, metres).

    joints : (B, 16, 3) float, in MANO joint order
    tips : (B, 5, 3) float, inner fingertip points (where the distal bone ends), DIGITS order
    dirs : (B, 5, 3, 3) float, unit direction of each digit's three bones
    radii : (B, 5, 4) float, limb radius at the digit's three joints and its tip
    lateral : (B, 5, 3) float, unit side direction of each finger, toward the thumb (zero for
        the thumb, whose cage rings follow its base instead)
    palm_hz, palm_hy : (B, 2) float, palm half width / half thickness at the wrist and distally
    palm_u1 : (B,) float, distal palm reference length (scales the cage's palm rings)
    s : (B,) float, overall scale
    """

    joints: np.ndarray
    tips: np.ndarray
    dirs: np.ndarray
    radii: np.ndarray
    lateral: np.ndarray
    palm_hz: np.ndarray
    palm_hy: np.ndarray
    palm_u1: np.ndarray
    s: np.ndarray


def skeleton(p: SubjectParams) -> Skeleton:
    """Skeleton and limb sizes of B hands from their parameters.

    The tables of :mod:`.dimensions` scaled: lengths along the palm by ``scale * palm_len``,
    across it by ``scale * palm_wid`` (the knuckle spacing by the mean of ``palm_wid`` and
    ``finger_wid``), thicknesses by ``scale * thick``, digit bones by ``scale * finger_len``,
    radii by ``scale * finger_wid * (0.75 + 0.25 thick)``.
    """
    b = p.batch
    s = p.scale
    su, sz, sy = s * p.palm_len, s * p.palm_wid, s * p.thick
    joints = np.zeros((b, 16, 3))
    joints[:, 0] = WRIST
    tips = np.zeros((b, 5, 3))
    dirs = np.zeros((b, 5, 3, 3))
    radii = np.zeros((b, 5, 4))
    lateral = np.zeros((b, 5, 3))
    rad_scale = s * p.finger_wid * (0.75 + 0.25 * p.thick)
    for d, name in enumerate(DIGITS[:4]):
        (mu, my, mz), fan, lengths, rad = FINGERS[name]
        a = np.radians(fan)
        dvec = np.array([-np.cos(a), 0.0, np.sin(a)])  # MANO frame
        # knuckle spacing follows the palm width and the finger width, so fingers never fuse
        j = to_mano(mu * su, my * sy, mz * s * (0.5 * p.palm_wid + 0.5 * p.finger_wid))
        joints[:, 1 + 3 * d] = j
        for i in range(3):
            j = j + (s * p.finger_len[:, d] * lengths[i])[:, None] * dvec
            if i < 2:
                joints[:, 2 + 3 * d + i] = j
            dirs[:, d, i] = dvec
        tips[:, d] = j
        radii[:, d] = np.asarray(rad)[None] * rad_scale[:, None]
        lateral[:, d] = np.array([np.sin(a), 0.0, np.cos(a)])
    j = to_mano(THUMB_CMC[0] * su, THUMB_CMC[1] * sy, THUMB_CMC[2] * sz)
    joints[:, 13] = j
    for i in range(3):
        du, dy, dz = THUMB_DIRS[i]
        dvec = unit(np.array([-du, dy, dz]))
        j = j + (s * p.finger_len[:, 4] * THUMB_LEN[i])[:, None] * dvec
        if i < 2:
            joints[:, 14 + i] = j
        dirs[:, 4, i] = dvec
    tips[:, 4] = j
    radii[:, 4] = np.asarray(THUMB_RAD)[None] * rad_scale[:, None]
    return Skeleton(
        joints=joints, tips=tips, dirs=dirs, radii=radii, lateral=lateral,
        palm_hz=np.asarray(PALM_HZ)[None] * sz[:, None],
        palm_hy=np.asarray(PALM_HY)[None] * sy[:, None],
        palm_u1=PALM_U1 * su, s=s,
    )
