"""MRPB 1.0 (Mobile Robot Local Planning Benchmark) tests -> benchmark scenarios.

Data: ``<benchmarks>/mrpb/tests.json``, ``[{name, scene, map, start {x, y, yaw}, goal {x, y, yaw, tolerance},
partially_unknown}]``, and one ROS map_server map per scene (``<scene>/map.yaml``). The world is the scene's map
(absolute path); a ``partially_unknown`` test's map omits obstacles of the real world, so its world is the scene of
the same name without that suffix (``office02_partially_unknown`` -> ``office02``), as the data's README says; the
test's own map (what a map-based planner would be given) is kept as ``benchmark.test_map``.

Choices (the data set has no time limit and no vehicle): the vehicle defaults to the F1TENTH car, as for BARN (the
scenes are indoor, 38 m across); L* is the A* reference path on the world map inflated by the vehicle's half width
plus ``margin`` (:func:`vphmpc_ros.bench.astar.reference_path`) and the time limit is
:func:`vphmpc_ros.bench.scenarios.time_limit_for` of it. A test without an A* path is kept, not dropped, with
``reference_path_length`` None and the time limit of twice its straight-line distance; the goal's yaw is dropped
(the simulator's goal is a position with a tolerance).

MRPB's protocol (a local planner that follows a global path): with ``global_path`` > 0 [m] the scenario's goal
becomes waypoints every ``global_path`` metres along the A* path on the *test's* map (what a map-based global
planner is given: a partially unknown test's map lacks some obstacles; its unknown cells are traversable), the goal
last with its own tolerance (:func:`with_global_path`). The controllers are unchanged: they drive to each waypoint
the simulator publishes on ``goal_pose`` in turn.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from vphmpc_ros.bench import BenchmarkDataError, benchmarks_dir
from vphmpc_ros.bench.astar import inflate, plan_path, reference_path
from vphmpc_ros.bench.rasterize import world_to_cell
from vphmpc_ros.bench.scenarios import BENCHMARK_KEY, make_scenario, time_limit_for
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.maps import load_map

MRPB_VEHICLE = 'f1tenth'
GLOBAL_PATH_TOLERANCE = 1.0  # [m] an intermediate waypoint of the global path is passed this near (the goal's own)
PARTIALLY_UNKNOWN_SUFFIX = '_partially_unknown'


def mrpb_dir() -> Path:
    """The MRPB folder: ``mrpb/`` under :func:`vphmpc_ros.bench.benchmarks_dir`."""
    return benchmarks_dir() / 'mrpb'


def world_scene(scene: str, partially_unknown: bool) -> str:
    """The scene whose map is the simulated world: ``scene`` without ``_partially_unknown`` for such a test."""
    if partially_unknown and scene.endswith(PARTIALLY_UNKNOWN_SUFFIX):
        return scene[: -len(PARTIALLY_UNKNOWN_SUFFIX)]
    return scene


def _field(entry: dict, key: str, source: str, kind: type | tuple[type, ...]):
    if key not in entry:
        raise BenchmarkDataError(f'{source}: missing field {key!r}')
    value = entry[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        raise BenchmarkDataError(f'{source}: field {key!r} has the wrong type: {value!r}')
    return value


def _pose(entry: dict, key: str, fields: tuple[str, str, str], source: str) -> tuple[float, float, float]:
    data = _field(entry, key, source, dict)
    values = []
    for name in fields:
        value = data.get(name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise BenchmarkDataError(f'{source}: field {key}.{name} must be a finite number, got {value!r}')
        values.append(float(value))
    first, second, third = values
    return first, second, third


def points_along(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points (K, 2) [m] every ``spacing`` [m] of arc length along the polyline ``path`` (M, 2) [m], its first
    point excluded and its last included (K ≥ 1; the last gap is at most ``spacing``).
    """
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ValueError(f'global path spacing must be finite and > 0, got {spacing!r}')
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    if len(path) < 2:
        return path[-1:]
    steps = np.hypot(*np.diff(path, axis=0).T)
    along = np.concatenate(([0.0], np.cumsum(steps)))  # [m] arc length at each vertex
    total = float(along[-1])
    marks: np.ndarray = np.arange(spacing, total, spacing)
    if len(marks) and total - marks[-1] < 1e-9:
        marks = marks[:-1]  # a mark on the end: the end itself follows
    x = np.interp(marks, along, path[:, 0])
    y = np.interp(marks, along, path[:, 1])
    return np.vstack((np.column_stack((x, y)), path[-1:]))


def global_path(scenario: dict, half_width: float, margin: float = 0.05) -> np.ndarray | None:
    """The global path (M, 2) [m] of an MRPB scenario dict: A* from its start to its goal on its test's map
    (``benchmark.test_map``) inflated by ``half_width + margin`` [m], or None when there is none. Unknown cells of
    the test map are traversable, as for ROS navigation's global planners (``allow_unknown``, their default): a
    partially unknown test's map is mostly unknown around its goal, and the local planner is what must find the way
    there (MRPB's premise). The goal is not checked against the true world here (the scenario reader does that).
    """
    test_map = load_map(scenario[BENCHMARK_KEY]['test_map'], unknown_blocks=False)
    start, goal = scenario['start'], scenario['goal']
    planned = plan_path(test_map, (start['x'], start['y']), (goal['x'], goal['y']), half_width + margin)
    return planned.path if planned.feasible else None


