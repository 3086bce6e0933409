"""Operations on built hands: shape, joints, pose, mirroring, correctives.

A hand is an armature object with the ``mano_side`` property and one child mesh. Poses use
MANO's parameters (axis-angle, metres); conversion to bone quaternions is ``mano_core.rig``.
"""

from __future__ import annotations

import bpy
import numpy as np

from . import builder
from .core import mc, naming, rig, validate
from .errors import HandError


# ---------------------------------------------------------------------- finding hands
def is_hand(ob) -> bool:
    return ob is not None and ob.type == "ARMATURE" and naming.SIDE_PROPERTY in ob


def hand_of(ob):
    """The hand armature of ``ob`` (the armature itself or its child mesh), or None."""
    if ob is None:
        return None
    if is_hand(ob):
        return ob
    if ob.parent is not None and is_hand(ob.parent):
        return ob.parent
    return None


def require_hand(ob):
    arm = hand_of(ob)
    if arm is None:
        raise HandError(f"{getattr(ob, 'name', 'nothing')!r} is not a MANO hand "
                        "(select a hand's armature or mesh)")
    return arm


def side_of(arm) -> str:
    return naming.check_side(arm[naming.SIDE_PROPERTY])


def mesh_of(arm):
    for ch in arm.children:
        if ch.type == "MESH" and ch.data.shape_keys is not None:
            return ch
    raise HandError(f"hand {arm.name!r} has no mesh with shape keys")


def other_hand(arm, scene):
    """The hand of the other side in ``scene``: ``MANO.L`` for ``MANO.R`` if present, else any."""
    side = naming.other_side(side_of(arm))
    hands = [ob for ob in scene.objects if is_hand(ob) and ob[naming.SIDE_PROPERTY] == side]
    if not hands:
        raise HandError(f"no {side} hand in the scene")
    preferred = [ob for ob in hands if ob.name == naming.armature_name(side)]
    return (preferred or hands)[0]


def bone_names(arm) -> tuple[str, ...]:
    side = side_of(arm)
    return tuple(naming.bone_name(k, side) for k in range(len(naming.JOINT_NAMES)))


def rest_orientations(arm) -> np.ndarray:
    """Rest orientations B_k (16, 3, 3) of the hand's bones, as Blender stores them."""
    return builder.bone_rest_matrices(arm, bone_names(arm))


def _vector(name: str, x, sizes: tuple[int, ...], max_abs: float | None = None) -> np.ndarray:
    """``x`` as a flat vector of one of ``sizes`` numbers (any nesting), checked by the core."""
    try:
        a = validate.float_array(name, x, max_abs=max_abs)
    except ValueError as e:
        raise HandError(str(e)) from None
    if a.size not in sizes or a.ndim > 2:
        want = " or ".join(str(s) for s in sizes) if len(sizes) < 4 else \
            f"{sizes[0]} to {sizes[-1]}"
        raise HandError(f"{name}: expected {want} numbers, got shape {a.shape}")
    return a.ravel()


# ---------------------------------------------------------------------- shape
def num_betas(arm) -> int:
    return len(arm.data[builder.PROP_JOINT_BETAS])


def get_betas(arm) -> np.ndarray:
    """Current betas: the values of the ``beta_*`` shape keys, (S,)."""
    blocks = mesh_of(arm).data.shape_keys.key_blocks
    return np.array([blocks[naming.beta_key(n)].value for n in range(num_betas(arm))])


def set_betas(arm, betas, *, update=True) -> None:
    """Set the ``beta_*`` shape keys to ``betas`` (S,) and, with ``update``, move the joints."""
    b = _vector("betas", betas, (num_betas(arm),), max_abs=builder.BETA_RANGE)
    blocks = mesh_of(arm).data.shape_keys.key_blocks
    for n, value in enumerate(b):
        blocks[naming.beta_key(n)].value = float(value)
    if update:
        update_joints(arm)


def joints_for(arm, betas) -> np.ndarray:
    """Rest joints J(beta) (16, 3) from the joint basis stored on the armature."""
    basis = np.asarray(arm.data[builder.PROP_JOINT_BASIS], float)
    return mc.lbs.joints_from_basis(basis.reshape(-1, naming.NUM_JOINTS, 3), betas)


def update_joints(arm, context=None, *, force=False) -> bool:
    """Move the bone heads to J(beta) for the current ``beta_*`` values; orientations stay.

    Keeping orientations keeps the rebased correctives valid, so the rig stays exact.
    Returns False when the bones already sit at J(beta) (nothing done).
    """
    context = context or bpy.context
    betas = get_betas(arm)
    applied = np.asarray(arm.data[builder.PROP_JOINT_BETAS], float)
    if not force and applied.shape == betas.shape and np.array_equal(applied, betas):
        return False
    joints = joints_for(arm, betas)
    names = bone_names(arm)
    with _edit_mode(context, arm):
        ebones = arm.data.edit_bones
        for k, name in enumerate(names):
            eb = ebones[name]
            roll = eb.roll
            offset = eb.tail - eb.head
            eb.head = joints[k]
            eb.tail = eb.head + offset
            eb.roll = roll
    arm.data[builder.PROP_JOINT_BETAS] = betas.tolist()
    _sync_panel_betas(arm, betas)
    return True


