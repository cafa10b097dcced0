"""Dynamic window approach on hand-built scans; expected values from kinematics and geometry.

Vehicle numbers are the F1TENTH's, written out so the hand calculations below stay valid: wheelbase 0.3302 m,
delta_max 0.4189 rad, steering rate 3.2 rad/s, acceleration 3 m/s^2, braking 4 m/s^2, control period 0.1 s;
footprint circles of radius 0.262 m at 0.02 m and 0.31 m ahead of base_link (front circle reaches 0.572 m ahead).
"""

import math

import numpy as np
import pytest

from vphmpc_ros.core.dwa import DWA_BLOCKED, DWA_OK, DwaParams, dwa_command, dynamic_window, rollout
from vphmpc_ros.core.scan_arrays import scan_points
from vphmpc_ros.core.vehicle import load_vehicle

ANGLES = np.radians(np.arange(-90.0, 91.0, 1.0))
LASER_X = 0.275  # [m]


def params(**overrides):
    base = dict(
        wheelbase=0.3302,
        max_steering_angle=0.4189,
        max_steering_rate=3.2,
        max_speed=2.0,
        max_acceleration=3.0,
        max_deceleration=4.0,
        laser_x=LASER_X,
        vehicle_radius=0.262,
        footprint_offsets=(0.02, 0.31),
        control_period=0.1,
        horizon=2.0,
        rollout_step=0.05,
        n_steering=11,
        n_speed=5,
        heading_weight=1.0,
        clearance_weight=0.5,
        speed_weight=0.3,
        clearance_cap=1.0,
    )
    base.update(overrides)
    return DwaParams(**base)


def run(ranges, goal_bearing=0.0, goal_distance=8.0, speed=1.0, steering_angle=0.0, **overrides):
    return dwa_command(
        ranges,
        ANGLES,
        goal_bearing=goal_bearing,
        goal_distance=goal_distance,
        speed=speed,
        steering_angle=steering_angle,
        params=params(**overrides),
    )


def free_scan():
    return np.full(ANGLES.size, math.inf)


def wall_ahead(x_base_link, half_length=3.0):
    """A straight wall across the path at ``x_base_link`` [m] ahead of base_link, +-``half_length`` [m] wide."""
    x = x_base_link - LASER_X
    r = x / np.cos(ANGLES)
    return np.where(np.abs(r * np.sin(ANGLES)) <= half_length, r, math.inf)


def test_window_is_what_one_period_reaches():
    p = params()
    deltas, speeds = dynamic_window(0.1, 1.0, p)
    # steering 0.1 +- 3.2 * 0.1 rad, clipped at 0.4189; speed 1.0 - 0.4 .. 1.0 + 0.3 m/s
    assert deltas.min() == pytest.approx(-0.22) and deltas.max() == pytest.approx(0.4189)
    assert speeds.min() == pytest.approx(0.6) and speeds.max() == pytest.approx(1.3)
    assert deltas.size == speeds.size == 55
    _, speeds = dynamic_window(0.0, 0.0, p)
    assert speeds.min() == 0.0 and speeds.max() == pytest.approx(0.3)  # no reversing
    _, speeds = dynamic_window(0.0, 2.0, p)
    assert speeds.min() == pytest.approx(1.6) and speeds.max() == pytest.approx(2.0)


def test_rollout_is_the_exact_bicycle_arc():
    # tan(delta) / L = 1 /m: after s = pi/2 m at 1 m/s the rear axle is at (1, 1) heading +90 deg
    p = params(horizon=math.pi / 2, rollout_step=math.pi / 20)
    delta = math.atan(0.3302)
    poses = rollout(np.array([delta, 0.0]), np.array([1.0, 1.5]), p)
    assert poses.shape == (2, 11, 3)
    assert poses[0, -1] == pytest.approx([1.0, 1.0, math.pi / 2], abs=1e-9)
    assert poses[1, -1] == pytest.approx([1.5 * math.pi / 2, 0.0, 0.0], abs=1e-12)


