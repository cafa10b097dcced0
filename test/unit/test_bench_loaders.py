"""BARN and MRPB loaders against entries read by hand from the shared data files, and the BARN score formula."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vphmpc_ros.bench import BENCHMARKS_ENV, BenchmarkDataError, benchmarks_dir
from vphmpc_ros.bench.barn import barn_dir, barn_files, barn_score, load_barn_suite, load_barn_world
from vphmpc_ros.bench.mrpb import load_mrpb_tests, world_scene
from vphmpc_ros.bench.rasterize import parse_scenario
from vphmpc_ros.bench.scenarios import BENCHMARK_KEY, reference_length, sim_scenario

REPO = Path(__file__).resolve().parents[2]
DATA = benchmarks_dir()  # where the loaders look: $VPHMPC_BENCHMARKS_DIR, else <repo>/../shared/benchmarks


@pytest.fixture
def shared_data(monkeypatch):
    """The shared data must be there (CI has it next to the clone): a missing folder fails, it never skips. The
    loaders read it where it is (the autouse fixture below unsets the variable for the tests of the default).
    """
    monkeypatch.setenv(BENCHMARKS_ENV, str(DATA))
    assert (DATA / 'barn').is_dir() and (DATA / 'mrpb').is_dir(), (
        f'shared benchmark data not found at {DATA}: put shared/benchmarks next to the clone or set ${BENCHMARKS_ENV}'
    )


needs_data = pytest.mark.usefixtures('shared_data')


@pytest.fixture(autouse=True)
def default_location(monkeypatch):
    monkeypatch.delenv(BENCHMARKS_ENV, raising=False)


# --- BARN score: score = success * OT / clip(AT, 2 OT, 8 OT), OT = L / 2 --------------------------------------


@pytest.mark.parametrize(
    'time, expected',
    [
        (20.0, 6.2156 / 20.0),  # L = 12.4312 m: OT = 6.2156 s; 2 OT = 12.4312 s <= 20 s <= 8 OT = 49.7248 s
        (30.0, 6.2156 / 30.0),  # 0.20719
        (5.0, 0.5),  # faster than 2 OT: clipped to 2 OT
        (12.4312, 0.5),
        (60.0, 0.125),  # slower than 8 OT: clipped to 8 OT
    ],
)
def test_barn_score_by_hand(time, expected):
    assert barn_score(True, time, 12.4312) == pytest.approx(expected)


def test_barn_score_of_a_failure_is_zero_and_bad_input_raises():
    assert barn_score(False, math.nan, 12.4312) == 0.0
    assert barn_score(False, 20.0, 12.4312) == 0.0
    with pytest.raises(ValueError, match='time'):
        barn_score(True, math.nan, 12.4312)
    with pytest.raises(ValueError, match='optimal_path_length'):
        barn_score(True, 20.0, 0.0)


# --- where the data lives ----------------------------------------------------------------------------------------


def test_data_folder_defaults_next_to_the_repository_and_follows_the_env_var(monkeypatch, tmp_path):
    assert benchmarks_dir() == REPO.parent / 'shared' / 'benchmarks'
    monkeypatch.setenv(BENCHMARKS_ENV, str(tmp_path))
    assert benchmarks_dir() == tmp_path and barn_dir() == tmp_path / 'barn'


def test_a_missing_data_folder_is_named(monkeypatch, tmp_path):
    monkeypatch.setenv(BENCHMARKS_ENV, str(tmp_path / 'nowhere'))
    with pytest.raises(BenchmarkDataError, match='nowhere'):
        load_barn_suite()
    with pytest.raises(BenchmarkDataError, match='tests.json'):
        load_mrpb_tests()


# --- BARN loader -----------------------------------------------------------------------------------------------


@needs_data
def test_barn_world_1_as_read_by_hand():
    scenario = load_barn_world(DATA / 'barn' / 'barn_1.json')
    assert scenario['name'] == 'barn_1'
    assert scenario['vehicle'] == 'f1tenth'
    assert scenario['time_limit'] == 100.0
    assert scenario['start'] == {'x': -2.25, 'y': 3.0, 'yaw': 1.57}
    assert scenario['goal'] == {'x': -2.25, 'y': 13.0, 'tolerance': 1.0}
    obstacles = scenario['world']['obstacles']
    assert len(obstacles) == 237
    assert obstacles[0] == {'type': 'cylinder', 'x': -0.075, 'y': 0.075, 'radius': 0.075}
    assert 'map' not in scenario['world']
    assert reference_length(scenario) == 12.4312
    assert scenario[BENCHMARK_KEY]['suite'] == 'barn' and scenario[BENCHMARK_KEY]['family'] == 'barn'


@needs_data
def test_barn_world_10_as_read_by_hand():
    scenario = load_barn_world(DATA / 'barn' / 'barn_10.json')
    obstacles = scenario['world']['obstacles']
    assert len(obstacles) == 318
    assert obstacles[-1] == {'type': 'cylinder', 'x': -0.075, 'y': 9.525, 'radius': 0.075}
    assert reference_length(scenario) == 11.1155


@needs_data
def test_barn_suite_is_the_250_worlds_in_index_order_without_the_evaluation_worlds():
    files = barn_files()
    assert len(files) == 250
    assert [f.name for f in files[:6]] == [
        'barn_1.json',
        'barn_2.json',
        'barn_3.json',
        'barn_4.json',
        'barn_5.json',
        'barn_7.json',
    ]
    assert not any(int(f.stem.split('_')[1]) % 6 == 0 for f in files)
    assert [s['name'] for s in load_barn_suite(limit=3)] == ['barn_1', 'barn_2', 'barn_3']


@needs_data
def test_barn_scenario_is_accepted_by_the_simulator_reader():
    scenario = load_barn_world(DATA / 'barn' / 'barn_1.json')
    parsed = parse_scenario(scenario, check_vehicle=True)  # also: the F1TENTH footprint is clear at the start
    assert len(parsed.world.cylinders) == 237
    assert BENCHMARK_KEY not in sim_scenario(scenario) and BENCHMARK_KEY in scenario


def test_broken_barn_files_name_the_file_and_the_field(tmp_path):
    good = {
        'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 5.0, 'y': 0.0, 'tolerance': 1.0},
        'time_limit': 100.0,
        'optimal_path_length': 5.0,
        'cylinders': [[1.0, 2.0, 0.075]],
    }
    cases = {
        'no_goal': ({k: v for k, v in good.items() if k != 'goal'}, 'goal'),
        'bad_radius': ({**good, 'cylinders': [[1.0, 2.0, -1.0]]}, r'cylinders\[0\]'),
        'bad_length': ({**good, 'optimal_path_length': 'long'}, 'optimal_path_length'),
        'bad_start': ({**good, 'start': {'x': 0.0, 'y': None, 'yaw': 0.0}}, 'y'),
    }
    for name, (data, field) in cases.items():
        path = tmp_path / f'{name}.json'
        path.write_text(json.dumps(data))
        with pytest.raises(BenchmarkDataError, match=field) as info:
            load_barn_world(path)
        assert name in str(info.value)
    (tmp_path / 'garbage.json').write_text('{not json')
    with pytest.raises(BenchmarkDataError, match='garbage.json'):
        load_barn_world(tmp_path / 'garbage.json')


# --- MRPB loader -----------------------------------------------------------------------------------------------


def test_partially_unknown_tests_run_in_the_full_scene():
    assert world_scene('office02_partially_unknown', True) == 'office02'
    assert world_scene('office02', False) == 'office02'


@needs_data
def test_mrpb_entries_as_read_by_hand():
    scenarios = load_mrpb_tests(with_reference=False)
    assert len(scenarios) == 25
    maze = scenarios[0]
    assert maze['name'] == 'mrpb_maze_1'
    assert maze['start'] == {'x': 8.671, 'y': -12.264, 'yaw': 1.571}
    assert maze['goal'] == {'x': 2.881, 'y': 10.824, 'tolerance': 0.5}  # the goal's yaw is dropped
    assert maze['world'] == {'map': str((DATA / 'mrpb' / 'maze' / 'map.yaml').resolve())}
    assert Path(maze['world']['map']).is_absolute()
    unknown = next(s for s in scenarios if s['name'] == 'mrpb_office02_partially_unknown_1')
    assert unknown['start'] == {'x': -12.775, 'y': -5.447, 'yaw': 0.0}
    assert unknown['goal'] == {'x': 4.052, 'y': -2.671, 'tolerance': 0.5}
    assert unknown['world']['map'] == str((DATA / 'mrpb' / 'office02' / 'map.yaml').resolve())
    assert unknown[BENCHMARK_KEY]['test_map'] == str(
        (DATA / 'mrpb' / 'office02_partially_unknown' / 'map.yaml').resolve()
    )
    assert unknown[BENCHMARK_KEY]['family'] == 'office02'
    # without a reference path: twice the straight line sets the time limit, 20 s + 2 * 23.79 m / 0.5 m/s
    assert reference_length(maze) is None
    straight = math.hypot(8.671 - 2.881, -12.264 - 10.824)
    assert maze['time_limit'] == math.ceil(20.0 + 2.0 * straight / 0.5)


@needs_data
def test_mrpb_reference_path_is_at_least_the_straight_line():
    narrow = load_mrpb_tests(limit=6)[5]
    assert narrow['name'] == 'mrpb_narrow_graph_3'
    length = reference_length(narrow)
    straight = math.hypot(4.55 - 3.986, -0.402 - 3.975)  # start and goal of the entry, by hand: 4.41 m
    assert length is not None and length >= straight
    assert narrow['time_limit'] == math.ceil(20.0 + length / 0.5)
    parsed = parse_scenario(narrow, check_vehicle=True)
    assert parsed.world.grid is not None and parsed.world.grid.blocked.shape == (380, 380)


def test_broken_mrpb_tests_name_the_field(tmp_path):
    (tmp_path / 'room').mkdir()
    (tmp_path / 'room' / 'map.yaml').write_text('image: map.pgm\n')
    entry = {
        'name': 't1',
        'scene': 'room',
        'map': 'room/map.yaml',
        'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 1.0, 'y': 0.0, 'yaw': 0.0, 'tolerance': 0.5},
        'partially_unknown': False,
    }
    cases = [
        ({**entry, 'goal': {'x': 1.0, 'tolerance': 0.5}}, 'goal.y'),
        ({**entry, 'scene': 'hall'}, 'scene'),
        ({k: v for k, v in entry.items() if k != 'partially_unknown'}, 'partially_unknown'),
    ]
    for data, field in cases:
        (tmp_path / 'tests.json').write_text(json.dumps([data]))
        with pytest.raises(BenchmarkDataError, match=field):
            load_mrpb_tests(tmp_path, with_reference=False)


def test_points_along_a_polyline_by_hand():
    from vphmpc_ros.bench.mrpb import points_along

    # an L: 0 -> (4, 0) -> (4, 3), 7 m; every 3 m: (3, 0), (4, 2), then the end (4, 3)
    path = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]])
    np.testing.assert_allclose(points_along(path, 3.0), [[3.0, 0.0], [4.0, 2.0], [4.0, 3.0]])
    # a mark exactly on the end is the end, once
    np.testing.assert_allclose(points_along(np.array([[0.0, 0.0], [6.0, 0.0]]), 3.0), [[3.0, 0.0], [6.0, 0.0]])
    np.testing.assert_allclose(points_along(np.array([[0.0, 0.0], [1.0, 0.0]]), 3.0), [[1.0, 0.0]])  # shorter
    with pytest.raises(ValueError):
        points_along(path, 0.0)


@needs_data
def test_mrpb_with_a_global_path_follows_waypoints_on_the_tests_map():
    from vphmpc_ros.bench.astar import inflate
    from vphmpc_ros.bench.mrpb import GLOBAL_PATH_TOLERANCE
    from vphmpc_ros.bench.rasterize import rasterize, world_to_cell
    from vphmpc_ros.bench.suites import mrpb_suite
    from vphmpc_ros.core.vehicle import load_vehicle
    from vphmpc_sim.maps import load_map

    plain = mrpb_suite(DATA / 'mrpb', 'mrpb', names=('mrpb_maze_1',)).scenarios[0]
    (followed,) = mrpb_suite(DATA / 'mrpb', 'mrpb', names=('mrpb_maze_1',), global_path=3.0).scenarios
    assert 'goal' not in followed and followed[BENCHMARK_KEY]['global_path'] == 3.0
    waypoints = followed['waypoints']
    assert waypoints[-1] == plain['goal']  # the goal last, with its own tolerance
    assert all(w['tolerance'] == GLOBAL_PATH_TOLERANCE for w in waypoints[:-1]) and len(waypoints) >= 3
    points = [(followed['start']['x'], followed['start']['y'])] + [(w['x'], w['y']) for w in waypoints]
    gaps = [math.dist(a, b) for a, b in zip(points, points[1:], strict=False)]
    assert max(gaps) <= 3.0 + 1e-6  # along the path every 3 m: straight-line gaps are no longer
    # every waypoint is free on the test's own map (what the global planner was given)
    test_map = {**plain, 'world': {'map': plain[BENCHMARK_KEY]['test_map']}}
    grid = rasterize(parse_scenario(test_map))
    assert not any(grid.blocked[world_to_cell(grid, x, y)] for x, y in points[1:])
    # the world stays the full scene; the reference path runs through points of the same A* path: as long, to the
    # few per cent by which a shortcut A* polyline through them differs
    assert followed['world'] == plain['world']
    assert reference_length(followed) == pytest.approx(reference_length(plain), rel=0.05)
    # the partially unknown office: its goal lies in a part of the test's map that is unknown; the global planner
    # plans through unknown cells (ROS navigation's allow_unknown), so the test gets waypoints, each free of the true
    # world's obstacles (inflated by the half width) though the test map did not show them all
    (unknown,) = mrpb_suite(
        DATA / 'mrpb', 'mrpb', names=('mrpb_office02_partially_unknown_1',), global_path=3.0
    ).scenarios
    assert 'goal' not in unknown and unknown[BENCHMARK_KEY]['global_path'] == 3.0
    test_grid = load_map(unknown[BENCHMARK_KEY]['test_map'])  # unknown blocks: what the test map does not show
    goal = unknown['waypoints'][-1]
    assert test_grid.blocked[world_to_cell(test_grid, goal['x'], goal['y'])]  # the goal is in the unknown part
    world = inflate(load_map(unknown['world']['map']), load_vehicle('f1tenth').half_width)
    assert not any(world[world_to_cell(test_grid, w['x'], w['y'])] for w in unknown['waypoints'])
    with pytest.raises(ValueError, match='mrpb-global-path'):
        mrpb_suite(DATA / 'mrpb', 'mrpb', names=('mrpb_maze_1',), global_path=-1.0)


def _map_files(folder: Path, name: str, pixels: np.ndarray) -> str:
    """A map_server map (0.1 m cells, origin (0, 0)) of ``pixels`` (row 0 the top) -> its YAML path."""
    h, w = pixels.shape
    (folder / f'{name}.pgm').write_bytes(b'P5\n%d %d\n255\n' % (w, h) + pixels.astype(np.uint8).tobytes())
    (folder / f'{name}.yaml').write_text(
        f'image: {name}.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n'
        'occupied_thresh: 0.65\nfree_thresh: 0.196\n'
    )
    return str(folder / f'{name}.yaml')


def test_global_path_runs_through_unknown_cells_and_skips_waypoints_on_true_obstacles(tmp_path):
    from vphmpc_ros.bench.mrpb import GLOBAL_PATH_TOLERANCE, with_global_path

    # 4 m x 2 m; the test map knows x < 2 m only (the rest unknown, 205); the true world is free but for a wall
    # x in [2.9, 3.1] m, y in [0, 1.4] m (rows 6..19 from the top, 20 rows of 0.1 m)
    known = np.full((20, 40), 254)
    known[:, 20:] = 205
    world = np.full((20, 40), 254)
    world[6:, 29:31] = 0
    scenario = {
        'start': {'x': 0.5, 'y': 1.0, 'yaw': 0.0},
        'goal': {'x': 3.6, 'y': 1.0, 'tolerance': 0.3},
        'world': {'map': _map_files(tmp_path, 'world', world)},
        BENCHMARK_KEY: {'test_map': _map_files(tmp_path, 'test', known)},
    }
    half_width = 0.155  # [m] inflated by 0.205 m in all: the 2 m wide test map's straight line y = 1 m stays free
    # every 2.5 m along the straight 3.1 m path: (3.0, 1.0), on the true wall: left out, the goal alone remains
    sparse = with_global_path(scenario, 2.5, half_width)
    assert sparse[BENCHMARK_KEY]['global_path'] == 2.5 and sparse['waypoints'] == [scenario['goal']]
    # every 1 m: (1.5, 1), (2.5, 1), (3.5, 1): 0.4 m from the wall (more than 0.205 m), all kept, then the goal
    dense = with_global_path(scenario, 1.0, half_width)
    points = [(w['x'], w['y']) for w in dense['waypoints'][:-1]]
    np.testing.assert_allclose(points, [(1.5, 1.0), (2.5, 1.0), (3.5, 1.0)], atol=1e-9)
    assert all(w['tolerance'] == GLOBAL_PATH_TOLERANCE for w in dense['waypoints'][:-1])
    assert dense['waypoints'][-1] == scenario['goal'] and 'goal' not in dense
    # the goal on an occupied cell of the test map: no global path, the goal is kept
    known[6:, 35:38] = 0
    scenario[BENCHMARK_KEY]['test_map'] = _map_files(tmp_path, 'test2', known)
    none = with_global_path(scenario, 1.0, half_width)
    assert none[BENCHMARK_KEY]['global_path'] == 'none' and none['goal'] == scenario['goal']
