"""The feasibility oracle on hand-drawn worlds whose answers follow from the F1TENTH car's geometry.

F1TENTH (config/vehicles/f1tenth.yaml): body l x w = 0.58 m x 0.31 m, base_link (rear axle) o = 0.125 m ahead of
the rear edge, so the front edge is f = l - o = 0.455 m ahead of it; wheelbase L = 0.3302 m, δ_max = 0.4189 rad:
minimum turning radius R = L / tan(δ_max) = 0.7416 m. Every expected value below is derived from these numbers.
"""

import contextlib
import dataclasses
import math
import os

import numpy as np
import pytest
from proc_sockets import descendants

from vphmpc_ros.bench.oracle import (
    GRID_EXCESS,
    Body,
    GridHeuristic,
    ObstacleIndex,
    OracleError,
    OracleParams,
    OracleResult,
    arc_poses,
    cached_feasibility,
    feasibility,
    oracle_key,
    path_clearance,
    path_poses,
    search_area,
)
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.scenario import scenario_from_dict

CAR = load_vehicle('f1tenth')
W, REAR = CAR.body_width, CAR.body_rear_overhang
F = CAR.body_length - REAR  # [m] front edge ahead of base_link
R = CAR.wheelbase / math.tan(CAR.max_steering_angle)  # [m]
#: coarse enough for fast tests: 0.1 m cells, 10 degree headings, one pass (weighted A*, as by default)
FAST = OracleParams(yaw_bins=36, refine=False, max_expansions=60_000)
WALL = 0.1  # [m] thickness of the hand-drawn walls


def box(x_min, y_min, x_max, y_max, yaw=0.0):
    return {
        'type': 'box',
        'x': 0.5 * (x_min + x_max),
        'y': 0.5 * (y_min + y_max),
        'yaw': yaw,
        'size_x': x_max - x_min,
        'size_y': y_max - y_min,
    }


def closed_room(x_min, y_min, x_max, y_max):
    """Four walls whose inner faces are the given rectangle."""
    t = WALL
    return [
        box(x_min - t, y_min - t, x_max + t, y_min),
        box(x_min - t, y_max, x_max + t, y_max + t),
        box(x_min - t, y_min, x_min, y_max),
        box(x_max, y_min, x_max + t, y_max),
    ]


def world(obstacles, start, goal=None, waypoints=None, name='hand'):
    data = {
        'name': name,
        'time_limit': 60.0,
        'vehicle': 'f1tenth',
        'start': {'x': start[0], 'y': start[1], 'yaw': start[2]},
        'world': {'obstacles': obstacles},
    }
    if waypoints is not None:
        data['waypoints'] = [{'x': x, 'y': y, 'tolerance': tol} for x, y, tol in waypoints]
    else:
        data['goal'] = {'x': goal[0], 'y': goal[1], 'tolerance': goal[2]}
    return scenario_from_dict(data, check_vehicle=False)


def oracle(scenario, **changes):
    return feasibility(scenario, CAR, dataclasses.replace(FAST, **changes))


# --- the exact collision test -----------------------------------------------------------------------------------


def collides_alone(obstacle, pose=(0.0, 0.0, 0.0)):
    scenario = world([obstacle], start=(-3.0, -3.0, 0.0), goal=(3.0, 3.0, 0.5))
    body = Body.of(CAR)
    index = ObstacleIndex(scenario, body, search_area(scenario, 2.0))
    return bool(index.collides(*(np.array([v]) for v in pose))[0])


@pytest.mark.parametrize('gap, hit', [(0.001, False), (-0.001, True)])
def test_cylinders_beside_in_front_and_at_a_corner(gap, hit):
    # body at the origin heading +x: x in [-o, f], y in [-w/2, w/2]
    r = 0.1
    assert collides_alone({'type': 'cylinder', 'x': F + r + gap, 'y': 0.0, 'radius': r}) is hit
    assert collides_alone({'type': 'cylinder', 'x': 0.1, 'y': -(W / 2 + r + gap), 'radius': r}) is hit
    assert collides_alone({'type': 'cylinder', 'x': -(REAR + r + gap), 'y': 0.05, 'radius': r}) is hit
    # diagonally off the front-left corner: the nearest body point is the corner itself
    d = (r + gap) / math.sqrt(2.0)
    assert collides_alone({'type': 'cylinder', 'x': F + d, 'y': W / 2 + d, 'radius': r}) is hit


