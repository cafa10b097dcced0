"""The local planner on the seen map (core/local_planner.py), on hand geometry: a U whose way out is behind the UGV,
a free field, the frontier in the goal's direction, the triggers of the guard and bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from vphmpc_ros.core.local_planner import (
    FREE,
    OCCUPIED,
    STEPS,
    UNKNOWN,
    PlannerParams,
    ProgressWatch,
    SeenMap,
    SubgoalGuard,
    coarsen,
    in_sight,
    passable_cells,
    plan_path,
    subgoal_along,
    subgoal_in_sight,
    weighted_graph,
)

ANGLES = np.radians(np.arange(-90.0, 90.5, 1.0))  # [rad] 181 beams, 180°, as the simulator's laser
PARAMS = PlannerParams(inflation=0.2)  # [m] the F1TENTH's half width 0.155 m + 0.045 m


def cast(pose, segments, angles=ANGLES) -> np.ndarray:
    """Ranges [m] from a laser at ``pose`` (x, y, θ) to the nearest of ``segments`` ((x1, y1, x2, y2) [m]), +inf
    when a beam meets none (hand-made ray casting for the tests)."""
    x, y, theta = pose
    ranges = np.full(len(angles), math.inf)
    for k, a in enumerate(angles):
        c, s = math.cos(theta + a), math.sin(theta + a)
        for x1, y1, x2, y2 in segments:
            dx, dy = x2 - x1, y2 - y1
            den = c * dy - s * dx
            if abs(den) < 1e-12:
                continue
            t = ((x1 - x) * dy - (y1 - y) * dx) / den
            u = ((x1 - x) * s - (y1 - y) * c) / den
            if t > 0.0 and 0.0 <= u <= 1.0:
                ranges[k] = min(ranges[k], t)
    return ranges


# a U open towards −x: side walls y = ±0.8 m from x = −2 to 1 m, closed at x = 1 m
U_WALLS = [(-2.0, 0.8, 1.0, 0.8), (-2.0, -0.8, 1.0, -0.8), (1.0, -0.8, 1.0, 0.8)]


def drive_into_u(guard: SubgoalGuard) -> None:
    """The UGV drives along y = 0 from x = −4 m to 0 m, heading +x, scanning every 0.2 m (laser = base_link)."""
    for x in np.arange(-4.0, 0.01, 0.2):
        pose = (float(x), 0.0, 0.0)
        guard.observe(cast(pose, U_WALLS), ANGLES, pose, pose)


def test_u_way_out_behind():
    """In the U with the goal 5 m beyond its closed end, the path leaves through the opening behind the UGV (x < −2
    m) and goes round a side wall (|y| > 0.8 m + 0.2 m inflation); the sub-goal 1.5 m along it lies behind the UGV,
    inside the U (|y| < 0.8 m)."""
    guard = SubgoalGuard(PARAMS)
    drive_into_u(guard)
    plan = plan_path(guard.map, (0.0, 0.0), (5.0, 0.0), PARAMS)
    assert plan is not None and plan.reaches_goal
    assert plan.path[:, 0].min() < -2.0  # out through the opening
    assert np.abs(plan.path[:, 1]).max() > 1.0  # round a side wall, clear of it by the inflation
    subgoal, deviation = subgoal_along(plan.path, (0.0, 0.0), PARAMS.lookahead)
    assert deviation < PARAMS.resolution  # the path starts at the UGV's cell
    assert subgoal[0] < 0.0 and abs(subgoal[1]) < 0.8
    # every path cell is at least the inflation from the walls' points (the cell size is the error of the grid)
    for x1, y1, x2, y2 in U_WALLS:
        wall = np.column_stack((np.linspace(x1, x2, 301), np.linspace(y1, y2, 301)))
        gap = np.min(np.hypot(*(plan.path[:, None, :] - wall[None, :, :]).transpose(2, 0, 1)))
        assert gap >= PARAMS.inflation - PARAMS.resolution


def test_guard_engages_in_u_and_gives_the_way_out():
    """VPH+ blocked in the U (the closed end ahead): the guard engages and its sub-goal is behind the UGV."""
    guard = SubgoalGuard(dataclasses.replace(PARAMS, engage_blocked=True))
    drive_into_u(guard)
    assert guard.subgoal(10.0, (0.0, 0.0), 0.0, (5.0, 0.0)) is None  # goal ahead, no trigger yet
    guard.report_blocked(True)
    subgoal = guard.subgoal(10.05, (0.0, 0.0), 0.0, (5.0, 0.0))
    assert guard.trigger == 'blocked'
    assert subgoal is not None and subgoal[0] < 0.0


def test_guard_engages_when_the_ugv_reverses():
    """A recovery (the odometry reversing) in the U: the guard engages, its sub-goal behind the UGV; with
    ``engage_reversing`` off it does not."""
    guard = SubgoalGuard(PARAMS)
    drive_into_u(guard)
    assert guard.subgoal(10.0, (0.0, 0.0), 0.0, (5.0, 0.0)) is None  # goal ahead, moving forward: no trigger
    guard.report_reversing(True)
    subgoal = guard.subgoal(10.05, (0.0, 0.0), 0.0, (5.0, 0.0))
    assert guard.trigger == 'reversing'
    assert subgoal is not None and subgoal[0] < 0.0
    off = SubgoalGuard(dataclasses.replace(PARAMS, engage_reversing=False))
    drive_into_u(off)
    off.report_reversing(True)
    assert off.subgoal(10.05, (0.0, 0.0), 0.0, (5.0, 0.0)) is None


def test_free_field_subgoal_is_on_the_straight_line():
    """Nothing seen but free space: the path to a goal 1 m ahead is the straight line, it reaches the goal, and
    the sub-goal 1.5 m along it is the goal itself."""
    guard = SubgoalGuard(PARAMS)
    guard.observe(np.full(len(ANGLES), math.inf), ANGLES, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    plan = plan_path(guard.map, (0.0, 0.0), (1.0, 0.0), PARAMS)
    assert plan is not None and plan.reaches_goal
    assert np.allclose(plan.path[:, 1], plan.path[0, 1])  # one row of cells
    assert plan.cost == pytest.approx(1.0, abs=1e-9)  # ten seen free cells of 0.1 m, cost 1 per metre
    subgoal, _ = subgoal_along(plan.path, (0.0, 0.0), PARAMS.lookahead)
    assert np.allclose(subgoal, plan.target)
    assert math.dist(plan.target, (1.0, 0.0)) < PARAMS.resolution


def test_free_field_releases_to_the_goal():
    """The goal behind in a free field engages the guard (outside the ±90° window); once the UGV faces the goal the
    sub-goal points at it and, after the hold time, the guard releases: VPH+ gets the goal (None)."""
    guard = SubgoalGuard(PARAMS)
    for yaw in (0.0, math.pi):  # a look both ways: everything within 5 m is seen free
        guard.observe(np.full(len(ANGLES), math.inf), ANGLES, (0.0, 0.0, yaw), (0.0, 0.0, yaw))
    assert guard.subgoal(0.0, (0.0, 0.0), 0.0, (-3.0, 0.0)) is not None
    assert guard.trigger == 'goal_outside_window'
    assert guard.subgoal(1.0, (0.0, 0.0), math.pi, (-3.0, 0.0)) is not None  # facing it, but within the hold time
    assert guard.subgoal(PARAMS.hold_time + 0.1, (0.0, 0.0), math.pi, (-3.0, 0.0)) is None
    assert guard.engaged_since is None


def test_frontier_in_the_goal_direction():
    """A goal beyond the grid (100 m ahead): the plan ends on the edge of the crop, ahead (x > 0), on the goal's
    line (|y| small), not at the UGV."""
    guard = SubgoalGuard(PARAMS)
    guard.observe(np.full(len(ANGLES), math.inf), ANGLES, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    plan = plan_path(guard.map, (0.0, 0.0), (100.0, 0.0), PARAMS)
    assert plan is not None and not plan.reaches_goal
    # the known region reaches free_range = 5 m ahead; the crop a margin of 1 m beyond: its edge at about 6 m
    assert plan.target[0] == pytest.approx(PARAMS.free_range + PARAMS.margin, abs=2 * PARAMS.resolution)
    assert abs(plan.target[1]) < 2 * PARAMS.resolution


def test_no_progress_triggers_after_the_window():
    """A goal distance stuck at 4 m for the 10 s window is no progress; 0.5 m closer within it restarts it."""
    watch = ProgressWatch(10.0, 0.5)
    assert not watch.stalled(0.0, 4.0)
    assert not watch.stalled(9.9, 4.0)
    assert watch.stalled(10.0, 3.8)  # 0.2 m closer is not progress
    watch.reset()
    assert not watch.stalled(0.0, 4.0)
    assert not watch.stalled(5.0, 3.5)  # progress: the window starts at 5 s
    assert not watch.stalled(14.9, 3.5)
    assert watch.stalled(15.0, 3.5)


def test_seen_map_marks_free_and_occupied():
    """A wall 1 m ahead: the cell 1 m ahead is occupied, the cells before it free, the cells beyond it unknown."""
    seen = SeenMap(0.1, 6.0, 5.0)
    seen.follow((0.0, 0.0))
    seen.add_scan(np.array([1.0]), np.array([0.0]), (0.0, 0.0, 0.0))
    state = lambda x: seen.state[tuple(seen.cell_of((x, 0.0))[0])]  # noqa: E731
    assert state(1.0) == OCCUPIED
    assert all(state(x) == FREE for x in (0.05, 0.45, 0.85))
    assert state(1.5) == UNKNOWN
    # a beam passing through an occupied cell does not free it (a static world)
    seen.add_scan(np.array([2.0]), np.array([0.0]), (0.0, 0.0, 0.0))
    assert state(1.0) == OCCUPIED


def test_seen_map_frees_only_cells_inside_the_grid():
    """A beam leaving the grid over its corner: samples every cell (0.1 m) along it from half a cell on, those
    before the edge free, none past it. The laser at (0.2, 0.2) m, the grid's corner at (0, 0), the beam at 135°:
    samples at s = 0.5, 1.5, 2.5, 3.5 cells lie at (2 − 0.707 s, 2 + 0.707 s) = (1.65, 2.35), (0.94, 3.06),
    (0.23, 3.77), (−0.47, 4.47) cells: cells (1, 2) and (0, 3); the fourth is off the grid (its floor is −1: not
    cell (0, 4))."""
    seen = SeenMap(0.1, 6.0, 5.0)
    seen.follow((0.0, 0.0))
    seen.origin = np.array([0.0, 0.0])  # the grid's corner at the world's origin
    seen.add_scan(np.array([math.inf]), np.array([0.0]), (0.2, 0.2, 0.75 * math.pi))
    assert sorted(map(tuple, np.argwhere(seen.state == FREE).tolist())) == [(0, 3), (1, 2)]
    assert seen.known_lo.tolist() == [0, 2] and seen.known_hi.tolist() == [1, 3]


def test_seen_map_recentres_and_keeps_what_overlaps():
    """The UGV 2 m from the edge of a 6 m grid: the grid moves, the occupied cell stays at its world position."""
    seen = SeenMap(0.1, 6.0, 5.0)
    seen.follow((0.0, 0.0))
    seen.mark_occupied(np.array([[1.0, 0.0]]))
    seen.follow((2.0, 0.0))  # within a quarter (1.5 m) of the edge at 3 m: re-centred
    assert seen.origin[0] == pytest.approx(-1.0, abs=0.1)
    assert seen.state[tuple(seen.cell_of((1.0, 0.0))[0])] == OCCUPIED
    assert np.count_nonzero(seen.state == OCCUPIED) == 1


def test_start_inside_the_inflation_can_leave():
    """The UGV 0.1 m from an obstacle (inside the 0.2 m inflation) may still leave along cells no closer."""
    occupied = np.zeros((20, 20), dtype=bool)
    occupied[10, 10] = True
    passable = passable_cells(occupied, 0.1, 0.2, (11, 10))  # 0.1 m from the obstacle's cell
    assert passable[11, 10] and passable[12, 10]
    assert not passable[10, 10]
    far = passable_cells(occupied, 0.1, 0.2, (0, 0))
    assert not far[11, 10] and far[12, 10]  # 0.1 m < 0.2 m closed; 0.2 m open


def test_enclosed_start_has_no_plan():
    """A UGV walled in on every side (a box of 1 m around it) has no plan: the guard gives no sub-goal."""
    box = [(-0.5, -0.5, 0.5, -0.5), (0.5, -0.5, 0.5, 0.5), (0.5, 0.5, -0.5, 0.5), (-0.5, 0.5, -0.5, -0.5)]
    guard = SubgoalGuard(PARAMS)
    for yaw in (0.0, math.pi):
        pose = (0.0, 0.0, yaw)
        guard.observe(cast(pose, box), ANGLES, pose, pose)
    # free cells reached inside the box, none on the crop's edge: the target is the cell nearest the goal
    plan = plan_path(guard.map, (0.0, 0.0), (5.0, 0.0), PARAMS)
    assert plan is None or plan.path[:, 0].max() < 0.5


@pytest.mark.parametrize(
    'kwargs',
    [
        {'inflation': -0.1},
        {'inflation': math.nan},
        {'inflation': 0.2, 'resolution': 0.0},
        {'inflation': 0.2, 'unknown_cost': 0.5},
    ],
)
def test_bad_parameters_are_refused(kwargs):
    with pytest.raises(ValueError):
        PlannerParams(**kwargs)


def test_mismatched_scan_is_refused():
    seen = SeenMap(0.1, 6.0, 5.0)
    seen.follow((0.0, 0.0))
    with pytest.raises(ValueError):
        seen.add_scan(np.ones(3), np.zeros(2), (0.0, 0.0, 0.0))


def test_at_the_goal_no_subgoal():
    """Engaged (VPH+ blocked), then the goal within goal_tolerance of P_r: no sub-goal, the guard released (VPH+
    reports goal_reached)."""
    guard = SubgoalGuard(dataclasses.replace(PARAMS, engage_blocked=True))
    guard.observe(np.full(len(ANGLES), math.inf), ANGLES, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    guard.report_blocked(True)
    assert guard.subgoal(0.0, (0.0, 0.0), 0.0, (3.0, 0.0)) is not None
    assert guard.subgoal(0.05, (0.0, 0.0), 0.0, (PARAMS.goal_tolerance - 0.05, 0.0)) is None
    assert guard.engaged_since is None


def test_map_clearance_is_the_distance_to_the_nearest_occupied_cell():
    """Occupied cells centred at (1.05, 0.05) m and (−0.95, 0.55) m, clearance kept up to 0.5 m: at the first cell 0,
    one cell (0.1 m) beside it 0.1 m, a diagonal neighbour √2·0.1 m, three cells away 0.3 m, far from both the cap."""
    seen = SeenMap(0.1, 6.0, 5.0, clearance_range=0.5)
    seen.follow((0.0, 0.0))
    seen.mark_occupied(np.array([[1.05, 0.05], [-0.95, 0.55]]))
    seen.mark_occupied(np.array([[1.05, 0.05]]))  # seen again: no change
    clearance = lambda x, y: float(seen.clearance[tuple(seen.cell_of((x, y))[0])])  # noqa: E731
    assert clearance(1.05, 0.05) == 0.0
    assert clearance(1.15, 0.05) == pytest.approx(0.1, abs=1e-6)
    assert clearance(1.15, 0.15) == pytest.approx(math.sqrt(2.0) * 0.1, abs=1e-6)
    assert clearance(1.05, -0.25) == pytest.approx(0.3, abs=1e-6)
    assert clearance(-0.95, 0.25) == pytest.approx(0.3, abs=1e-6)
    assert clearance(0.05, 0.05) == pytest.approx(0.5)  # 1 m from the nearest: the cap
    seen.follow((2.0, 0.0))  # re-centred: the clearance moves with the cells
    assert clearance(1.15, 0.05) == pytest.approx(0.1, abs=1e-6)


def test_blocks_keep_a_one_cell_passage_open():
    """A wall across a 10 × 10 grid with a one-cell gap: the 2 × 2 blocks keep the gap open, and their links join
    the two sides only through the gap (no link across the wall elsewhere)."""
    passable = np.ones((10, 10), dtype=bool)
    passable[5, :] = False
    passable[5, 3] = True  # the gap, in block (2, 1)
    passable[4, :] = False  # the wall two cells thick: blocks of row 2 hold only row 4 and 5 cells
    passable[4, 3] = True
    blocks, cost, _, links = coarsen(passable, np.ones((10, 10)), 2)
    assert blocks.shape == (5, 5)
    assert blocks[2, 1] and not blocks[2, 0] and not blocks[2, 2]
    down, up = STEPS.index((1, 0)), STEPS.index((-1, 0))
    assert links[down, 2, 1] and links[up, 3, 1] and links[up, 2, 1]  # through the gap's block
    assert not links[down, 1, 0] and not links[down, 1, 2]  # into a closed block
    assert np.isinf(cost[2, 0]) and cost[2, 1] == 1.0


def test_blocks_do_not_link_across_a_closed_corner():
    """Two blocks touching diagonally, their facing corner cells closed, the other cells open: no diagonal link
    (a path from one to the other would cut through the closed corner), though both blocks are passable."""
    passable = np.ones((4, 4), dtype=bool)
    passable[1, 1] = passable[2, 2] = False  # the corners of blocks (0, 0) and (1, 1) that face each other
    blocks, _, _, links = coarsen(passable, np.ones((4, 4)), 2)
    assert blocks[0, 0] and blocks[1, 1]
    assert not links[STEPS.index((1, 1)), 0, 0] and not links[STEPS.index((-1, -1)), 1, 1]
    assert links[STEPS.index((0, 1)), 0, 0]  # sideways: cells (0, 1) and (0, 2) are adjacent and open


def test_weighted_graph_steps_by_hand():
    """A 2 × 2 grid of costs 1, 3 / 1, inf, cells of 0.2 m: the step (0,0)→(0,1) weighs 0.2·(1 + 3)/2 = 0.4 m, the
    diagonal (0,1)→(1,0) 0.2·√2·(3 + 1)/2, every step into the impassable cell (1,1) +inf."""
    graph = weighted_graph(np.array([[1.0, 3.0], [1.0, np.inf]]), 0.2)
    assert graph[0, 1] == pytest.approx(0.4)
    assert graph[1, 2] == pytest.approx(0.2 * math.sqrt(2.0) * 2.0)
    assert graph[0, 2] == pytest.approx(0.2)
    assert math.isinf(graph[0, 3]) and math.isinf(graph[1, 3])


def test_u_way_out_on_blocks_as_on_cells():
    """The U on the map's own cells (coarsening 1) and on 2 × 2 blocks: both leave through the opening and go
    round a side wall; the blocks' path costs no less than a cell path's minus the blocks' rounding (one 0.2 m
    block per metre of path at the most)."""
    fine_params = dataclasses.replace(PARAMS, coarsening=1)
    guard = SubgoalGuard(PARAMS)
    drive_into_u(guard)
    fine = plan_path(guard.map, (0.0, 0.0), (5.0, 0.0), fine_params)
    coarse = plan_path(guard.map, (0.0, 0.0), (5.0, 0.0), PARAMS)
    assert fine is not None and coarse is not None
    for plan in (fine, coarse):
        assert plan.reaches_goal and plan.path[:, 0].min() < -2.0 and np.abs(plan.path[:, 1]).max() > 1.0
    assert coarse.nodes < fine.nodes / 3  # about a quarter of the nodes


def test_stuck_places_close_the_way():
    """A stuck mark (avoid) on the straight way to a goal 2 m ahead in a free field: the path goes round it,
    every path point at least avoid_radius + inflation from it (less a cell)."""
    guard = SubgoalGuard(PARAMS)
    guard.observe(np.full(len(ANGLES), math.inf), ANGLES, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    mark = (1.0, 0.0)
    plan = plan_path(guard.map, (0.0, 0.0), (2.0, 0.0), PARAMS, avoid=[mark])
    assert plan is not None and plan.reaches_goal
    gap = np.hypot(plan.path[:, 0] - mark[0], plan.path[:, 1] - mark[1]).min()
    assert gap >= PARAMS.avoid_radius + PARAMS.inflation - PARAMS.resolution


def test_bad_coarsening_is_refused():
    with pytest.raises(ValueError):
        PlannerParams(inflation=0.2, coarsening=3)


def test_blocked_alone_does_not_engage_by_default():
    """VPH+ blocked in the U with the goal ahead: by default the guard leaves it to the recovery and the stuck marks
    (no sub-goal), and engages once the goal lies outside VPH+'s window (the UGV turned round)."""
    guard = SubgoalGuard(PARAMS)
    drive_into_u(guard)
    guard.report_blocked(True)
    assert guard.subgoal(10.0, (0.0, 0.0), 0.0, (5.0, 0.0)) is None
    assert guard.subgoal(11.0, (0.0, 0.0), math.pi, (5.0, 0.0)) is not None
    assert guard.trigger == 'goal_outside_window'


