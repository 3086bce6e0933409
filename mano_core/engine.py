"""Fast evaluation of ``HandModel.forward``: the same mathematics as :mod:`mano_core.lbs`,
arranged for few numpy calls.

Why it is fast:

- Joints are renumbered by depth in the kinematic tree (wrist, then the first joint of every
  finger, ...), so each level of the chain is one product over a contiguous block. Weights,
  pose blend shapes and rest joints are permuted once to match; outputs return in MANO order.
- One coefficient vector ``c = [R - I of joints 1..15 | 1 | betas]`` turns the template, shape
  and pose blend shapes into a single matrix product, and ``[1 | betas | transl]`` gives every
  rest joint, bone offset and skinning matrix from one more.
- Rotations come from unit quaternions: ``R`` and ``R - I`` are quadratic forms of ``q``, so
  both are one product of the quaternion outer products with a constant matrix.
- ``transl`` moves the root of the chain; since weights sum to 1 this equals adding it to
  every output point (models whose weight rows are further than ``16 eps`` from 1 add it after).
- Skinning keeps coordinates in rows of length 3V and pairs each blended matrix entry with the
  coordinate it multiplies by cyclic shifts, so the per-vertex 3x4 product is one einsum.
- One hand (B = 1) reuses per-thread buffers whose views are built once.

Shapes: B hands, V vertices, S shape components, 16 joints, ``V3 = 3 V``.
"""

from __future__ import annotations

import threading

import numpy as np

from .lbs import joint_depths
from .naming import NUM_JOINTS, NUM_POSE_FEATURES
from .quaternion import R_MINUS_I

_CHUNK = 64  # hands skinned together: keeps the (B, 12, V) blended matrices in cache


def tiny_angle(dtype) -> float:
    """The 4th component of each axis-angle row: keeps ``|aa| > 0`` so ``sin(h) / h`` is defined.

    Its half, squared, must stay a normal number of ``dtype`` (the batched path sums squares;
    1e-30 underflowed to 0 in float32 and gave NaN), and it must be far too small to change
    ``sin(h) / h`` or ``cos(h)`` of any angle: ``4 sqrt(finfo.tiny)``, 4.3e-19 in float32.
    """
    return 4.0 * float(np.sqrt(np.finfo(dtype).tiny))


def _quaternion_maps() -> tuple[np.ndarray, np.ndarray]:
    """``(16, 9)``: vec(q q^T) -> vec(R - I); ``(16, 12)``: vec(q q^T) -> top 3x4 of [R | 0]."""
    rmi = R_MINUS_I
    top = np.zeros((4, 4, 3, 4))
    top[..., :3] = rmi
    for i in range(3):  # R = (R - I) + |q|^2 I
        for a in range(4):
            top[a, a, i, i] += 1
    return rmi.reshape(16, 9), top.reshape(16, 12)


_QMAP_RMI, _QMAP_TOP = _quaternion_maps()
# Row d of the blended matrices pairs entry (i, (i + d) % 3) with coordinate (i + d) % 3; the
# last three rows are the translations. Columns index the 3x4 top of a joint matrix (4 i + k).
_SHIFT_COLS = np.array([4 * i + (i + d) % 3 for d in range(3) for i in range(3)]
                       + [4 * i + 3 for i in range(3)])


