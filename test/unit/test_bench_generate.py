"""Generated built-in suite: deterministic per seed, only feasible scenarios kept, infeasible ones dropped."""

import copy
import math

import numpy as np
import pytest

from vphmpc_ros.bench import generate
from vphmpc_ros.bench.astar import reference_path
from vphmpc_ros.bench.generate import FAMILIES, candidate, generate_family, generate_suite, keep_if_feasible
from vphmpc_ros.bench.rasterize import parse_scenario
from vphmpc_ros.bench.scenarios import BENCHMARK_KEY, make_scenario, reference_length
from vphmpc_ros.core.vehicle import load_vehicle

RES = 0.1  # [m] coarse grid keeps the tests fast
MARGIN = 0.05  # [m]
MANTA = load_vehicle('manta')


@pytest.fixture(scope='module')
def suite():
    return generate_suite(seed=7, count_per_family=1, resolution=RES, margin=MARGIN)


def test_every_family_yields_scenarios_in_order(suite):
    assert [s[BENCHMARK_KEY]['family'] for s in suite] == list(FAMILIES)
    assert all(s[BENCHMARK_KEY]['suite'] == 'generated' and s['vehicle'] == 'manta' for s in suite)
    assert len({s['name'] for s in suite}) == len(suite)


def test_generation_is_deterministic_per_seed():
    first = generate_family('forest_dense', seed=3, count=2, resolution=RES)
    again = generate_family('forest_dense', seed=3, count=2, resolution=RES)
    other = generate_family('forest_dense', seed=4, count=2, resolution=RES)
    assert first == again
    assert first[0]['world'] != other[0]['world']
    # a candidate depends only on (family, seed, index): not on how many are asked for
    assert generate_family('forest_dense', seed=3, count=1, resolution=RES)[0] == first[0]
    assert candidate('u_dead_end', 5, 2) == candidate('u_dead_end', 5, 2)


def _distance_to_obstacle(points, obstacle):
    """Distance [m] from points (P, 2) to one primitive, from plane geometry (a wall is a box lengthened by half
    its thickness at both ends, as the simulator builds it)."""
    if obstacle['type'] == 'cylinder':
        return np.hypot(points[:, 0] - obstacle['x'], points[:, 1] - obstacle['y']) - obstacle['radius']
    if obstacle['type'] == 'wall':
        x1, y1, x2, y2, t = (obstacle[k] for k in ('x1', 'y1', 'x2', 'y2', 'thickness'))
        cx, cy, yaw = (x1 + x2) / 2, (y1 + y2) / 2, math.atan2(y2 - y1, x2 - x1)
        sx, sy = math.hypot(x2 - x1, y2 - y1) + t, t
    else:
        cx, cy, yaw, sx, sy = (obstacle[k] for k in ('x', 'y', 'yaw', 'size_x', 'size_y'))
    c, s = math.cos(yaw), math.sin(yaw)
    u = np.abs(c * (points[:, 0] - cx) + s * (points[:, 1] - cy)) - sx / 2
    v = np.abs(-s * (points[:, 0] - cx) + c * (points[:, 1] - cy)) - sy / 2
    return np.hypot(np.maximum(u, 0), np.maximum(v, 0))  # 0 inside


def test_generated_scenarios_are_feasible(suite):
    for scenario in suite:
        parse_scenario(scenario, check_vehicle=True)  # the simulator accepts it, start clear
        length = reference_length(scenario)
        start, goal = scenario['start'], scenario['goal']
        assert length >= math.hypot(goal['x'] - start['x'], goal['y'] - start['y']) - 1e-9, scenario['name']
        assert scenario['time_limit'] == math.ceil(20.0 + length / 0.5)
        # the reference path keeps the vehicle's half width plus margin from every obstacle, up to a grid cell
        path = reference_path(scenario, MANTA.half_width, MARGIN, RES).path
        assert reference_path(scenario, MANTA.half_width, MARGIN, RES).length == pytest.approx(length)
        samples = np.concatenate(
            [np.linspace(a, b, max(2, int(np.linalg.norm(b - a) / 0.02))) for a, b in zip(path[:-1], path[1:])]
        )
        clearance = min(_distance_to_obstacle(samples, o).min() for o in scenario['world']['obstacles'])
        assert clearance >= MANTA.half_width + MARGIN - RES, scenario['name']


def test_infeasible_candidates_are_dropped(monkeypatch):
    # even candidates get a gap of 0.5 body widths (0.225 m): narrower than the manta inflated, 2 * (0.225 + 0.05) m;
    # odd ones 4 body widths (1.8 m)
    monkeypatch.setattr(generate, 'GAP_WIDTH_FACTORS', (0.5, 4.0))
    kept = generate_family('wall_gap', seed=11, count=2, resolution=RES, max_attempts=4)
    assert [s['name'] for s in kept] == ['wall_gap_11_001', 'wall_gap_11_003']
    assert keep_if_feasible(candidate('wall_gap', 11, 0), resolution=RES) is None


def _two_rooms(gap_width):
    """A 10 m x 6 m arena split by a wall at x = 5 m with a centred gap of ``gap_width`` m (0: closed)."""
    half = gap_width / 2
    obstacles = generate.arena(-1.0, -3.0, 9.0, 3.0)
    obstacles += (
        [generate.box(4.9, -3.0, 5.1, -half), generate.box(4.9, half, 5.1, 3.0)]
        if gap_width
        else [generate.box(4.9, -3.0, 5.1, 3.0)]
    )
    return make_scenario(
        'rooms',
        vehicle='manta',
        time_limit=1.0,
        start=(0.0, 0.0, 0.0),
        goal=(8.0, 0.0, 1.0),
        suite='generated',
        family='test',
        obstacles=obstacles,
    )


def test_keep_if_feasible_by_geometry():
    closed = keep_if_feasible(_two_rooms(0.0), resolution=RES)
    assert closed is None
    narrow = keep_if_feasible(_two_rooms(0.4), resolution=RES)  # 0.4 m < 2 * (0.225 + 0.05) m
    assert narrow is None
    scenario = _two_rooms(1.2)
    original = copy.deepcopy(scenario)
    kept = keep_if_feasible(scenario, resolution=RES)
    assert scenario == original  # input untouched
    assert reference_length(kept) == pytest.approx(8.0)  # straight through the centred gap
    assert kept['time_limit'] == math.ceil(20.0 + 8.0 / 0.5)


def test_start_inside_an_obstacle_is_dropped():
    scenario = _two_rooms(1.2)
    scenario['world']['obstacles'].append({'type': 'cylinder', 'x': 0.3, 'y': 0.0, 'radius': 0.2})
    assert keep_if_feasible(scenario, resolution=RES) is None


def test_corridor_walls_are_mitred_offsets():
    # centre line (0,0) -> (4,0) -> (4,3); offset 1 m to the left: (0,1) (3,1) (3,3); to the right: (0,-1) (5,-1) (5,3)
    centre = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]])
    assert generate.orthogonal_offset(centre, 1.0) == pytest.approx(np.array([[0, 1], [3, 1], [3, 3]]))
    assert generate.orthogonal_offset(centre, -1.0) == pytest.approx(np.array([[0, -1], [5, -1], [5, 3]]))


def test_bad_requests_raise():
    with pytest.raises(ValueError, match='family'):
        candidate('lava_lake', 0, 0)
    with pytest.raises(ValueError, match='seed'):
        candidate('wall_gap', -1, 0)
    with pytest.raises(ValueError, match='count'):
        generate_family('wall_gap', 0, -2)
