"""Hand poses: joint motion axes and limits, the synergy pose distribution, pose PCA.

A pose is (n, 45) axis-angle of joints 1..15 (MANO's ``hand_pose``). Samplers draw angles in
degrees about each joint's rest axes (flexion, abduction, twist) of a given skeleton
(:func:`joint_axes`), inside :func:`joint_limits`.
"""

from __future__ import annotations

import numpy as np

from .dimensions import TIP_TO_DIGIT, unit


def joint_axes(joints: np.ndarray, tips: np.ndarray) -> np.ndarray:
    """Rest-pose motion axes of joints 1..15.

    joints : (16, 3) float; tips : (5, 3) float, digit end points in DIGITS order (index,
    middle, pinky, ring, thumb) -> (15, 3, 3) float, rows (flexion, abduction, twist) of
    each joint, unit vectors. Positive flexion curls a digit toward the palm (-y), for the
    thumb toward the palm centre; positive abduction moves a finger toward the thumb; twist
    is about the bone.
    """
    axes = np.zeros((15, 3, 3))
    for k in range(1, 16):
        d, i = divmod(k - 1, 3)
        child = joints[k + 1] if i < 2 else tips[d]
        bone = unit(child - joints[k])
        if d < 4:
            motion = np.array([0.0, -1.0, 0.0])
        else:
            motion = np.array([0.0, -0.5, -1.0])
        motion = unit(motion - (motion @ bone) * bone)
        flex = np.cross(bone, motion)
        if d < 4:  # about the palm normal: positive moves the finger toward the thumb
            abd = unit(np.array([0.0, 1.0, 0.0]) - bone[1] * bone)
        else:
            abd = np.cross(bone, flex)
        axes[k - 1] = [flex, abd, bone]
    return axes


