"""The kinematic path (core/kinematic_path.py) and the MPC's reference along it (core/mpc.path_reference).

Expected values from the geometry: the F1TENTH car (config/vehicles/f1tenth.yaml: wheelbase 0.3302 m, δ_max
0.4189 rad: turning radius L / tan δ_max = 0.741 m; body 0.58 m x 0.31 m, rear overhang 0.125 m) and hand-made
clearance fields.
"""

import math

import numpy as np
import pytest

from vphmpc_ros.core.controllers import paper_params
from vphmpc_ros.core.kinematic_path import (
    FollowParams,
    KinematicParams,
    PathFollower,
    arc_end,
    body_discs,
    forward_path,
    grid_target,
    point_along,
)
from vphmpc_ros.core.mpc import MpcController, params_for_vehicle, path_reference, straight_reference
from vphmpc_ros.core.vehicle import load_vehicle

F1TENTH = load_vehicle('f1tenth')
WHEELBASE, MAX_STEERING = 0.3302, 0.4189  # [m], [rad]
R_MIN = WHEELBASE / math.tan(MAX_STEERING)  # [m] 0.741
REAR, FRONT, HALF_WIDTH = 0.125, 0.455, 0.155  # [m] the F1TENTH's body from base_link


def open_space(points):
    """Nothing seen anywhere: every point is 10 m from an obstacle."""
    return np.full(len(np.asarray(points).reshape(-1, 2)), 10.0)


def corridor(half_width: float):
    """Walls y = ±half_width [m] (infinitely long): a point's clearance is its distance to the nearer wall."""

    def clearance(points):
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        return half_width - np.abs(points[:, 1])

    return clearance


def wall_at(x_wall: float):
    """A wall across everything at x = x_wall [m]."""

    def clearance(points):
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        return np.abs(points[:, 0] - x_wall)

    return clearance


def discs():
    return body_discs(REAR, FRONT, HALF_WIDTH, 5)


def params(**changes):
    return KinematicParams(WHEELBASE, MAX_STEERING, **changes)


def test_five_discs_cover_the_body_rectangle():
    centres, radius = discs()
    slice_length = (REAR + FRONT) / 5  # [m] 0.116
    assert radius == pytest.approx(math.hypot(slice_length / 2, HALF_WIDTH))  # 0.1655 m: 1 cm over each side
    np.testing.assert_allclose(centres[:, 0], -REAR + slice_length * (np.arange(5) + 0.5))
    # every point of the rectangle on a 1 cm grid lies in a disc
    xs, ys = np.meshgrid(np.linspace(-REAR, FRONT, 59), np.linspace(-HALF_WIDTH, HALF_WIDTH, 32))
    points = np.column_stack((xs.ravel(), ys.ravel()))
    nearest = np.min(np.hypot(points[:, None, 0] - centres[:, 0], points[:, None, 1] - centres[:, 1]), axis=1)
    assert np.all(nearest <= radius + 1e-12)


def test_arcs_end_where_the_bicycle_model_puts_them():
    start = np.array([1.0, 2.0, 0.0])
    ends = arc_end(start, np.array([0.0, 1.0 / R_MIN]), 0.5 * math.pi * R_MIN)
    np.testing.assert_allclose(ends[0], [1.0 + 0.5 * math.pi * R_MIN, 2.0, 0.0])  # straight on
    np.testing.assert_allclose(ends[1], [1.0 + R_MIN, 2.0 + R_MIN, 0.5 * math.pi], atol=1e-12)  # a quarter circle


def curvatures(path: np.ndarray) -> np.ndarray:
    """Of each step between poses: an arc turning by Δθ has the chord c = 2 sin(Δθ/2) / κ."""
    chords = np.hypot(*np.diff(path[:, :2], axis=0).T)
    turns = np.abs(np.diff(np.unwrap(path[:, 2])))
    return 2.0 * np.sin(0.5 * turns) / chords


def test_a_forward_path_in_open_space_reaches_the_goal_within_the_turning_radius():
    centres, radius = discs()
    goal = (3.0, 1.0, 0.0)  # [m, m, rad] a sidestep of 1 m over 3 m
    path = forward_path((0.0, 0.0, 0.0), goal, open_space, centres, radius, params())
    assert path is not None
    np.testing.assert_allclose(path[0], [0.0, 0.0, 0.0])
    assert math.hypot(path[-1, 0] - goal[0], path[-1, 1] - goal[1]) <= params().goal_radius
    assert abs(path[-1, 2]) <= params().goal_heading_tolerance
    assert np.all(curvatures(path) <= 1.0 / R_MIN + 1e-9)  # never tighter than full lock
    assert np.all(np.diff(path[:, 0]) > 0.0)  # forward only: x grows along the whole path here


