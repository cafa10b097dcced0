"""Scenario files (``config/scenarios/*.yaml``): start, goal or waypoints, time limit, vehicle and world.

Format (lengths [m], angles [rad], time [s] of simulated time)::

    name: forest_dense
    description: free text                 # optional
    time_limit: 60.0
    vehicle: manta                         # config/vehicles/manta.yaml, or a path (relative to this file)
    start: {x: 0.0, y: 0.0, yaw: 0.0}      # pose of base_link (the rear-axle centre)
    goal: {x: 40.0, y: 0.0, tolerance: 1.0}
    # or: waypoints: [{x: .., y: .., tolerance: ..}, ...], reached in order; the last one is the goal
    world:
      map: maps/office.yaml                # optional map_server YAML (relative to this file)
      obstacles:                           # optional primitives
        - {type: box, x: 5.0, y: 1.0, yaw: 0.0, size_x: 1.0, size_y: 2.0}
        - {type: cylinder, x: 8.0, y: -1.0, radius: 0.5}
        - {type: wall, x1: 0.0, y1: 3.0, x2: 10.0, y2: 3.0, thickness: 0.2}

A wall is a box from (x1, y1) to (x2, y2), lengthened by ``thickness/2`` at both ends so that walls sharing an end
point close their corner. A goal or waypoint inside an obstacle (or on its edge) is an error: it cannot be reached.
Every error names the file and the field (``world.obstacles[2].radius``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from vphmpc_ros.core.paths import config_dir, resolve_config_file
from vphmpc_ros.core.vehicle import VehicleConfigError, VehicleParams, load_vehicle
from vphmpc_sim.geometry import (
    Box,
    Cylinder,
    Pose2D,
    box_clearance,
    boxes_array,
    cylinders_array,
    point_to_box_distance,
    vehicle_footprint,
)
from vphmpc_sim.maps import MapError, OccupancyGrid, grid_boxes, load_map

# libyaml's parser when PyYAML has it: the same SafeConstructor makes the same values, and the C parser is several
# times faster on a scenario of hundreds of obstacles (a benchmark world), which sim_node may load between episodes
YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


class ScenarioError(ValueError):
    """A scenario is invalid; the message names the file and the field."""


@dataclass(frozen=True)
class Waypoint:
    """A point to reach: position [m], reached when the vehicle body comes within ``tolerance`` [m] of it."""

    x: float
    y: float
    tolerance: float = 1.0


@dataclass(frozen=True, eq=False)
class World:
    """Static obstacles: primitives and, optionally, a map whose blocked cells are merged into ``map_boxes``."""

    boxes: tuple[Box, ...] = ()  # boxes and walls
    cylinders: tuple[Cylinder, ...] = ()
    grid: OccupancyGrid | None = None
    map_boxes: tuple[Box, ...] = ()  # the grid's blocked cells as few large boxes

    @classmethod
    def with_grid(cls, boxes=(), cylinders=(), grid: OccupancyGrid | None = None) -> World:
        """A world whose ``map_boxes`` are computed from ``grid`` (for scenarios built in code)."""
        return cls(tuple(boxes), tuple(cylinders), grid, grid_boxes(grid) if grid is not None else ())

    @property
    def all_boxes(self) -> tuple[Box, ...]:
        """Primitive boxes and walls, then the map's boxes."""
        return self.boxes + self.map_boxes

    def shapes(self) -> tuple[tuple[Box, ...], tuple[Cylinder, ...]]:
        """Every obstacle as planar shapes (boxes, cylinders), e.g. for plots."""
        return self.all_boxes, self.cylinders


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario. ``source`` is the file it came from (or a label), used in error messages."""

    name: str
    time_limit: float  # [s] simulated time
    vehicle: str  # vehicle name or resolved path
    start: Pose2D
    waypoints: tuple[Waypoint, ...]  # reached in order; the last is the goal
    world: World = field(default_factory=World)
    description: str = ''
    source: str = '<dict>'

    @property
    def goal(self) -> Waypoint:
        """The final waypoint."""
        return self.waypoints[-1]


_TOP_FIELDS = {'name', 'description', 'time_limit', 'vehicle', 'start', 'goal', 'waypoints', 'world'}
_OBSTACLE_FIELDS = {
    'box': ('x', 'y', 'size_x', 'size_y'),
    'cylinder': ('x', 'y', 'radius'),
    'wall': ('x1', 'y1', 'x2', 'y2', 'thickness'),
}
_OPTIONAL_OBSTACLE_FIELDS = {'box': {'yaw'}, 'cylinder': set(), 'wall': set()}
_POSITIVE = {'time_limit', 'size_x', 'size_y', 'radius', 'thickness', 'tolerance'}


class _Reader:
    """Typed field access with error messages that name the source file and the field path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, what: str) -> ScenarioError:
        return ScenarioError(f'{self.source}: field {path!r}: {what}')

    def mapping(self, value, path: str, allowed: set[str]) -> dict:
        if not isinstance(value, dict):
            raise self.fail(path, f'expected a mapping, got {type(value).__name__}')
        unknown = sorted(set(value) - allowed, key=str)
        if unknown:
            raise self.fail(
                f'{path}.{unknown[0]}' if path else str(unknown[0]),
                f'unknown field (allowed: {", ".join(sorted(allowed))})',
            )
        return value

    def number(self, data: dict, key: str, path: str, default: float | None = None) -> float:
        full = f'{path}.{key}' if path else key
        if key not in data:
            if default is None:
                raise self.fail(full, 'missing')
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.fail(full, f'must be a finite number, got {value!r}')
        if key in _POSITIVE and value <= 0.0:
            raise self.fail(full, f'must be > 0, got {value}')
        return float(value)

    def string(self, data: dict, key: str, path: str = '', default: str | None = None) -> str:
        full = f'{path}.{key}' if path else key
        if key not in data:
            if default is None:
                raise self.fail(full, 'missing')
            return default
        value = data[key]
        if not isinstance(value, str) or (default is None and not value):
            raise self.fail(full, f'must be a non-empty string, got {value!r}')
        return value

    def waypoint(self, value, path: str) -> Waypoint:
        data = self.mapping(value, path, {'x', 'y', 'tolerance'})
        return Waypoint(
            self.number(data, 'x', path), self.number(data, 'y', path), self.number(data, 'tolerance', path, 1.0)
        )

    def obstacle(self, value, path: str) -> Box | Cylinder:
        if not isinstance(value, dict):
            raise self.fail(path, f'expected a mapping, got {type(value).__name__}')
        kind = value.get('type')
        if kind not in _OBSTACLE_FIELDS:
            raise self.fail(f'{path}.type', f'unknown obstacle type {kind!r} (allowed: {", ".join(_OBSTACLE_FIELDS)})')
        data = self.mapping(value, path, {'type', *_OBSTACLE_FIELDS[kind], *_OPTIONAL_OBSTACLE_FIELDS[kind]})
        v = {k: self.number(data, k, path) for k in _OBSTACLE_FIELDS[kind]}
        if kind == 'box':
            return Box(v['x'], v['y'], self.number(data, 'yaw', path, 0.0), v['size_x'], v['size_y'])
        if kind == 'cylinder':
            return Cylinder(v['x'], v['y'], v['radius'])
        length = math.hypot(v['x2'] - v['x1'], v['y2'] - v['y1'])
        if length == 0.0:
            raise self.fail(path, 'a wall needs two distinct end points')
        return Box(
            0.5 * (v['x1'] + v['x2']),
            0.5 * (v['y1'] + v['y2']),
            math.atan2(v['y2'] - v['y1'], v['x2'] - v['x1']),
            length + v['thickness'],
            v['thickness'],
        )