class _edit_mode:
    """Enter edit mode on ``arm`` and restore the previous mode and active object."""

    def __init__(self, context, arm):
        self.context, self.arm = context, arm

    def __enter__(self):
        vl = self.context.view_layer
        self.previous = vl.objects.active
        self.mode = self.context.mode
        if self.mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        vl.objects.active = self.arm
        self.hidden = self.arm.hide_get()
        self.arm.hide_set(False)  # hidden objects cannot enter edit mode
        bpy.ops.object.mode_set(mode="EDIT")
        return self

    def __exit__(self, *exc):
        bpy.ops.object.mode_set(mode="OBJECT")
        self.arm.hide_set(self.hidden)
        self.context.view_layer.objects.active = self.previous
        back = {"POSE": "POSE", "EDIT_ARMATURE": "EDIT", "EDIT_MESH": "EDIT"}.get(self.mode)
        if back is not None and self.previous is not None:
            bpy.ops.object.mode_set(mode=back)
        return False


def _sync_panel_betas(arm, betas) -> None:
    props = getattr(arm, "mano", None)
    if props is None:
        return
    n = min(len(props.betas), len(betas))
    current = np.array(props.betas[:n])
    if not np.allclose(current, betas[:n], rtol=0, atol=1e-7):
        padded = list(props.betas)
        padded[:n] = [float(v) for v in betas[:n]]
        props.betas = padded  # its update callback finds the joints already placed


def randomize_shape(arm, scale=1.0, seed=None) -> np.ndarray:
    """Normal random betas times ``scale`` (clipped to the slider range); returns them."""
    rng = np.random.default_rng(seed)
    b = np.clip(rng.normal(size=num_betas(arm)) * scale, -builder.BETA_RANGE, builder.BETA_RANGE)
    set_betas(arm, b)
    return b


# ---------------------------------------------------------------------- pose
def pose_from_pca(arm, coeffs) -> np.ndarray:
    """Hand pose (45,) from 1..45 PCA coefficients: ``c @ components[:n] + mean`` (smplx), with
    the PCA basis stored on the armature."""
    n = naming.NUM_POSE
    c = _vector("PCA coefficients", coeffs, tuple(range(1, n + 1)))
    comps = np.asarray(arm.data[builder.PROP_COMPONENTS], float).reshape(n, n)
    mean = np.asarray(arm.data[builder.PROP_MEAN], float)
    return mc.model.pose_from_pca(c, comps, mean)


def set_pose(arm, hand_pose, global_orient=None, transl=None) -> None:
    """Pose the bones from MANO parameters.

    hand_pose : 45 numbers (axis-angle of joints 1..15) or 48 (global orient first);
    global_orient : (3,) or None; transl : (3,) metres or None (zero).
    """
    hp = _vector("hand_pose", hand_pose, (45, 48))
    go = None if global_orient is None else _vector("global_orient", global_orient, (3,))
    if hp.size == 48:
        if go is not None:
            raise HandError("hand_pose has 48 numbers and global_orient is given too")
        hp, go = hp[3:], hp[:3]
    tr = np.zeros(3) if transl is None else _vector("transl", transl, (3,))
    rest = rest_orientations(arm)
    quats = rig.pose_to_bone_quats(hp, go, rest)
    pbones = arm.pose.bones
    for k, name in enumerate(bone_names(arm)):
        pb = pbones[name]
        pb.rotation_mode = "QUATERNION"
        pb.rotation_quaternion = quats[k]
        pb.location = rig.transl_to_wrist_location(tr, rest[0]) if k == 0 else (0.0, 0.0, 0.0)
        pb.scale = (1.0, 1.0, 1.0)


def get_pose(arm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """MANO parameters of the current pose: hand_pose (45,), global_orient (3,), transl (3,)."""
    rest = rest_orientations(arm)
    names = bone_names(arm)
    pbones = arm.pose.bones
    quats = np.array([tuple(pbones[n].rotation_quaternion) for n in names])
    hp, go = rig.bone_quats_to_pose(quats, rest)
    tr = rig.wrist_location_to_transl(np.array(pbones[names[0]].location), rest[0])
    return hp, go, tr


def reset_pose(arm) -> None:
    set_pose(arm, np.zeros(45))


def mirror_pose_to(src, dst, *, shape=True) -> None:
    """Give ``dst`` the mirror image of ``src``'s pose (and, with ``shape``, its betas)."""
    if side_of(src) == side_of(dst):
        raise HandError(f"{src.name!r} and {dst.name!r} are both {side_of(src)} hands")
    hp, go, tr = get_pose(src)
    if shape and num_betas(src) == num_betas(dst):
        set_betas(dst, get_betas(src))
    mirrored = mc.HandParams(get_betas(src), hp, go, tr, side_of(src)).mirrored()
    set_pose(dst, mirrored.hand_pose[0], mirrored.global_orient[0], mirrored.transl[0])


# ---------------------------------------------------------------------- correctives
def corrective_fcurves(arm) -> list:
    """The 135 driver F-curves of the corrective shape keys, in feature order."""
    key = mesh_of(arm).data.shape_keys
    by_path = {fc.data_path: fc for fc in key.animation_data.drivers} if key.animation_data else {}
    out = []
    for name in naming.corrective_keys():
        fc = by_path.get(f'key_blocks["{name}"].value')
        if fc is None:
            raise HandError(f"hand {arm.name!r} lacks the driver of {name}")
        out.append(fc)
    return out


def correctives_enabled(arm) -> bool:
    return not all(fc.mute for fc in corrective_fcurves(arm))


def set_correctives(arm, enabled: bool) -> None:
    """Mute or unmute the corrective drivers; muted correctives are also zeroed and muted."""
    blocks = mesh_of(arm).data.shape_keys.key_blocks
    for name, fc in zip(naming.corrective_keys(), corrective_fcurves(arm)):
        fc.mute = not enabled
        kb = blocks[name]
        kb.mute = not enabled
        if not enabled:
            kb.value = 0.0
