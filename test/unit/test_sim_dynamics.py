"""Vehicle dynamics against the kinematic model and Newton: turning circle, steering rate, speed, torque limit,
saturation, non-finite commands and the actuation delay."""

import dataclasses
import math

import numpy as np
import pytest
from sim_worlds import make_sim

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.vehicle_urdf import vehicle_layout


def fit_circle(points):
    """Least-squares circle through points (N, 2) -> radius (Kasa fit: x^2 + y^2 = 2ax + 2by + c)."""
    a = np.column_stack([2 * points[:, 0], 2 * points[:, 1], np.ones(len(points))])
    cx, cy, c = np.linalg.lstsq(a, (points**2).sum(axis=1), rcond=None)[0]
    return math.sqrt(c + cx * cx + cy * cy)


@pytest.mark.parametrize('vehicle', ['manta', 'f1tenth'])
def test_fixed_steering_drives_a_circle_of_radius_l_over_tan_delta(vehicle):
    """At 0.5 m/s the lateral acceleration v^2/R is 0.15 m/s^2 (manta), 0.28 m/s^2 (F1TENTH), far below mu g =
    9.8 m/s^2: the tyres do not slide and the rear-axle centre follows the kinematic model (paper eq. 1). The
    2 % tolerance covers the contact solver's compliance and sampling the path every 0.1 s.
    """
    params = load_vehicle(vehicle)
    delta = math.radians(20.0)
    with make_sim(vehicle=vehicle) as sim:
        sim.command(DriveCommand(0.5, delta))
        sim.advance(3.0)  # steering and speed settle
        points = []
        for _ in range(120):  # 12 s: more than half a circle for both vehicles
            sim.advance(0.1)
            points.append((sim.pose.x, sim.pose.y))
    assert fit_circle(np.array(points)) == pytest.approx(params.wheelbase / math.tan(delta), rel=0.02)


@pytest.mark.parametrize('vehicle', ['manta', 'f1tenth'])
def test_steering_step_is_followed_at_the_rate_limit(vehicle):
    params = load_vehicle(vehicle)
    with make_sim(vehicle=vehicle) as sim:
        sim.command(DriveCommand(0.0, params.max_steering_angle))
        samples = []
        for _ in range(80):
            sim.step()
            samples.append((sim.time, sim.state().steering_angle))  # measured on the wheels' joints
    times, angles = np.array(samples).T
    assert np.all(angles <= params.max_steering_rate * times + math.radians(0.1))
    full = params.max_steering_angle / params.max_steering_rate  # [s] 30 deg / 70 deg/s = 0.43 s for the manta
    assert np.all(angles[times < full - 0.02] < params.max_steering_angle - math.radians(0.5))
    assert angles[times > full + 0.05] == pytest.approx(params.max_steering_angle, abs=math.radians(0.2))


@pytest.mark.parametrize('vehicle', ['manta', 'f1tenth'])
def test_speed_ramps_at_the_acceleration_limit_and_settles_at_the_command(vehicle):
    params = load_vehicle(vehicle)
    target = 1.5
    ramp_time = target / params.max_acceleration
    with make_sim(vehicle=vehicle) as sim:
        sim.command(DriveCommand(target, 0.0))
        sim.advance(0.4 * ramp_time)
        mid = sim.state().v_x
        sim.advance(0.6 * ramp_time + 2.0)
        settled = sim.state()
    # a tracking lag of one physics step (10 ms) is allowed on the ramp
    assert mid == pytest.approx(0.4 * target, abs=params.max_acceleration * 0.015)
    assert settled.v_x == pytest.approx(target, rel=0.005)
    assert abs(settled.v_y) < 0.01 and abs(settled.yaw_rate) < 0.01


def test_acceleration_is_limited_by_the_motor_torque():
    """With 2 N*m per rear wheel and no ramp limit, F = 2 tau / r accelerates the whole vehicle plus the four
    wheels' rotational inertia (solid discs: I / r^2 = m_w / 2 each)."""
    base = load_vehicle('manta')
    params = dataclasses.replace(base, max_motor_torque=2.0, max_acceleration=50.0)
    layout = vehicle_layout(params)
    expected = 2 * params.max_motor_torque / params.wheel_radius / (layout.total_mass(params) + 2 * layout.wheel_mass)
    with make_sim(params=params) as sim:
        sim.command(DriveCommand(params.max_speed, 0.0))
        sim.advance(0.2)
        v0 = sim.state().v_x
        sim.advance(0.5)
        v1 = sim.state().v_x
    assert (v1 - v0) / 0.5 == pytest.approx(expected, rel=0.02)


def test_out_of_range_commands_are_saturated():
    params = load_vehicle('manta')
    with make_sim() as sim:
        assert sim.command(DriveCommand(25.0, 2.0))
        sim.advance(4.0)
        state = sim.state()
    assert sim.commands_saturated == 1
    assert state.v_x == pytest.approx(params.max_speed, rel=0.01)
    assert state.steering_angle == pytest.approx(params.max_steering_angle, abs=1e-3)


def test_non_finite_commands_are_ignored_and_counted():
    with make_sim() as sim:
        sim.command(DriveCommand(1.0, 0.0))
        assert not sim.command(DriveCommand(math.nan, 0.0))
        assert not sim.command(DriveCommand(0.0, math.inf))
        sim.advance(3.0)
        assert sim.commands_ignored == 2
        assert sim.state().v_x == pytest.approx(1.0, rel=0.01)  # the last valid command stays in force


def test_commands_act_after_the_actuation_delay():
    with make_sim(actuation_delay=0.3) as sim:
        sim.command(DriveCommand(1.0, 0.0))
        sim.advance(0.29)
        assert abs(sim.state().v_x) < 1e-3
        sim.advance(0.51)  # 0.5 s after the delay: 0.5 m/s at 1 m/s^2 (one step of tracking lag allowed)
        assert sim.state().v_x == pytest.approx(0.5, abs=0.015)


def test_reverse_drives_backwards():
    with make_sim() as sim:
        sim.command(DriveCommand(-0.5, 0.0))
        sim.advance(3.0)
        assert sim.pose.x < -1.0 and sim.state().v_x == pytest.approx(-0.5, rel=0.01)