@pytest.mark.parametrize('gap, hit', [(0.001, False), (-0.001, True)])
def test_a_rotated_box_that_only_its_own_axis_separates(gap, hit):
    # a 0.4 m square turned by 45 degrees whose face passes `gap` from the body's front-left corner: its extent
    # along the body's x and y axes overlaps the body's, so only the box's face normal (1, 1)/sqrt(2) separates
    h = 0.2
    n = np.array([1.0, 1.0]) / math.sqrt(2.0)
    centre = np.array([F, W / 2]) + n * (h + gap)
    square = box(centre[0] - h, centre[1] - h, centre[0] + h, centre[1] + h, yaw=math.pi / 4)
    assert collides_alone(square) is hit
    # and the same box turned with the car: the car at yaw 90 deg has its front-left corner at (-w/2, f)
    turned = np.array([-W / 2, F]) + np.array([-n[0], n[1]]) * (h + gap)
    square = box(turned[0] - h, turned[1] - h, turned[0] + h, turned[1] + h, yaw=-math.pi / 4)
    assert collides_alone(square, pose=(0.0, 0.0, math.pi / 2)) is hit


def test_arcs_are_the_bicycle_circles():
    # a quarter circle at full lock: the rear axle ends R ahead and R to the left
    dx, dy, dyaw = arc_poses(1.0 / R, np.array([0.5 * math.pi * R, -0.5 * math.pi * R]))
    assert (
        dx == pytest.approx([R, -R])
        and dy == pytest.approx([R, R])
        and dyaw == pytest.approx([math.pi / 2, -math.pi / 2])
    )
    assert Body.of(CAR).turning_radius == pytest.approx(0.7416, abs=1e-4)


# --- hand worlds ------------------------------------------------------------------------------------------------

CORRIDOR = closed_room(-1.0, -0.5, 8.0, 0.5)  # 1 m wide, 9 m long


def test_straight_corridor_is_the_straight_distance():
    # goal (5, 0) within 0.3 m: driving straight, the front edge reaches x = 4.7 when base_link is at 5 - 0.3 - f
    # = 4.245 m. No path is shorter than the distance at which base_link comes within tol + reach of the goal
    # (reach = hypot(f, w/2) = 0.481 m): 5 - 0.3 - 0.481 = 4.219 m. The goal is checked every 0.2 / 9 m of arc.
    result = oracle(world(CORRIDOR, (0.0, 0.0, 0.0), goal=(5.0, 0.0, 0.3)))
    assert result.feasible == 'yes' and result.reason == 'goal reached'
    assert 5.0 - 0.3 - math.hypot(F, W / 2) - 1e-9 <= result.path_length <= 5.0 - 0.3 - F + 0.2 / 9 + 1e-9
    assert result.reverse_length == 0.0 and result.direction_changes == 0
    assert result.path[0][:3] == (0.0, 0.0, 0.0)


def test_waypoints_are_passed_in_order():
    # (4, 0) first, then back to (2, 0): forward until the front is within 0.3 of x = 4 (base_link at 3.245), then
    # the rear edge (o behind base_link) must come within 0.3 of x = 2: base_link back to 2.425, 0.82 m of reverse
    result = oracle(world(CORRIDOR, (0.0, 0.0, 0.0), waypoints=[(4.0, 0.0, 0.3), (2.0, 0.0, 0.3)]))
    assert result.feasible == 'yes'
    forward, back = 4.0 - 0.3 - F, (4.0 - 0.3 - F) - (2.0 + 0.3 + REAR)
    assert result.path_length == pytest.approx(forward + back, abs=0.06)
    assert result.reverse_length == pytest.approx(back, abs=0.06)
    # in the other order the goal (4, 0) ends it: straight ahead
    other = oracle(world(CORRIDOR, (0.0, 0.0, 0.0), waypoints=[(2.0, 0.0, 0.3), (4.0, 0.0, 0.3)]))
    assert other.path_length == pytest.approx(forward, abs=0.03) and other.reverse_length == 0.0


