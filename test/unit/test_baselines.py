"""The scan baselines ftg and dwa behind the controller interface: goal conversion to base_link, the command they
answer with, braking on blocked or malformed input and without a goal. Hand-built scans; expected values from
geometry."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.baselines import DwaController, FtgController, body_to_world, goal_in_base_link
from vphmpc_ros.core.control import CommandSource, ControlInputs
from vphmpc_ros.core.status import VphState, VphStatusReport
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
    ftg = FtgController(F1TENTH, T, max_speed=1.0)
    result = ftg.decide(
        wall_on_the_left(), ANGLES, goal_bearing=0.0, goal_distance=20.0, measured_speed=0.5, applied_steering=0.0
    )
    cmd = result.command
    assert result.source is CommandSource.FTG and result.solver_status == 'ok'
    assert cmd.steering_angle < 0.0  # to the right, away from the wall
    assert 0.0 < cmd.speed <= 1.0  # capped at the reference speed, not the car's 2 m/s
    assert cmd.steering_angle_velocity == F1TENTH.max_steering_rate
    assert cmd.acceleration == F1TENTH.max_acceleration  # faster than now
    assert ftg.stats.steps == 1 and ftg.stats.solved == 1
    assert result.predicted is None


def test_dwa_turns_towards_a_goal_on_the_right_by_one_rate_step():
    # nothing in sight, the goal 90 deg to the right: the best sample is the rightmost of the window,
    # delta = 0 - 3.2 rad/s * 0.05 s
    dwa = DwaController(F1TENTH, T, max_speed=1.0)
    result = dwa.decide(
        np.full(ANGLES.size, np.inf),
        ANGLES,
        goal_bearing=-math.pi / 2,
        goal_distance=5.0,
        measured_speed=0.5,
        applied_steering=0.0,
        pose=(0.0, 0.0, 0.0),
    )
    assert result.source is CommandSource.DWA
    assert result.command.steering_angle == pytest.approx(-F1TENTH.max_steering_rate * T)
    assert result.command.speed <= 1.0
    # its trajectory, one pose per scan period, starts at the vehicle and bends right
    assert result.predicted[0] == pytest.approx([0.0, 0.0, 0.0]) and result.predicted[-1, 1] < 0.0


def test_dwa_without_a_goal_bearing_and_blocked_baselines_brake():
    dwa = DwaController(F1TENTH, T, max_speed=1.0)
    result = dwa.decide(np.full(ANGLES.size, np.inf), ANGLES, math.nan, math.nan, 0.5, 0.1)
    assert (result.source, result.command.speed, result.command.steering_angle, result.solver_status) == (
        CommandSource.BRAKE,
        0.0,
        0.1,
        'no_goal_bearing',
    )
    # an obstacle touching the laser on every beam: nothing is free, nothing admissible
    touching = np.full(ANGLES.size, -np.inf)
    for make in (FtgController, DwaController):
        blocked = make(F1TENTH, T, 1.0).decide(touching, ANGLES, 0.0, 5.0, 0.5, -0.2)
        assert (blocked.source, blocked.command.speed, blocked.command.steering_angle) == (
            CommandSource.BRAKE,
            0.0,
            -0.2,
        )
        assert blocked.solver_status == 'blocked'


def test_malformed_scans_brake_instead_of_raising():
    ftg = FtgController(F1TENTH, T, 1.0)
    result = ftg.decide(np.ones(10), ANGLES, 0.0, 5.0, 0.5, 0.0)  # 10 ranges, 181 angles
    assert (result.source, result.command.speed, result.solver_status) == (CommandSource.BRAKE, 0.0, 'invalid_input')
    assert ftg.stats.invalid_inputs == 1 and ftg.stats.brakes == 1


def inputs(goal, pose=(1.0, 2.0, math.pi / 2), state=VphState.OK):
    """A scan with nothing in sight, the vehicle at ``pose`` moving at 0.5 m/s, steering 0.1 rad."""
    return ControlInputs(
        1.0, pose, 0.5, 0.1, VphStatusReport(state, 1.0), scan=(np.full(ANGLES.size, np.inf), ANGLES), goal=goal
    )


@pytest.mark.parametrize('make', [FtgController, DwaController], ids=['ftg', 'dwa'])
def test_the_controller_step_sees_the_goal_from_base_link_and_brakes_without_one(make):
    # the vehicle at (1, 2) facing +y; a goal at (4, 2) lies 90 deg to its right, 3 m away
    controller = make(F1TENTH, T, 1.0)
    expected = make(F1TENTH, T, 1.0).decide(*inputs(None).scan, -math.pi / 2, 3.0, 0.5, 0.1, (1.0, 2.0, math.pi / 2))
    result = controller.step(inputs((4.0, 2.0)))
    assert result.command == expected.command and result.command.steering_angle < 0.0
    # no /goal_pose yet: a brake, whatever the scan or VPH+'s status says
    for state in (VphState.OK, VphState.BLOCKED):
        braked = controller.step(inputs(None, state=state))
        assert (braked.source, braked.command.speed, braked.solver_status) == (CommandSource.BRAKE, 0.0, 'no_goal')
        assert braked.command.steering_angle == 0.1
