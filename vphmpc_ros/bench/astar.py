"""Grid A* on an inflated occupancy grid: the feasibility check and the reference path length L* of a scenario.

Steps, each a function:

1. :func:`inflate`: block every cell closer than ``radius`` [m] (the vehicle's half width plus a margin) to an
   obstacle. A blocked cell's surface is taken half a cell in front of its centre, so a free cell stays free when the
   Euclidean distance between its centre and the nearest blocked centre is >= ``radius + resolution/2``. With this
   rule a straight gap of an odd number of free cells, ``w`` [m] wide, stays open exactly when ``radius <= w / 2``.
2. :func:`astar`: A* (Hart, Nilsson, Raphael 1968) over the 8-connected free cells, step costs 1 and sqrt(2) cells,
   the octile distance as its (consistent) heuristic; a diagonal step may not cut the corner of a blocked cell (both
   cells beside it must be free), so paths never squeeze between two diagonal obstacles.
3. :func:`shortcut`: the 8-connected path zig-zags (up to 8 % longer than the straight line at 22.5 degrees), so its
   vertices are pulled taut greedily: from each anchor, the furthest next vertex still in line of sight on the
   inflated grid. L* is the length of that polyline, from the exact start to the exact goal point; never longer than
   the grid path (triangle inequality).

Cells are (iy, ix) of ``vphmpc_sim.maps.OccupancyGrid.blocked``; lengths in [m].
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from vphmpc_ros.bench.rasterize import parse_scenario, rasterize, world_to_cell
from vphmpc_sim.maps import OccupancyGrid

SQRT2 = math.sqrt(2.0)
_MOVES = (
    (-1, -1, SQRT2),
    (-1, 0, 1.0),
    (-1, 1, SQRT2),
    (0, -1, 1.0),
    (0, 1, 1.0),
    (1, -1, SQRT2),
    (1, 0, 1.0),
    (1, 1, SQRT2),
)


@dataclass(frozen=True)
class PathResult:
    """A reference path, or why there is none. Lengths [m]; ``path`` (M, 2) world points [m]."""

    feasible: bool
    length: float  # [m] L*, the shortcut polyline from start to goal (inf when infeasible)
    grid_length: float  # [m] the 8-connected A* path between cell centres (inf when infeasible)
    path: np.ndarray  # (M, 2) [m] shortcut polyline, start first; (0, 2) when infeasible
    reason: str = ''  # why infeasible: 'start blocked', 'goal blocked', 'no path', 'outside the grid'


def inflate(grid: OccupancyGrid, radius: float) -> np.ndarray:
    """Blocked cells grown by ``radius`` [m] (>= 0): (H, W) bool, True where a disc of ``radius`` around the cell
    centre would reach an obstacle (rule in the module docstring).
    """
    if not radius >= 0.0:
        raise ValueError(f'inflation radius must be >= 0 m, got {radius!r}')
    blocked = grid.blocked
    if not blocked.any():
        return blocked.copy()
    distance = ndimage.distance_transform_edt(~blocked, sampling=grid.resolution)  # [m] to nearest blocked centre
    return distance < radius + 0.5 * grid.resolution - 1e-9


def octile(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Octile distance [cells] between two cells: the 8-connected path length without obstacles."""
    dy, dx = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy)


Cell = tuple[int, int]


def astar(blocked: np.ndarray, start: Cell, goal: Cell) -> tuple[list[Cell], float] | None:
    """Shortest 8-connected path over the free cells of ``blocked`` (H, W) from ``start`` to ``goal`` (iy, ix).
    Returns (cells from start to goal, length [cells]) or None when the goal cannot be reached (or either end is
    blocked or outside the grid).
    """
    h, w = blocked.shape
    if not (0 <= start[0] < h and 0 <= start[1] < w and 0 <= goal[0] < h and 0 <= goal[1] < w):
        return None
    free = (~blocked).ravel().tolist()
    s, g = start[0] * w + start[1], goal[0] * w + goal[1]
    if not free[s] or not free[g]:
        return None
    gy, gx = goal
    cost = {s: 0.0}
    parent = {s: -1}
    closed = bytearray(h * w)
    heap = [(octile(start, goal), 0.0, s)]
    while heap:
        _, c, idx = heapq.heappop(heap)
        if closed[idx]:
            continue
        if idx == g:
            cells = []
            while idx != -1:
                cells.append(divmod(idx, w))
                idx = parent[idx]
            return cells[::-1], c
        closed[idx] = 1
        y, x = divmod(idx, w)
        for dy, dx, step in _MOVES:
            ny, nx = y + dy, x + dx
            if not (0 <= ny < h and 0 <= nx < w):
                continue
            n = ny * w + nx
            if not free[n] or closed[n]:
                continue
            if dy and dx and not (free[y * w + nx] and free[ny * w + x]):
                continue
            nc = c + step
            if nc < cost.get(n, math.inf):
                cost[n] = nc
                parent[n] = idx
                ay, ax = abs(ny - gy), abs(nx - gx)
                heapq.heappush(heap, (nc + max(ax, ay) + (SQRT2 - 1.0) * min(ax, ay), nc, n))
    return None