def with_global_path(scenario: dict, spacing: float, half_width: float, margin: float = 0.05) -> dict:
    """``scenario`` (an MRPB scenario dict) with its goal replaced by waypoints every ``spacing`` [m] along its
    :func:`global_path`; the intermediate ones with :data:`GLOBAL_PATH_TOLERANCE`, the goal last with its own
    tolerance. An intermediate waypoint on an obstacle of the true world (the test map did not show it; inflated
    like the path) is left out: the simulator cannot place a goal there, and the next waypoint guides on. Without a
    global path (also when its start or goal lies on an occupied cell of the test's map, with the inflation) the goal
    is kept (``benchmark.global_path`` says so).
    """
    bench = scenario[BENCHMARK_KEY]
    path = global_path(scenario, half_width, margin)
    result = {**scenario, BENCHMARK_KEY: {**bench, 'global_path': spacing if path is not None else 'none'}}
    if path is None:
        return result
    goal = scenario['goal']
    points = points_along(path, spacing)[:-1]
    world = load_map(scenario['world']['map'])
    blocked = inflate(world, half_width + margin)
    h, w = blocked.shape
    waypoints = []
    for x, y in points:
        iy, ix = world_to_cell(world, x, y)
        if not (0 <= iy < h and 0 <= ix < w) or not blocked[iy, ix]:
            waypoints.append({'x': float(x), 'y': float(y), 'tolerance': GLOBAL_PATH_TOLERANCE})
    waypoints.append(dict(goal))
    del result['goal']
    result['waypoints'] = waypoints
    return result


def mrpb_test_scenario(
    entry: dict,
    directory: Path,
    vehicle: str = MRPB_VEHICLE,
    with_reference: bool = True,
    margin: float = 0.05,
    source: str = 'tests.json',
    global_path: float = 0.0,
) -> dict:
    """One ``tests.json`` entry -> a benchmark scenario dict (suite ``mrpb``, family = the world scene). With
    ``with_reference`` the A* L* and the time limit are computed (a fraction of a second per test); without, both
    are left out (``reference_path_length`` None, ``time_limit`` from the straight-line distance). ``global_path``
    > 0 [m]: the goal becomes waypoints along the global path (:func:`with_global_path`); L* then runs through them.
    """
    if not isinstance(entry, dict):
        raise BenchmarkDataError(f'{source}: expected an object, got {entry!r}')
    name = _field(entry, 'name', source, str)
    where = f'{source}: test {name!r}'
    scene = _field(entry, 'scene', where, str)
    partially_unknown = _field(entry, 'partially_unknown', where, bool)
    start = _pose(entry, 'start', ('x', 'y', 'yaw'), where)
    goal = _pose(entry, 'goal', ('x', 'y', 'tolerance'), where)
    world = world_scene(scene, partially_unknown)
    map_path = (directory / world / 'map.yaml').resolve()
    if not map_path.is_file():
        raise BenchmarkDataError(f"{where}: field 'scene': no map {map_path}")
    straight = math.hypot(goal[0] - start[0], goal[1] - start[1])
    scenario = make_scenario(
        name,
        vehicle=vehicle,
        time_limit=time_limit_for(2.0 * straight),
        start=start,
        goal=goal,
        suite='mrpb',
        family=world,
        map_path=str(map_path),
        variant='partially unknown' if partially_unknown else 'known',
        source=source,
        test_map=str((directory / _field(entry, 'map', where, str)).resolve()),
    )
    if not (math.isfinite(global_path) and global_path >= 0.0):
        raise ValueError(
            f'the global path spacing (--mrpb-global-path) must be a finite number >= 0, got {global_path}'
        )
    if global_path > 0.0:
        scenario = with_global_path(scenario, global_path, load_vehicle(vehicle).half_width, margin)
    if with_reference:
        result = reference_path(scenario, load_vehicle(vehicle).half_width, margin)
        if result.feasible:
            scenario[BENCHMARK_KEY]['reference_path_length'] = result.length
            scenario['time_limit'] = time_limit_for(result.length)
    return scenario


def load_mrpb_tests(
    directory: str | Path | None = None,
    limit: int | None = None,
    vehicle: str = MRPB_VEHICLE,
    with_reference: bool = True,
    margin: float = 0.05,
) -> list[dict]:
    """The tests of ``<directory>/tests.json`` (default :func:`mrpb_dir`) as scenario dicts, in file order; the
    first ``limit`` only when given. Raises :class:`vphmpc_ros.bench.BenchmarkDataError` naming the file and the
    field for missing or broken data.
    """
    folder = Path(directory) if directory is not None else mrpb_dir()
    path = folder / 'tests.json'
    try:
        entries = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise BenchmarkDataError(f'{path}: cannot read MRPB tests (set VPHMPC_BENCHMARKS_DIR?): {exc}') from exc
    if not isinstance(entries, list):
        raise BenchmarkDataError(f'{path}: expected a JSON list of tests')
    chosen = entries if limit is None else entries[:limit]
    return [
        mrpb_test_scenario(e, folder, vehicle, with_reference, margin, f'{path}[{i}]') for i, e in enumerate(chosen)
    ]
