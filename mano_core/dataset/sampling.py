"""Sampling the hands, camera and appearance of synthetic samples (numpy only).

Random numbers come from Philox keyed by the dataset seed, one stream per group of
:data:`RNG_GROUP` consecutive samples (the group number in the counter), drawn for the whole
group at once; a sample's numbers are its row in the group and sit at fixed places in two
fixed-size blocks (normals and uniforms, with room for both hands). So sample ``i`` of seed ``s``
is the same whether it is made in a batch, in another shard, or alone (alone, its group's
numbers are drawn and its row kept).

World frame: the MANO frame of the Blender scene (metres). Each hand's canonical parameters
place it there; the scene centre is the origin. The camera is a pinhole camera (OpenCV axes:
x right, y down, z forward) on a sphere around the origin, looking at it (with a small offset so
the hands are not always centred), rolled at random, its focal length chosen so that the hands'
bounding sphere spans ``fill`` of the image width.

Shapes: B samples, H hands per sample (the dataset's sides, in order), V vertices.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..naming import NUM_BETAS, NUM_POSE, SIDES, check_side
from ..quaternion import axis_angle_to_quat, quat_multiply, quat_to_axis_angle, quat_to_matrix

__all__ = ["SamplingConfig", "SceneBatch", "random_blocks", "sample_hands", "place_scene",
           "camera_rotations", "BUNDLED_PCA_STD", "PALM_NORMAL"]

#: Standard deviation of the bundled hand's pose-PCA coefficients (its generator's poses,
#: 20,000 samples), first 12 components. MANO files hold ``hands_coeffs``; pass their
#: ``std(0)`` as ``pca_std`` to sample MANO's prior.
BUNDLED_PCA_STD = (1.499, 0.494, 0.493, 0.491, 0.279, 0.261, 0.209, 0.188, 0.165, 0.164,
                   0.162, 0.163)

#: Palm normal in the MANO frame, for both hands (mirroring in x keeps it).
PALM_NORMAL = np.array([0.0, -1.0, 0.0])

# Layout of a sample's random numbers (per hand slot: 0 right, 1 left).
_HAND_NORMALS = NUM_BETAS + NUM_POSE + 4  # betas, PCA coefficients, rotation quaternion
_CAM_NORMALS = 3  # camera direction
NUM_NORMALS = 2 * _HAND_NORMALS + _CAM_NORMALS
_HAND_UNIFORMS = 4  # poses-file frame, cone cos, cone azimuth, spin
_U_SCENE = 2 * _HAND_UNIFORMS  # then: fill, distance, roll, jitter x, y, gap, gap angle, depth
_U_LOOK = _U_SCENE + 8  # then: skin tone, 3 lights x (azimuth, elevation, power), world (3), seed
NUM_UNIFORMS = _U_LOOK + 1 + 9 + 3 + 1


@dataclass(frozen=True)
class SamplingConfig:
    """What a dataset samples; part of its settings (a manifest stores :meth:`to_dict`).

    sides : hands in every sample, ('right',), ('left',) or ('right', 'left').
    resolution : image width = height, pixels.
    beta_std, beta_clip : betas ~ N(0, beta_std^2) (MANO's shape prior is N(0, 1)), clipped.
    pca_std : standard deviations of the pose-PCA coefficients drawn (their count is the number
        of components used); the pose is ``c @ hands_components[:n] + hands_mean``.
    orientation : 'uniform' (global orientation uniform on SO(3)) or 'cone' (the palm normal
        within ``cone_deg`` of the direction toward the camera, spin about it uniform).
    fill : range of the fraction of the image width the hands' bounding sphere spans.
    distance : range of the camera's distance to the scene centre, metres.
    gap : for two hands, distance between their centres over the sum of their radii.
    """

    sides: tuple[str, ...] = ("right",)
    resolution: int = 256
    beta_std: float = 1.0
    beta_clip: float = 3.0
    pca_std: tuple[float, ...] = BUNDLED_PCA_STD
    orientation: str = "uniform"
    cone_deg: float = 60.0
    fill: tuple[float, float] = (0.55, 0.85)
    distance: tuple[float, float] = (0.35, 0.7)
    gap: tuple[float, float] = (0.75, 1.25)

    def __post_init__(self) -> None:
        sides = tuple(check_side(s) for s in self.sides)
        if not sides or len(set(sides)) != len(sides):
            raise ValueError(f"sides: expected one or both of right, left, got {self.sides}")
        object.__setattr__(self, "sides", tuple(s for s in SIDES if s in sides))
        if not 8 <= int(self.resolution) <= 8192:
            raise ValueError(f"resolution: expected 8..8192 pixels, got {self.resolution}")
        if not 1 <= len(self.pca_std) <= NUM_POSE:
            raise ValueError(f"pca_std: expected 1..{NUM_POSE} values, got {len(self.pca_std)}")
        if self.orientation not in ("uniform", "cone"):
            raise ValueError(f"orientation: 'uniform' or 'cone', got {self.orientation!r}")
        for name in ("fill", "distance", "gap"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"{name}: expected 0 < low <= high, got {(lo, hi)}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["sides"] = list(self.sides)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


#: Samples whose random numbers are drawn together from one Philox stream.
RNG_GROUP = 64


def random_blocks(seed: int, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each sample's own random numbers: normals (B, NUM_NORMALS), uniforms (B, NUM_UNIFORMS).

    Sample ``i`` is row ``i % RNG_GROUP`` of its group ``g = i // RNG_GROUP``, whose numbers are
    Philox with key ``seed`` and counter ``(0, g, 0, 0)``: first ``RNG_GROUP x NUM_NORMALS``
    normals, then ``RNG_GROUP x NUM_UNIFORMS`` uniforms, whatever else is drawn; the stream
    advances in the first counter word, far from any other group's.
    """
    if not 0 <= int(seed) < 2**63:
        raise ValueError(f"seed: expected 0 <= seed < 2**63, got {seed}")
    indices = np.asarray(indices, dtype=np.int64)
    if indices.size and indices.min() < 0:
        raise ValueError(f"indices: must be >= 0, got {indices.min()}")
    bits = np.random.Philox(key=int(seed))
    gen = np.random.Generator(bits)
    state = bits.state
    normals = np.empty((len(indices), NUM_NORMALS))
    uniforms = np.empty((len(indices), NUM_UNIFORMS))
    groups = indices // RNG_GROUP
    for g in np.unique(groups):
        state["state"]["counter"] = np.array([0, g, 0, 0], dtype=np.uint64)
        state["buffer_pos"], state["has_uint32"] = 4, 0
        bits.state = state
        rows = np.flatnonzero(groups == g)
        within = indices[rows] % RNG_GROUP
        normals[rows] = gen.standard_normal((RNG_GROUP, NUM_NORMALS))[within]
        uniforms[rows] = gen.random((RNG_GROUP, NUM_UNIFORMS))[within]
    return normals, uniforms


@dataclass(frozen=True)
class HandDraw:
    """One hand's sampled shape and articulation, before it is placed.

    betas : (B, 10); hand_pose : (B, 45) flat-mean axis-angle; orient_q : (B, 4) a rotation
    (w, x, y, z), final for 'uniform', relative to the camera direction for 'cone'.
    """

    betas: np.ndarray
    hand_pose: np.ndarray
    orient_q: np.ndarray


def sample_hands(cfg: SamplingConfig, model, normals: np.ndarray, uniforms: np.ndarray,
                 slot: int, poses: np.ndarray | None = None) -> HandDraw:
    """Shape and pose of the hand in ``slot`` (0 right, 1 left) for a batch.

    model : the HandModel of that side (its pose PCA basis and mean).
    poses : (T, 45) hand poses of that side to pick from (a poses file) instead of the PCA prior.
    """
    n0 = slot * _HAND_NORMALS
    u0 = slot * _HAND_UNIFORMS
    betas = np.clip(cfg.beta_std * normals[:, n0:n0 + NUM_BETAS], -cfg.beta_clip, cfg.beta_clip)
    if poses is None:
        k = len(cfg.pca_std)
        coeffs = normals[:, n0 + NUM_BETAS:n0 + NUM_BETAS + k] * np.asarray(cfg.pca_std)
        comps = np.asarray(model.hands_components, dtype=float)
        hand_pose = coeffs @ comps[:k] + np.asarray(model.hands_mean, dtype=float)
    else:
        frame = np.minimum((uniforms[:, u0] * len(poses)).astype(np.int64), len(poses) - 1)
        hand_pose = np.asarray(poses, dtype=float)[frame]
    q = normals[:, n0 + NUM_BETAS + NUM_POSE:n0 + _HAND_NORMALS]
    if cfg.orientation == "uniform":
        q = q / np.linalg.norm(q, axis=1, keepdims=True)  # uniform on SO(3)
    else:  # palm normal tilted from the camera direction within the cone, spin uniform
        cos_t = 1.0 - uniforms[:, u0 + 1] * (1.0 - np.cos(np.radians(cfg.cone_deg)))
        az = 2 * np.pi * uniforms[:, u0 + 2]
        spin = 2 * np.pi * uniforms[:, u0 + 3]
        tilt_axis = np.stack([np.cos(az), np.zeros_like(az), np.sin(az)], 1)  # ⟂ palm normal
        q_tilt = axis_angle_to_quat(tilt_axis * np.arccos(cos_t)[:, None])
        q_spin = axis_angle_to_quat(PALM_NORMAL * spin[:, None])
        q = quat_multiply(q_tilt, q_spin)
    return HandDraw(betas, hand_pose, q)


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternions (B, 4) of the shortest rotations taking unit vector ``a`` (3,) to ``b`` (B, 3)."""
    w = 1.0 + b @ a
    v = np.cross(np.broadcast_to(a, b.shape), b)
    anti = w < 1e-9  # opposite: half a turn about any axis perpendicular to a
    if anti.any():
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        v[anti], w[anti] = perp / np.linalg.norm(perp), 0.0
    q = np.concatenate([w[:, None], v], 1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def camera_directions(normals: np.ndarray) -> np.ndarray:
    """(B, 3) unit vectors from the scene centre toward the camera (uniform on the sphere)."""
    d = normals[:, 2 * _HAND_NORMALS:2 * _HAND_NORMALS + 3]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def world_orientations(cfg: SamplingConfig, draw: HandDraw, to_camera: np.ndarray) -> np.ndarray:
    """Global orientations (B, 4) unit quaternions (w, x, y, z) in the world frame."""
    q = draw.orient_q
    if cfg.orientation == "cone":  # carry the palm normal from -y to the camera direction
        q = quat_multiply(_align(PALM_NORMAL, to_camera), q)
    return q


def camera_rotations(uniforms: np.ndarray, to_camera: np.ndarray) -> np.ndarray:
    """World -> camera rotations (B, 3, 3), rows the camera's x, y, z axes in world coordinates
    (OpenCV: z the optical axis, toward the scene), rolled about the axis at random. They do not
    depend on where the hands are, so the hands can be posed in camera axes first."""
    roll = 2 * np.pi * uniforms[:, _U_SCENE + 2]
    z = -to_camera  # optical axis, camera -> scene
    ref = np.where(np.abs(z[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    x0 = np.cross(ref, z)
    x0 /= np.linalg.norm(x0, axis=1, keepdims=True)
    y0 = np.cross(z, x0)
    c, s = np.cos(roll)[:, None], np.sin(roll)[:, None]
    return np.stack([c * x0 + s * y0, -s * x0 + c * y0, z], 1)


@dataclass(frozen=True)
class SceneBatch:
    """Where the hands go and the camera that sees them.

    centres : (B, H, 3) world positions of the hands' bounding-sphere centres; K : (B, 3, 3);
    extrinsics : (B, 4, 4) world -> camera (OpenCV axes).
    """

    centres: np.ndarray
    K: np.ndarray
    extrinsics: np.ndarray


def place_scene(cfg: SamplingConfig, uniforms: np.ndarray, rot: np.ndarray,
                radii: np.ndarray) -> SceneBatch:
    """Hand centres and camera of a batch. rot : (B, 3, 3) :func:`camera_rotations`;
    radii : (B, H) bounding-sphere radii of the hands."""
    u = uniforms[:, _U_SCENE:_U_SCENE + 8]
    lerp = lambda r, t: r[0] + (r[1] - r[0]) * t  # noqa: E731
    fill, dist = lerp(cfg.fill, u[:, 0]), lerp(cfg.distance, u[:, 1])
    x, y, z = rot[:, 0], rot[:, 1], rot[:, 2]
    b, h = radii.shape
    centres = np.zeros((b, h, 3))
    if h == 2:  # side by side in the image plane, a little apart in depth
        gap = lerp(cfg.gap, u[:, 5]) * radii.sum(1)
        ang = 2 * np.pi * u[:, 6]
        off = (np.cos(ang)[:, None] * x + np.sin(ang)[:, None] * y) * gap[:, None] / 2
        off += z * ((u[:, 7] - 0.5) * 0.5 * radii.min(1))[:, None]
        centres[:, 0], centres[:, 1] = off, -off
    reach = np.max(np.linalg.norm(centres, axis=2) + radii, axis=1)  # scene bounding radius
    w = float(cfg.resolution)
    f = fill * w * dist / (2.0 * reach)
    # look a little off the centre: the hands move by up to (1 - fill) / 2 of the half-frame
    slack = (1.0 - fill) * reach / fill
    target = (x * ((u[:, 3] - 0.5) * slack)[:, None] + y * ((u[:, 4] - 0.5) * slack)[:, None])
    eye = target - z * dist[:, None]
    ext = np.zeros((b, 4, 4))
    ext[:, :3, :3] = rot
    ext[:, :3, 3] = -np.einsum("bij,bj->bi", rot, eye)
    ext[:, 3, 3] = 1.0
    k = np.zeros((b, 3, 3))
    k[:, 0, 0] = k[:, 1, 1] = f
    k[:, 0, 2] = k[:, 1, 2] = w / 2.0
    k[:, 2, 2] = 1.0
    return SceneBatch(centres, k, ext)


def appearance(uniforms: np.ndarray) -> dict[str, np.ndarray]:
    """Render-only randomness of a batch: ``skin`` (B,) tone in [0, 1] (light to dark),
    ``lights`` (B, 3, 3) azimuth, elevation (radians, camera frame) and power in [0, 1],
    ``world`` (B, 3) background colour, ``seed`` (B,) int Cycles seed."""
    u = uniforms[:, _U_LOOK:]
    lights = u[:, 1:10].reshape(-1, 3, 3).copy()
    lights[..., 0] *= 2 * np.pi
    lights[..., 1] = (lights[..., 1] - 0.2) * np.pi / 2  # mostly from above the camera
    return {"skin": u[:, 0], "lights": lights, "world": u[:, 10:13],
            "seed": (u[:, 13] * 2**31).astype(np.int64)}


def rotations(axis_angle: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle -> (..., 3, 3) rotation matrices."""
    return quat_to_matrix(axis_angle_to_quat(axis_angle))