def test_open_space_goal_ahead_goes_straight_at_the_fastest_reachable_speed():
    cmd = run(free_scan(), speed=1.0)
    assert cmd.status == DWA_OK
    assert cmd.steering_angle == 0.0
    assert cmd.speed == pytest.approx(1.3)  # 1.0 + 3 m/s^2 * 0.1 s
    assert cmd.admissible_count == cmd.sample_count == 55
    assert cmd.min_clearance == math.inf
    assert cmd.trajectory[-1] == pytest.approx([2.6, 0.0, 0.0])  # 1.3 m/s for 2 s, straight


def test_steers_towards_the_goal_side_and_mirrors():
    left = run(free_scan(), goal_bearing=0.7)
    right = run(free_scan(), goal_bearing=-0.7)
    assert left.steering_angle > 0.0
    assert right.steering_angle == pytest.approx(-left.steering_angle)
    assert right.speed == pytest.approx(left.speed)


def test_clearance_term_turns_away_from_a_post_right_of_the_path():
    # a post 0.93 m from the laser on beams -8..-5 deg: points at x = 1.196..1.201 m, y = -0.129..-0.081 m (base_link).
    # Straight ahead the footprint (radius 0.262 m > |y|) hits it within the horizon: clearance 0. The hardest left
    # turn (radius 1 m about (0, 1)) keeps the front circle 1.043 m from (0, 1), the points are >= 1.6 m from there:
    # clearance > 0.3 m. Every right sample is the mirror q' = (q_x, -q_y) of a left one and passes closer to each
    # point p with p_y < 0 (|q' - p|^2 - |q - p|^2 = 4 q_y p_y < 0): with clearance alone scored, it must turn left.
    ranges = free_scan()
    ranges[90 - 8 : 90 - 5 + 1] = 0.93
    cmd = run(ranges, heading_weight=0.0, speed_weight=0.0, clearance_weight=1.0)
    assert cmd.status == DWA_OK
    assert cmd.steering_angle > 0.0
    assert cmd.min_clearance > 0.0
    straight = run(ranges, heading_weight=1.0, speed_weight=0.0, clearance_weight=0.0)
    assert straight.steering_angle == 0.0 and straight.min_clearance < 0.0  # heading alone drives at it


def test_cannot_stop_before_a_wall_so_brakes():
    # wall 0.9 m ahead, at 2 m/s: every window speed (>= 1.6 m/s) needs >= 0.16 + 1.6^2 / 8 = 0.48 m to stop;
    # on any arc of the window (curvature <= tan(0.37) / 0.3302 = 1.175 /m) the front circle's centre is >= 0.717 m
    # ahead after 0.48 m, i.e. within 0.183 m < 0.262 m of the wall: collision before the stopping distance.
    cmd = run(wall_ahead(0.9), speed=2.0, steering_angle=0.05)
    assert cmd.status == DWA_BLOCKED
    assert cmd.speed == 0.0
    assert cmd.steering_angle == pytest.approx(0.05)
    assert cmd.admissible_count == 0


def test_only_speeds_that_can_stop_are_admissible():
    # same wall, from 1.2 m/s: the window's 1.5 m/s needs 0.15 + 1.5^2 / 8 = 0.431 m, but after 0.431 m on any arc
    # (curvature <= 1.004 /m) the front circle's centre is >= 0.699 m ahead: within 0.201 m < 0.262 m of the wall.
    # 0.8 m/s needs 0.08 + 0.08 = 0.16 m, and straight ahead the first collision is at s = 0.9 - 0.572 = 0.328 m.
    cmd = run(wall_ahead(0.9), speed=1.2)
    assert cmd.status == DWA_OK
    assert 0.8 - 1e-12 <= cmd.speed < 1.5
    assert 0 < cmd.admissible_count < cmd.sample_count