def mesh_joint_axes(verts: np.ndarray, joints: np.ndarray,
                    tip_vertex_ids: np.ndarray) -> np.ndarray:
    """:func:`joint_axes` of a mesh, with its fingertip vertices as the digit ends.

    verts : (V, 3) float; joints : (16, 3) float; tip_vertex_ids : (5,) int in
    tip_vertex_ids order (thumb, index, middle, ring, pinky) -> (15, 3, 3) float.
    """
    return joint_axes(joints, verts[tip_vertex_ids][list(TIP_TO_DIGIT)])


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper joint limits, each (15, 3) float, degrees about the :func:`joint_axes`
    (flexion, abduction, twist) of joints 1..15."""
    lo = np.tile([[-25.0, -25.0, -8.0], [-5.0, -6.0, -6.0], [-5.0, -5.0, -5.0]], (5, 1))
    hi = np.tile([[90.0, 25.0, 8.0], [110.0, 6.0, 6.0], [85.0, 5.0, 5.0]], (5, 1))
    lo[12:] = [[-20.0, -25.0, -10.0], [-10.0, -8.0, -8.0], [-15.0, -5.0, -5.0]]
    hi[12:] = [[50.0, 35.0, 10.0], [60.0, 8.0, 8.0], [85.0, 5.0, 5.0]]
    return lo, hi


def sample_poses(rng: np.random.Generator, n: int, axes: np.ndarray, *,
                 grasp: tuple[float, float] = (-0.1, 1.0), spread: float = 1.0,
                 offset: np.ndarray | None = None) -> np.ndarray:
    """Plausible hand poses from a synergy model, inside the joint limits.

    A common grasp level, uniform in ``grasp``, drives every finger's curl (MCP, PIP, and DIP
    = 2/3 PIP; 0 is about straight, 1 a fist); each finger deviates from it; a spread factor,
    normal with standard deviation ``spread``, opens the fingers (less when curled); the
    thumb flexes and opposes with the grasp; small independent noise on every degree of
    freedom (of a different size per degree of freedom, so that no two pose-PCA variances
    tie). ``offset`` (15, 3) float, degrees, is added to every pose before the joint limits
    clip it. Two hands with different ``grasp`` ranges or offsets get different, overlapping
    pose distributions.

    rng : numpy Generator, the only source of randomness; n : int; axes : (15, 3, 3) float,
    :func:`joint_axes` of the skeleton the poses are for -> (n, 45) float, axis-angle.
    The defaults give the distribution of the bundled model's pose PCA.
    """
    if not grasp[0] <= grasp[1]:
        raise ValueError(f"grasp must be a range (low, high) with low <= high, got {grasp}")
    deg = np.pi / 180.0
    level = rng.uniform(grasp[0], grasp[1], n)  # common grasp level of each pose
    fan = rng.standard_normal(n) * spread  # common spread factor
    ang = np.zeros((n, 15, 3))
    spread_dir = {0: 9.0, 1: 2.0, 2: -13.0, 3: -6.0}
    for d in range(4):
        curl = np.clip(level + 0.22 * rng.standard_normal(n) + 0.04 * d, -0.2, 1.1)
        mcp = np.clip(curl * 78 + 8 * rng.standard_normal(n), -25, 90)
        pip = np.clip(curl * 92 + 9 * rng.standard_normal(n), -5, 110)
        dip = np.clip(0.67 * pip + 6 * rng.standard_normal(n), -5, 80)
        abd = np.clip(fan * spread_dir[d] * (1 - 0.7 * np.clip(curl, 0, 1))
                      + 3 * rng.standard_normal(n), -25, 25)
        k = 3 * d
        ang[:, k, 0], ang[:, k + 1, 0], ang[:, k + 2, 0] = mcp, pip, dip
        ang[:, k, 1] = abd
    opp = np.clip(0.7 * level + 0.35 * rng.standard_normal(n), -0.3, 1.1)
    ang[:, 12, 0] = np.clip(opp * 35 + 6 * rng.standard_normal(n), -20, 50)
    ang[:, 12, 1] = np.clip(opp * 20 + 10 * rng.standard_normal(n), -25, 35)
    ang[:, 13, 0] = np.clip(level * 40 + 10 * rng.standard_normal(n), -10, 60)
    ang[:, 14, 0] = np.clip(level * 55 + 15 * rng.standard_normal(n), -15, 85)
    ang += rng.standard_normal(ang.shape) * (1.5 + 0.05 * np.arange(45).reshape(15, 3))
    if offset is not None:
        ang += np.asarray(offset, dtype=float).reshape(15, 3)
    lo, hi = joint_limits()
    ang = np.clip(ang, lo, hi)
    aa = np.einsum("nkc,kcd->nkd", ang * deg, axes)
    return aa.reshape(n, 45)


def independent_poses(rng: np.random.Generator, n: int, axes: np.ndarray) -> np.ndarray:
    """Poses with every joint angle uniform inside its limits, independently.

    rng : numpy Generator; n : int; axes : (15, 3, 3) float -> (n, 45) float, axis-angle.
    Used with :func:`sample_poses` to train the correctives, so that no joint's effect is
    confounded with another's by the synergies.
    """
    deg = np.pi / 180.0
    lo, hi = joint_limits()
    ang = lo + (hi - lo) * rng.uniform(size=(n, 15, 3))
    return np.einsum("nkc,kcd->nkd", ang * deg, axes).reshape(n, 45)


def pose_pca(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """PCA of poses (n, 45) float -> mean (45,) float and components (45, 45) float.

    Components are rows, in decreasing variance, each sign fixed by a fixed probe vector.
    """
    mean = poses.mean(0)
    cov = np.cov(poses - mean, rowvar=False)
    val, vec = np.linalg.eigh(cov)
    order = np.argsort(val)[::-1]
    comps = vec[:, order].T
    probe = np.random.default_rng(11).standard_normal(45)
    comps *= np.sign(comps @ probe)[:, None]
    return mean, comps