def test_no_forward_path_turns_round_in_a_corridor_narrower_than_the_turning_circle():
    # in a 1.2 m corridor the heading cannot pass ±90°: while it turns by 90° the rear axle moves sideways by R_MIN
    # (0.74 m) and the front corner reaches beyond it, which the corridor's 1.2 m do not leave room for
    centres, radius = discs()
    path = forward_path((0.0, 0.0, 0.0), (-2.0, 0.0, math.pi), corridor(0.6), centres, radius, params())
    assert path is None


def test_no_forward_path_goes_through_a_wall():
    centres, radius = discs()
    path = forward_path((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), wall_at(1.5), centres, radius, params(max_expansions=800))
    assert path is None


def test_a_start_too_near_an_obstacle_has_no_path():
    centres, radius = discs()
    # the wall 0.15 m in front of the body's front (0.455 m ahead of base_link): less than a disc radius + margin
    path = forward_path((0.0, 0.0, 0.0), (-3.0, 0.0, 0.0), wall_at(0.6), centres, radius, params())
    assert path is None


def test_the_grid_target_is_reach_along_from_the_nearest_vertex():
    grid = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    point, direction, length = grid_target(grid, (0.1, 0.1), 3.0)
    np.testing.assert_allclose(point, [2.0, 1.0])  # 2 m along x, then 1 m along y
    assert direction == pytest.approx(0.5 * math.pi)
    assert length == pytest.approx(4.0)
    point, _, _ = grid_target(grid, (0.0, 0.0), 10.0)
    np.testing.assert_allclose(point, [2.0, 2.0])  # shorter than reach: its end
    assert grid_target(grid[:1], (0.0, 0.0), 3.0) is None


def test_point_along_counts_the_length_from_its_start():
    path = np.column_stack((np.arange(11) * 0.1, np.zeros(11), np.zeros(11)))
    assert point_along(path, 0, 0.25) == 3  # the first vertex at least 0.25 m on
    assert point_along(path, 4, 0.3) == 7
    assert point_along(path, 8, 5.0) == 10  # beyond the end: the last vertex
    assert point_along(path, 10, 1.0) == 10


def follower():
    centres, radius = discs()
    return PathFollower(params(), FollowParams(lookahead=1.0, reach=3.0), centres, radius)


def test_the_follower_plans_towards_the_grid_path_and_points_along_it():
    follow = follower()
    grid = np.column_stack((np.linspace(0.0, 6.0, 61), np.zeros(61)))  # straight on along x
    reference = follow.update(0.0, (0.0, 0.0, 0.0), grid, open_space)
    assert reference is not None and follow.plans == 1
    assert reference.heading == pytest.approx(0.0, abs=1e-9)
    # the path ends within goal_radius (0.3 m) of the grid path's point 3 m on
    assert 2.7 - 1e-9 <= reference.remaining <= 3.3 + 1e-9
    np.testing.assert_allclose(reference.poses[0], [0.0, 0.0, 0.0])
    # 1 m on, off the path by 0.2 m: the pose nearest is the place on it, the direction to the point 1 m beyond
    reference = follow.update(0.1, (1.0, 0.2, 0.0), grid, open_space)
    assert follow.plans == 1  # not due: 0.1 s after the plan and 0.2 m off
    assert reference.poses[0][0] == pytest.approx(1.0, abs=0.05)
    assert reference.remaining == pytest.approx(follow.path[-1, 0] - reference.poses[0][0], abs=1e-9)
    assert reference.heading == pytest.approx(math.atan2(-0.2, 1.0), abs=0.03)


def test_the_follower_replans_when_due_or_off_the_path_and_drops_it_when_released():
    follow = follower()
    grid = np.column_stack((np.linspace(0.0, 6.0, 61), np.zeros(61)))
    follow.update(0.0, (0.0, 0.0, 0.0), grid, open_space)
    follow.update(0.6, (0.5, 0.0, 0.0), grid, open_space)  # replan_period (0.5 s) passed
    assert follow.plans == 2
    follow.update(0.7, (0.6, 0.4, 0.0), grid, open_space)  # 0.4 m off the path: more than max_deviation
    assert follow.plans == 3
    assert follow.update(0.8, (0.7, 0.4, 0.0), None, open_space) is None  # the local planner released
    assert follow.path is None
    follow.update(0.9, (0.7, 0.4, 0.0), grid, open_space)  # engaged again 0.2 s after the last plan: not yet
    assert follow.plans == 3 and follow.path is None


