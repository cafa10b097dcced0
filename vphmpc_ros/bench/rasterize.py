"""Scenario worlds -> occupancy grids, for the A* reference path.

The scenario is read by the simulator's own reader (``vphmpc_sim.scenario.scenario_from_dict``), so obstacles mean
exactly what the simulator builds (a wall is a box lengthened by ``thickness/2`` at both ends; a map's occupied and
unknown cells block). Grids are ``vphmpc_sim.maps.OccupancyGrid``: ``blocked[iy, ix]``, row 0 at the bottom, cell
(0, 0)'s lower-left corner at ``origin`` [m, m, rad], square cells of ``resolution`` [m].

Rasterisation rule: a cell is blocked when its *centre* lies inside (or on) a primitive, the reading map_server maps
have too. A world with a map uses the map's grid (its resolution and extent); a world of primitives only gets a grid
over the obstacles, the start and the goals, grown by ``padding`` [m]. Outside the grid nothing is known: A* stays
inside it, so the generated scenarios enclose their obstacles in walls.
"""

from __future__ import annotations

import math

import numpy as np

from vphmpc_ros.bench.scenarios import sim_scenario
from vphmpc_sim.geometry import Box, Cylinder, Pose2D, boxes_array, cylinders_array, shapes_extent
from vphmpc_sim.maps import OccupancyGrid
from vphmpc_sim.scenario import Scenario, scenario_from_dict


def empty_grid(x_min: float, y_min: float, x_max: float, y_max: float, resolution: float) -> OccupancyGrid:
    """An all-free, axis-aligned grid covering [x_min, x_max] x [y_min, y_max] [m] with cells of ``resolution`` [m]."""
    if not resolution > 0.0:
        raise ValueError(f'resolution must be > 0 m, got {resolution!r}')
    width = max(1, math.ceil((x_max - x_min) / resolution - 1e-9))
    height = max(1, math.ceil((y_max - y_min) / resolution - 1e-9))
    return OccupancyGrid(
        blocked=np.zeros((height, width), dtype=bool),
        resolution=resolution,
        origin=Pose2D(x_min, y_min, 0.0),
        source='<rasterised>',
    )


def cell_centres(
    grid: OccupancyGrid, rows: slice = slice(None), cols: slice = slice(None)
) -> tuple[np.ndarray, np.ndarray]:
    """World coordinates (x, y) [m] of the centres of the cells ``blocked[rows, cols]``, two arrays of that shape."""
    h, w = grid.blocked.shape
    iy = np.arange(h)[rows] + 0.5
    ix = np.arange(w)[cols] + 0.5
    mx, my = np.meshgrid(ix * grid.resolution, iy * grid.resolution)  # map frame
    c, s = math.cos(grid.origin.yaw), math.sin(grid.origin.yaw)
    return grid.origin.x + c * mx - s * my, grid.origin.y + s * mx + c * my


def world_to_cell(grid: OccupancyGrid, x: float, y: float) -> tuple[int, int]:
    """The (iy, ix) cell containing the world point (x, y) [m] (may lie outside the grid)."""
    dx, dy = x - grid.origin.x, y - grid.origin.y
    c, s = math.cos(grid.origin.yaw), math.sin(grid.origin.yaw)
    mx, my = c * dx + s * dy, -s * dx + c * dy
    return math.floor(my / grid.resolution), math.floor(mx / grid.resolution)


def _window(grid: OccupancyGrid, x_min: float, y_min: float, x_max: float, y_max: float) -> tuple[slice, slice]:
    """Row and column slices of the cells whose centres may lie in the world box [x_min, x_max] x [y_min, y_max]."""
    cells = [world_to_cell(grid, x, y) for x in (x_min, x_max) for y in (y_min, y_max)]
    h, w = grid.blocked.shape
    rows = slice(max(0, min(c[0] for c in cells) - 1), min(h, max(c[0] for c in cells) + 2))
    cols = slice(max(0, min(c[1] for c in cells) - 1), min(w, max(c[1] for c in cells) + 2))
    return rows, cols


def mark_box(grid: OccupancyGrid, box: Box) -> None:
    """Block, in place, every cell whose centre lies inside the oriented rectangle ``box``."""
    corners = box.corners()
    rows, cols = _window(grid, *corners.min(axis=0), *corners.max(axis=0))
    x, y = cell_centres(grid, rows, cols)
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    u = c * (x - box.x) + s * (y - box.y)
    v = -s * (x - box.x) + c * (y - box.y)
    inside = (np.abs(u) <= 0.5 * box.size_x + 1e-9) & (np.abs(v) <= 0.5 * box.size_y + 1e-9)
    grid.blocked[rows, cols] |= inside


def mark_cylinder(grid: OccupancyGrid, cylinder: Cylinder) -> None:
    """Block, in place, every cell whose centre lies inside the circle ``cylinder``."""
    r = cylinder.radius
    rows, cols = _window(grid, cylinder.x - r, cylinder.y - r, cylinder.x + r, cylinder.y + r)
    x, y = cell_centres(grid, rows, cols)
    grid.blocked[rows, cols] |= np.hypot(x - cylinder.x, y - cylinder.y) <= r + 1e-9


def rasterize(scenario: Scenario, resolution: float = 0.05, padding: float = 1.0) -> OccupancyGrid:
    """The blocked cells of a parsed scenario's world: its map grid (copied), or a grid of ``resolution`` [m] over
    the primitives, the start and the goals grown by ``padding`` [m]; primitives marked on top.
    """
    world = scenario.world
    if world.grid is not None:
        grid = OccupancyGrid(
            blocked=world.grid.blocked.copy(),
            resolution=world.grid.resolution,
            origin=world.grid.origin,
            source=world.grid.source,
        )
    else:
        xs = [scenario.start.x] + [w.x for w in scenario.waypoints]
        ys = [scenario.start.y] + [w.y for w in scenario.waypoints]
        extent = shapes_extent(boxes_array(world.boxes), cylinders_array(world.cylinders))
        if extent is not None:
            xs += [extent[0], extent[2]]
            ys += [extent[1], extent[3]]
        grid = empty_grid(min(xs) - padding, min(ys) - padding, max(xs) + padding, max(ys) + padding, resolution)
    for box in world.boxes:
        mark_box(grid, box)
    for cylinder in world.cylinders:
        mark_cylinder(grid, cylinder)
    return grid


def parse_scenario(scenario: dict, check_vehicle: bool = False) -> Scenario:
    """A benchmark scenario dict read by the simulator's reader (``ScenarioError`` naming the field when broken);
    with ``check_vehicle`` the vehicle file must load and its footprint at the start must be clear.
    """
    return scenario_from_dict(
        sim_scenario(scenario), source=str(scenario.get('name', '<scenario>')), check_vehicle=check_vehicle
    )