class Engine:
    """Constants of one model for :meth:`evaluate` (built once per model, read-only)."""

    def __init__(self, model) -> None:
        dt = model.dtype
        v, s = model.num_verts, model.num_betas
        parents = np.asarray(model.parents)
        depth = joint_depths(parents)
        order = np.argsort(depth, kind="stable")  # order[n]: the joint at internal position n
        inv = np.argsort(order)
        self.dtype, self.num_verts, self.num_betas = dt, v, s
        self.order, self.inv = order, inv
        # per level: (children block, parents block or index array) in internal numbering
        dsorted = depth[order]
        int_parent = inv[parents[order[1:]]]  # parent of internal joint n (n >= 1), internal
        self.levels = []
        for d in range(1, dsorted.max() + 1):
            kids = np.flatnonzero(dsorted == d)
            pars = int_parent[kids - 1]
            ks = slice(int(kids[0]), int(kids[-1]) + 1)
            if np.all(pars == pars[0]):
                ps = slice(int(pars[0]), int(pars[0]) + 1)  # broadcast one parent
            elif np.all(np.diff(pars) == 1):
                ps = slice(int(pars[0]), int(pars[-1]) + 1)
            else:
                ps = pars
            self.levels.append((ks, ps))
        # MANO's hand_pose is finger-major (5 fingers x 3 joints); internally it is depth-major.
        self.finger_major = bool(np.array_equal(order[1:], np.arange(1, 16).reshape(5, 3).T.ravel()))
        self.pose_index = order[1:] - 1  # internal joint n >= 1 takes hand_pose joint order[n] - 1

        # coefficient layout of one hand's row in the work buffer
        self.n_rmi = NUM_POSE_FEATURES
        self.one = self.n_rmi
        self.nc = self.one + 1 + s  # [R - I | 1 | betas]
        self.tr = self.nc  # transl follows the betas: [1 | betas | transl] drives the joints
        self.aa = self.nc + 3  # 16 x 4 axis-angle rows, 4th column tiny_angle
        self.width = self.aa + 4 * NUM_JOINTS
        row = np.zeros(self.width, dt)
        row[self.one] = 1
        row[self.aa:].reshape(NUM_JOINTS, 4)[:, 3] = tiny_angle(dt)
        self.row0 = row

        pose_rows = model._blend_dirs[s:].reshape(15, 9, 3 * v)[order[1:] - 1].reshape(-1, 3 * v)
        self.blend = np.ascontiguousarray(np.concatenate(
            [pose_rows, model._soa[0].reshape(1, -1), model._blend_dirs[:s]]).astype(dt))
        self.weights_t = np.ascontiguousarray(model._soa[1][order])  # (16, V), internal rows

        # [1 | betas | transl] -> bone offsets (16, 3) and per-joint [I -J; 0 1] (16, 4, 4)
        j0, jd = model._joint_basis
        rest = np.concatenate([j0.reshape(1, -1), jd]).reshape(1 + s, NUM_JOINTS, 3)[:, order]
        offsets = np.zeros((4 + s, NUM_JOINTS, 3))
        offsets[:1 + s] = rest
        offsets[:1 + s, 1:] -= rest[:, int_parent]
        sums = model.weights.sum(axis=1)
        self.fold_transl = bool(np.abs(sums - 1).max() <= 16 * np.finfo(dt).eps)
        if self.fold_transl:
            offsets[1 + s:, 0] = np.eye(3)  # transl moves the root
        unshift = np.zeros((4 + s, NUM_JOINTS, 4, 4))
        unshift[0, :, [0, 1, 2, 3], [0, 1, 2, 3]] = 1
        unshift[:1 + s, :, :3, 3] = -rest
        self.joint_map = np.ascontiguousarray(np.concatenate(
            [offsets.reshape(4 + s, -1), unshift.reshape(4 + s, -1)], axis=1).astype(dt))
        self.qmap_rmi = _QMAP_RMI.astype(dt)
        self.qmap_top = _QMAP_TOP.astype(dt)
        self._local = threading.local()

    # ------------------------------------------------------------------ workspace
    def workspace(self, b: int) -> "_Workspace":
        """Buffers for b <= _CHUNK hands; those for 1 and _CHUNK hands are kept per thread."""
        if b == 1:
            ws = getattr(self._local, "one", None)
            if ws is None:
                ws = self._local.one = _Workspace(self, 1)
            return ws
        if b == _CHUNK:
            ws = getattr(self._local, "chunk", None)
            if ws is None:
                ws = self._local.chunk = _Workspace(self, b)
            return ws
        return _Workspace(self, b)

    def run(self, pose, betas, orient, transl, b: int,
            coordinate_major: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Posed vertices (b, V, 3), or (b, 3, V) with ``coordinate_major``, and joints
        (b, 16, 3), MANO order.

        pose (45,) or (B, 45); betas (S,) or (B, S); orient, transl (3,) or (B, 3); each may be
        None (zeros) and any may have batch size 1. ``b`` is the common batch size. Raises
        ValueError naming an input that holds NaN or inf.
        """
        if b == 1:
            w = self.workspace(1)
            self._load(w, pose, betas, orient, transl)
            return self.evaluate(w, 1, coordinate_major=coordinate_major)
        shape = (b, 3, self.num_verts) if coordinate_major else (b, self.num_verts, 3)
        verts = np.empty(shape, self.dtype)
        joints = np.empty((b, NUM_JOINTS, 3), self.dtype)
        for lo in range(0, b, _CHUNK):  # chunks keep every buffer in cache
            hi = min(lo + _CHUNK, b)
            part = [x if x is None or x.ndim == 1 or len(x) == 1 else x[lo:hi]
                    for x in (pose, betas, orient, transl)]
            w = self.workspace(hi - lo)
            self._load(w, *part)
            self.evaluate(w, hi - lo, verts[lo:hi], joints[lo:hi], coordinate_major)
        return verts, joints

    def _load(self, w: "_Workspace", pose, betas, orient, transl) -> None:
        """Write one chunk's inputs into ``w.buf``: every input, since buffers are reused."""
        if self.finger_major:
            w.pose[...] = pose.reshape(-1, 5, 3, 3)
        else:
            w.pose[...] = pose.reshape(-1, NUM_JOINTS - 1, 3)[:, self.pose_index]
        w.betas[...] = 0 if betas is None else betas
        w.orient[...] = 0 if orient is None else orient
        w.transl[...] = 0 if transl is None else transl
        if not np.isfinite(w.inputs).all():
            for name, x in (("hand_pose", pose), ("betas", betas), ("global_orient", orient),
                            ("transl", transl)):
                if x is not None and not np.isfinite(x).all():
                    raise ValueError(f"{name}: contains NaN or infinite values")

    def __getstate__(self):
        state = self.__dict__.copy()
        state.pop("_local")
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._local = threading.local()

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, w: "_Workspace", b: int, verts=None, joints=None,
                 coordinate_major: bool = False):
        """Posed vertices (b, V, 3) (or (b, 3, V)) and joints (b, 16, 3) of the inputs in
        ``w.buf``, b <= _CHUNK. Writes into ``verts`` and ``joints`` when given, else returns
        new arrays.
        """
        batched = b > 1
        # unit quaternions q = (cos h, sin(h) / h * aa / 2), h = |aa| / 2
        np.multiply(w.aa, 0.5, out=w.hv)
        if batched:
            np.sqrt(np.add.reduce(w.hv * w.hv, axis=-1, keepdims=True), out=w.h)
        else:
            np.hypot.reduce(w.hv, axis=-1, keepdims=True, out=w.h)
        np.cos(w.h, out=w.q_w)
        np.sin(w.h, out=w.s)
        np.divide(w.s, w.h, out=w.s)
        np.multiply(w.hv3, w.s, out=w.q_v)
        (np.multiply if batched else np.matmul)(w.q_col, w.q_row, out=w.qq)  # outer products
        np.matmul(w.qq_rest, self.qmap_rmi, out=w.rmi)  # pose features, into the coefficients
        np.matmul(w.qq16, self.qmap_top, out=w.local_top)  # local [R | .] of every joint
        np.matmul(w.joint_in, self.joint_map, out=w.jm)
        w.local_t[...] = w.offsets
        # chain: global transforms, one product per depth
        w.glob_root[...] = w.local_root
        for par, loc, out in w.chain:
            if par.dtype.kind != "f":  # parents not in one block: gather them
                par = w.glob[:, par]
            np.matmul(par, loc, out=out)
        if joints is None:
            joints = w.glob_t[:, self.inv]
        else:
            np.take(w.glob_t, self.inv, axis=1, out=joints)
        # skinning matrices A = G [I -J; 0 1], columns in the shifted order
        np.matmul(w.glob_top, w.unshift, out=w.skin_mats)
        if verts is None:
            shape = (b, 3, self.num_verts) if coordinate_major else (b, self.num_verts, 3)
            verts = np.empty(shape, self.dtype)
        shifted = w.skin_mats.reshape(b, NUM_JOINTS, 12)[:, :, _SHIFT_COLS]
        if not batched:  # one hand: 2-D products into the kept buffers
            np.matmul(w.coeffs1, self.blend, out=w.vp1)  # posed rest mesh (3V,)
            w.vp_tail[...] = w.vp_head  # [x y z x y]: rows shifted by d start at d V
            np.matmul(shifted[0].T, self.weights_t, out=w.blended1)  # (12, V)
            np.einsum("dn,dn->n", w.blended_rot1, w.vp_rows[0], out=w.sum1)
            w.sum1 += w.blended_tr1
            if coordinate_major:
                verts[0] = w.sum1.reshape(3, -1)
            else:
                for c, row in enumerate(w.sum_rows1):  # per-coordinate copies into (V, 3)
                    verts[0, :, c] = row
            return verts, joints
        v, v3 = self.num_verts, 3 * self.num_verts
        ext = w.vp_ext
        np.matmul(w.coeffs, self.blend, out=ext[:, :v3])  # posed rest mesh (b, 3V)
        ext[:, v3:] = ext[:, :2 * v]
        blended = np.matmul(shifted.transpose(0, 2, 1), self.weights_t)  # (b, 12, V)
        blended = blended.reshape(b, 4, v3)
        np.einsum("bdn,bdn->bn", blended[:, :3], w.vp_rows, out=w.sum)
        w.sum += blended[:, 3]
        out3 = w.sum.reshape(b, 3, v)
        if coordinate_major:
            verts[...] = out3
        else:
            for c in range(3):
                verts[:, :, c] = out3[:, c]
        return verts, joints