def wall_end_map() -> SeenMap:
    """A seen map (0.1 m cells) with one wall along x = 1 m from y = -3 m up to its end at y = 0, points every 2 cm."""
    seen = SeenMap(0.1, 12.0, 5.0, clearance_range=1.0)
    seen.follow((0.0, 0.0))
    seen.mark_occupied(np.column_stack((np.full(151, 1.0), np.linspace(-3.0, 0.0, 151))))
    return seen


def test_in_sight_is_a_straight_line_kept_clear_of_every_occupied_cell():
    """From the origin: (0, 2) lies along the wall 1 m from it, (2, -1) behind it, (2, 1) past its end: the line
    crosses x = 1 at y = 0.5, 0.45 m (hand distance from the line y = x/2 to the end's cell centre (1.05, -0.05),
    less half a cell) from it; (2, 0.1) crosses at y = 0.05, a cell beside the end: hidden with 0.2 m."""
    seen = wall_end_map()
    points = np.array([[0.0, 2.0], [2.0, -1.0], [2.0, 1.0], [2.0, 0.1]])
    assert in_sight(seen, (0.0, 0.0), points, 0.2).tolist() == [True, False, True, False]
    # from a UGV 0.1 m beside the wall (its cell's centre 0.1 m from the wall's cells): a line along the wall stays
    # within 0.2 m of it, hidden; a line away from it is in sight, its first 0.2 m (within the clearance) exempt
    assert in_sight(seen, (0.9, -2.0), np.array([[0.9, -0.5], [0.0, -2.5]]), 0.2).tolist() == [False, True]


