"""The MANO hand model: a frozen, validated bundle of arrays and its forward function."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .engine import Engine
from .lbs import joints_from_basis
from .errors import ModelFormatError
from .naming import NUM_JOINTS, NUM_POSE, NUM_POSE_FEATURES, check_side
from . import validate
from .validate import batch_size, batched

_FLOAT_FIELDS = (
    "v_template", "shapedirs", "posedirs", "J_regressor", "weights",
    "hands_components", "hands_mean",
)


@dataclass(frozen=True)
class ForwardOutput:
    """Result of :meth:`HandModel.forward`.

    vertices : (B, V, 3) float, metres (unbatched input gives (V, 3))
    joints : (B, 16, 3) float, posed joints in MANO order
    keypoints : (B, 21, 3) float or None, the 16 joints then the fingertip vertices
        (thumb, index, middle, ring, pinky); None when the model names no fingertips.
    """

    vertices: np.ndarray
    joints: np.ndarray
    keypoints: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class HandModel:
    """A MANO-layout hand model. Arrays are read-only after construction.

    Fields (V vertices, F faces, S shape components):

    v_template : (V, 3) float, rest mesh in metres
    shapedirs : (V, 3, S) float, shape blend shapes
    posedirs : (V, 3, 135) float, pose blend shapes; feature ``9 (k-1) + 3 i + j``
        multiplies ``(R_k - I)[i, j]``
    J_regressor : (16, V) float, dense, joints from vertices
    weights : (V, 16) float, skinning weights, rows sum to 1
    parents : (16,) int, parent joint of each joint, -1 for the wrist
    faces : (F, 3) int, triangles, outward (counter-clockwise) winding
    hands_components : (45, 45) float, pose PCA basis, one component per row
    hands_mean : (45,) float, mean hand pose (axis-angle)
    side : 'right' or 'left'
    tip_vertex_ids : (5,) int or None, fingertip vertices (thumb, index, middle, ring, pinky)
    name : free text, e.g. where the model came from

    Construction validates every field and raises :class:`ModelFormatError` naming the bad one.
    """

    v_template: np.ndarray
    shapedirs: np.ndarray
    posedirs: np.ndarray
    J_regressor: np.ndarray
    weights: np.ndarray
    parents: np.ndarray
    faces: np.ndarray
    hands_components: np.ndarray
    hands_mean: np.ndarray
    side: str
    tip_vertex_ids: np.ndarray | None = None
    name: str = field(default="")

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        try:
            set_(self, "side", check_side(self.side))
        except ValueError as e:
            raise ModelFormatError(f"side: {e}") from None
        dtype = _common_float_dtype([getattr(self, f) for f in _FLOAT_FIELDS])
        for f in _FLOAT_FIELDS:
            set_(self, f, _readonly(_as_float(f, getattr(self, f), dtype)))
        set_(self, "parents", _readonly(_as_int("parents", self.parents)))
        set_(self, "faces", _readonly(_as_int("faces", self.faces)))
        if self.tip_vertex_ids is not None:
            set_(self, "tip_vertex_ids", _readonly(_as_int("tip_vertex_ids", self.tip_vertex_ids)))
        set_(self, "name", str(self.name))
        self._validate()

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        _expect_shape("v_template", self.v_template, (None, 3))
        v = self.v_template.shape[0]
        if v < 4:
            raise ModelFormatError(f"v_template: needs at least 4 vertices, got {v}")
        _expect_shape("shapedirs", self.shapedirs, (v, 3, None))
        _expect_shape("posedirs", self.posedirs, (v, 3, NUM_POSE_FEATURES))
        _expect_shape("J_regressor", self.J_regressor, (NUM_JOINTS, v))
        _expect_shape("weights", self.weights, (v, NUM_JOINTS))
        _expect_shape("parents", self.parents, (NUM_JOINTS,))
        _expect_shape("faces", self.faces, (None, 3))
        _expect_shape("hands_components", self.hands_components, (NUM_POSE, NUM_POSE))
        _expect_shape("hands_mean", self.hands_mean, (NUM_POSE,))
        for f in _FLOAT_FIELDS:
            if not np.all(np.isfinite(getattr(self, f))):
                raise ModelFormatError(f"{f}: contains NaN or infinite values")
        p = self.parents
        if p[0] != -1:
            raise ModelFormatError(f"parents: joint 0 must be the root (-1), got {p[0]}")
        for k in range(1, NUM_JOINTS):
            if not 0 <= p[k] < k:
                raise ModelFormatError(
                    f"parents: joint {k} has parent {p[k]}; parents must come before children"
                )
        if self.faces.shape[0] == 0:
            raise ModelFormatError("faces: no triangles")
        if self.faces.min() < 0 or self.faces.max() >= v:
            raise ModelFormatError(f"faces: vertex index out of range 0..{v - 1}")
        unused = np.setdiff1d(np.arange(v), self.faces)
        if unused.size:  # exporters drop such vertices, shifting every later vertex index
            raise ModelFormatError(f"faces: {unused.size} vertices belong to no face "
                                   f"(first: {unused[0]}); every vertex must be in a triangle")
        sums = self.weights.sum(axis=1)
        bad = np.flatnonzero(np.abs(sums - 1.0) > 1e-4)
        if bad.size:
            raise ModelFormatError(
                f"weights: rows must sum to 1; row {bad[0]} sums to {sums[bad[0]]:.6g} "
                f"({bad.size} bad rows)"
            )
        if self.tip_vertex_ids is not None:
            t = self.tip_vertex_ids
            _expect_shape("tip_vertex_ids", t, (5,))
            if t.min() < 0 or t.max() >= v:
                raise ModelFormatError(f"tip_vertex_ids: vertex index out of range 0..{v - 1}")

    # ------------------------------------------------------------------ sizes
    @property
    def num_verts(self) -> int:
        return self.v_template.shape[0]

    @property
    def num_betas(self) -> int:
        return self.shapedirs.shape[2]

    @property
    def dtype(self) -> np.dtype:
        return self.v_template.dtype

    # ------------------------------------------------------------------ derived arrays
    @cached_property
    def _blend_dirs(self) -> np.ndarray:
        """(S + 135, 3V): shape and pose blend shapes stacked, coordinate-major (``c V + v``)."""
        s = self.shapedirs.transpose(2, 1, 0).reshape(self.num_betas, 3 * self.num_verts)
        p = self.posedirs.transpose(2, 1, 0).reshape(NUM_POSE_FEATURES, -1)
        return np.ascontiguousarray(np.concatenate([s, p], axis=0))

    @cached_property
    def _soa(self) -> tuple[np.ndarray, np.ndarray]:
        """``v_template.T`` (3, V) and ``weights.T`` (16, V), contiguous."""
        return (np.ascontiguousarray(self.v_template.T), np.ascontiguousarray(self.weights.T))

    @cached_property
    def _basis(self) -> np.ndarray:
        """(1 + S, 16, 3), read-only: see :meth:`joint_basis`."""
        j0 = self.J_regressor @ self.v_template
        # (16 x V) x (V, 3, S) -> S x 16 x 3
        jd = np.einsum("jv,vcs->sjc", self.J_regressor, self.shapedirs)
        return _readonly(np.ascontiguousarray(np.concatenate([j0[None], jd], axis=0)))

    @cached_property
    def _joint_basis(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint basis for the engine: ``(16, 3)`` and ``(S, 48)``."""
        return self._basis[0], self._basis[1:].reshape(self.num_betas, 3 * NUM_JOINTS)

    def joint_basis(self) -> np.ndarray:
        """Rest joints as a linear function of betas, ``J(b) = basis[0] + sum_n b_n basis[1 + n]``:
        (1 + S, 16, 3) float (a new array; see ``lbs.joints_from_basis``)."""
        return self._basis.copy()

    # ------------------------------------------------------------------ evaluation
    def rest_joints(self, betas: np.ndarray | None = None) -> np.ndarray:
        """Rest joints ``J_regressor @ (v_template + shapedirs @ betas)``.

        betas : (S,) or (B, S) or None -> (16, 3) or (B, 16, 3).
        """
        if betas is not None:
            betas, _ = batched("betas", betas, self.num_betas, self.dtype, finite=True)
        return joints_from_basis(self._basis, betas)

    def shaped_vertices(self, betas: np.ndarray | None = None) -> np.ndarray:
        """Rest mesh of a shape, ``v_template + shapedirs @ betas``: (V, 3) or (B, V, 3)."""
        if betas is None:
            return self.v_template.copy()
        b, single = batched("betas", betas, self.num_betas, self.dtype, finite=True)
        offsets = (np.atleast_2d(b) @ self._blend_dirs[: self.num_betas]).reshape(-1, 3, self.num_verts)
        out = self.v_template + offsets.transpose(0, 2, 1)
        return out[0] if single else out

    def forward(
        self,
        betas: np.ndarray | None,
        hand_pose: np.ndarray,
        global_orient: np.ndarray | None = None,
        transl: np.ndarray | None = None,
        *,
        coordinate_major: bool = False,
    ) -> ForwardOutput:
        """Pose the hand (smplx MANO semantics, ``use_pca=False, flat_hand_mean=True``).

        betas : (B, S) or (S,) or None (zeros)
        hand_pose : (B, 45) or (45,), axis-angle of joints 1..15 (no mean pose added)
        global_orient : (B, 3) or (3,) or None, axis-angle about the wrist joint
        transl : (B, 3) or (3,) or None, added to every output point, metres
        coordinate_major : vertices as (B, 3, V), the layout the engine computes (no copy into
            (B, V, 3); reductions over vertices then run on contiguous rows)

        Inputs of batch size 1 or without a batch axis broadcast against the others.
        Returns vertices (B, V, 3) and joints (B, 16, 3); without any batch axis in the
        inputs, (V, 3) and (16, 3). Computed in the model's dtype.
        """
        e = self._engine
        dt = e.dtype
        if hand_pose is None:
            raise ValueError(f"hand_pose: expected shape ({NUM_POSE},) or (B, {NUM_POSE}), got None")
        pose, s_pose = batched("hand_pose", hand_pose, NUM_POSE, dt)
        betas, s_betas = batched("betas", betas, self.num_betas, dt)
        orient, s_orient = batched("global_orient", global_orient, 3, dt)
        transl, s_transl = batched("transl", transl, 3, dt)
        single = s_pose and s_betas and s_orient and s_transl
        if single:
            bsz = 1
        else:
            bsz = batch_size([a for a in (pose, betas, orient, transl)
                              if a is not None and a.ndim == 2])
        verts, joints = e.run(pose, betas, orient, transl, bsz, coordinate_major)
        if transl is not None and not e.fold_transl:
            t = transl.reshape(-1, 1, 3)
            verts += t.transpose(0, 2, 1) if coordinate_major else t
            joints += t
        keypoints = None
        if self.tip_vertex_ids is not None:
            tips = (verts[:, :, self.tip_vertex_ids].transpose(0, 2, 1) if coordinate_major
                    else verts[:, self.tip_vertex_ids])
            keypoints = np.concatenate([joints, tips], axis=1)
        if single:
            verts, joints = verts[0], joints[0]
            keypoints = None if keypoints is None else keypoints[0]
        return ForwardOutput(verts, joints, keypoints)

    @cached_property
    def _engine(self) -> Engine:
        return Engine(self)

    def pose_from_pca(self, coeffs: np.ndarray) -> np.ndarray:
        """Hand pose from PCA coefficients: ``coeffs @ hands_components[:n] + hands_mean``.

        coeffs : (B, n) or (n,), n <= 45 -> (B, 45) or (45,). This is smplx's ``use_pca=True,
        flat_hand_mean=False`` convention; pass the result to :meth:`forward`.
        """
        return pose_from_pca(coeffs, self.hands_components, self.hands_mean)

    # ------------------------------------------------------------------ variants
    def astype(self, dtype) -> "HandModel":
        """The same model with float arrays in ``dtype`` (e.g. ``np.float32`` for speed)."""
        dtype = np.dtype(dtype)
        if dtype.kind != "f":
            raise ValueError(f"dtype must be a float type, got {dtype}")
        return dataclasses.replace(self, **{f: getattr(self, f).astype(dtype) for f in _FLOAT_FIELDS})

    def replace(self, **changes) -> "HandModel":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------------- helpers
