"""The hand frame and the measured dimensions of the mean synthetic right hand.

Tables are in the *hand frame*, metres: ``u`` from the wrist toward the fingertips, ``y``
dorsal (back of the hand), ``z`` across the palm toward the thumb. :func:`to_mano` maps them
to MANO's right-hand frame (fingers toward -x, palm facing -y, thumb toward +z).
"""

from __future__ import annotations

import numpy as np

#: Wrist joint of the template, near MANO's mean right hand: (3,) float, MANO frame.
WRIST = np.array([0.096, 0.006, 0.006])

#: Digits in MANO joint-block order: digit d owns joints 1+3d, 2+3d, 3+3d.
DIGITS = ("index", "middle", "pinky", "ring", "thumb")
#: Digits in ``tip_vertex_ids`` order (thumb, index, middle, ring, pinky), as DIGITS indices.
TIP_DIGITS = (4, 0, 1, 3, 2)
#: ``tips[list(TIP_TO_DIGIT)]`` puts points in tip_vertex_ids order into DIGITS order.
TIP_TO_DIGIT = (1, 2, 4, 3, 0)

# Fingers: MCP (u, y, z), fan angle (deg, + toward the thumb), bone lengths (MCP-PIP, PIP-DIP,
# DIP-inner tip), radii at MCP, PIP, DIP and tip.
FINGERS = {
    "index": ((0.083, 0.002, 0.0285), 6.0, (0.040, 0.024, 0.016),
              (0.0092, 0.0084, 0.0076, 0.0070)),
    "middle": ((0.087, 0.002, 0.0065), 0.0, (0.045, 0.028, 0.017),
               (0.0095, 0.0086, 0.0078, 0.0071)),
    "pinky": ((0.074, 0.001, -0.0335), -13.0, (0.033, 0.020, 0.015),
              (0.0079, 0.0072, 0.0066, 0.0061)),
    "ring": ((0.082, 0.002, -0.0145), -6.0, (0.042, 0.027, 0.017),
             (0.0089, 0.0081, 0.0074, 0.0068)),
}
# Thumb: CMC joint (thumb1), bone directions (u, y, z), lengths, radii at CMC, MCP, IP, tip.
THUMB_CMC = (0.022, -0.008, 0.020)
THUMB_DIRS = ((0.60, -0.25, 0.72), (0.78, -0.12, 0.55), (0.85, -0.08, 0.48))
THUMB_LEN = (0.040, 0.031, 0.019)
THUMB_RAD = (0.0125, 0.0105, 0.0095, 0.0088)
# Palm: half widths (z) and half thicknesses (y) at the wrist and from u = 0.05 on; it ends
# just past the knuckle line, and the forearm stub goes to u = -0.06.
PALM_HZ = (0.029, 0.0385)
PALM_HY = (0.0165, 0.0125)
PALM_U1 = 0.076  # distal palm ring reference (cage stations scale with it)
WEB = 0.006  # the palm (and so the webs between fingers) reaches this far past the knuckles
PALM_ZC = (0.0, -0.0018)  # palm centre line (z) at the wrist and distally


def to_mano(u, y, z) -> np.ndarray:
    """Hand-frame coordinates -> MANO right-hand coordinates.

    u, y, z : broadcastable float arrays -> (..., 3) float.
    """
    u, y, z = np.broadcast_arrays(u, y, z)
    return np.stack([WRIST[0] - u, WRIST[1] + y, WRIST[2] + z], axis=-1)


def unit(v: np.ndarray) -> np.ndarray:
    """Vectors scaled to unit length: (..., 3) float -> (..., 3) float."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