def test_object_below_minimum_range_stops_without_nan():
    ranges = free_scan()
    ranges[90] = -math.inf  # REP 117: closer than the minimum range, i.e. at the laser, inside the footprint
    ranges[10:20] = math.nan  # no information: no points
    cmd = run(ranges, speed=0.0)
    assert cmd.status == DWA_OK and cmd.speed == 0.0  # only standing still is admissible (nothing to stop)
    assert math.isfinite(cmd.steering_angle)


def test_scan_points_read_rep117():
    ranges = np.array([2.0, math.inf, math.nan, -math.inf])
    angles = np.radians([90.0, 0.0, 10.0, 20.0])
    points = scan_points(ranges, angles, 0.5)
    assert points == pytest.approx(np.array([[0.5, 2.0], [0.5, 0.0]]), abs=1e-12)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match='goal_distance'):
        run(free_scan(), goal_distance=math.nan)
    with pytest.raises(ValueError, match='ranges but'):
        dwa_command(
            np.ones(3), ANGLES, goal_bearing=0.0, goal_distance=1.0, speed=0.0, steering_angle=0.0, params=params()
        )


@pytest.mark.parametrize(
    'name, value',
    [
        ('horizon', 0.3),
        ('n_speed', 0),
        ('footprint_offsets', ()),
        ('vehicle_radius', -0.1),
        ('rollout_step', 3.0),
        ('heading_weight', math.inf),
        ('n_steering', 2.5),
    ],
)
def test_invalid_parameters_name_themselves(name, value):
    # horizon 0.3 s < 0.1 s + 2 m/s / (2 * 4 m/s^2) = 0.35 s cannot cover the stopping distance
    with pytest.raises(ValueError, match=name):
        params(**{name: value})


def test_params_from_the_vehicle_file_cover_the_chassis():
    vehicle = load_vehicle('f1tenth')
    p = DwaParams.from_vehicle(vehicle, margin=0.0)
    # chassis from -0.125 m to 0.455 m, 0.31 m wide: circles at the quarters 0.02 m and 0.31 m, radius
    # hypot(0.145, 0.155) = 0.2122 m
    assert p.footprint_offsets == pytest.approx((0.02, 0.31))
    assert p.vehicle_radius == pytest.approx(math.hypot(0.145, 0.155))
    corners = [(-0.125, 0.155), (0.455, -0.155), (0.165, 0.155)]
    for cx, cy in corners:
        assert min(math.hypot(cx - o, cy) for o in p.footprint_offsets) <= p.vehicle_radius + 1e-12


def test_at_rest_near_an_obstacle_beside_the_path_it_drives_on():
    # a post 1.3 m from the laser at +30 deg: (1.401, 0.65) m in base_link. Standing still keeps the front circle
    # hypot(1.091, 0.65) - 0.262 = 1.008 m (> clearance_cap) from it; driving straight passes it at 0.65 - 0.262 =
    # 0.388 m. Clearance and heading are measured along each steering angle's path, whatever the speed, so standing
    # still earns nothing and the fastest reachable speed wins (0 + 3 m/s^2 * 0.1 s). Straight on: the smallest
    # turn away, -0.064 rad, ends its 4 m path 4 * tan(0.064) / 0.3302 = 0.78 rad off the goal, a heading loss of
    # 0.78 / pi = 0.25, while it bends the path only about kappa * x^2 / 2 = 0.194 * 1.4^2 / 2 = 0.19 m away from
    # the post (x = 1.4 m): a clearance gain of about 0.5 * 0.19 = 0.1.
    ranges = free_scan()
    ranges[90 + 30] = 1.3
    cmd = run(ranges, speed=0.0)
    assert cmd.status == DWA_OK
    assert cmd.speed == pytest.approx(0.3)
    assert cmd.steering_angle == 0.0
    # the path's poses lie 0.1 m apart (2 m/s * 0.05 s): within 0.05 m of the closest approach, where the distance
    # exceeds the minimum by at most 0.05^2 / (2 * 0.65) = 0.002 m
    assert cmd.min_clearance == pytest.approx(0.65 - 0.262, abs=0.002)
