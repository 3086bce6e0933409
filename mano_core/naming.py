"""Names of MANO joints, bones, shape keys and properties, in one place.

Pure functions and constants; used by the core, the CLI and the Blender add-on.
"""

from __future__ import annotations

#: The 16 MANO joints in model order (note: pinky before ring).
JOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "index1", "index2", "index3",
    "middle1", "middle2", "middle3",
    "pinky1", "pinky2", "pinky3",
    "ring1", "ring2", "ring3",
    "thumb1", "thumb2", "thumb3",
)

#: Parent of each joint (-1 for the wrist).
PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14)

#: Fingertips, in the order they follow the 16 joints in the 21 keypoints.
TIP_NAMES: tuple[str, ...] = ("thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip")

#: The 21 keypoints returned by ``HandModel.keypoints``: 16 joints, then 5 fingertips.
KEYPOINT_NAMES: tuple[str, ...] = JOINT_NAMES + TIP_NAMES

#: Fingertip vertex ids used by smplx for MANO's topology (778 vertices), order as TIP_NAMES.
SMPLX_TIP_VERTEX_IDS: tuple[int, ...] = (744, 320, 443, 554, 671)
#: Fingertip vertex ids used by manopth for MANO's right hand, order as TIP_NAMES.
MANOPTH_TIP_VERTEX_IDS: tuple[int, ...] = (745, 317, 444, 556, 673)

SIDES: tuple[str, ...] = ("right", "left")

#: Custom property on Blender objects holding the side.
SIDE_PROPERTY = "mano_side"

NUM_JOINTS = len(JOINT_NAMES)  # 16: the wrist and 3 per digit
NUM_POSE = 3 * (NUM_JOINTS - 1)  # 45 axis-angle numbers of joints 1..15 (hand_pose)
NUM_POSE_FEATURES = 9 * (NUM_JOINTS - 1)  # 135 pose-corrective features, (R_k - I) of joints 1..15
NUM_BETAS = 10  # shape components of MANO (and of the bundled hand)
MAX_ABS_BETA = 10.0  # Blender caps shape-key sliders (the betas of a rigged hand) at +-10
NUM_KEYPOINTS = len(KEYPOINT_NAMES)  # 21


def check_side(side: str) -> str:
    """Return ``side`` lower-cased, or raise ``ValueError`` if it is not right/left."""
    s = str(side).lower()
    if s not in SIDES:
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return s


def other_side(side: str) -> str:
    return "left" if check_side(side) == "right" else "right"


def side_suffix(side: str) -> str:
    """``'.R'`` for the right hand, ``'.L'`` for the left (Blender's convention)."""
    return ".R" if check_side(side) == "right" else ".L"


def bone_name(joint: int | str, side: str) -> str:
    """Bone / vertex-group name of a joint, e.g. ``bone_name(1, 'right') == 'index1.R'``."""
    name = JOINT_NAMES[joint] if isinstance(joint, int) else joint
    if name not in JOINT_NAMES:
        raise ValueError(f"unknown joint {joint!r}")
    return name + side_suffix(side)


def armature_name(side: str) -> str:
    """``'MANO.R'`` or ``'MANO.L'``."""
    return "MANO" + side_suffix(side)


def mesh_name(side: str) -> str:
    """``'MANO_mesh.R'`` or ``'MANO_mesh.L'``."""
    return "MANO_mesh" + side_suffix(side)


def beta_key(n: int) -> str:
    """Shape-key name of shape component ``n``: ``'beta_00'`` ... ``'beta_09'``."""
    return f"beta_{n:02d}"


def corrective_key(feature: int) -> str:
    """Shape-key name of pose corrective ``feature`` (0..134).

    Feature ``9 (k - 1) + 3 i + j`` multiplies entry ``(i, j)`` of ``Q_k - I``, where ``Q_k``
    is the rotation matrix of bone ``k`` (1..15) in its own rest frame. Name:
    ``'pc_<joint>_<i><j>'``, e.g. ``'pc_index1_01'``.
    """
    if not 0 <= feature < NUM_POSE_FEATURES:
        raise ValueError(f"pose feature must be in 0..134, got {feature}")
    k, rest = divmod(feature, 9)
    i, j = divmod(rest, 3)
    return f"pc_{JOINT_NAMES[k + 1]}_{i}{j}"


def corrective_keys() -> tuple[str, ...]:
    """All 135 corrective shape-key names in feature order."""
    return tuple(corrective_key(f) for f in range(NUM_POSE_FEATURES))