def gap_world(gap):
    """A 3.6 m x 1.2 m room split at x = 1 by a wall with a centred gap ``gap`` [m] wide; start left, goal right."""
    wall = [box(1.0, -0.6, 1.0 + WALL, -gap / 2), box(1.0, gap / 2, 1.0 + WALL, 0.6)]
    return world(closed_room(-0.8, -0.6, 2.8, 0.6) + wall, (-0.2, 0.0, 0.0), goal=(2.2, 0.0, 0.2))


def test_a_gap_narrower_than_the_body_is_infeasible():
    # 0.9 w = 0.279 m: the body (0.31 m wide) cannot pass whatever its heading, though the 0.25 m disc inscribed
    # around base_link could: so it is the search that has to find out, by exhausting the left half of the room
    result = oracle(gap_world(0.9 * W))
    assert (result.feasible, result.reason) == ('no', 'reachable space exhausted')
    assert result.expansions > 100 and math.isnan(result.path_length)


def test_a_gap_one_and_a_half_body_widths_wide_is_feasible():
    # 1.5 w = 0.465 m, straight ahead: base_link from x = -0.2 until the front is within 0.2 of x = 2.2
    scenario = gap_world(1.5 * W)
    result = oracle(scenario)
    assert result.feasible == 'yes'
    assert result.path_length == pytest.approx((2.2 - 0.2 - F) - (-0.2), abs=0.03)
    # the simulator's clearance along the path: the body passes the gap's edges (0.465 - 0.31) / 2 from each side
    assert path_clearance(scenario, CAR, result) == pytest.approx((1.5 * W - W) / 2, abs=0.01)


def test_paths_are_the_arcs_between_their_poses():
    # a quarter circle at full lock, forward, then back along a straight line: 0.5 pi R + 0.3 m of rear-axle path
    quarter = (R, R, math.pi / 2, 1)
    poses = path_poses(((0.0, 0.0, 0.0, 0), quarter, (R, R - 0.3, math.pi / 2, -1)), spacing=0.01)
    assert poses[0] == pytest.approx([0.0, 0.0, 0.0]) and poses[-1] == pytest.approx([R, R - 0.3, math.pi / 2])
    on_arc = poses[poses[:, 2] < math.pi / 2 - 1e-9]  # the first leg: every pose R from the centre (0, R)
    assert np.hypot(on_arc[:, 0], on_arc[:, 1] - R) == pytest.approx(R)
    steps = np.hypot(np.diff(poses[:, 0]), np.diff(poses[:, 1]))
    assert steps.sum() == pytest.approx(0.5 * math.pi * R + 0.3, abs=1e-3) and steps.max() <= 0.01 + 1e-9


def test_a_closed_wall_is_a_no_without_search():
    closed = world(closed_room(-0.8, -0.6, 2.8, 0.6) + [box(1.0, -0.6, 1.1, 0.6)], (-0.2, 0.0, 0.0), (2.2, 0.0, 0.2))
    result = oracle(closed)
    assert (result.feasible, result.expansions) == ('no', 0)
    assert result.reason == 'no 2D path for the disc inscribed in the body'


def test_a_start_in_an_obstacle_is_a_no():
    result = oracle(world([box(-0.1, -0.1, 0.1, 0.1)], (0.0, 0.0, 0.0), goal=(3.0, 0.0, 0.2)))
    assert (result.feasible, result.reason) == ('no', 'start in collision')


