"""Actuator models: Ackermann geometry, the rate-limited steering servo, the speed ramp and saturation."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.actuators import (
    DriveCommand,
    SpeedRamp,
    SteeringServo,
    ackermann_wheel_angles,
    bicycle_angle,
    differential_wheel_speeds,
    saturate,
)

MANTA = load_vehicle('manta')
L, T = MANTA.wheelbase, MANTA.track


@given(st.floats(min_value=-0.5, max_value=0.5).filter(lambda d: abs(d) > 1e-3))
def test_front_wheels_point_at_one_turning_centre(delta):
    left, right = ackermann_wheel_angles(delta, L, T)
    radius = L / math.tan(delta)  # signed: turning centre at (0, radius) in base_link
    # each front wheel at (L, +-T/2) is perpendicular to the line to the turning centre
    assert math.tan(left) == pytest.approx(L / (radius - T / 2), rel=1e-9)
    assert math.tan(right) == pytest.approx(L / (radius + T / 2), rel=1e-9)
    assert bicycle_angle(left, right) == pytest.approx(delta, rel=1e-9)


def test_inner_wheel_turns_more():
    left, right = ackermann_wheel_angles(math.radians(30), L, T)
    assert left > math.radians(30) > right > 0
    assert ackermann_wheel_angles(0.0, L, T) == (0.0, 0.0)


def test_differential_speeds_follow_the_two_radii():
    delta, v, r = math.radians(20), 1.0, MANTA.wheel_radius
    radius = L / math.tan(delta)
    left, right = differential_wheel_speeds(v, delta, L, T, r)
    assert left * r == pytest.approx(v * (radius - T / 2) / radius)
    assert right * r == pytest.approx(v * (radius + T / 2) / radius)


def test_servo_moves_no_faster_than_the_rate_limit():
    servo, dt = SteeringServo(MANTA), 0.01
    servo.command(MANTA.max_steering_angle)
    angles = [servo.update(dt) for _ in range(100)]
    assert max(b - a for a, b in zip([0.0, *angles], angles)) <= MANTA.max_steering_rate * dt + 1e-12
    # 30 deg at 70 deg/s: reached after 30/70 s, i.e. within 43 steps of 10 ms
    assert angles[42] == pytest.approx(MANTA.max_steering_angle) and angles[40] < MANTA.max_steering_angle
    servo.command(0.0, rate=0.5)  # a slower commanded rate is honoured
    assert servo.update(1.0) == pytest.approx(MANTA.max_steering_angle - 0.5)


def test_ramp_uses_acceleration_then_deceleration_limits():
    ramp = SpeedRamp(MANTA)
    ramp.command(2.0)
    assert ramp.update(0.5) == pytest.approx(0.5 * MANTA.max_acceleration)
    ramp.command(0.0)
    assert ramp.update(0.1) == pytest.approx(0.5 * MANTA.max_acceleration - 0.1 * MANTA.max_deceleration)
    ramp.command(1.0, acceleration=0.2)
    before = ramp.speed
    assert ramp.update(1.0) == pytest.approx(before + 0.2)


def test_saturation_clips_to_the_vehicle_limits():
    cmd, clipped = saturate(DriveCommand(speed=9.0, steering_angle=-2.0), MANTA)
    assert clipped and cmd.speed == MANTA.max_speed and cmd.steering_angle == -MANTA.max_steering_angle
    cmd, clipped = saturate(DriveCommand(speed=-0.5, steering_angle=0.1, steering_angle_velocity=-1.0), MANTA)
    assert not clipped and cmd.speed == -0.5 and cmd.steering_angle_velocity == 1.0


def test_non_finite_commands_are_recognised():
    assert DriveCommand(1.0, 0.0).is_finite()
    for bad in (DriveCommand(math.nan, 0.0), DriveCommand(1.0, math.inf), DriveCommand(1.0, 0.0, 0.0, -math.inf)):
        assert not bad.is_finite()
