"""The vehicle's actuators, as pure functions and small state machines: Ackermann steering geometry, a
rate-limited steering servo, a speed ramp, and the wheel speeds of an electronic differential.

The steering angle everywhere is the *bicycle-equivalent* angle delta of paper eq. (1): the angle of a virtual
wheel on the centre line, so that the rear-axle centre turns on a circle of radius L / tan(delta).
"""

from __future__ import annotations

import math

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.vehicle import VehicleParams


def saturate(command: DriveCommand, vehicle: VehicleParams) -> tuple[DriveCommand, bool]:
    """Clip a command to the vehicle's limits: speed to ±max_speed, angle to ±max_steering_angle, rate and
    acceleration limits to their magnitudes. Returns the clipped command and whether anything was clipped.
    """
    speed = min(max(command.speed, -vehicle.max_speed), vehicle.max_speed)
    angle = min(max(command.steering_angle, -vehicle.max_steering_angle), vehicle.max_steering_angle)
    clipped = DriveCommand(speed, angle, abs(command.steering_angle_velocity), abs(command.acceleration))
    return clipped, (speed != command.speed or angle != command.steering_angle)


def ackermann_wheel_angles(delta: float, wheelbase: float, track: float) -> tuple[float, float]:
    """Bicycle angle delta [rad] -> (left, right) front wheel angles [rad] that point at one turning centre.

    With R = L / tan(delta) the turning radius of the rear-axle centre, tan(delta_left) = L / (R - t/2) and
    tan(delta_right) = L / (R + t/2); written with cot to stay finite at delta = 0.
    """
    if delta == 0.0:
        return 0.0, 0.0
    cot = 1.0 / math.tan(delta)  # R / L
    half = 0.5 * track / wheelbase
    return math.atan(1.0 / (cot - half)), math.atan(1.0 / (cot + half))


def bicycle_angle(left: float, right: float) -> float:
    """Inverse of :func:`ackermann_wheel_angles` on average: cot(delta) = (cot(left) + cot(right)) / 2, so
    tan(delta) = 2 tan(l) tan(r) / (tan(l) + tan(r)) [rad].
    """
    tl, tr = math.tan(left), math.tan(right)
    if tl + tr == 0.0 or tl * tr <= 0.0:
        return 0.5 * (left + right)  # straight, or wheels not toed consistently
    return math.atan(2.0 * tl * tr / (tl + tr))


def differential_wheel_speeds(
    speed: float, delta: float, wheelbase: float, track: float, wheel_radius: float
) -> tuple[float, float]:
    """Rear wheel angular speeds (left, right) [rad/s] for rear-axle speed ``speed`` [m/s] on a turn ``delta``.

    On a circle of radius R = L / tan(delta) the rear wheels travel on R -/+ t/2: omega = v (1 -/+ t tan(delta)
    / (2 L)) / r, so neither wheel scrubs (an electronic differential).
    """
    k = 0.5 * track * math.tan(delta) / wheelbase
    return speed * (1.0 - k) / wheel_radius, speed * (1.0 + k) / wheel_radius


def rate_limited(current: float, target: float, max_step: float) -> float:
    """Move ``current`` towards ``target`` by at most ``max_step`` (>= 0)."""
    return current + min(max(target - current, -max_step), max_step)


class SteeringServo:
    """The steering actuator: follows the commanded angle no faster than the rate limit [rad/s]."""

    def __init__(self, vehicle: VehicleParams) -> None:
        self.max_rate = vehicle.max_steering_rate  # [rad/s]
        self.angle = 0.0  # [rad] current bicycle-equivalent angle
        self.target = 0.0  # [rad]
        self.rate = self.max_rate  # [rad/s] limit in force for the current command

    def command(self, angle: float, rate: float = 0.0) -> None:
        """Set the target angle [rad] (already saturated) and optional rate limit [rad/s] (0 = max)."""
        self.target = angle
        self.rate = min(rate, self.max_rate) if rate > 0.0 else self.max_rate

    def update(self, dt: float) -> float:
        """Advance by ``dt`` [s]; return the new angle [rad]."""
        self.angle = rate_limited(self.angle, self.target, self.rate * dt)
        return self.angle


class SpeedRamp:
    """The drive's speed set-point: moves towards the commanded speed within the acceleration limits
    (``max_acceleration`` when speeding up, ``max_deceleration`` when slowing down) [m/s^2].
    """

    def __init__(self, vehicle: VehicleParams) -> None:
        self.max_acceleration = vehicle.max_acceleration  # [m/s^2]
        self.max_deceleration = vehicle.max_deceleration  # [m/s^2]
        self.speed = 0.0  # [m/s] current set-point
        self.target = 0.0  # [m/s]
        self.acceleration = 0.0  # [m/s^2] commanded limit, 0 = vehicle's

    def command(self, speed: float, acceleration: float = 0.0) -> None:
        """Set the target speed [m/s] (already saturated) and optional acceleration magnitude [m/s^2]."""
        self.target = speed
        self.acceleration = acceleration

    def update(self, dt: float) -> float:
        """Advance by ``dt`` [s]; return the new set-point [m/s]."""
        slowing = abs(self.target) < abs(self.speed) or self.target * self.speed < 0.0
        limit = self.max_deceleration if slowing else self.max_acceleration
        if self.acceleration > 0.0:
            limit = min(limit, self.acceleration)
        self.speed = rate_limited(self.speed, self.target, limit * dt)
        return self.speed