# A dead-end corridor of inner width 1.2 m along x, closed at x = 1.3 (ahead of the start) and x = -4; the start
# (0, -0.34) heads +x, towards the closed end; the goal (-3, 0) lies behind it.
#
# Forward only: while the heading turns from 0 to 90 deg (curvature <= 1/R), base_link rises by at least
# R (1 - cos 90 deg) = R, and the body spans from its right side (w/2 below base_link, at heading 0) to its front
# edge (f above base_link, at heading 90 deg): the corridor would have to be wider than R + f + w/2 = 1.352 m. In
# 1.2 m the heading therefore stays within (-90, 90) deg, x only grows, and no body point ever gets behind
# x = -hypot(o, w/2): the goal, 3 m back, is out of reach.
#
# With reversing, a three-point turn fits: forward at full left lock through 62 deg, reverse at full right lock
# through 35 deg, forward at full left lock through 83 deg sweeps the body over y in [-0.188, 0.870] m around the
# start's y (sampled in `three_point_turn_sweep`, below: 1.058 m), inside [-0.6, 0.6] from y = -0.34.
UTURN_Y = -0.34
UTURN = world(closed_room(-4.0, -0.6, 1.3, 0.6), (0.0, UTURN_Y, 0.0), goal=(-3.0, 0.0, 0.2))


def three_point_turn_sweep(start_y):
    """(y_min, y_max, x_max) [m] of the body corners over the three-point turn above, from (0, start_y, 0)."""
    corners = np.array([[F, W / 2], [F, -W / 2], [-REAR, W / 2], [-REAR, -W / 2]])
    x, y, yaw = 0.0, start_y, 0.0
    ys, xs = [], []
    for direction, turn_sign, angle in ((1, 1, 62.0), (-1, -1, 35.0), (1, 1, 83.0)):
        kappa = turn_sign / R
        for s in direction * np.radians(np.linspace(0.0, angle, 100)) * R:
            dx, dy, dyaw = arc_poses(kappa, np.array([s]))
            c, sn = math.cos(yaw), math.sin(yaw)
            px, py, pyaw = x + c * dx[0] - sn * dy[0], y + sn * dx[0] + c * dy[0], yaw + dyaw[0]
            rot = np.array([[math.cos(pyaw), math.sin(pyaw)], [-math.sin(pyaw), math.cos(pyaw)]])
            points = np.array([px, py]) + corners @ rot
            xs += points[:, 0].tolist()
            ys += points[:, 1].tolist()
        x, y, yaw = px, py, pyaw
    assert yaw == pytest.approx(math.pi)  # 62 + 35 + 83 = 180 deg: turned round
    return min(ys), max(ys), max(xs)


def test_the_three_point_turn_fits_the_corridor():
    # the premise of the next test, checked: the manoeuvre stays off the walls
    y_min, y_max, x_max = three_point_turn_sweep(UTURN_Y)
    assert y_max - y_min == pytest.approx(1.058, abs=0.002)
    assert y_min > -0.6 and y_max < 0.6 and x_max < 1.3
    forward_only_width = R + F + W / 2  # [m] the narrowest corridor in which the heading can reach 90 deg
    assert forward_only_width == pytest.approx(1.352, abs=1e-3) and forward_only_width > 1.2


def test_a_u_turn_narrower_than_the_turning_circle_needs_reversing():
    forward_only = oracle(UTURN, allow_reverse=False)
    assert (forward_only.feasible, forward_only.reason) == ('no', 'reachable space exhausted')
    # with reversing at 3x the cost of driving forward, reversing all the way (about 2.7 m, cost 8) costs more
    # than turning round (a few metres of manoeuvre, then forward): the path found turns and arrives forward
    turned = oracle(UTURN, allow_reverse=True, reverse_factor=3.0, heuristic_weight=1.0)  # the cheapest path
    assert turned.feasible == 'yes'
    assert turned.direction_changes >= 1 and turned.reverse_length < 1.5
    last = turned.path[-1]
    assert last[3] == 1 and math.cos(last[2]) < -0.5  # driving forward, heading back towards -x


