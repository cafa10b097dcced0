"""Orientations as they come from other programs: a quaternion is used only when it is a rotation.

A message's quaternion should have unit norm, but a driver's arithmetic (or a hand-typed ``ros2 topic pub``) can
send one scaled, zero or NaN. Read with the unit-norm formula, a yaw of 90° scaled by 2 reads as 126.9° (and the
controller steers to full lock while aligned), and an all-zero quaternion as 0°. :func:`planar_yaw` reads the yaw
with a formula that does not depend on the norm, after checking the norm is within :data:`NORM_TOLERANCE` of 1.
"""

from __future__ import annotations

import math

#: |‖q‖ − 1| above this is not a rounding error but a wrong message (float32 rounding is ~1e-7) [-]
NORM_TOLERANCE = 1e-2


class OrientationError(ValueError):
    """A quaternion that is not a rotation (zero, not finite, or far from unit norm)."""


def planar_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] in (-pi, pi] of the rotation ``(x, y, z, w)`` about z (roll and pitch ignored).

    ``atan2(2(wz + xy), w² + x² − y² − z²)`` is the unit-norm formula with the 1 written as the squared norm, so a
    quaternion of norm within :data:`NORM_TOLERANCE` of 1 reads as its normalised self. Raises
    :class:`OrientationError` for a non-finite, zero or far-from-unit quaternion.
    """
    if not all(math.isfinite(c) for c in (x, y, z, w)):
        raise OrientationError(f'quaternion not finite: ({x}, {y}, {z}, {w})')
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > NORM_TOLERANCE:
        raise OrientationError(f'quaternion norm {norm:.6g} is not 1: ({x}, {y}, {z}, {w})')
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)
