"""The drive command shared by the controllers, the nodes and the simulator (ackermann_msgs/AckermannDrive)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class DriveCommand:
    """A command as ackermann_msgs/AckermannDrive has it.

    ``steering_angle_velocity`` [rad/s] and ``acceleration`` [m/s^2] are magnitude limits; 0 means "as fast as
    the actuator can" (the ackermann_msgs convention).
    """

    speed: float  # [m/s] forward (negative: reverse)
    steering_angle: float  # [rad] bicycle-equivalent, positive to the left
    steering_angle_velocity: float = 0.0  # [rad/s]
    acceleration: float = 0.0  # [m/s^2]

    def is_finite(self) -> bool:
        """True when every field is a finite number."""
        return all(
            math.isfinite(v) for v in (self.speed, self.steering_angle, self.steering_angle_velocity, self.acceleration)
        )