def test_the_refined_pass_runs_after_an_exhausted_one():
    result = oracle(UTURN, allow_reverse=False, refine=True)
    assert (result.feasible, result.passes) == ('no', 2)
    coarse = oracle(UTURN, allow_reverse=False)
    assert coarse.passes == 1 and result.expansions > coarse.expansions


# --- budget and heuristic ---------------------------------------------------------------------------------------


def test_an_exhausted_budget_is_unknown():
    straight = world(CORRIDOR, (0.0, 0.0, 0.0), goal=(5.0, 0.0, 0.3))
    result = oracle(straight, max_expansions=3)
    assert (result.feasible, result.reason, result.expansions) == ('unknown', 'expansion budget', 3)
    ticks = iter(range(10_000))  # a clock one second further on every look
    timed = feasibility(straight, CAR, dataclasses.replace(FAST, max_seconds=0.5), clock=lambda: float(next(ticks)))
    assert (timed.feasible, timed.reason) == ('unknown', 'time budget')


def test_the_heuristic_is_below_the_path_length():
    for scenario in (gap_world(1.5 * W), UTURN):
        result = oracle(scenario)
        body = Body.of(CAR)
        heuristic = GridHeuristic(scenario, body, search_area(scenario, 2.0 * R + CAR.body_length), 0.05)
        start = (np.array([scenario.start.x]), np.array([scenario.start.y]))
        assert 0.0 < heuristic(*start, 0)[0] <= result.path_length
    assert pytest.approx(1.0275, abs=1e-4) == GRID_EXCESS  # 16-neighbour length over straight, at 13.3 deg


def test_parameters_are_checked():
    with pytest.raises(OracleError, match='steering_values'):
        oracle(UTURN, steering_values=4)  # no straight-ahead arc
    with pytest.raises(OracleError, match='reverse_factor'):
        oracle(UTURN, reverse_factor=0.5)


# --- the cache --------------------------------------------------------------------------------------------------


def test_a_cache_hit_returns_the_stored_verdict_without_searching(tmp_path):
    scenario = gap_world(1.5 * W)
    first = cached_feasibility(scenario, CAR, FAST, tmp_path)
    assert not first.cached and first.expansions > 0 and len(list(tmp_path.rglob('*.json'))) == 1

    def no_search(*args):
        raise AssertionError('searched although the result was cached')

    again = cached_feasibility(scenario, CAR, FAST, tmp_path, search=no_search)
    assert again.cached and again.key == first.key
    assert (again.feasible, again.path_length, again.expansions, again.path) == (
        first.feasible,
        first.path_length,
        first.expansions,
        first.path,
    )
    # the name does not count, the world, the vehicle and the parameters do
    renamed = dataclasses.replace(scenario, name='other')
    assert oracle_key(renamed, CAR, FAST) == first.key
    assert oracle_key(gap_world(1.4 * W), CAR, FAST) != first.key
    assert oracle_key(scenario, dataclasses.replace(CAR, body_width=0.3), FAST) != first.key
    assert oracle_key(scenario, CAR, dataclasses.replace(FAST, margin=0.01)) != first.key
    # the budgets do not: a search that ended within one ends the same within a larger one
    assert oracle_key(scenario, CAR, dataclasses.replace(FAST, max_expansions=5, max_seconds=9.0)) == first.key


def test_a_cached_unknown_is_searched_again_with_a_larger_budget(tmp_path):
    scenario = gap_world(1.5 * W)
    small = cached_feasibility(scenario, CAR, dataclasses.replace(FAST, max_expansions=2), tmp_path)
    assert (small.feasible, small.expansions) == ('unknown', 2)
    again = cached_feasibility(scenario, CAR, dataclasses.replace(FAST, max_expansions=2), tmp_path)
    assert again.cached and again.feasible == 'unknown'  # the same budget: nothing to gain
    larger = cached_feasibility(scenario, CAR, FAST, tmp_path)
    assert not larger.cached and larger.feasible == 'yes'
    assert cached_feasibility(scenario, CAR, FAST, tmp_path).cached  # and stored in its place