def line_of_sight(blocked: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """True when the segment between the points ``a`` and ``b`` (grid coordinates in cells, (2,) as (y, x), cell
    (iy, ix) spanning [iy, iy+1) x [ix, ix+1)) crosses only free cells; sampled every quarter cell.
    """
    n = max(2, int(math.ceil(4.0 * float(np.max(np.abs(b - a))))) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    cells = np.floor(a + t * (b - a)).astype(int)
    return not blocked[cells[:, 0], cells[:, 1]].any()


def shortcut(blocked: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Greedy string pulling of a polyline ``points`` (M, 2) in grid coordinates (y, x) [cells]: keep the first
    point, then repeatedly the furthest following point (searched back from the end) in line of sight of the last
    kept one; consecutive points are always kept. -> (K, 2), K <= M.
    """
    kept = [0]
    i = 0
    while i < len(points) - 1:
        j = len(points) - 1
        while j > i + 1 and not line_of_sight(blocked, points[i], points[j]):
            j -= 1
        kept.append(j)
        i = j
    return points[kept]


def plan_path(
    grid: OccupancyGrid, start_xy: tuple[float, float], goal_xy: tuple[float, float], radius: float
) -> PathResult:
    """A* from ``start_xy`` to ``goal_xy`` (world [m]) on ``grid`` inflated by ``radius`` [m], then shortcut.
    Infeasible when either end's cell is outside the grid or blocked after inflation, or no path exists.
    """
    blocked = inflate(grid, radius)
    h, w = blocked.shape
    start, goal = world_to_cell(grid, *start_xy), world_to_cell(grid, *goal_xy)
    none = np.zeros((0, 2))
    for cell in (start, goal):
        if not (0 <= cell[0] < h and 0 <= cell[1] < w):
            return PathResult(False, math.inf, math.inf, none, 'outside the grid')
    if blocked[start]:
        return PathResult(False, math.inf, math.inf, none, 'start blocked')
    if blocked[goal]:
        return PathResult(False, math.inf, math.inf, none, 'goal blocked')
    found = astar(blocked, start, goal)
    if found is None:
        return PathResult(False, math.inf, math.inf, none, 'no path')
    cells, cost = found
    res, o = grid.resolution, grid.origin
    c, s = math.cos(o.yaw), math.sin(o.yaw)

    def to_grid(x: float, y: float) -> np.ndarray:  # world [m] -> grid coordinates (y, x) [cells]
        dx, dy = x - o.x, y - o.y
        return np.array([(-s * dx + c * dy) / res, (c * dx + s * dy) / res])

    points = np.array(cells, dtype=float) + 0.5
    points[0], points[-1] = to_grid(*start_xy), to_grid(*goal_xy)
    taut = shortcut(blocked, points) * res  # (K, 2) map frame (y, x) [m]
    world = np.column_stack((o.x + c * taut[:, 1] - s * taut[:, 0], o.y + s * taut[:, 1] + c * taut[:, 0]))
    length = float(np.linalg.norm(np.diff(world, axis=0), axis=1).sum())
    return PathResult(True, length, cost * res, world)


def reference_path(
    scenario: dict, half_width: float, margin: float = 0.05, resolution: float = 0.05, padding: float = 1.0
) -> PathResult:
    """The reference path of a benchmark scenario dict: A* from the start through its goal (or each waypoint in
    turn) on its rasterised world (:func:`vphmpc_ros.bench.rasterize.rasterize`, ``resolution`` and ``padding``
    [m] for worlds without a map) inflated by ``half_width + margin`` [m].
    """
    parsed = parse_scenario(scenario)
    grid = rasterize(parsed, resolution, padding)
    radius = half_width + margin
    here = (parsed.start.x, parsed.start.y)
    legs = []
    for waypoint in parsed.waypoints:
        leg = plan_path(grid, here, (waypoint.x, waypoint.y), radius)
        if not leg.feasible:
            return leg
        legs.append(leg)
        here = (waypoint.x, waypoint.y)
    path = np.concatenate([legs[0].path] + [leg.path[1:] for leg in legs[1:]])
    return PathResult(True, sum(leg.length for leg in legs), sum(leg.grid_length for leg in legs), path)