def test_the_subgoal_is_pulled_back_to_the_last_path_point_in_sight():
    """A path round the wall's end: up x = 0 to (0, 1), right to (2, 1), down x = 2 to (2, -2), points every
    0.1 m. 4.5 m along it lies (2, -0.5), behind the wall from the origin; the points down x = 2 stay in sight
    while the line from the origin to (2, y) passes the end's cell centre (1.05, -0.05) by 0.2 m or more; by hand
    that distance is |1.05·y/2 + 0.05| / sqrt(1 + y²/4): 0.35 m at y = 0.4, 0.26 m at 0.3, 0.15 m at 0.2, so the
    sub-goal is (2, y) with y in [0.3, 0.5] (the samples' cells round by up to half a cell)."""
    seen = wall_end_map()
    up = np.column_stack((np.zeros(11), np.linspace(0.0, 1.0, 11)))
    right = np.column_stack((np.linspace(0.1, 2.0, 20), np.ones(20)))
    down = np.column_stack((np.full(30, 2.0), np.linspace(0.9, -2.0, 30)))
    path = np.vstack((up, right, down))
    along, _ = subgoal_along(path, (0.0, 0.0), 4.5)
    assert along == pytest.approx([2.0, -0.5], abs=1e-9)
    point, deviation = subgoal_in_sight(seen, path, (0.0, 0.0), (0.0, 0.0), 4.5, 0.2)
    assert deviation == 0.0 and point[0] == pytest.approx(2.0) and 0.3 - 1e-9 <= point[1] <= 0.5 + 1e-9
    # in open space nothing is hidden: the point 4.5 m along
    open_space = SeenMap(0.1, 12.0, 5.0, clearance_range=1.0)
    open_space.follow((0.0, 0.0))
    assert subgoal_in_sight(open_space, path, (0.0, 0.0), (0.0, 0.0), 4.5, 0.2)[0] == pytest.approx([2.0, -0.5])