def _resolve_relative(value: str, base_dir: Path | None) -> Path:
    p = Path(value)
    return p if p.is_absolute() or base_dir is None else (base_dir / p)


def scenario_from_dict(
    data, source: str = '<dict>', base_dir: str | Path | None = None, check_vehicle: bool = True
) -> Scenario:
    """Validate a scenario mapping (the parsed YAML) into a :class:`Scenario`.

    Relative paths (``world.map``, a vehicle path) resolve against ``base_dir``, by default the folder of
    ``source`` when ``source`` names an existing file, else the working directory. With ``check_vehicle`` the
    vehicle file is loaded and the vehicle's footprint at ``start`` must not touch an obstacle.
    Raises :class:`ScenarioError` naming ``source`` and the field.
    """
    r = _Reader(source)
    if base_dir is None and Path(source).is_file():
        base_dir = Path(source).resolve().parent
    base_dir = Path(base_dir) if base_dir is not None else None
    top = r.mapping(data, '', _TOP_FIELDS)
    name = r.string(top, 'name')
    description = r.string(top, 'description', default='')
    time_limit = r.number(top, 'time_limit', '')
    vehicle = r.string(top, 'vehicle')
    if Path(vehicle).suffix in ('.yaml', '.yml') or Path(vehicle).parent != Path('.'):
        vehicle = str(_resolve_relative(vehicle, base_dir))
    start_data = r.mapping(top.get('start'), 'start', {'x', 'y', 'yaw'}) if 'start' in top else None
    if start_data is None:
        raise r.fail('start', 'missing')
    start = Pose2D(
        r.number(start_data, 'x', 'start'),
        r.number(start_data, 'y', 'start'),
        r.number(start_data, 'yaw', 'start', 0.0),
    )
    if ('goal' in top) == ('waypoints' in top):
        raise r.fail('goal', "give exactly one of 'goal' and 'waypoints'")
    waypoints: tuple[Waypoint, ...]
    if 'goal' in top:
        waypoints = (r.waypoint(top['goal'], 'goal'),)
    else:
        if not isinstance(top['waypoints'], list) or not top['waypoints']:
            raise r.fail('waypoints', 'must be a non-empty list')
        waypoints = tuple(r.waypoint(w, f'waypoints[{i}]') for i, w in enumerate(top['waypoints']))
    world_data = r.mapping(top.get('world', {}) or {}, 'world', {'map', 'obstacles'})
    obstacles = world_data.get('obstacles', []) or []
    if not isinstance(obstacles, list):
        raise r.fail('world.obstacles', 'must be a list')
    shapes = [r.obstacle(o, f'world.obstacles[{i}]') for i, o in enumerate(obstacles)]
    grid = None
    if 'map' in world_data:
        map_path = _resolve_relative(r.string(world_data, 'map', 'world'), base_dir)
        try:
            grid = load_map(map_path)
        except MapError as exc:
            raise r.fail('world.map', str(exc)) from exc
    world = World.with_grid(
        [s for s in shapes if isinstance(s, Box)], [s for s in shapes if isinstance(s, Cylinder)], grid
    )
    for i, point in enumerate(waypoints):
        where = _obstacle_at(point.x, point.y, shapes, world.map_boxes)
        if where is not None:
            raise r.fail(
                'goal' if 'goal' in top else f'waypoints[{i}]',
                f'({point.x}, {point.y}) lies inside an obstacle ({where}): it cannot be reached',
            )
    scenario = Scenario(
        name=name,
        time_limit=time_limit,
        vehicle=vehicle,
        start=start,
        waypoints=waypoints,
        world=world,
        description=description,
        source=source,
    )
    if check_vehicle:
        try:
            params = load_vehicle(vehicle)
        except VehicleConfigError as exc:
            raise r.fail('vehicle', str(exc)) from exc
        check_start_clear(scenario, params)
    return scenario