def pose_from_pca(coeffs, components: np.ndarray, mean: np.ndarray | None) -> np.ndarray:
    """``coeffs @ components[:n] + mean``: (n,) or (B, n), 1 <= n <= 45 -> (45,) or (B, 45).

    components : (45, 45) pose PCA basis (rows); mean : (45,), or None for smplx's
    ``flat_hand_mean=True`` (no mean added). Computed in the dtype of ``components``.
    """
    c = validate.float_array("coeffs", coeffs, None, np.result_type(components.dtype, np.float32))
    if c.ndim not in (1, 2) or not 1 <= c.shape[-1] <= NUM_POSE:
        raise ValueError(f"coeffs: expected shape (n,) or (B, n) with 1 <= n <= {NUM_POSE}, "
                         f"got {c.shape}")
    out = c @ components[: c.shape[-1]]
    return out if mean is None else out + mean


def _common_float_dtype(arrays) -> np.dtype:
    kinds = {np.asarray(a).dtype for a in arrays}
    return np.dtype(np.float32) if kinds == {np.dtype(np.float32)} else np.dtype(np.float64)


def _as_float(name: str, x, dtype) -> np.ndarray:
    try:
        return np.array(validate.float_array(name, x, None, dtype, finite=False), copy=True)
    except ValueError as e:
        raise ModelFormatError(str(e)) from None


def _as_int(name: str, x) -> np.ndarray:
    try:
        a = np.array(x)
    except (TypeError, ValueError) as e:
        raise ModelFormatError(f"{name}: not an integer array ({e})") from None
    if a.dtype.kind not in "iu":
        if a.dtype.kind == "f" and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
            a = a.astype(np.int64)
        else:
            raise ModelFormatError(f"{name}: expected integers, got dtype {a.dtype}")
    return a.astype(np.int64)


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _expect_shape(name: str, a: np.ndarray, shape: tuple) -> None:
    ok = a.ndim == len(shape) and all(s is None or s == n for s, n in zip(shape, a.shape))
    if not ok:
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ModelFormatError(f"{name}: expected shape {want}, got {a.shape}")