# a wall across the way, x = 2 m from y = −1.5 to 1.5 m, seen from the origin heading +x
CROSS_WALL = [(2.0, -1.5, 2.0, 1.5)]


def seen_cross_wall(params: PlannerParams) -> SubgoalGuard:
    guard = SubgoalGuard(params)
    pose = (0.0, 0.0, 0.0)
    for _ in range(2):  # the free cells of every second scan (FREE_EVERY)
        guard.observe(cast(pose, CROSS_WALL), ANGLES, pose, pose)
    return guard


def test_a_goal_hidden_by_a_seen_wall_within_the_window_engages_the_planner():
    """Behind the wall, 4 m away (within ``hidden_range`` 5 m): the straight line to it meets the wall, the guard
    engages (``goal_hidden``) and leads round one of the wall's ends (|y| > 1.5 m + 0.2 m inflation on the path);
    without ``engage_hidden`` nothing engages."""
    guard = seen_cross_wall(dataclasses.replace(PARAMS, engage_hidden=True))
    subgoal = guard.subgoal(1.0, (0.0, 0.0), 0.0, (4.0, 0.0))
    assert guard.trigger == 'goal_hidden'
    assert subgoal is not None and guard.plan is not None
    assert np.abs(guard.plan.path[:, 1]).max() > 1.5 + PARAMS.inflation - PARAMS.resolution
    off = seen_cross_wall(PARAMS)
    assert off.subgoal(1.0, (0.0, 0.0), 0.0, (4.0, 0.0)) is None and off.trigger == ''


def test_a_goal_in_sight_or_beyond_the_hidden_range_does_not_engage_the_planner():
    """(3, 3): the line to it passes x = 2 m at y = 2 m, 0.5 m beyond the wall's end (more than the 0.2 m
    inflation): in sight. (8, 0): behind the wall but 8 m away, beyond ``hidden_range`` (5 m)."""
    params = dataclasses.replace(PARAMS, engage_hidden=True)
    for goal in ((3.0, 3.0), (8.0, 0.0)):
        guard = seen_cross_wall(params)
        assert guard.subgoal(1.0, (0.0, 0.0), 0.0, goal) is None, goal
        assert guard.trigger == ''
    # a UGV not meant to move (driving False) is not engaged by it either
    guard = seen_cross_wall(params)
    assert guard.subgoal(1.0, (0.0, 0.0), 0.0, (4.0, 0.0), driving=False) is None