def test_a_time_cut_result_is_not_cached_and_a_broken_file_is_recomputed(tmp_path):
    def cut(*args):
        return OracleResult('unknown', math.nan, 'time budget', 7, 1.0)

    assert cached_feasibility(UTURN, CAR, FAST, tmp_path, search=cut).feasible == 'unknown'
    assert not list(tmp_path.rglob('*.json'))
    answer = OracleResult('no', math.nan, 'reachable space exhausted', 7, 1.0)
    cached_feasibility(UTURN, CAR, FAST, tmp_path, search=lambda *a: answer)
    (stored,) = tmp_path.rglob('*.json')
    stored.write_text('{"result": {"feasible": "maybe"}}')
    assert cached_feasibility(UTURN, CAR, FAST, tmp_path, search=lambda *a: answer).cached is False


def test_the_by_hand_command_prints_the_verdict(tmp_path, capsys):
    from vphmpc_ros.bench.oracle import main
    from vphmpc_ros.bench.suites import write_scenario

    data = {
        'name': 'gap',
        'time_limit': 20.0,
        'vehicle': 'f1tenth',
        'start': {'x': -0.2, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 2.2, 'y': 0.0, 'tolerance': 0.2},
        'world': {'obstacles': closed_room(-0.8, -0.6, 2.8, 0.6)},
    }
    path = write_scenario(data, tmp_path / 'gap.yaml')
    assert main([str(path), '--no-refine', '--plot', str(tmp_path / 'gap.png')]) == 0
    assert capsys.readouterr().out.startswith('gap: yes (goal reached); path 1.')
    assert (tmp_path / 'gap.png').read_bytes()[:4] == b'\x89PNG'
    assert main([str(tmp_path / 'missing.yaml')]) == 2


INTERRUPTED_JUDGE = """
import signal, sys, time
from vphmpc_ros.bench import oracle

def interrupt(signum, frame):
    raise KeyboardInterrupt  # as vphmpc-bench turns its SIGTERM

def search_for_minutes(scenario_file, params, cache_dir):
    time.sleep(300.0)  # a search of a large map with a large budget
    return scenario_file, 'never'

oracle.scenario_file_feasibility = search_for_minutes  # the workers are forked: they see it too
signal.signal(signal.SIGTERM, interrupt)
try:
    oracle.judge_files(['a.yaml', 'b.yaml', 'c.yaml'], oracle.OracleParams(), None, jobs=2)
except KeyboardInterrupt:
    sys.exit(130)
sys.exit(0)
"""


def _running(pid: int) -> bool:
    """The process exists and is no zombie (a reparented zombie may wait for a reaper that never comes)."""
    try:
        with open(f'/proc/{pid}/stat') as handle:
            return handle.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


def test_an_interrupt_stops_the_parallel_oracle_and_its_workers():
    """SIGTERM to the judging process alone (as a job runner or ``kill`` sends it) ends it and its workers at once,
    though each worker is in a search of minutes (stood in for by a sleep). Before, the parent waited for every
    search its workers had begun, and a worker took the next file after its own interrupt.
    """
    import subprocess
    import sys
    import time

    judge = subprocess.Popen([sys.executable, '-c', INTERRUPTED_JUDGE])
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60.0
        while len(descendants(judge.pid)) < 2 and judge.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        workers = sorted(descendants(judge.pid))
        assert len(workers) >= 2, 'the two workers did not start'
        time.sleep(1.0)  # both searches under way
        judge.send_signal(15)
        assert judge.wait(timeout=20.0) == 130
        deadline = time.monotonic() + 5.0
        while any(_running(pid) for pid in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert [pid for pid in workers if _running(pid)] == []
    finally:
        if judge.poll() is None:
            judge.kill()
        for pid in workers:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, 9)