class _Workspace:
    """Work buffers for b hands and the views ``Engine.evaluate`` writes through."""

    def __init__(self, e: Engine, b: int) -> None:
        dt, nj = e.dtype, NUM_JOINTS
        self.buf = buf = np.repeat(e.row0[None], b, axis=0)
        self.betas = buf[:, e.one + 1:e.nc]
        self.transl = buf[:, e.tr:e.tr + 3]
        self.aa = _view(buf[:, e.aa:], (b, nj, 4))
        self.orient = self.aa[:, 0, :3]
        if e.finger_major:  # hand_pose (b, 5, 3, 3) lands in depth-major rows by a strided view
            self.pose = _view(self.aa[:, 1:, :3], (b, 3, 5, 3)).transpose(0, 2, 1, 3)
        else:
            self.pose = self.aa[:, 1:, :3]
        self.inputs = buf[:, e.one:]
        self.coeffs = buf[:, :e.nc]
        self.joint_in = buf[:, e.one:e.tr + 3]
        self.hv = np.empty((b, nj, 4), dt)
        self.hv3 = self.hv[..., :3]
        self.h = np.empty((b, nj, 1), dt)
        self.s = np.empty((b, nj, 1), dt)
        q = np.empty((b, nj, 4), dt)
        self.q_w, self.q_v = q[..., :1], q[..., 1:]
        self.q_col, self.q_row = q[..., :, None], q[..., None, :]
        self.qq = np.empty((b, nj, 4, 4), dt)
        self.qq16 = _view(self.qq, (b, nj, 16))
        self.qq_rest = self.qq16[:, 1:]
        self.rmi = _view(buf[:, :e.n_rmi], (b, nj - 1, 9))
        local = np.zeros((b, nj, 4, 4), dt)
        local[..., 3, 3] = 1
        self.local_top = _view(local[:, :, :3], (b, nj, 12))
        self.local_t = local[:, :, :3, 3]
        self.local_root = local[:, 0]
        self.jm = np.empty((b, e.joint_map.shape[1]), dt)
        self.offsets = _view(self.jm[:, :3 * nj], (b, nj, 3))
        self.unshift = _view(self.jm[:, 3 * nj:], (b, nj, 4, 4))
        glob = np.empty((b, nj, 4, 4), dt)
        self.glob_root = glob[:, 0]
        self.glob = glob
        # (parents: a view, or an index array to gather, children's local, children's global)
        self.chain = [(glob[:, ps] if isinstance(ps, slice) else ps, local[:, ks], glob[:, ks])
                      for ks, ps in e.levels]
        self.glob_t = glob[:, :, :3, 3]
        self.glob_top = glob[:, :, :3]
        self.skin_mats = np.empty((b, nj, 3, 4), dt)
        v = e.num_verts
        self.vp_ext = np.empty((b, 5 * v), dt)
        item = self.vp_ext.itemsize
        self.vp_rows = np.ndarray((b, 3, 3 * v), dt, self.vp_ext, 0,
                                  (5 * v * item, v * item, item))
        self.sum = np.empty((b, 3 * v), dt)
        if b == 1:
            self.coeffs1 = self.coeffs[0]
            self.vp1 = self.vp_ext[0, :3 * v]
            self.vp_head, self.vp_tail = self.vp_ext[0, :2 * v], self.vp_ext[0, 3 * v:]
            self.blended1 = np.empty((12, v), dt)
            flat = self.blended1.reshape(-1)
            self.blended_rot1 = _view(flat[:9 * v], (3, 3 * v))
            self.blended_tr1 = flat[9 * v:]
            self.sum1 = self.sum[0]
            self.sum_rows1 = [self.sum1[c * v:(c + 1) * v] for c in range(3)]


def _view(a: np.ndarray, shape: tuple) -> np.ndarray:
    """``a`` reshaped without copying (raises if a copy would be needed): writes must land in ``a``."""
    v = a.reshape(shape)
    if v.__array_interface__["data"][0] != a.__array_interface__["data"][0] or v.base is None:
        raise ValueError(f"cannot view an array of shape {a.shape} as {shape} without a copy")
    return v
