"""Grid A* and L* on small hand-drawn maps whose shortest paths are known by hand."""

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from vphmpc_ros.bench.astar import astar, inflate, plan_path, reference_path
from vphmpc_ros.bench.rasterize import parse_scenario, rasterize, world_to_cell
from vphmpc_ros.bench.scenarios import make_scenario
from vphmpc_sim.geometry import Pose2D
from vphmpc_sim.maps import OccupancyGrid

SQRT2 = math.sqrt(2.0)


def grid(rows, resolution=0.1):
    """A grid from strings, top row first ('#' blocked, '.' free), origin (0, 0)."""
    blocked = np.array([[c == '#' for c in row] for row in rows[::-1]])
    return OccupancyGrid(blocked=blocked, resolution=resolution, origin=Pose2D(0.0, 0.0, 0.0))


def centre(iy, ix, resolution=0.1):
    return ((ix + 0.5) * resolution, (iy + 0.5) * resolution)


CORRIDOR = grid(['#' * 21, '.' * 21, '.' * 21, '.' * 21, '#' * 21])  # 3 free rows: 0.3 m wide


def test_straight_corridor_is_its_length():
    result = plan_path(CORRIDOR, centre(2, 1), centre(2, 19), radius=0.0)
    assert result.feasible
    assert result.grid_length == pytest.approx(1.8)  # 18 cells of 0.1 m
    assert result.length == pytest.approx(1.8)
    assert result.path[0] == pytest.approx(centre(2, 1)) and result.path[-1] == pytest.approx(centre(2, 19))


def test_inflation_closes_a_gap_narrower_than_the_vehicle():
    # the corridor is 0.3 m wide: a vehicle of half width up to 0.15 m fits through the middle row, 0.16 m does not
    assert plan_path(CORRIDOR, centre(2, 1), centre(2, 19), radius=0.15).length == pytest.approx(1.8)
    closed = plan_path(CORRIDOR, centre(2, 1), centre(2, 19), radius=0.16)
    assert not closed.feasible and closed.reason == 'start blocked'


def test_inflation_of_a_wall_gap():
    # a wall across a 2.1 m x 2.1 m map with a 5-cell (0.5 m) gap: open for radius 0.25 m, closed above
    rows = ['.' * 21] * 10 + ['#' * 8 + '.' * 5 + '#' * 8] + ['.' * 21] * 10
    g = grid(rows)
    start, goal = centre(2, 10), centre(18, 10)
    assert plan_path(g, start, goal, radius=0.25).length == pytest.approx(1.6)  # straight through the gap
    assert plan_path(g, start, goal, radius=0.26).reason == 'no path'
    blocked = inflate(g, 0.25)
    assert not blocked[10, 10] and blocked[10, 9] and blocked[10, 11]  # only the middle cell stays free


def test_detour_around_a_wall():
    # 4 m x 4 m, 0.1 m cells; a wall two cells thick (x 1.9..2.1 m) from the bottom up to y = 3.0 m.
    # start cell (5, 5), goal cell (5, 34). The 8-connected path must cross row 30 and may not cut the wall's
    # corner: (5,5) -> (30,18) costs 12 + 13 sqrt2, three straight cells to (30,21), the mirror leg back down:
    # 27 + 26 sqrt2 cells.
    blocked = np.zeros((40, 40), dtype=bool)
    blocked[0:30, 19:21] = True
    g = OccupancyGrid(blocked=blocked, resolution=0.1, origin=Pose2D(0.0, 0.0, 0.0))
    result = plan_path(g, centre(5, 5), centre(5, 34), radius=0.0)
    assert result.feasible
    assert result.grid_length == pytest.approx(0.1 * (27 + 26 * SQRT2))
    # Shortcut: the path's vertices include (30,18), (30,19), (30,20), (30,21), centres (1.85..2.15, 3.05). From
    # the start (0.55, 0.55) the sight line to (1.95, 3.05) crosses x = 1.9 at y = 2.96 < 3.0 (the wall), the one to
    # (1.85, 3.05) stays left of x = 1.9: kept. From there the furthest visible vertex is (2.15, 3.05) (lines further
    # down cross the wall's top cells), and from it the goal is in sight: 2 hypot(1.3, 2.5) + 0.3 m.
    assert result.length == pytest.approx(2 * math.hypot(1.3, 2.5) + 0.3)
    assert result.path == pytest.approx(np.array([[0.55, 0.55], [1.85, 3.05], [2.15, 3.05], [3.45, 0.55]]))
    # above the taut string around the wall's corners (1.9, 3.0) and (2.1, 3.0), below the grid path
    assert 2 * math.hypot(1.9 - 0.55, 3.0 - 0.55) + 0.2 < result.length < result.grid_length
    for x, y in result.path:
        assert not blocked[world_to_cell(g, x, y)]


def test_blocked_map_is_infeasible():
    rows = ['.' * 10 + '#' + '.' * 10] * 7
    result = plan_path(grid(rows), centre(3, 2), centre(3, 18), radius=0.0)
    assert not result.feasible and result.reason == 'no path'
    assert result.length == math.inf and len(result.path) == 0