def test_the_follower_gives_nothing_at_the_paths_end():
    follow = follower()
    grid = np.column_stack((np.linspace(0.0, 6.0, 61), np.zeros(61)))
    follow.update(0.0, (0.0, 0.0, 0.0), grid, open_space)
    end = follow.path[-1]
    assert follow.reference((end[0] - 0.2, end[1])) is None  # 0.2 m left: less than min_remaining (0.3 m)
    assert follow.path is None


def test_the_path_reference_along_a_straight_path_is_the_papers_straight_reference():
    path = np.column_stack((np.linspace(1.0, 4.0, 31), np.full(31, 2.0), np.zeros(31)))
    reference = path_reference(path, np.array([1.0, 2.0, 0.1]), 0.0, 1.0, 0.05, 30)
    np.testing.assert_allclose(reference, straight_reference(1.0, 0.05, 30), atol=1e-12)


def test_the_path_reference_follows_a_circle_and_stops_at_its_end():
    radius = 1.0  # [m] a left turn: centre (0, 1), from (0, 0) heading 0
    s = np.linspace(0.0, 0.5 * math.pi * radius, 158)  # 1 cm apart
    path = np.column_stack((radius * np.sin(s / radius), radius * (1.0 - np.cos(s / radius)), s / radius))
    reference = path_reference(path, np.zeros(3), 0.0, 1.0, 0.05, 40)  # 2 m asked, 1.571 m of path
    along = np.minimum(0.05 * np.arange(41), s[-1])
    expected = np.column_stack(
        (radius * np.sin(along / radius), radius * (1.0 - np.cos(along / radius)), along / radius)
    )
    np.testing.assert_allclose(reference, expected, atol=1e-4)  # chords of 1 cm: 1.25e-5 m off the arc
    # in the reference frame of a desired heading m the same points turn by −m
    m = 0.3
    turned = path_reference(path, np.zeros(3), m, 1.0, 0.05, 40)
    c, s_ = math.cos(m), math.sin(m)
    np.testing.assert_allclose(turned[:, 0], c * expected[:, 0] + s_ * expected[:, 1], atol=1e-4)
    np.testing.assert_allclose(turned[:, 1], -s_ * expected[:, 0] + c * expected[:, 1], atol=1e-4)
    np.testing.assert_allclose(turned[:, 2], expected[:, 2] - m, atol=1e-4)


def left_arc(length: float = 2.0):
    s = np.linspace(0.0, length, int(length / 0.05) + 1)
    return np.column_stack((R_MIN * np.sin(s / R_MIN), R_MIN * (1.0 - np.cos(s / R_MIN)), s / R_MIN))


def test_the_mpc_steers_into_the_turn_of_a_reference_path_and_the_paper_mpc_does_not():
    params = params_for_vehicle(F1TENTH)
    curved = MpcController(params).follow(np.zeros(3), 0.0, 0.0, 5.0, reference_path=left_arc())
    straight = MpcController(params).follow(np.zeros(3), 0.0, 0.0, 5.0)
    assert straight.command.steering_angle == pytest.approx(0.0, abs=1e-6)  # the heading is the desired one
    assert curved.command.steering_angle > 0.5 * params.max_steering_step  # left, towards the arc
    # the predicted path turns left with it
    assert curved.predicted[-1, 1] > 0.3 and curved.predicted[-1, 2] > 0.5
    paper = MpcController(paper_params(params)).follow(np.zeros(3), 0.0, 0.0, 5.0, reference_path=left_arc())
    assert paper.command.steering_angle == pytest.approx(0.0, abs=1e-6)


def test_a_reference_path_that_is_not_finite_or_too_short_is_not_used():
    params = params_for_vehicle(F1TENTH)
    bad = left_arc()
    bad[5, 1] = math.nan
    for path in (bad, left_arc()[:1]):
        result = MpcController(params).follow(np.zeros(3), 0.0, 0.0, 5.0, reference_path=path)
        assert result.command.steering_angle == pytest.approx(0.0, abs=1e-6)
        assert math.isfinite(result.command.speed)
