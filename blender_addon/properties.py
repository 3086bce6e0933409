"""Per-hand settings shown in the panel: live betas and the correctives toggle."""

import bpy
from bpy.props import BoolProperty, FloatVectorProperty

from . import hand
from .core import naming

NUM_SLIDERS = 10


def _betas_changed(self, context):
    arm = self.id_data
    if not hand.is_hand(arm):
        return
    blocks = hand.mesh_of(arm).data.shape_keys.key_blocks
    for n in range(min(NUM_SLIDERS, hand.num_betas(arm))):
        blocks[naming.beta_key(n)].value = self.betas[n]
    hand.update_joints(arm, context)


def _correctives_changed(self, context):
    arm = self.id_data
    if hand.is_hand(arm):
        hand.set_correctives(arm, self.use_correctives)


class MANO_PG_hand(bpy.types.PropertyGroup):
    """Settings of one hand (on its armature object as ``Object.mano``)."""

    betas: FloatVectorProperty(
        name="Shape", description="MANO shape parameters beta; bones follow J(beta) live",
        size=NUM_SLIDERS, soft_min=-5.0, soft_max=5.0, min=-10.0, max=10.0,
        update=_betas_changed,
    )
    use_correctives: BoolProperty(
        name="Pose Correctives", description="Drive the 135 pose-corrective shape keys",
        default=True, update=_correctives_changed,
    )


classes = (MANO_PG_hand,)


def register_pointer():
    bpy.types.Object.mano = bpy.props.PointerProperty(type=MANO_PG_hand)


def unregister_pointer():
    del bpy.types.Object.mano
