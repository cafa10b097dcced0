"""Built-in benchmark suite, generated from a seed: forests of cylinders at three densities, walls with gaps of
several widths, corridors with turns, U-shaped dead ends and fields of boxes.

Every scenario lies in a rectangular arena closed by walls (A* only knows the rasterised area, and the vehicle must
not bypass the obstacles outside it), starts at x = 0 heading +x, and is kept only when it is feasible: the
simulator's reader accepts it with the vehicle's footprint clear at the start, and grid A* finds a path on the world
inflated by the vehicle's half width plus ``margin`` (:func:`vphmpc_ros.bench.astar.reference_path`). That path's
length is stored as ``benchmark.reference_path_length`` (L*) and sets the time limit
(:func:`vphmpc_ros.bench.scenarios.time_limit_for`). A* ignores the turning radius: a kept scenario is feasible for
a vehicle that could turn on the spot, which is the published notion of feasibility (issue 7), not a guarantee for
a car.

Determinism: candidate ``k`` of family ``f`` is drawn from ``numpy.random.default_rng([seed, id(f), k])`` alone, so
it does not depend on other families, on how many candidates were dropped before it, or on ``count``. Names are
``<family>_<seed>_<k>``; gaps in ``k`` are the dropped candidates.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from vphmpc_ros.bench.astar import reference_path
from vphmpc_ros.bench.rasterize import parse_scenario
from vphmpc_ros.bench.scenarios import BENCHMARK_KEY, make_scenario, time_limit_for
from vphmpc_ros.core.vehicle import VehicleParams, load_vehicle
from vphmpc_sim.scenario import ScenarioError

WALL_THICKNESS = 0.2  # [m] arena and corridor walls
GOAL_TOLERANCE = 1.0  # [m]
FOREST_DENSITY = {'forest_sparse': 0.05, 'forest_medium': 0.10, 'forest_dense': 0.20}  # [cylinders per m^2]
GAP_WIDTH_FACTORS = (1.75, 2.5, 4.0)  # [-] wall gap widths as multiples of the vehicle's body width
CORRIDOR_TURNS = (1, 2, 3)  # [-] turns of the corridor variants

#: What a family builder returns: start (x, y, yaw), goal (x, y, tolerance), obstacles, variant description.
Candidate = tuple[tuple[float, float, float], tuple[float, float, float], list[dict], str]
#: A family builder: (random generator, vehicle, candidate index) -> candidate. Builders draw only from the generator.
Builder = Callable[[np.random.Generator, VehicleParams, int], Candidate]


def wall(x1: float, y1: float, x2: float, y2: float, thickness: float = WALL_THICKNESS) -> dict:
    """A wall primitive from (x1, y1) to (x2, y2) [m] (the simulator lengthens it by ``thickness/2`` at each end)."""
    return {
        'type': 'wall',
        'x1': float(x1),
        'y1': float(y1),
        'x2': float(x2),
        'y2': float(y2),
        'thickness': float(thickness),
    }


def box(x_min: float, y_min: float, x_max: float, y_max: float, yaw: float = 0.0) -> dict:
    """A box primitive spanning [x_min, x_max] x [y_min, y_max] [m] before its rotation by ``yaw`` [rad]."""
    return {
        'type': 'box',
        'x': 0.5 * (x_min + x_max),
        'y': 0.5 * (y_min + y_max),
        'yaw': float(yaw),
        'size_x': float(x_max - x_min),
        'size_y': float(y_max - y_min),
    }


def arena(x_min: float, y_min: float, x_max: float, y_max: float) -> list[dict]:
    """Four walls closing the rectangle [x_min, x_max] x [y_min, y_max] [m] (their centre lines)."""
    corners = [(x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max)]
    return [wall(*corners[i], *corners[(i + 1) % 4]) for i in range(4)]


def forest(density: float) -> Builder:
    """Family builder: cylinders (radius 0.1-0.4 m) at ``density`` [1/m^2], uniformly placed over a 22 m x 13 m
    field between a start and a goal 30 m apart, in a 34 m x 14 m arena.
    """

    def build(rng: np.random.Generator, vehicle: VehicleParams, index: int) -> Candidate:
        x0, x1, y0, y1 = 4.0, 26.0, -6.5, 6.5
        count = int(round(density * (x1 - x0) * (y1 - y0)))
        xy = rng.uniform((x0, y0), (x1, y1), size=(count, 2))
        radii = rng.uniform(0.1, 0.4, size=count)
        cylinders = [
            {'type': 'cylinder', 'x': float(x), 'y': float(y), 'radius': float(r)} for (x, y), r in zip(xy, radii)
        ]
        goal_y = float(rng.uniform(-3.0, 3.0))
        return (
            (0.0, 0.0, 0.0),
            (30.0, goal_y, GOAL_TOLERANCE),
            arena(-2.0, -7.0, 32.0, 7.0) + cylinders,
            f'{count} cylinders',
        )

    return build


def wall_gap(rng: np.random.Generator, vehicle: VehicleParams, index: int) -> Candidate:
    """Family builder: a wall across a 24 m x 12 m arena with one gap, ``GAP_WIDTH_FACTORS[index % 3]`` body widths
    wide, at a random height; built from two boxes so the gap's width is exact.
    """
    width = GAP_WIDTH_FACTORS[index % len(GAP_WIDTH_FACTORS)] * vehicle.body_width
    x = float(rng.uniform(8.0, 12.0))
    centre = float(rng.uniform(-3.5, 3.5))
    t = 0.5 * WALL_THICKNESS
    parts = [box(x - t, -6.0, x + t, centre - 0.5 * width), box(x - t, centre + 0.5 * width, x + t, 6.0)]
    goal_y = float(rng.uniform(-3.0, 3.0))
    return ((0.0, 0.0, 0.0), (20.0, goal_y, GOAL_TOLERANCE), arena(-2.0, -6.0, 22.0, 6.0) + parts, f'gap {width:.2f} m')


def orthogonal_offset(vertices: np.ndarray, offset: float) -> np.ndarray:
    """The polyline ``vertices`` (M, 2) [m] (axis-aligned segments, 90 degree turns) shifted ``offset`` [m] to its
    left (negative: right), with mitred corners: each inner vertex moves by ``offset * (n_in + n_out)``, n the left
    unit normals of the segments before and after it. -> (M, 2) [m].
    """
    d = np.diff(vertices, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    normals = np.column_stack((-d[:, 1], d[:, 0]))  # (M-1, 2) left normals
    shift = np.zeros_like(vertices)
    shift[:-1] += normals
    shift[1:] += normals
    shift[0], shift[-1] = normals[0], normals[-1]
    return vertices + offset * shift


def corridor(rng: np.random.Generator, vehicle: VehicleParams, index: int) -> Candidate:
    """Family builder: a corridor 2-3 m wide with ``CORRIDOR_TURNS[index % 3]`` right-angle turns, closed at both
    ends. Its centre line alternates +x segments (6-10 m) and +-y segments (5-8 m), so it never crosses itself.
    """
    turns = CORRIDOR_TURNS[index % len(CORRIDOR_TURNS)]
    width = float(rng.uniform(2.0, 3.0))
    points = [np.array([-1.0, 0.0]), np.array([float(rng.uniform(6.0, 10.0)), 0.0])]
    for k in range(turns):
        if k % 2 == 0:
            step = np.array([0.0, float(rng.choice([-1.0, 1.0]) * rng.uniform(5.0, 8.0))])
        else:
            step = np.array([float(rng.uniform(6.0, 10.0)), 0.0])
        points.append(points[-1] + step)
    centre = np.array(points)
    direction = (centre[-1] - centre[-2]) / np.linalg.norm(centre[-1] - centre[-2])
    goal = centre[-1] - 1.5 * direction
    left, right = orthogonal_offset(centre, 0.5 * width), orthogonal_offset(centre, -0.5 * width)
    walls = [wall(*a, *b) for side in (left, right) for a, b in zip(side[:-1], side[1:])]
    walls += [wall(*left[0], *right[0]), wall(*left[-1], *right[-1])]
    return (
        (0.0, 0.0, 0.0),
        (float(goal[0]), float(goal[1]), GOAL_TOLERANCE),
        walls,
        f'{turns} turn{"s" if turns > 1 else ""}, {width:.2f} m wide',
    )


def u_dead_end(rng: np.random.Generator, vehicle: VehicleParams, index: int) -> Candidate:
    """Family builder: a U of walls (3-5 m deep, 3-6 m wide inside) opening towards the start, the goal 4-7 m
    behind its base, in a 26 m x 18 m arena: the straight line to the goal leads into the trap.
    """
    base_x = float(rng.uniform(10.0, 13.0))
    depth = float(rng.uniform(3.0, 5.0))
    half = float(rng.uniform(1.5, 3.0))
    walls = [
        wall(base_x, -half, base_x, half),
        wall(base_x - depth, half, base_x, half),
        wall(base_x - depth, -half, base_x, -half),
    ]
    start = (0.0, float(rng.uniform(-0.5, 0.5)), 0.0)
    goal = (base_x + float(rng.uniform(4.0, 7.0)), float(rng.uniform(-1.0, 1.0)), GOAL_TOLERANCE)
    return start, goal, arena(-2.0, -9.0, 24.0, 9.0) + walls, f'{depth:.1f} m deep, {2 * half:.1f} m wide'


def mixed_boxes(rng: np.random.Generator, vehicle: VehicleParams, index: int) -> Candidate:
    """Family builder: 10-20 boxes (sides 0.4-2 m, any yaw) over a 17 m x 12 m field, in a 29 m x 14 m arena."""
    count = int(rng.integers(10, 21))
    xy = rng.uniform((4.0, -6.0), (21.0, 6.0), size=(count, 2))
    sizes = rng.uniform(0.4, 2.0, size=(count, 2))
    yaws = rng.uniform(0.0, math.pi, size=count)
    boxes = [
        {'type': 'box', 'x': float(x), 'y': float(y), 'yaw': float(a), 'size_x': float(sx), 'size_y': float(sy)}
        for (x, y), (sx, sy), a in zip(xy, sizes, yaws)
    ]
    goal_y = float(rng.uniform(-3.0, 3.0))
    return ((0.0, 0.0, 0.0), (25.0, goal_y, GOAL_TOLERANCE), arena(-2.0, -7.0, 27.0, 7.0) + boxes, f'{count} boxes')


_BUILDERS: dict[str, Builder] = {
    **{name: forest(density) for name, density in FOREST_DENSITY.items()},
    'wall_gap': wall_gap,
    'corridor_turns': corridor,
    'u_dead_end': u_dead_end,
    'mixed_boxes': mixed_boxes,
}
FAMILIES: tuple[str, ...] = tuple(_BUILDERS)
_FAMILY_IDS = {name: i for i, name in enumerate(FAMILIES)}


def candidate(family: str, seed: int, index: int, vehicle: str = 'manta') -> dict:
    """Candidate ``index`` of ``family`` for ``seed`` (both integers >= 0), not yet checked for feasibility: its
    ``time_limit`` is a placeholder and ``reference_path_length`` None until :func:`keep_if_feasible`.
    """
    if family not in _BUILDERS:
        raise ValueError(f'unknown scenario family {family!r} (known: {", ".join(FAMILIES)})')
    for name, value in (('seed', seed), ('index', index)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f'{name} must be an integer >= 0, got {value!r}')
    params = load_vehicle(vehicle)
    rng = np.random.default_rng([seed, _FAMILY_IDS[family], index])
    start, goal, obstacles, variant = _BUILDERS[family](rng, params, index)
    return make_scenario(
        f'{family}_{seed}_{index:03d}',
        vehicle=vehicle,
        time_limit=time_limit_for(0.0),
        start=start,
        goal=goal,
        suite='generated',
        family=family,
        obstacles=obstacles,
        variant=variant,
    )


def keep_if_feasible(scenario: dict, margin: float = 0.05, resolution: float = 0.05) -> dict | None:
    """The scenario with its L* and time limit filled in, or None when infeasible: the simulator's reader rejects
    it (e.g. the vehicle's footprint touches an obstacle at the start) or A* on the world inflated by the vehicle's
    half width plus ``margin`` [m] (grid ``resolution`` [m]) finds no path. The input is not modified.
    """
    try:
        parsed = parse_scenario(scenario, check_vehicle=True)
    except ScenarioError:
        return None
    result = reference_path(scenario, load_vehicle(parsed.vehicle).half_width, margin, resolution)
    if not result.feasible:
        return None
    kept = {
        **scenario,
        'time_limit': time_limit_for(result.length),
        BENCHMARK_KEY: {**scenario[BENCHMARK_KEY], 'reference_path_length': result.length},
    }
    return kept


def generate_family(
    family: str,
    seed: int,
    count: int,
    vehicle: str = 'manta',
    margin: float = 0.05,
    resolution: float = 0.05,
    max_attempts: int | None = None,
) -> list[dict]:
    """The first ``count`` feasible candidates of ``family`` (candidates 0, 1, ... tried in order, at most
    ``max_attempts``, default ``4 * count``); fewer when the attempts run out.
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise ValueError(f'count must be an integer >= 0, got {count!r}')
    attempts = 4 * count if max_attempts is None else max_attempts
    kept: list[dict] = []
    for index in range(attempts):
        if len(kept) == count:
            break
        scenario = keep_if_feasible(candidate(family, seed, index, vehicle), margin, resolution)
        if scenario is not None:
            kept.append(scenario)
    return kept


def generate_suite(
    seed: int = 0,
    count_per_family: int = 10,
    families: Sequence[str] = FAMILIES,
    vehicle: str = 'manta',
    margin: float = 0.05,
    resolution: float = 0.05,
) -> list[dict]:
    """The built-in suite: :func:`generate_family` for each of ``families``, in that order."""
    return [
        s for family in families for s in generate_family(family, seed, count_per_family, vehicle, margin, resolution)
    ]