def _obstacle_at(x: float, y: float, shapes: list[Box | Cylinder], map_boxes: tuple[Box, ...]) -> str | None:
    """The field of an obstacle that holds the point (x, y) [m] (inside or on its edge): ``world.obstacles[i]`` of
    the primitives ``shapes`` (in file order), ``world.map`` for a blocked cell of the map; None when it is free.
    """
    for i, shape in enumerate(shapes):
        if isinstance(shape, Cylinder):
            inside = math.hypot(x - shape.x, y - shape.y) <= shape.radius
        else:
            inside = point_to_box_distance(x, y, shape) == 0.0
        if inside:
            return f'world.obstacles[{i}]'
    if map_boxes:
        cells = boxes_array(map_boxes)  # (N, 5): x [m], y [m], yaw [rad], size_x [m], size_y [m]
        dx, dy = x - cells[:, 0], y - cells[:, 1]
        c, s = np.cos(cells[:, 2]), np.sin(cells[:, 2])
        along, across = np.abs(c * dx + s * dy), np.abs(-s * dx + c * dy)  # [m] in each box's own axes
        if np.any((along <= 0.5 * cells[:, 3]) & (across <= 0.5 * cells[:, 4])):
            return 'world.map'
    return None


def footprint_clearance(world: World, vehicle: VehicleParams, pose: Pose2D) -> float:
    """Distance [m] from ``vehicle``'s footprint with base_link at ``pose`` to the nearest obstacle of ``world``;
    <= 0 when they touch or overlap, +inf without obstacles.
    """
    footprint = vehicle_footprint(pose, vehicle.body_length, vehicle.body_width, vehicle.body_rear_overhang)
    return box_clearance(footprint, boxes_array(world.all_boxes), cylinders_array(world.cylinders))


def check_start_clear(scenario: Scenario, vehicle: VehicleParams) -> None:
    """Raise :class:`ScenarioError` (field ``start``) if the vehicle's footprint at the start touches an obstacle."""
    if footprint_clearance(scenario.world, vehicle, scenario.start) <= 0.0:
        raise ScenarioError(
            f"{scenario.source}: field 'start': the {vehicle.name} footprint at the start "
            f'({scenario.start.x}, {scenario.start.y}) touches an obstacle'
        )


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario name (``paper_like`` -> ``config/scenarios/paper_like.yaml``) or a path to a YAML file."""
    return resolve_config_file(name_or_path, 'scenarios')


def load_scenario(name_or_path: str | Path, check_vehicle: bool = True) -> Scenario:
    """Read and validate a scenario file (see the module docstring for the format)."""
    path = scenario_path(name_or_path)
    try:
        data = yaml.load(path.read_text(), Loader=YAML_LOADER)
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f'{path}: cannot read scenario file: {exc}') from exc
    return scenario_from_dict(data, str(path), base_dir=path.resolve().parent, check_vehicle=check_vehicle)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios in ``config/scenarios/``."""
    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))
