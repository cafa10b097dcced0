"""The turn-round beyond the paper (vphmpc_ros/core/turn_round.py and its use in core/guards.py): a k-point turn
planned with the car's kinematics against obstacle points and seen space. Geometry by hand: the F1TENTH car
(wheelbase L = 0.3302 m, δ_max = 0.4189 rad, so r_min = L / tan δ_max = 0.7416 m and a turning circle 1.48 m across;
body 0.58 m x 0.31 m, 0.125 m behind the rear axle); with the 0.05 m clearance the footprint is x in
[-0.175, 0.505], |y| <= 0.205 m in base_link."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.control import CommandSource, ControlInputs
from vphmpc_ros.core.controllers import build_controller
from vphmpc_ros.core.footprint import arc_poses, points_inside, vehicle_footprint
from vphmpc_ros.core.mpc import params_for_vehicle
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.turn_round import (
    SeenGrid,
    SeenScans,
    TurnRoundParams,
    body_samples,
    covered_by_bodies,
    heading_need,
    plan_turn_round,
    segment_curvature,
)
from vphmpc_ros.core.vehicle import load_vehicle

CAR = load_vehicle('f1tenth')
FOOTPRINT = vehicle_footprint(CAR, 0.05)
PARAMS = TurnRoundParams(CAR.wheelbase, CAR.max_steering_angle)


def corridor(width, x_min=-4.0, x_max=4.0, spacing=0.02):
    """Two walls along x at y = ±width/2 [m], points every ``spacing`` [m]."""
    xs = np.arange(x_min, x_max, spacing)
    return np.vstack([np.column_stack((xs, np.full_like(xs, side * width / 2))) for side in (1, -1)])


def driven_poses(plan, step=0.005):
    """Every pose of the plan's arcs, ``step`` [m] apart (independent of the planner's own sampling)."""
    poses, current = [], plan.poses[0]
    for segment in plan.segments:
        count = max(2, math.ceil(segment.length / step) + 1)
        arc = arc_poses(current, math.tan(segment.steering) / CAR.wheelbase, segment.gear * segment.length, count)
        poses.append(arc)
        current = arc[-1]
    return np.vstack(poses)


def test_the_minimum_turning_radius_is_that_of_full_lock():
    assert PARAMS.min_turning_radius == pytest.approx(0.3302 / math.tan(0.4189), rel=1e-12)
    assert PARAMS.min_turning_radius == pytest.approx(0.7416, abs=1e-4)


def test_forward_and_reverse_segments_of_opposite_lock_turn_the_heading_the_same_way():
    # eq. 1: dθ/ds = tan δ / L along the signed arc length s; forward (s > 0) at +δ_max and reverse (s < 0) at −δ_max
    # both make θ grow (counter-clockwise).
    for gear in (1, -1):
        steering, curvature = segment_curvature(gear, 1, PARAMS)
        assert steering == pytest.approx(gear * CAR.max_steering_angle)
        end = arc_poses((0.0, 0.0, 0.0), curvature, gear * 0.2, 2)[-1]
        assert end[2] == pytest.approx(0.2 / PARAMS.min_turning_radius, rel=1e-9)


def test_the_heading_need_counts_the_way_round_in_the_given_sense():
    assert heading_need(0.0, math.pi / 2, 1) == pytest.approx(math.pi / 2)
    assert heading_need(0.0, math.pi / 2, -1) == pytest.approx(3 * math.pi / 2)
    assert heading_need(3.0, -3.0, 1) == pytest.approx(2 * math.pi - 6.0)


def test_in_a_corridor_narrower_than_the_turning_circle_the_car_turns_round_in_k_segments_touching_nothing():
    # The corridor is 1.1 m wide, less than the 1.48 m turning circle: a U-turn forward at full lock would leave it
    # (base_link alone swings 2 r_min = 1.48 m sideways), so it takes at least three segments.
    walls = corridor(1.1)
    plan = plan_turn_round((0.0, 0.0, 0.0), math.pi, FOOTPRINT, walls, None, PARAMS)
    assert plan is not None
    assert 3 <= len(plan.segments) <= PARAMS.max_segments
    gears = [s.gear for s in plan.segments]
    assert all(a == -b for a, b in zip(gears, gears[1:]))  # the gears alternate
    assert all(abs(s.steering) == pytest.approx(CAR.max_steering_angle) for s in plan.segments)
    assert all(s.length >= PARAMS.min_segment_length for s in plan.segments)
    assert abs(math.remainder(plan.poses[-1, 2] - math.pi, 2 * math.pi)) <= PARAMS.heading_tolerance + 1e-9
    # no pose of the driven arcs (every 5 mm) has a wall point inside the footprint, clearance included
    for pose in driven_poses(plan):
        assert not points_inside(FOOTPRINT, pose, walls).any()


def test_in_a_dead_end_with_no_room_there_is_no_manoeuvre():
    # Walls 1 cm outside the footprint on all four sides: any arc of 0.1 m (the shortest segment) swings a corner
    # or an end into one of them.
    margin = 0.01
    x0, x1 = FOOTPRINT.rear - margin, FOOTPRINT.front + margin
    y = FOOTPRINT.half_width + margin
    xs, ys = np.arange(x0, x1, 0.01), np.arange(-y, y, 0.01)
    box = np.vstack(
        (
            np.column_stack((xs, np.full_like(xs, y))),
            np.column_stack((xs, np.full_like(xs, -y))),
            np.column_stack((np.full_like(ys, x0), ys)),
            np.column_stack((np.full_like(ys, x1), ys)),
        )
    )
    assert plan_turn_round((0.0, 0.0, 0.0), math.pi, FOOTPRINT, box, None, PARAMS) is None


def test_a_corridor_narrower_than_the_body_turning_in_place_allows_no_manoeuvre():
    # 0.75 m: less than the footprint's diagonal sqrt(0.68^2 + 0.41^2) = 0.79 m, so no sequence of motions turns it
    # across the corridor.
    assert plan_turn_round((0.0, 0.0, 0.0), math.pi, FOOTPRINT, corridor(0.75), None, PARAMS) is None


def test_a_heading_within_tolerance_needs_no_segment():
    plan = plan_turn_round((1.0, 2.0, 0.1), 0.1 + 0.3, FOOTPRINT, corridor(1.1), None, PARAMS)
    assert plan is not None and plan.segments == ()


def test_the_manoeuvre_never_sweeps_unseen_space():
    # Open ground, but only the strip |y| <= 0.55 m has been seen: the plan must keep the whole body inside it
    # (the corridor of the earlier test without its walls).
    def seen(points):
        return np.abs(points[:, 1]) <= 0.55

    plan = plan_turn_round((0.0, 0.0, 0.0), math.pi, FOOTPRINT, np.empty((0, 2)), seen, PARAMS)
    assert plan is not None and len(plan.segments) >= 3
    samples = body_samples(FOOTPRINT)
    for pose in driven_poses(plan, step=0.02):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        y = pose[1] + s * samples[:, 0] + c * samples[:, 1]
        assert np.all(np.abs(y) <= 0.55 + 1e-9)


def test_seen_scans_see_free_space_in_front_of_returns_only():
    # One scan from the origin facing +x: beams at -90..90 deg, all returning at 2 m except +inf at 0 deg.
    angles = np.radians(np.arange(-90.0, 91.0))
    ranges = np.full(angles.size, 2.0)
    ranges[90] = np.inf
    scans = SeenScans(4)
    scans.add(ranges, angles, (0.0, 0.0, 0.0))
    points = np.array(
        [
            [1.5, 1.0],  # 1.80 m away at 33.7 deg: in front of the 2 m returns
            [1.8, 1.0],  # 2.06 m: behind them
            [-0.5, 0.0],  # behind the laser: outside its field of view
            [0.5, 0.001],  # between the +inf beam and its 2 m neighbour: only up to the nearer return
            [3.0, 0.0],  # along the +inf beam, but between beams whose neighbours return at 2 m
        ]
    )
    np.testing.assert_array_equal(scans.covered(points), [True, False, False, True, False])


def test_the_seen_grid_rasterises_seen_space_eroded_by_one_cell():
    # Seen: the half plane x >= 0, on 0.1 m cells round the origin (cells [0, 0.1), [0.1, 0.2), ... in x). The cell
    # [0, 0.1) has its centre (0.05) seen but its left neighbour's (-0.05) not: eroded. The cell [0.1, 0.2) and its
    # neighbours have their centres at x >= 0.05: seen.
    grid = SeenGrid(lambda p: p[:, 0] >= 0.0, (0.0, 0.0), 1.0, 0.1)
    points = np.array([[0.05, 0.0], [0.15, 0.0], [0.85, 0.3], [-0.3, 0.0], [1.5, 0.0], [0.5, 0.95]])
    # (0.85, 0.3): a cell inside; (1.5, 0): outside the 2 m square; (0.5, 0.95): the square's border row, eroded
    np.testing.assert_array_equal(grid(points), [False, True, True, False, False, False])


def test_space_the_body_stood_on_counts_as_seen():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2]])
    points = np.array([[0.4, 0.1], [1.1, 0.4], [1.1, -0.3], [0.6, 0.0]])
    # (1.1, 0.4) is 0.4 m along and 0.1 m right of the second pose (heading +y): inside; (1.1, -0.3) is behind it
    # by 0.3 m > 0.175 m; (0.6, 0.0) is 0.1 m beyond the first pose's front (0.505 m): outside both.
    np.testing.assert_array_equal(covered_by_bodies(FOOTPRINT, poses, points), [True, True, False, False])


def test_the_params_are_validated():
    with pytest.raises(ValueError, match='max_segments'):
        TurnRoundParams(0.33, 0.4, max_segments=0)
    with pytest.raises(ValueError, match='heading_tolerance'):
        TurnRoundParams(0.33, 0.4, heading_tolerance=math.nan)
    with pytest.raises(ValueError, match='finite pose'):
        plan_turn_round((0.0, math.nan, 0.0), 1.0, FOOTPRINT, np.empty((0, 2)), None, PARAMS)


# --- the turn-round in the guarded controller --------------------------------------------------------------------

ANGLES = np.radians(np.arange(-90.0, 91.0))


SUBGOAL_DIRECTION = math.pi - 0.2  # [rad] world: where the sub-goal lies, seen from far away


BEHIND_FROM = 1.5  # [s] the sub-goal straight ahead before (the car drives on and sees), in SUBGOAL_DIRECTION after


def behind_inputs(stamp, pose, speed, steering, blocked_while_behind=True, goal=None, turn=0.0):
    """A status with the sub-goal straight ahead before :data:`BEHIND_FROM`, then in :data:`SUBGOAL_DIRECTION`
    (way_behind while its bearing exceeds 90 deg): VPH+ ``blocked`` (no direction) while the way lies behind when
    ``blocked_while_behind``, else ``ok`` on the heading + ``turn`` [rad]; the goal 20 m away, or as far as
    ``goal`` (x, y) [m]; with a scan that sees nothing within 80 m (all +inf: free space up to 5 m ahead, nothing
    behind)."""
    bearing = math.remainder(SUBGOAL_DIRECTION - pose[2], 2 * math.pi) if stamp >= BEHIND_FROM else 0.0
    behind = abs(bearing) > math.pi / 2
    blocked = behind and blocked_while_behind
    status = VphStatusReport(
        VphState.BLOCKED if blocked else VphState.OK,
        stamp,
        free_distance=0.0 if blocked else 10.0,
        goal_distance=20.0 if goal is None else math.dist(pose[:2], goal),
        subgoal_bearing=bearing,
        way_behind=behind,
    )
    scan = (np.full(ANGLES.size, np.inf), ANGLES)
    return ControlInputs(stamp, pose, speed, steering, status, None if blocked else pose[2] + turn, scan)


def drive(
    controller, steps, pose=(0.0, 0.0, 0.0), speed=0.0, blocked_while_behind=True, goal=None, turn=0.0, poses=None
):
    """Close the loop by the kinematics (eq. 1, steering as commanded, speed reached at once) for ``steps``; the
    pose before each step appended to ``poses`` when given."""
    pose, steering, results = np.array(pose, dtype=float), 0.0, []
    for k in range(steps):
        if poses is not None:
            poses.append(pose.copy())
        inputs = behind_inputs(0.05 * k, tuple(pose), speed, steering, blocked_while_behind, goal, turn)
        result = controller.step(inputs)
        results.append(result)
        steering, speed = result.command.steering_angle, result.command.speed
        pose = arc_poses(pose, math.tan(steering) / CAR.wheelbase, speed * 0.05, 2)[-1]
    return results, pose


def test_blocked_with_the_way_behind_the_car_steers_at_rest_within_the_rate_limit_and_turns_forward_first():
    # blocked for recovery_delay (1 s) once the way lies behind: the recovery begins and turns round first
    controller = build_controller('vphmpc', params_for_vehicle(CAR), CAR)
    results, pose = drive(controller, 300)
    steering = np.array([0.0] + [r.command.steering_angle for r in results])
    step = CAR.max_steering_rate * 0.05  # [rad] per command
    assert np.all(np.abs(np.diff(steering)) <= step + 1e-12)
    turning = [r for r in results if r.source is CommandSource.RECOVERY]
    assert turning, 'no turn-round'
    # nothing behind the car was seen: the first segment drives forward (reversing would sweep unseen space), and
    # the wheels reach full lock before the car moves
    moving = [r for r in turning if r.command.speed != 0.0]
    assert moving[0].command.speed > 0.0
    assert abs(moving[0].command.steering_angle) == pytest.approx(CAR.max_steering_angle)
    # and it ends facing the sub-goal (the status no longer says the way lies behind)
    assert abs(math.remainder(pose[2] - SUBGOAL_DIRECTION, 2 * math.pi)) <= math.pi / 2


def test_driving_forward_on_a_direction_of_vph_the_car_never_turns_round_though_the_way_lies_behind():
    # the local planner's sub-goal behind the car while VPH+ leads on ahead (BARN's clutter) and the goal comes no
    # farther: no turn-round, on
    controller = build_controller('vphmpc', params_for_vehicle(CAR), CAR)
    results, pose = drive(controller, 100, blocked_while_behind=False)
    assert all(r.source is CommandSource.MPC for r in results)
    assert pose[0] > 3.0  # 5 s, 3.5 of them with the way behind: on forward


def test_driving_straight_on_away_from_the_goal_with_the_way_behind_the_car_turns_round():
    # the goal 3 m behind the start (x = -3): driving on along +x takes the car away from it. The way lies behind
    # from 1.5 s on; the turn-round begins once the goal is turn_round_away (0.5 m) farther than it was at 1.5 s
    # (the nearest since: the car only moves away) -- at x >= x(1.5 s) + 0.5 m, and no later than one step on.
    params = params_for_vehicle(CAR)
    assert params.turn_round_away == pytest.approx(0.5)
    controller = build_controller('vphmpc', params, CAR)
    driven = []
    results, _ = drive(controller, 100, blocked_while_behind=False, goal=(-3.0, 0.0), poses=driven)
    poses = np.array(driven)
    first = next(k for k, r in enumerate(results) if r.source is CommandSource.RECOVERY)
    assert results[first].solver_status.startswith('turning round')
    behind_from = round(BEHIND_FROM / 0.05)
    distance = poses[:, 0] + 3.0  # [m] to the goal, along the x axis (the car drives straight: y and yaw stay 0)
    assert np.abs(poses[:first, 1]).max() < 1e-9
    assert distance[first] - distance[behind_from] >= 0.5
    assert distance[first - 1] - distance[behind_from] < 0.5 + 0.05 * CAR.max_speed
    # with turn_round_away 0 it drives on
    off = build_controller('vphmpc', params_for_vehicle(CAR, turn_round_away=0.0), CAR)
    results, pose = drive(off, 100, blocked_while_behind=False, goal=(-3.0, 0.0))
    assert all(r.source is CommandSource.MPC for r in results) and pose[0] > 3.0


def test_a_car_that_vph_steers_round_is_not_turned_round_however_far_the_goal():
    # VPH+'s direction 0.6 rad off the heading (more than turn_round_tolerance, 0.35 rad): the car is turning on
    # its own (a forward U-turn) and its goal distance swings as it circles; no turn-round
    controller = build_controller('vphmpc', params_for_vehicle(CAR), CAR)
    driven = []
    results, _ = drive(controller, 200, blocked_while_behind=False, goal=(-3.0, 0.0), turn=0.6, poses=driven)
    poses = np.array(driven)
    distance = np.hypot(poses[:, 0] + 3.0, poses[:, 1])
    assert distance[40:].max() - distance[40:].min() > 1.0  # it would have triggered on the distance alone
    assert all(r.source is CommandSource.MPC for r in results)


def test_without_the_switch_there_is_no_turn_round():
    controller = build_controller('vphmpc', params_for_vehicle(CAR, recovery_turn_round=False), CAR)
    results, _ = drive(controller, 40)
    assert all(r.source is not CommandSource.RECOVERY for r in results)


def test_a_brake_ends_the_turn_round():
    # a status that says stop (stuck, goal reached, the watchdog) ends the manoeuvre: the next step is driven as
    # without it
    controller = build_controller('vphmpc', params_for_vehicle(CAR), CAR)
    results, _ = drive(controller, 60)
    assert controller.turn is not None and results[-1].source is CommandSource.RECOVERY
    assert controller.brake(0.0, 'stuck').command.speed == 0.0
    assert controller.turn is None