def test_start_inside_an_obstacle_or_outside_the_map():
    assert plan_path(CORRIDOR, centre(0, 3), centre(2, 19), 0.0).reason == 'start blocked'
    assert plan_path(CORRIDOR, centre(2, 3), centre(4, 19), 0.0).reason == 'goal blocked'
    assert plan_path(CORRIDOR, (-1.0, 0.25), centre(2, 19), 0.0).reason == 'outside the grid'


def test_no_corner_cutting_between_diagonal_obstacles():
    # two blocked cells touching at a corner: the diagonal between them is closed, the way round is 2 cells longer
    rows = ['...', '.#.', '#..']  # top row first: cells (iy, ix) = (0, 0) and (1, 1) blocked
    g = grid(rows, resolution=1.0)
    # (1, 0) -> (0, 1) is one diagonal step between the two blocked cells: closed. Round the top instead:
    # (1,0) (2,0) (2,1) (2,2) (1,2) (0,2) (0,1), six straight steps (every diagonal there touches (1, 1))
    found = astar(g.blocked, (1, 0), (0, 1))
    assert found is not None and found[1] == pytest.approx(6.0)
    found = astar(g.blocked, (2, 0), (0, 2))
    assert found is not None and found[1] == pytest.approx(4.0)  # (2,0)->(2,1)->(2,2)->(1,2)->(0,2)


def eight_connected_dijkstra(blocked, start, goal):
    """Shortest path by scipy's Dijkstra over the same graph (8 neighbours, no corner cutting): an oracle."""
    h, w = blocked.shape
    rows, cols, costs = [], [], []
    for y in range(h):
        for x in range(w):
            if blocked[y, x]:
                continue
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    ny, nx = y + dy, x + dx
                    if (dy or dx) and 0 <= ny < h and 0 <= nx < w and not blocked[ny, nx]:
                        if dy and dx and (blocked[y, nx] or blocked[ny, x]):
                            continue
                        rows.append(y * w + x)
                        cols.append(ny * w + nx)
                        costs.append(SQRT2 if dy and dx else 1.0)
    graph = coo_matrix((costs, (rows, cols)), shape=(h * w, h * w)).tocsr()
    return dijkstra(graph, indices=start[0] * w + start[1])[goal[0] * w + goal[1]]


@pytest.mark.parametrize('seed', range(5))
def test_astar_is_optimal_on_random_maps(seed):
    rng = np.random.default_rng(seed)
    blocked = rng.random((25, 25)) < 0.3
    blocked[0, 0] = blocked[24, 24] = False
    expected = eight_connected_dijkstra(blocked, (0, 0), (24, 24))
    found = astar(blocked, (0, 0), (24, 24))
    if math.isinf(expected):
        assert found is None
    else:
        assert found is not None and found[1] == pytest.approx(expected)
        cells = found[0]
        assert cells[0] == (0, 0) and cells[-1] == (24, 24)
        assert all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1 for a, b in zip(cells, cells[1:]))


def test_reference_path_of_a_scenario_around_a_cylinder():
    # a cylinder of radius 0.5 m between start (0, 0) and goal (6, 0); half width 0.2 + margin 0.05 m: the taut path
    # wraps a circle of radius 0.75 m: 2 * sqrt(3^2 - 0.75^2) + 0.75 * (pi - 2 acos(0.75 / 3)) = 6.1885 m
    scenario = make_scenario(
        'around',
        vehicle='manta',
        time_limit=30.0,
        start=(0.0, 0.0, 0.0),
        goal=(6.0, 0.0, 0.5),
        suite='test',
        family='test',
        obstacles=[{'type': 'cylinder', 'x': 3.0, 'y': 0.0, 'radius': 0.5}],
    )
    result = reference_path(scenario, half_width=0.2, margin=0.05, resolution=0.05, padding=1.5)
    expected = 2 * math.sqrt(9 - 0.75**2) + 0.75 * (math.pi - 2 * math.acos(0.75 / 3))
    assert result.feasible
    assert expected - 0.03 <= result.length <= expected + 0.1
    assert np.hypot(result.path[:, 0] - 3.0, result.path[:, 1]).min() >= 0.75 - 0.05


def test_rasterised_wall_is_lengthened_by_half_its_thickness_like_the_simulator():
    scenario = make_scenario(
        'wall',
        vehicle='manta',
        time_limit=30.0,
        start=(0.0, 0.0, 0.0),
        goal=(4.0, 0.0, 0.5),
        suite='test',
        family='test',
        obstacles=[{'type': 'wall', 'x1': 1.0, 'y1': 1.0, 'x2': 3.0, 'y2': 1.0, 'thickness': 0.2}],
    )
    g = rasterize(parse_scenario(scenario), resolution=0.1, padding=1.0)
    for (x, y), blocked in [
        ((0.95, 1.05), True),
        ((0.85, 1.05), False),
        ((3.05, 0.95), True),
        ((3.15, 0.95), False),
        ((2.0, 1.15), False),
        ((2.0, 0.95), True),
    ]:
        assert g.blocked[world_to_cell(g, x, y)] == blocked, (x, y)
