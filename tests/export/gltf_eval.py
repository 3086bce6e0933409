"""Independent numpy evaluator of a skinned, morphed, animated glTF 2.0 asset.

Reads everything from the file with ``pygltflib`` (no Blender): accessors (strided and
sparse), node TRS hierarchy, skins (inverse bind matrices, JOINTS_n/WEIGHTS_n), morph
targets and animation samplers (STEP, LINEAR with quaternion slerp, CUBICSPLINE).
Positions come out in glTF's frame (+Y up); ``gltf_to_blender`` converts to Z-up.

Glossary: V vertices, N nodes, J joints of the skin, K morph targets.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass

import numpy as np
import pygltflib

_COMPONENT_DTYPES = {
    5120: np.int8, 5121: np.uint8, 5122: np.int16,
    5123: np.uint16, 5125: np.uint32, 5126: np.float32,
}
_TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

#: glTF (+Y up) -> Blender (+Z up): (x, y, z)_blender = (x, -z, y)_gltf.
GLTF_TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def gltf_to_blender(points: np.ndarray) -> np.ndarray:
    """Map ``(..., 3)`` points from glTF's Y-up frame to Blender's Z-up frame."""
    return points @ GLTF_TO_BLENDER.T


def _buffer_bytes(gltf: pygltflib.GLTF2, index: int) -> bytes:
    buf = gltf.buffers[index]
    if buf.uri is None:
        blob = gltf.binary_blob()
        if blob is None:
            raise ValueError("GLB buffer without a binary chunk")
        return blob
    if buf.uri.startswith("data:"):
        return base64.b64decode(buf.uri.split(",", 1)[1])
    raise ValueError(f"external buffer {buf.uri!r} not supported")


def _read_view(gltf, view_index, offset, count, dtype, ncomp) -> np.ndarray:
    """``(count, ncomp)`` elements of a buffer view, honouring its byteStride."""
    view = gltf.bufferViews[view_index]
    data = _buffer_bytes(gltf, view.buffer)
    start = (view.byteOffset or 0) + offset
    item = np.dtype(dtype).itemsize * ncomp
    stride = view.byteStride or item
    if stride == item:
        flat = np.frombuffer(data, dtype=dtype, count=count * ncomp, offset=start)
        return flat.reshape(count, ncomp).copy()
    rows = [np.frombuffer(data, dtype=dtype, count=ncomp, offset=start + r * stride)
            for r in range(count)]
    return np.array(rows).reshape(count, ncomp)


def _normalize(values: np.ndarray, dtype) -> np.ndarray:
    """Decode normalized integers as the glTF spec says."""
    info = np.iinfo(dtype)
    if info.min < 0:
        return np.maximum(values / info.max, -1.0)
    return values / info.max


def read_accessor(gltf: pygltflib.GLTF2, index: int) -> np.ndarray:
    """An accessor as a ``(count, ncomp)`` float64 array (ints stay ints unless normalized)."""
    acc = gltf.accessors[index]
    dtype = _COMPONENT_DTYPES[acc.componentType]
    ncomp = _TYPE_SIZES[acc.type]
    if acc.bufferView is not None:
        out = _read_view(gltf, acc.bufferView, acc.byteOffset or 0, acc.count, dtype, ncomp)
    else:
        out = np.zeros((acc.count, ncomp), dtype=dtype)
    if acc.sparse is not None and acc.sparse.count > 0:
        sp = acc.sparse
        idx = _read_view(gltf, sp.indices.bufferView, sp.indices.byteOffset or 0, sp.count,
                         _COMPONENT_DTYPES[sp.indices.componentType], 1)[:, 0]
        vals = _read_view(gltf, sp.values.bufferView, sp.values.byteOffset or 0, sp.count,
                          dtype, ncomp)
        out = out.copy()
        out[idx.astype(np.int64)] = vals
    if acc.normalized:
        return _normalize(out.astype(np.float64), dtype)
    if dtype == np.float32:
        return out.astype(np.float64)
    return out


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` unit quaternions in glTF order (x, y, z, w) -> ``(..., 3, 3)`` rotations."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def trs_matrix(t, r, s) -> np.ndarray:
    """4x4 matrix ``T · R · S`` from translation (3,), quaternion xyzw (4,), scale (3,)."""
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(np.asarray(r, float)) * np.asarray(s, float)[None, :]
    m[:3, 3] = t
    return m


def _slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - u) * th) * q0 + np.sin(u * th) * q1) / np.sin(th)


@dataclass
class Channel:
    """One animation channel: node, path, keyframe times ``(T,)``, values ``(T, C)``."""
    node: int
    path: str
    times: np.ndarray
    values: np.ndarray
    interpolation: str

    def sample(self, t: float) -> np.ndarray:
        """Value ``(C,)`` at time ``t`` (clamped to the keyframe range)."""
        times, vals = self.times, self.values
        cubic = self.interpolation == "CUBICSPLINE"
        if cubic:  # (in-tangent, value, out-tangent) triplets
            vals = vals.reshape(len(times), 3, -1)
            a, v, b = vals[:, 0], vals[:, 1], vals[:, 2]
        else:
            v = vals
        if t <= times[0]:
            return v[0].copy()
        if t >= times[-1]:
            return v[-1].copy()
        k = int(np.searchsorted(times, t, side="right") - 1)
        dt = times[k + 1] - times[k]
        u = (t - times[k]) / dt
        if self.interpolation == "STEP":
            return v[k].copy()
        if cubic:
            u2, u3 = u * u, u * u * u
            out = ((2 * u3 - 3 * u2 + 1) * v[k] + (u3 - 2 * u2 + u) * dt * b[k]
                   + (-2 * u3 + 3 * u2) * v[k + 1] + (u3 - u2) * dt * a[k + 1])
            return out / np.linalg.norm(out) if self.path == "rotation" else out
        if self.path == "rotation":
            return _slerp(v[k], v[k + 1], u)
        return (1 - u) * v[k] + u * v[k + 1]


class GltfAsset:
    """A loaded glTF file and the evaluation of its (single) skinned mesh.

    Parameters
    ----------
    path : str
        A ``.glb`` or ``.gltf`` file with embedded buffers.
    """

    def __init__(self, path: str):
        self.gltf = pygltflib.GLTF2().load(str(path))
        g = self.gltf
        self.parent = np.full(len(g.nodes), -1, dtype=np.int64)
        for i, node in enumerate(g.nodes):
            for c in node.children or []:
                self.parent[c] = i

    # ---- static data -------------------------------------------------------------------
    def skinned_mesh_node(self) -> int:
        """Index of the one node with both a mesh and a skin."""
        nodes = [i for i, n in enumerate(self.gltf.nodes)
                 if n.mesh is not None and n.skin is not None]
        if len(nodes) != 1:
            raise ValueError(f"expected one skinned mesh node, found {len(nodes)}")
        return nodes[0]

    def rest_trs(self, node: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rest translation (3,), rotation xyzw (4,), scale (3,) of a node."""
        n = self.gltf.nodes[node]
        if n.matrix is not None and not np.allclose(np.reshape(n.matrix, (4, 4)), np.eye(4)):
            raise ValueError("node matrices are not supported by this evaluator; use TRS")
        t = np.array(n.translation if n.translation is not None else [0, 0, 0], float)
        r = np.array(n.rotation if n.rotation is not None else [0, 0, 0, 1], float)
        s = np.array(n.scale if n.scale is not None else [1, 1, 1], float)
        return t, r, s

    def primitive(self, node: int | None = None):
        node = self.skinned_mesh_node() if node is None else node
        prims = self.gltf.meshes[self.gltf.nodes[node].mesh].primitives
        if len(prims) != 1:
            raise ValueError(f"expected one primitive, found {len(prims)}")
        return prims[0]

    def positions(self) -> np.ndarray:
        """Base POSITION ``(V, 3)``."""
        return read_accessor(self.gltf, self.primitive().attributes.POSITION)

    def triangles(self) -> np.ndarray:
        """Triangle vertex indices ``(F, 3)`` of the skinned mesh's primitive."""
        prim = self.primitive()
        if prim.mode not in (None, 4):
            raise ValueError(f"primitive mode {prim.mode} is not TRIANGLES")
        return read_accessor(self.gltf, prim.indices).reshape(-1, 3).astype(np.int64)

    def morph_positions(self) -> np.ndarray:
        """Morph target POSITION displacements ``(K, V, 3)``."""
        prim = self.primitive()
        targets = prim.targets or []
        v = self.positions().shape[0]
        out = np.zeros((len(targets), v, 3))
        for k, tgt in enumerate(targets):
            acc = tgt.get("POSITION") if isinstance(tgt, dict) else getattr(tgt, "POSITION", None)
            if acc is not None:
                out[k] = read_accessor(self.gltf, acc)
        return out

    def target_names(self) -> list[str]:
        mesh = self.gltf.meshes[self.gltf.nodes[self.skinned_mesh_node()].mesh]
        extras = mesh.extras or {}
        return list(extras.get("targetNames", []))

    def default_weights(self) -> np.ndarray:
        """Morph weights ``(K,)``: node.weights, else mesh.weights, else zeros."""
        node = self.gltf.nodes[self.skinned_mesh_node()]
        k = len(self.primitive().targets or [])
        w = getattr(node, "weights", None) or self.gltf.meshes[node.mesh].weights
        return np.array(w if w else np.zeros(k), float)

    def skin_influences(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint indices ``(V, 4n)`` (into ``skin.joints``) and weights ``(V, 4n)``."""
        attrs = self.primitive().attributes
        joints, weights = [], []
        for n in range(8):
            j = getattr(attrs, f"JOINTS_{n}", None)
            w = getattr(attrs, f"WEIGHTS_{n}", None)
            if j is None:
                break
            joints.append(read_accessor(self.gltf, j).astype(np.int64))
            weights.append(read_accessor(self.gltf, w))
        return np.concatenate(joints, 1), np.concatenate(weights, 1)

    def skin(self):
        return self.gltf.skins[self.gltf.nodes[self.skinned_mesh_node()].skin]

    def inverse_bind_matrices(self) -> np.ndarray:
        """``(J, 4, 4)`` inverse bind matrices (column-major in the file)."""
        flat = read_accessor(self.gltf, self.skin().inverseBindMatrices)
        return flat.reshape(-1, 4, 4).transpose(0, 2, 1)

    # ---- animation ---------------------------------------------------------------------
    def channels(self, animation: int = 0) -> list[Channel]:
        anim = self.gltf.animations[animation]
        out = []
        for ch in anim.channels:
            s = anim.samplers[ch.sampler]
            out.append(Channel(ch.target.node, ch.target.path,
                               read_accessor(self.gltf, s.input)[:, 0],
                               read_accessor(self.gltf, s.output),
                               s.interpolation or "LINEAR"))
        return out

    def world_matrices(self, t: float | None = None, animation: int = 0) -> np.ndarray:
        """``(N, 4, 4)`` global node matrices at time ``t`` (rest when ``t`` is None)."""
        n = len(self.gltf.nodes)
        trs = [list(self.rest_trs(i)) for i in range(n)]
        if t is not None and self.gltf.animations:
            slot = {"translation": 0, "rotation": 1, "scale": 2}
            for ch in self.channels(animation):
                if ch.path in slot:
                    trs[ch.node][slot[ch.path]] = ch.sample(t)
        local = np.stack([trs_matrix(*trs[i]) for i in range(n)])
        world = np.zeros_like(local)
        done = np.zeros(n, bool)

        def solve(i):
            if not done[i]:
                p = self.parent[i]
                world[i] = local[i] if p < 0 else solve(p) @ local[i]
                done[i] = True
            return world[i]

        for i in range(n):
            solve(i)
        return world

    def morph_weights(self, t: float | None = None, animation: int = 0) -> np.ndarray:
        """Morph weights ``(K,)`` of the skinned mesh at time ``t``."""
        w = self.default_weights()
        node = self.skinned_mesh_node()
        if t is not None and self.gltf.animations:
            for ch in self.channels(animation):
                if ch.path == "weights" and ch.node == node:
                    # each keyframe holds K weights (3 K with cubic-spline tangents)
                    per_key = 3 if ch.interpolation == "CUBICSPLINE" else 1
                    values = ch.values.reshape(len(ch.times) * per_key, len(w))
                    w = Channel(ch.node, ch.path, ch.times, values, ch.interpolation).sample(t)
        return w

    def evaluate(self, t: float | None = None, animation: int = 0) -> np.ndarray:
        """Skinned, morphed vertex positions ``(V, 3)`` in glTF world space at time ``t``.

        Per the spec the skinned mesh node's own transform is ignored: each vertex is
        ``Σ_i w_i · world(joint_i) · IBM_i · (p + Σ_k weight_k · d_k)``.
        """
        p = self.positions() + np.einsum("k,kvc->vc", self.morph_weights(t, animation),
                                         self.morph_positions())
        world = self.world_matrices(t, animation)
        joint_nodes = np.asarray(self.skin().joints)
        mats = world[joint_nodes] @ self.inverse_bind_matrices()     # (J, 4, 4)
        idx, wts = self.skin_influences()                             # (V, 4n)
        ph = np.concatenate([p, np.ones((len(p), 1))], 1)              # (V, 4)
        per = np.einsum("vnab,vb->vna", mats[idx], ph)[..., :3]        # (V, 4n, 3)
        return np.einsum("vn,vna->va", wts, per)
