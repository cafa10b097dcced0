"""The ftg/dwa strategy of mpc_node: goal conversion from the laser to base_link, the command it answers with,
braking on blocked or malformed input. Hand-built scans; expected values from geometry."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.baselines import ScanController, body_to_world, goal_in_base_link
from vphmpc_ros.core.mpc import CommandSource
from vphmpc_ros.core.vehicle import load_vehicle

ANGLES = np.radians(np.arange(-90.0, 91.0, 1.0))
F1TENTH = load_vehicle('f1tenth')  # laser_x 0.275 m, delta_max 0.4189 rad, 3.2 rad/s
T = 0.05  # [s] scan period


def test_goal_in_base_link():
    # a goal 3 m north of a vehicle at (1, 2) facing east: 90 deg to the left, 3 m away
    assert goal_in_base_link((1.0, 5.0), (1.0, 2.0, 0.0)) == pytest.approx((math.pi / 2, 3.0))
    # facing north-west (135 deg), the goal due south-east of it (at -45 deg) lies straight behind: +-pi
    bearing, distance = goal_in_base_link((2.0, 1.0), (1.0, 2.0, 3 * math.pi / 4))
    assert abs(bearing) == pytest.approx(math.pi) and distance == pytest.approx(math.sqrt(2.0))
    # wrapped: facing -170 deg, a goal in the direction +170 deg lies 20 deg to the right
    bearing, _ = goal_in_base_link(
        (math.cos(math.radians(170)), math.sin(math.radians(170))), (0.0, 0.0, math.radians(-170))
    )
    assert bearing == pytest.approx(math.radians(-20))
    assert all(math.isnan(v) for v in goal_in_base_link((math.nan, 0.0), (0.0, 0.0, 0.0)))


def test_body_poses_to_world():
    # a point 1 m ahead of a vehicle at (1, 2) facing +y lies at (1, 3), facing +y
    world = body_to_world(np.array([[1.0, 0.0, 0.0]]), (1.0, 2.0, math.pi / 2))
    assert world == pytest.approx(np.array([[1.0, 3.0, math.pi / 2]]))


def wall_on_the_left(distance=0.6):
    """A wall parallel to the vehicle's axis, ``distance`` [m] left of the laser: r = d / sin(a) for a > 0."""
    ranges = np.full(ANGLES.size, np.inf)
    left = math.radians(10.0) < ANGLES
    ranges[left] = np.minimum(distance / np.sin(ANGLES[left]), 30.0)
    return ranges


def test_ftg_steers_away_from_a_wall_on_the_left_at_the_reference_speed_at_most():
    ftg = ScanController('ftg', F1TENTH, T, max_speed=1.0)
    cmd = ftg.step(
        wall_on_the_left(), ANGLES, goal_bearing=0.0, goal_distance=20.0, measured_speed=0.5, applied_steering=0.0
    )
    assert cmd.source is CommandSource.FTG and cmd.solver_status == 'ok'
    assert cmd.steering_angle < 0.0  # to the right, away from the wall
    assert 0.0 < cmd.speed <= 1.0  # capped at the reference speed, not the car's 2 m/s
    assert cmd.steering_angle_velocity == F1TENTH.max_steering_rate
    assert cmd.acceleration == F1TENTH.max_acceleration  # faster than now
    assert ftg.stats.steps == 1 and ftg.stats.solved == 1


def test_dwa_turns_towards_a_goal_on_the_right_by_one_rate_step():
    # nothing in sight, the goal 90 deg to the right: the best sample is the rightmost of the window,
    # delta = 0 - 3.2 rad/s * 0.05 s
    dwa = ScanController('dwa', F1TENTH, T, max_speed=1.0)
    cmd = dwa.step(
        np.full(ANGLES.size, np.inf),
        ANGLES,
        goal_bearing=-math.pi / 2,
        goal_distance=5.0,
        measured_speed=0.5,
        applied_steering=0.0,
        pose=(0.0, 0.0, 0.0),
    )
    assert cmd.source is CommandSource.DWA
    assert cmd.steering_angle == pytest.approx(-F1TENTH.max_steering_rate * T)
    assert cmd.speed <= 1.0
    # its trajectory, one pose per scan period, starts at the vehicle and bends right
    assert cmd.predicted[0] == pytest.approx([0.0, 0.0, 0.0]) and cmd.predicted[-1, 1] < 0.0


def test_dwa_without_a_goal_bearing_and_blocked_baselines_brake():
    dwa = ScanController('dwa', F1TENTH, T, max_speed=1.0)
    cmd = dwa.step(np.full(ANGLES.size, np.inf), ANGLES, math.nan, math.nan, 0.5, 0.1)
    assert (cmd.source, cmd.speed, cmd.steering_angle, cmd.solver_status) == (
        CommandSource.BRAKE,
        0.0,
        0.1,
        'no_goal_bearing',
    )
    # an obstacle touching the laser on every beam: nothing is free, nothing admissible
    touching = np.full(ANGLES.size, -np.inf)
    for name in ('ftg', 'dwa'):
        blocked = ScanController(name, F1TENTH, T, 1.0).step(touching, ANGLES, 0.0, 5.0, 0.5, -0.2)
        assert (blocked.source, blocked.speed, blocked.steering_angle) == (CommandSource.BRAKE, 0.0, -0.2)
        assert blocked.solver_status == 'blocked'


def test_malformed_scans_brake_instead_of_raising():
    ftg = ScanController('ftg', F1TENTH, T, 1.0)
    cmd = ftg.step(np.ones(10), ANGLES, 0.0, 5.0, 0.5, 0.0)  # 10 ranges, 181 angles
    assert (cmd.source, cmd.speed, cmd.solver_status) == (CommandSource.BRAKE, 0.0, 'invalid_input')
    assert ftg.stats.invalid_inputs == 1 and ftg.stats.brakes == 1


def test_only_scan_baselines_are_accepted():
    with pytest.raises(ValueError, match="'controller'"):
        ScanController('vphmpc', F1TENTH, T, 1.0)
