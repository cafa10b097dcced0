"""Feasibility oracle of a benchmark scenario: can the car reach the goal at all, forward and reverse, on the true
world? Hybrid A* over (x, y, yaw) with the car's own arcs and its exact body. Benchmark only, never a controller:
it knows the whole world, which no controller does.

Beyond the paper (the paper has no such oracle); the method is Hybrid A* (Dolgov, Thrun, Montemerlo, Diebel 2010):
A* over cells of (x, y, yaw) whose nodes keep their continuous pose, expanded by the vehicle's motion primitives.
Steps, each a function or class below:

1. :class:`Body`: the chassis rectangle from the vehicle file (``body_length``, ``body_width``,
   ``body_rear_overhang`` behind base_link = rear-axle centre), the minimum turning radius R = L / tan(δ_max) and
   the radii the checks and the heuristic need.
2. :class:`ObstacleIndex`: the exact collision test of the body at many poses against the world's boxes (walls, a
   map's blocked cells as the simulator merges them) and cylinders: rectangle-circle distance and the separating-axis
   test, touching counting as contact as in the simulator; each pose is tested against the obstacles listed for
   its body centre's cell only.
3. :func:`motion_primitives`: arcs of arc length ``step`` at ``steering_values`` steering angles from -δ_max to
   +δ_max, forward and (optionally) reverse, sampled so that no body point moves more than ``check_spacing``
   between two checked poses (a body point on an arc of curvature κ moves at most (1 + |κ| reach) per metre of
   the rear axle's arc). Every point the body sweeps between two checked poses then lies within half the check
   spacing of the body at one of them, so the checked body is grown by half the spacing: a path found is clear in
   the continuous motion, not only at its samples (:func:`path_clearance` checks that independently).
4. :class:`GridHeuristic`: the cost-to-go estimate, max of the straight-line bound and a 2D Dijkstra distance over
   a grid of base_link positions (see its docstring for why it stays a lower bound), and a sound early ``no``
   when even the disc inscribed in the body around base_link cannot reach the goal.
5. :func:`hybrid_astar`: the search. The goal is the simulator's: every waypoint in turn, reached when the body
   comes within the waypoint's tolerance of it (position only). Cost = forward length + ``reverse_factor`` x
   reverse length + ``switch_penalty`` per change of direction, the heuristic weighted by ``heuristic_weight``
   (weighted A*: the path found costs at most that many times the lattice's cheapest); the reported length is the
   rear axle's path length.
6. :func:`feasibility`: ``yes`` (a path, its length), ``no`` (every reachable cell expanded, at the coarse and then
   at the refined resolution) or ``unknown`` (the expansion or time budget ran out first).
7. :func:`cached_feasibility`: results stored as JSON, keyed by a hash of the world, start, waypoints, vehicle,
   parameters and :data:`ORACLE_VERSION`, so a second run costs nothing.

What ``yes`` means: a path exists (the one found, clear of every obstacle along its whole motion). What ``no``
means: no path of the lattice of these primitives exists within the search area (the bounding box of the
obstacles, start and waypoints grown by ``padding``, by default room for a full turn) that keeps half the refined
pass's check spacing (1 cm by default) clear of every obstacle. That is the usual resolution-completeness of
Hybrid A*: a passage that only a pose between the lattice's arcs could take, or that leaves less than that
clearance, is missed. The refined pass (cells halved, more steering angles, shorter arcs, half the clearance)
makes that unlikely, not impossible.

Units: lengths [m], angles [rad], times [s]. Poses are of base_link, world frame.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import hashlib
import heapq
import json
import math
import multiprocessing
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from vphmpc_ros.core.vehicle import VehicleParams, load_vehicle
from vphmpc_sim.geometry import Pose2D, box_clearance, boxes_array, cylinders_array, shapes_extent, vehicle_footprint
from vphmpc_sim.scenario import Scenario, Waypoint, scenario_from_dict

#: Bump when the search or the check changes what a result can be: cached results of other versions are not used.
ORACLE_VERSION = 2
FEASIBLE_VALUES = ('yes', 'no', 'unknown')
#: Moves of the 2D heuristic grid (16 neighbours): (rows, columns), and the cells a move passes beside, which must be
#: free too (so a long move is a shortcut of 8-neighbour moves the grid has anyway). The other 8 are their opposites.
GRID_MOVES: tuple[tuple[int, int, tuple[tuple[int, int], ...]], ...] = (
    (0, 1, ()),
    (1, 0, ()),
    (1, 1, ()),
    (1, -1, ()),
    (1, 2, ((0, 1), (1, 1))),
    (2, 1, ((1, 0), (1, 1))),
    (1, -2, ((0, -1), (1, -1))),
    (2, -1, ((1, 0), (1, -1))),
)
#: [-] largest ratio of the grid length to the Euclidean length of a straight segment: 1 / cos(Δ/2) for the widest
#: angle Δ between neighbouring moves, atan(1/2) = 26.6 deg between (1, 0) and (2, 1).
GRID_EXCESS = 1.0 / math.cos(0.5 * math.atan(0.5))
MAX_HEURISTIC_CELLS = 400_000  # [-] the 2D heuristic grid grows its cells beyond this count
TIME_CHECK_EVERY = 256  # [expansions] between looks at the clock


class OracleError(ValueError):
    """The oracle cannot judge a scenario (bad parameters, a vehicle or scenario that does not load)."""


@dataclass(frozen=True)
class OracleParams:
    """Search parameters. The refined pass (``refine``) halves ``xy_resolution``, ``step`` and ``check_spacing``,
    doubles ``yaw_bins`` and uses ``2 * steering_values - 1`` steering angles.
    """

    xy_resolution: float = 0.1  # [m] side of a search cell
    yaw_bins: int = 72  # [-] heading cells over 2 pi (5 deg)
    steering_values: int = 5  # [-] steering angles per direction, evenly from -delta_max to +delta_max (odd)
    step: float = 0.2  # [m] arc length of the rear axle per motion primitive
    # [m] largest move of any body point between two collision-checked poses; the checked body is grown by half of it
    check_spacing: float = 0.04
    allow_reverse: bool = True
    reverse_factor: float = 1.5  # [-] cost per metre reversing, relative to a metre forward (>= 1)
    switch_penalty: float = 0.5  # [m] cost of a change between forward and reverse
    # [-] f = g + weight h (weighted A*, Pohl 1970): 1 finds the lattice's cheapest path, w > 1 one at most w times
    # as costly, with far fewer expansions (docs/benchmarks/README.md, "Feasibility oracle", measures it); the
    # verdict does not depend on it but through the budget
    heuristic_weight: float = 1.2
    refine: bool = True  # after an exhausted search, search again at the refined resolution
    max_expansions: int = 1_000_000  # [-] budget over both passes; exhausted -> unknown
    max_seconds: float = 0.0  # [s] wall-clock budget over both passes, 0 = none (results cut by it are not cached)
    padding: float | None = None  # [m] search area around obstacles, start, waypoints; None: 2 R + body length
    margin: float = 0.0  # [m] the body grown by this on every side (0: the true body)
    heuristic_resolution: float = 0.05  # [m] cell of the 2D heuristic grid (grown for large worlds)

    def validate(self) -> None:
        """:class:`OracleError` naming the first parameter out of range."""
        checks = (
            ('xy_resolution', self.xy_resolution > 0.0),
            ('yaw_bins', self.yaw_bins >= 4),
            ('steering_values', self.steering_values >= 3 and self.steering_values % 2 == 1),  # straight ahead too
            ('step', self.step > 0.0),
            ('check_spacing', self.check_spacing > 0.0),
            ('reverse_factor', self.reverse_factor >= 1.0),
            ('switch_penalty', self.switch_penalty >= 0.0),
            ('heuristic_weight', self.heuristic_weight >= 1.0),
            ('max_expansions', self.max_expansions >= 1),
            ('max_seconds', self.max_seconds >= 0.0),
            ('padding', self.padding is None or self.padding >= 0.0),
            ('margin', self.margin >= 0.0),
            ('heuristic_resolution', self.heuristic_resolution > 0.0),
        )
        for name, ok in checks:
            if not ok:
                raise OracleError(f'oracle parameter {name!r} out of range: {getattr(self, name)!r}')

    def refined(self) -> OracleParams:
        """The parameters of the refined pass."""
        return dataclasses.replace(
            self,
            xy_resolution=0.5 * self.xy_resolution,
            yaw_bins=2 * self.yaw_bins,
            steering_values=2 * self.steering_values - 1,
            step=0.5 * self.step,
            check_spacing=0.5 * self.check_spacing,
        )


@dataclass(frozen=True)
class OracleResult:
    """The oracle's verdict on one scenario. ``path``: (x [m], y [m], yaw [rad], direction +1/-1/0) of the rear
    axle at the end of every primitive, start first (empty unless ``yes``).
    """

    feasible: str  # yes | no | unknown
    path_length: float  # [m] rear-axle path length of the path found (NaN unless yes)
    reason: str  # why: goal reached, reachable space exhausted, start in collision, expansion budget, ...
    expansions: int  # [-] nodes expanded over all passes (0 for an answer without search)
    seconds: float  # [s] wall clock of the search
    cpu_seconds: float = math.nan  # [s] processor time of the search (the wall clock depends on the machine's load)
    reverse_length: float = math.nan  # [m] of path_length driven in reverse
    direction_changes: int = 0  # [-] forward/reverse switches along the path
    passes: int = 0  # [-] searches run (1, or 2 with the refined one)
    path: tuple[tuple[float, float, float, int], ...] = ()
    cached: bool = False  # read from the cache, not searched now
    key: str = ''  # the cache key

    def to_dict(self) -> dict:
        """JSON-ready (NaN as None)."""
        data = dataclasses.asdict(self)
        data['path'] = [list(p) for p in self.path]
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in data.items()}

    @classmethod
    def from_dict(cls, data: dict) -> OracleResult:
        """Inverse of :meth:`to_dict`; ``ValueError`` (or ``KeyError``/``TypeError``) for anything else."""
        if data.get('feasible') not in FEASIBLE_VALUES:
            raise ValueError(f'feasible must be one of {FEASIBLE_VALUES}, got {data.get("feasible")!r}')
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in data.items() if k in names}
        for name in ('path_length', 'reverse_length', 'seconds', 'cpu_seconds'):
            values[name] = math.nan if values.get(name) is None else float(values[name])
        values['path'] = tuple((float(p[0]), float(p[1]), float(p[2]), int(p[3])) for p in data.get('path', ()))
        return cls(**values)


# --- 1. the body ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Body:
    """The chassis rectangle relative to base_link (the rear-axle centre, +x forward) and the vehicle's arcs."""

    half_length: float  # [m]
    half_width: float  # [m]
    centre_ahead: float  # [m] rectangle centre ahead of base_link
    wheelbase: float  # [m]
    max_steering: float  # [rad]

    @classmethod
    def of(cls, vehicle: VehicleParams, margin: float = 0.0) -> Body:
        """The body of ``vehicle`` grown by ``margin`` [m] on every side."""
        return cls(
            half_length=0.5 * vehicle.body_length + margin,
            half_width=0.5 * vehicle.body_width + margin,
            centre_ahead=0.5 * vehicle.body_length - vehicle.body_rear_overhang,
            wheelbase=vehicle.wheelbase,
            max_steering=vehicle.max_steering_angle,
        )

    @property
    def turning_radius(self) -> float:
        """R = L / tan(δ_max) [m], the rear axle's tightest circle."""
        return self.wheelbase / math.tan(self.max_steering)

    @property
    def half_diagonal(self) -> float:
        """Distance [m] from the rectangle's centre to its corners: every body point lies within it."""
        return math.hypot(self.half_length, self.half_width)

    @property
    def reach(self) -> float:
        """Distance [m] from base_link to the farthest body point (a front or a rear corner)."""
        return math.hypot(abs(self.centre_ahead) + self.half_length, self.half_width)

    @property
    def inscribed_radius(self) -> float:
        """Radius [m] of the largest disc around base_link inside the body (0 when base_link is outside it): a
        collision-free body keeps every obstacle farther than this from base_link.
        """
        front = self.centre_ahead + self.half_length
        rear = self.half_length - self.centre_ahead
        return max(0.0, min(self.half_width, front, rear))


def footprint_distance(
    px: np.ndarray, py: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, body: Body
) -> np.ndarray:
    """Distance [m] from the points (px, py) to the body at base_link poses (x, y, yaw), elementwise (broadcast);
    0 inside. The simulator's waypoint test (a waypoint is passed when this is <= its tolerance).
    """
    c, s = np.cos(yaw), np.sin(yaw)
    dx = px - (x + body.centre_ahead * c)
    dy = py - (y + body.centre_ahead * s)
    u = np.abs(c * dx + s * dy) - body.half_length
    v = np.abs(-s * dx + c * dy) - body.half_width
    return np.hypot(np.maximum(u, 0.0), np.maximum(v, 0.0))


# --- 2. exact collision test ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Area:
    """An axis-aligned rectangle [x_min, x_max) x [y_min, y_max) [m]."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def contains(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Elementwise: the points (x, y) [m] lie inside."""
        return (x >= self.x_min) & (x < self.x_max) & (y >= self.y_min) & (y < self.y_max)


def search_area(scenario: Scenario, padding: float) -> Area:
    """The bounding box of the world's obstacles (a map's whole grid included), the start and the waypoints, grown
    by ``padding`` [m]: the oracle searches inside it only.
    """
    world = scenario.world
    xs = [scenario.start.x] + [w.x for w in scenario.waypoints]
    ys = [scenario.start.y] + [w.y for w in scenario.waypoints]
    extent = shapes_extent(boxes_array(world.all_boxes), cylinders_array(world.cylinders))
    if extent is not None:
        xs += [extent[0], extent[2]]
        ys += [extent[1], extent[3]]
    return Area(min(xs) - padding, min(ys) - padding, max(xs) + padding, max(ys) + padding)


class CellLists:
    """For each cell of a square grid over an area, the obstacles that come within ``radius`` [m] of some point of
    the cell: a padded index table (cells, K), the padding pointing at a dummy obstacle that never touches.
    """

    def __init__(self, area: Area, cell: float) -> None:
        self.area = area
        self.cell = cell  # [m]
        self.nx = max(1, math.ceil((area.x_max - area.x_min) / cell))
        self.ny = max(1, math.ceil((area.y_max - area.y_min) / cell))
        xs = area.x_min + (np.arange(self.nx) + 0.5) * cell
        ys = area.y_min + (np.arange(self.ny) + 0.5) * cell
        self.cx, self.cy = np.meshgrid(xs, ys)  # (ny, nx) cell centres [m]

    def window(self, x_min: float, y_min: float, x_max: float, y_max: float) -> tuple[slice, slice]:
        """Row and column slices of the cells overlapping [x_min, x_max] x [y_min, y_max]."""
        i0 = max(0, math.floor((y_min - self.area.y_min) / self.cell))
        i1 = min(self.ny, math.floor((y_max - self.area.y_min) / self.cell) + 1)
        j0 = max(0, math.floor((x_min - self.area.x_min) / self.cell))
        j1 = min(self.nx, math.floor((x_max - self.area.x_min) / self.cell) + 1)
        return slice(i0, max(i0, i1)), slice(j0, max(j0, j1))

    def cell_of(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Flat cell index of the points (x, y) [m], clipped to the grid."""
        j = np.minimum(np.maximum(((x - self.area.x_min) / self.cell).astype(np.int64), 0), self.nx - 1)
        i = np.minimum(np.maximum(((y - self.area.y_min) / self.cell).astype(np.int64), 0), self.ny - 1)
        return i * self.nx + j

    def table(self, near: Iterable[tuple[int, np.ndarray]], dummy: int) -> tuple[np.ndarray, np.ndarray]:
        """From (obstacle index, flat cells near it) pairs: the (cells, K) int table of each cell's obstacles,
        first in each row and padded with ``dummy``, and the (cells,) count of each row's obstacles.
        """
        per_cell: list[list[int]] = [[] for _ in range(self.nx * self.ny)]
        for index, cells in near:
            for c in cells.tolist():
                per_cell[c].append(index)
        counts = np.array([len(p) for p in per_cell], dtype=np.int64)
        table = np.full((self.nx * self.ny, int(counts.max(initial=0))), dummy, dtype=np.int64)
        for c, items in enumerate(per_cell):
            if items:
                table[c, : len(items)] = items
        return table, counts


def _point_box_distance(x: np.ndarray, y: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Distance [m] from points to the filled box (x, y, yaw, size_x, size_y); 0 inside."""
    c, s = math.cos(box[2]), math.sin(box[2])
    dx, dy = x - box[0], y - box[1]
    u = np.abs(c * dx + s * dy) - 0.5 * box[3]
    v = np.abs(-s * dx + c * dy) - 0.5 * box[4]
    return np.hypot(np.maximum(u, 0.0), np.maximum(v, 0.0))


class ObstacleIndex:
    """The exact collision test of the body against the world's boxes and cylinders at many poses at once.

    A pose is in collision when the body rectangle touches or overlaps an obstacle (as the simulator's contacts:
    touching counts), or when base_link lies outside the search area. Every obstacle that can touch the body comes
    within ``half_diagonal`` of the body's centre, so each pose is tested against the obstacles listed for the cell
    of its body centre (lists built for ``half_diagonal`` plus half a cell diagonal). Cylinder: the distance from
    its centre to the rectangle <= its radius. Box: no separating axis among the four edge normals
    (|d . a| > sum of both projected half extents on axis a).
    """

    def __init__(self, scenario: Scenario, body: Body, area: Area, cell: float = 0.1) -> None:
        self.body = body
        self.area = area
        boxes = boxes_array(scenario.world.all_boxes)  # (B, 5): x, y, yaw, size_x, size_y
        cylinders = cylinders_array(scenario.world.cylinders)  # (C, 3): x, y, radius
        grown = Area(area.x_min - 1.0, area.y_min - 1.0, area.x_max + 1.0, area.y_max + 1.0)
        self.cells = CellLists(grown, cell)
        radius = body.half_diagonal + cell / math.sqrt(2.0)  # [m] body centre anywhere in a cell
        far = 1e9  # [m] where the dummy obstacles sit
        self.cylinders = np.vstack([cylinders, [[far, far, 0.0]]])
        self.boxes = np.vstack([boxes, [[far, far, 0.0, 0.0, 0.0]]])
        self.cylinder_table, self.cylinder_count = self.cells.table(
            self._near_cylinders(cylinders, radius), len(cylinders)
        )
        self.box_table, self.box_count = self.cells.table(self._near_boxes(boxes, radius), len(boxes))
        self.box_cos, self.box_sin = np.cos(self.boxes[:, 2]), np.sin(self.boxes[:, 2])
        self.box_half = 0.5 * self.boxes[:, 3:5]

    def _near_cylinders(self, cylinders: np.ndarray, radius: float):
        g = self.cells
        for k, (x, y, r) in enumerate(cylinders):
            reach = radius + r
            rows, cols = g.window(x - reach, y - reach, x + reach, y + reach)
            near = np.hypot(g.cx[rows, cols] - x, g.cy[rows, cols] - y) <= reach
            i, j = np.nonzero(near)
            yield k, (i + rows.start) * g.nx + (j + cols.start)

    def _near_boxes(self, boxes: np.ndarray, radius: float):
        g = self.cells
        for k, box in enumerate(boxes):
            reach = radius + 0.5 * math.hypot(box[3], box[4])
            rows, cols = g.window(box[0] - reach, box[1] - reach, box[0] + reach, box[1] + reach)
            near = _point_box_distance(g.cx[rows, cols], g.cy[rows, cols], box) <= radius
            i, j = np.nonzero(near)
            yield k, (i + rows.start) * g.nx + (j + cols.start)

    def collides(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """Collision (or outside the search area) of the body at base_link poses: 1-D arrays (N,) -> bool (N,)."""
        b = self.body
        c, s = np.cos(yaw), np.sin(yaw)
        cx, cy = x + b.centre_ahead * c, y + b.centre_ahead * s  # rectangle centres (N,)
        hit = ~self.area.contains(x, y)
        cell = self.cells.cell_of(cx, cy)
        c2, s2 = c[:, None], s[:, None]
        width = int(self.cylinder_count[cell].max(initial=0))  # only as many columns as these cells need
        if width:
            cyl = self.cylinders[self.cylinder_table[cell, :width]]  # (N, K, 3)
            dx, dy = cyl[..., 0] - cx[:, None], cyl[..., 1] - cy[:, None]
            u = np.maximum(np.abs(c2 * dx + s2 * dy) - b.half_length, 0.0)
            v = np.maximum(np.abs(-s2 * dx + c2 * dy) - b.half_width, 0.0)
            hit |= (u * u + v * v <= cyl[..., 2] ** 2).any(axis=1)
        width = int(self.box_count[cell].max(initial=0))
        if width:
            idx = self.box_table[cell, :width]  # (N, K)
            bx, by = self.boxes[idx, 0], self.boxes[idx, 1]
            bc, bs = self.box_cos[idx], self.box_sin[idx]
            hx, hy = self.box_half[idx, 0], self.box_half[idx, 1]
            dx, dy = bx - cx[:, None], by - cy[:, None]
            cos_d = np.abs(c2 * bc + s2 * bs)  # |cos(yaw_box - yaw)|
            sin_d = np.abs(c2 * bs - s2 * bc)  # |sin(yaw_box - yaw)|
            separated = (
                (np.abs(c2 * dx + s2 * dy) > b.half_length + hx * cos_d + hy * sin_d)
                | (np.abs(-s2 * dx + c2 * dy) > b.half_width + hx * sin_d + hy * cos_d)
                | (np.abs(bc * dx + bs * dy) > hx + b.half_length * cos_d + b.half_width * sin_d)
                | (np.abs(-bs * dx + bc * dy) > hy + b.half_length * sin_d + b.half_width * cos_d)
            )
            hit |= (~separated).any(axis=1)
        return hit


# --- 3. motion primitives ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Primitives:
    """Arcs in base_link's frame at the start of the arc: P primitives of S samples each."""

    dx: np.ndarray  # (P, S) [m] sample positions
    dy: np.ndarray  # (P, S) [m]
    dyaw: np.ndarray  # (P, S) [rad]
    arc: np.ndarray  # (P, S) [m] rear-axle arc length to each sample (>= 0)
    direction: np.ndarray  # (P,) +1 forward, -1 reverse
    cost: np.ndarray  # (P,) [m] cost of the whole arc (length, times reverse_factor in reverse)


def arc_poses(curvature: float, signed_length: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose (dx, dy, dyaw) reached by the rear axle after a signed arc length (negative: reverse) [m] at constant
    ``curvature`` [1/m], from the origin heading +x: dyaw = κ s, dx = sin(κ s) / κ, dy = (1 - cos(κ s)) / κ
    (the kinematic bicycle, paper eq. 1, at constant steering).
    """
    s = np.asarray(signed_length, dtype=float)
    if abs(curvature) < 1e-12:
        return s, np.zeros_like(s), np.zeros_like(s)
    turn = curvature * s
    return np.sin(turn) / curvature, (1.0 - np.cos(turn)) / curvature, turn


def motion_primitives(body: Body, params: OracleParams) -> Primitives:
    """The primitives of one expansion (see the module docstring, step 3)."""
    steering = np.linspace(-body.max_steering, body.max_steering, params.steering_values)  # [rad]
    curvatures = np.tan(steering) / body.wheelbase  # [1/m]
    spread = 1.0 + body.reach / body.turning_radius  # [-] body-point move per metre of rear-axle arc, at most
    samples = max(1, math.ceil(params.step * spread / params.check_spacing))
    arc = params.step * np.arange(1, samples + 1) / samples  # (S,) [m]
    directions = (1, -1) if params.allow_reverse else (1,)
    rows = [(d, k) for d in directions for k in curvatures]
    poses = [arc_poses(k, d * arc) for d, k in rows]
    return Primitives(
        dx=np.array([p[0] for p in poses]),
        dy=np.array([p[1] for p in poses]),
        dyaw=np.array([p[2] for p in poses]),
        arc=np.tile(arc, (len(rows), 1)),
        direction=np.array([d for d, _ in rows]),
        cost=np.array([params.step * (1.0 if d > 0 else params.reverse_factor) for d, _ in rows]),
    )


# --- 4. the heuristic -------------------------------------------------------------------------------------------


def goal_radius(waypoint: Waypoint, body: Body) -> float:
    """Distance [m] from the waypoint within which base_link must come for the body to pass it: its tolerance
    plus the body's reach from base_link.
    """
    return waypoint.tolerance + body.reach


class GridHeuristic:
    """A lower bound of the cost to go: max of the straight-line bound max(0, |p - w| - tol - reach) and a 2D
    Dijkstra distance over a grid of base_link positions, plus, before the last waypoint, the straight-line bounds
    between the remaining ones.

    The grid: a cell is free when its centre lies farther than ρ = r_in - res sqrt(2)/2 from every obstacle (r_in,
    :attr:`Body.inscribed_radius`: a collision-free body keeps obstacles farther than r_in from base_link, and every
    point of a cell is within res sqrt(2)/2 of its centre), so every cell a feasible base_link path passes is free
    and consecutive ones are 8-neighbours. The graph has every move between free 8-neighbours (no corner-cutting
    rule) and the knight moves (:data:`GRID_MOVES`) as shortcuts, so it holds a chain for every feasible path, and
    an infinite distance at the start is a sound ``no``. Inflating by more (the half width, say) would close
    passages the car can take backwards or at an angle. The source cells are the free cells within
    tol + reach + res sqrt(2)/2 of the waypoint. Grid moves exceed a straight segment by up to
    :data:`GRID_EXCESS`, so the distance is divided by that and lowered by two cell diagonals (one at each end): a
    lower bound of the car's path length up to the grid's rounding along curves.
    """

    def __init__(self, scenario: Scenario, body: Body, area: Area, resolution: float) -> None:
        self.body = body
        self.waypoints = scenario.waypoints
        r_in = body.inscribed_radius
        width, height = area.x_max - area.x_min, area.y_max - area.y_min
        resolution = max(resolution, math.sqrt(width * height / MAX_HEURISTIC_CELLS))
        self.grid = CellLists(area, resolution)
        self.slack = resolution * math.sqrt(2.0)  # [m] two half cell diagonals
        self.free = self._free_cells(scenario, r_in - 0.5 * self.slack)
        self.distance = [self._distance_to(w) for w in self.waypoints]  # (ny, nx) [m] per waypoint
        # the grid term of the bound, flat, with one extra cell (inf) for points outside the grid
        self.bound = [np.append(np.maximum(0.0, d.ravel() / GRID_EXCESS - self.slack), math.inf) for d in self.distance]
        # straight-line bound of the legs after waypoint k: sum over j > k of the gaps between goal discs
        legs = [
            max(0.0, math.hypot(b.x - a.x, b.y - a.y) - goal_radius(a, body) - goal_radius(b, body))
            for a, b in zip(self.waypoints, self.waypoints[1:])
        ]
        self.tail = [sum(legs[k:]) for k in range(len(self.waypoints))]

    def _free_cells(self, scenario: Scenario, rho: float) -> np.ndarray:
        """(ny, nx) bool: cell centres farther than ``rho`` [m] (clipped at 0) from every obstacle."""
        g, rho = self.grid, max(rho, 0.0)
        blocked = np.zeros((g.ny, g.nx), dtype=bool)
        for x, y, r in cylinders_array(scenario.world.cylinders):
            reach = r + rho
            rows, cols = g.window(x - reach, y - reach, x + reach, y + reach)
            blocked[rows, cols] |= np.hypot(g.cx[rows, cols] - x, g.cy[rows, cols] - y) <= reach
        for box in boxes_array(scenario.world.all_boxes):
            reach = 0.5 * math.hypot(box[3], box[4]) + rho
            rows, cols = g.window(box[0] - reach, box[1] - reach, box[0] + reach, box[1] + reach)
            blocked[rows, cols] |= _point_box_distance(g.cx[rows, cols], g.cy[rows, cols], box) <= rho
        return ~blocked

    def _distance_to(self, waypoint: Waypoint) -> np.ndarray:
        """Grid distance [m] from every cell to the waypoint's source cells (inf where unreachable)."""
        g, free = self.grid, self.free
        index = np.arange(g.nx * g.ny).reshape(g.ny, g.nx)
        rows, cols, weights = [], [], []
        # a pad of blocked cells, so that every move's cells can be read as shifted views
        pad = 2
        free_pad = np.zeros((g.ny + 2 * pad, g.nx + 2 * pad), dtype=bool)
        free_pad[pad:-pad, pad:-pad] = free

        def shifted(di: int, dj: int) -> np.ndarray:
            return free_pad[pad + di : pad + di + g.ny, pad + dj : pad + dj + g.nx]

        for di, dj, beside in GRID_MOVES:
            ok = free & shifted(di, dj)
            for bi, bj in beside:
                ok &= shifted(bi, bj)
            src = index[ok]
            rows.append(src)
            cols.append(src + di * g.nx + dj)
            weights.append(np.full(src.size, math.hypot(di, dj) * g.cell))
        n = g.nx * g.ny
        graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        near = np.hypot(g.cx - waypoint.x, g.cy - waypoint.y) <= goal_radius(waypoint, self.body) + 0.5 * self.slack
        sources = index[near & free]
        if sources.size == 0:
            return np.full((g.ny, g.nx), math.inf)
        dist = dijkstra(graph.tocsr(), directed=False, indices=sources, min_only=True)
        return dist.reshape(g.ny, g.nx)

    def _flat_cell(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Flat grid cell of the points (x, y) [m]; nx * ny (the extra cell) outside the grid."""
        g = self.grid
        j = np.floor((x - g.area.x_min) / g.cell).astype(np.int64)
        i = np.floor((y - g.area.y_min) / g.cell).astype(np.int64)
        inside = (i >= 0) & (i < g.ny) & (j >= 0) & (j < g.nx)
        return np.where(inside, i * g.nx + j, g.nx * g.ny)

    def grid_distance(self, x: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """The raw grid distance [m] from the cells of (x, y) to waypoint ``k`` (inf outside the grid)."""
        return np.append(self.distance[k].ravel(), math.inf)[self._flat_cell(x, y)]

    def __call__(self, x: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """Lower bound [m] of the path length from base_link at (x, y) through waypoints k, k+1, ... (arrays)."""
        w = self.waypoints[k]
        straight = np.maximum(0.0, np.hypot(x - w.x, y - w.y) - goal_radius(w, self.body))
        return np.maximum(straight, self.bound[k][self._flat_cell(x, y)]) + self.tail[k]


# --- 5. the search ----------------------------------------------------------------------------------------------


@dataclass
class SearchOutcome:
    """What one pass of :func:`hybrid_astar` found."""

    status: str  # reached | exhausted | expansions | seconds
    expansions: int
    path: list[tuple[float, float, float, int]] = field(default_factory=list)
    length: float = math.nan  # [m]
    reverse_length: float = math.nan  # [m]


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _passed(
    wp_index: int, px: np.ndarray, py: np.ndarray, pyaw: np.ndarray, waypoints, body: Body
) -> list[tuple[int, int]]:
    """Walk the waypoints along the sampled poses of one arc, from waypoint ``wp_index`` on: -> the (sample, index
    of the next waypoint to pass) at every sample where waypoints are passed, in order; an index of
    ``len(waypoints)`` means the last one is passed. As in the simulator, several may be passed at one pose.
    """
    events: list[tuple[int, int]] = []
    k, start = wp_index, 0
    while k < len(waypoints):
        w = waypoints[k]
        d = footprint_distance(w.x, w.y, px[start:], py[start:], pyaw[start:], body)
        hits = np.nonzero(d <= w.tolerance)[0]
        if hits.size == 0:
            break
        start += int(hits[0])
        k += 1
        if events and events[-1][0] == start:
            events[-1] = (start, k)
        else:
            events.append((start, k))
    return events


def hybrid_astar(
    start: tuple[float, float, float],
    waypoints: tuple[Waypoint, ...],
    body: Body,
    obstacles: ObstacleIndex,
    heuristic: GridHeuristic,
    params: OracleParams,
    max_expansions: int,
    deadline: float = math.inf,
    clock: Callable[[], float] = time.monotonic,
) -> SearchOutcome:
    """Hybrid A* from base_link pose ``start`` through ``waypoints`` (see the module docstring, step 5).

    A node keeps its continuous pose; nodes are merged per cell (x, y at ``xy_resolution``, yaw in ``yaw_bins``,
    waypoint index), the cheaper one kept, and a cell is expanded once. An arc is kept when none of its sampled
    poses collides; the goal is tested at every sample, the path cut at the first sample that passes the last
    waypoint. Ends with ``reached``, ``exhausted`` (no open node left), or the budget that ran out (``expansions``
    after ``max_expansions`` nodes, ``seconds`` at the ``clock`` time ``deadline``).
    """
    prim = motion_primitives(body, params)
    area, res, n_yaw = obstacles.area, params.xy_resolution, params.yaw_bins
    nx = math.ceil((area.x_max - area.x_min) / res)
    ny = math.ceil((area.y_max - area.y_min) / res)
    yaw_cell = 2.0 * math.pi / n_yaw
    n_prim, n_samples = prim.dx.shape
    # cost of each primitive after a node driven in direction 0 (the start), +1 or -1: a change costs the penalty
    cost_after = {d: prim.cost + params.switch_penalty * ((prim.direction != d) & (d != 0)) for d in (0, 1, -1)}
    directions = prim.direction.tolist()

    def keys_of(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, k: np.ndarray) -> list[int]:
        ix = ((x - area.x_min) / res).astype(np.int64)
        iy = ((y - area.y_min) / res).astype(np.int64)
        iyaw = (np.mod(yaw, 2.0 * math.pi) / yaw_cell).astype(np.int64) % n_yaw
        return (((k * ny + iy) * nx + ix) * n_yaw + iyaw).tolist()

    n_wp = len(waypoints)
    # node arrays: pose, parent, direction, waypoint index (n_wp: the goal is reached), lengths, cell key
    xs, ys, yaws = [start[0]], [start[1]], [start[2]]
    parents, dirs, wps = [-1], [0], [0]
    lengths, reverse = [0.0], [0.0]
    keys = keys_of(np.array([start[0]]), np.array([start[1]]), np.array([start[2]]), np.array([0]))
    best = {keys[0]: 0.0}
    closed: set[int] = set()
    weight = params.heuristic_weight

    def estimate(x: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        return weight * heuristic(x, y, k)

    h0 = float(estimate(np.array([start[0]]), np.array([start[1]]), 0)[0])
    heap = [(h0, -0.0, 0)]  # (f, -g, node): among equal f the deepest node first
    expansions = 0
    near_goal = params.step + body.reach  # [m] beyond this (plus the tolerance) no arc can reach a waypoint

    def add(x: float, y: float, yaw: float, parent: int, d: int, k: int, key: int, arc: float) -> int:
        xs.append(x)
        ys.append(y)
        yaws.append(yaw)
        parents.append(parent)
        dirs.append(d)
        wps.append(k)
        keys.append(key)
        lengths.append(lengths[parent] + arc)
        reverse.append(reverse[parent] + (arc if d < 0 else 0.0))
        return len(xs) - 1

    while heap:
        _, neg_g, i = heapq.heappop(heap)
        g, k = -neg_g, wps[i]
        if k == n_wp:  # a goal node is popped: no way to the goal cheaper than 1 / weight of it remains
            path, j = [], i
            while j >= 0:
                path.append((xs[j], ys[j], yaws[j], dirs[j]))
                j = parents[j]
            return SearchOutcome('reached', expansions, path[::-1], lengths[i], reverse[i])
        key = keys[i]
        if key in closed or g > best.get(key, math.inf) + 1e-9:
            continue
        closed.add(key)
        if expansions >= max_expansions:
            return SearchOutcome('expansions', expansions)
        if expansions % TIME_CHECK_EVERY == 0 and clock() > deadline:
            return SearchOutcome('seconds', expansions)
        expansions += 1
        x, y, yaw = xs[i], ys[i], yaws[i]
        c, s = math.cos(yaw), math.sin(yaw)
        px = x + c * prim.dx - s * prim.dy  # (P, S)
        py = y + s * prim.dx + c * prim.dy
        pyaw = yaw + prim.dyaw
        hit = obstacles.collides(px.ravel(), py.ravel(), pyaw.ravel()).reshape(n_prim, n_samples)
        first_hit = np.where(hit.any(axis=1), hit.argmax(axis=1), n_samples)  # (P,)
        costs = g + cost_after[dirs[i]]  # (P,)
        ends_k = np.full(n_prim, k)
        w = waypoints[k]
        if math.hypot(x - w.x, y - w.y) <= near_goal + w.tolerance:
            for p in range(n_prim):
                n = int(first_hit[p])
                events = _passed(k, px[p, :n], py[p, :n], pyaw[p, :n], waypoints, body)
                if not events:
                    continue
                # the path is cut where the arc passes the goal (a goal node, no ordinary successor) or else its
                # first waypoint (a node there, besides the arc's end, which carries the index after its last one)
                at, index = events[-1] if events[-1][1] == n_wp else events[0]
                arc = float(prim.arc[p, at])
                factor = 1.0 if directions[p] > 0 else params.reverse_factor
                g_cut = float(costs[p]) - factor * (params.step - arc)
                cx, cy, cyaw = float(px[p, at]), float(py[p, at]), _wrap(float(pyaw[p, at]))
                if index == n_wp:
                    goal = add(cx, cy, cyaw, i, directions[p], n_wp, -1, arc)
                    heapq.heappush(heap, (g_cut, -g_cut, goal))
                    first_hit[p] = -1
                    continue
                ends_k[p] = events[-1][1]
                cut_key = keys_of(np.array([cx]), np.array([cy]), np.array([cyaw]), np.array([index]))[0]
                h_cut = float(estimate(np.array([cx]), np.array([cy]), index)[0])
                if cut_key not in closed and math.isfinite(h_cut) and g_cut < best.get(cut_key, math.inf):
                    best[cut_key] = g_cut
                    node = add(cx, cy, cyaw, i, directions[p], index, cut_key, arc)
                    heapq.heappush(heap, (g_cut + h_cut, -g_cut, node))
        ok = np.nonzero(first_hit == n_samples)[0]
        if ok.size == 0:
            continue
        ex, ey = px[ok, -1], py[ok, -1]
        eyaw = np.mod(pyaw[ok, -1] + math.pi, 2.0 * math.pi) - math.pi
        ek = ends_k[ok]
        new_keys = keys_of(ex, ey, eyaw, ek)
        if (ek == k).all():
            h = estimate(ex, ey, k)
        else:
            h = np.array([estimate(ex[j : j + 1], ey[j : j + 1], int(ek[j]))[0] for j in range(ok.size)])
        new_costs = costs[ok]
        f_values = (new_costs + h).tolist()
        for j, (p, new_key, g_new, f_new) in enumerate(zip(ok.tolist(), new_keys, new_costs.tolist(), f_values)):
            if new_key in closed or not math.isfinite(f_new) or g_new >= best.get(new_key, math.inf):
                continue
            best[new_key] = g_new
            node = add(float(ex[j]), float(ey[j]), float(eyaw[j]), i, directions[p], int(ek[j]), new_key, params.step)
            heapq.heappush(heap, (f_new, -g_new, node))
    return SearchOutcome('exhausted', expansions)


# --- 6. the verdict ---------------------------------------------------------------------------------------------


def feasibility(
    scenario: Scenario,
    vehicle: VehicleParams,
    params: OracleParams | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> OracleResult:
    """The oracle's verdict on a parsed scenario for ``vehicle`` (default parameters when ``params`` is None;
    module docstring, step 6). ``clock`` [s] is what the wall-clock budget is measured with.
    """
    params = OracleParams() if params is None else params
    params.validate()
    started, cpu_started = clock(), time.process_time()
    result = _judge(scenario, vehicle, params, started, clock)
    return dataclasses.replace(result, seconds=clock() - started, cpu_seconds=time.process_time() - cpu_started)


def _judge(
    scenario: Scenario, vehicle: VehicleParams, params: OracleParams, started: float, clock: Callable[[], float]
) -> OracleResult:
    """:func:`feasibility` without the timing."""
    body = Body.of(vehicle, params.margin)  # the body the goal is tested with
    padding = params.padding if params.padding is not None else 2.0 * body.turning_radius + vehicle.body_length
    area = search_area(scenario, padding)
    start = (scenario.start.x, scenario.start.y, _wrap(scenario.start.yaw))

    def answer(feasible: str, reason: str, expansions: int = 0, passes: int = 0) -> OracleResult:
        return OracleResult(feasible, math.nan, reason, expansions, math.nan, passes=passes)

    sx, sy, syaw = (np.array([v]) for v in start)
    if ObstacleIndex(scenario, body, area).collides(sx, sy, syaw)[0]:
        return answer('no', 'start in collision')
    events = _passed(0, sx, sy, syaw, scenario.waypoints, body)
    if events and events[-1][1] == len(scenario.waypoints):
        return OracleResult(
            'yes', 0.0, 'goal reached at the start', 0, math.nan, reverse_length=0.0, path=(start + (0,),)
        )
    deadline = started + params.max_seconds if params.max_seconds > 0.0 else math.inf
    passes = [params, params.refined()] if params.refine else [params]
    expansions = 0
    for n, pass_params in enumerate(passes, start=1):
        # every point of the body's sweep between two checked poses lies within half the check spacing of one of
        # them (it moves at most the spacing along an arc): the checked body, grown by that, makes a path sound
        swept = Body.of(vehicle, params.margin + 0.5 * pass_params.check_spacing)
        heuristic = GridHeuristic(scenario, swept, area, params.heuristic_resolution)
        if not math.isfinite(float(heuristic(sx, sy, 0)[0])):
            return answer('no', 'no 2D path for the disc inscribed in the body', expansions, n)
        outcome = hybrid_astar(
            start,
            scenario.waypoints,
            body,
            ObstacleIndex(scenario, swept, area),
            heuristic,
            pass_params,
            params.max_expansions - expansions,
            deadline,
            clock,
        )
        expansions += outcome.expansions
        if outcome.status == 'reached':
            path = tuple(outcome.path)
            return OracleResult(
                feasible='yes',
                path_length=outcome.length,
                reason='goal reached',
                expansions=expansions,
                seconds=math.nan,
                reverse_length=outcome.reverse_length,
                direction_changes=sum(1 for a, b in zip(path[1:], path[2:]) if a[3] != b[3]),
                passes=n,
                path=path,
            )
        if outcome.status == 'expansions':
            return answer('unknown', 'expansion budget', expansions, n)
        if outcome.status == 'seconds':
            return answer('unknown', 'time budget', expansions, n)
    return answer('no', 'reachable space exhausted', expansions, len(passes))


def path_poses(path: tuple[tuple[float, float, float, int], ...], spacing: float = 0.005) -> np.ndarray:
    """The rear-axle poses (M, 3) (x [m], y [m], yaw [rad]) along a result's path, every ``spacing`` [m] of arc:
    each step from one path pose to the next is the circular arc (or segment) that joins them in the direction of
    the step (its chord c and turn Δψ give the arc length c Δψ / (2 sin(Δψ/2)) and the curvature Δψ / s).
    """
    poses = [np.array([path[0][:3]])] if path else []
    for (x0, y0, yaw0, _), (x1, y1, yaw1, direction) in zip(path, path[1:]):
        turn = _wrap(yaw1 - yaw0)
        chord = math.hypot(x1 - x0, y1 - y0)
        length = chord if abs(turn) < 1e-9 else abs(turn) * chord / (2.0 * math.sin(0.5 * abs(turn)))
        curvature = 0.0 if length == 0.0 or abs(turn) < 1e-9 else turn / (direction * length)
        s = direction * np.linspace(0.0, length, max(2, math.ceil(length / spacing) + 1))[1:]
        dx, dy, dyaw = arc_poses(curvature, s)
        c, sn = math.cos(yaw0), math.sin(yaw0)
        poses.append(np.column_stack((x0 + c * dx - sn * dy, y0 + sn * dx + c * dy, yaw0 + dyaw)))
    return np.concatenate(poses) if poses else np.zeros((0, 3))


def path_clearance(scenario: Scenario, vehicle: VehicleParams, result: OracleResult, spacing: float = 0.005) -> float:
    """An independent check of a ``yes``: the smallest distance [m] between the body and the obstacles along the
    result's path (:func:`path_poses` every ``spacing`` [m]), measured by the simulator's own
    ``vphmpc_sim.geometry.box_clearance``; > 0 when the path is clear. NaN without a path.
    """
    if not result.path:
        return math.nan
    boxes, cylinders = boxes_array(scenario.world.all_boxes), cylinders_array(scenario.world.cylinders)
    worst = math.inf
    for x, y, yaw in path_poses(result.path, spacing):
        body = vehicle_footprint(Pose2D(x, y, yaw), vehicle.body_length, vehicle.body_width, vehicle.body_rear_overhang)
        worst = min(worst, box_clearance(body, boxes, cylinders, below=worst))
    return worst


# --- 7. the cache -----------------------------------------------------------------------------------------------


def _digest_array(h, array: np.ndarray) -> None:
    a = np.ascontiguousarray(array)
    h.update(str((a.dtype.str, a.shape)).encode())
    h.update(a.tobytes())


def oracle_key(scenario: Scenario, vehicle: VehicleParams, params: OracleParams) -> str:
    """SHA-256 (hex) of what the verdict depends on: the world's boxes, cylinders and map grid, the start, the
    waypoints, every vehicle parameter, the oracle's parameters and :data:`ORACLE_VERSION`. Names, time limits,
    descriptions and the budgets do not count: the search is deterministic, so a verdict it reached within one
    budget is the one it reaches within any larger one (:func:`cached_feasibility` handles ``unknown``).
    """
    h = hashlib.sha256()
    h.update(f'oracle v{ORACLE_VERSION}\n'.encode())
    world = scenario.world
    _digest_array(h, boxes_array(world.boxes))
    _digest_array(h, cylinders_array(world.cylinders))
    if world.grid is not None:
        grid = world.grid
        _digest_array(h, grid.blocked.astype(bool))
        h.update(repr((grid.resolution, grid.origin.x, grid.origin.y, grid.origin.yaw)).encode())
    h.update(repr((scenario.start.x, scenario.start.y, scenario.start.yaw)).encode())
    h.update(repr([(w.x, w.y, w.tolerance) for w in scenario.waypoints]).encode())
    h.update(repr(sorted(dataclasses.asdict(vehicle).items())).encode())
    settings = dataclasses.asdict(params)
    settings.pop('max_seconds')
    settings.pop('max_expansions')
    h.update(repr(sorted(settings.items())).encode())
    return h.hexdigest()


def cache_file(cache_dir: str | Path, key: str) -> Path:
    """Where the result of ``key`` is stored: ``<cache_dir>/<first 2 hex digits>/<key>.json``."""
    return Path(cache_dir) / key[:2] / f'{key}.json'


def read_cached(cache_dir: str | Path, key: str) -> OracleResult | None:
    """The stored result of ``key``, or None when there is none or it is unreadable (it is then recomputed)."""
    path = cache_file(cache_dir, key)
    try:
        data = json.loads(path.read_text())
        result = OracleResult.from_dict(data['result'])
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None
    return dataclasses.replace(result, cached=True, key=key)


def write_cached(cache_dir: str | Path, key: str, result: OracleResult, about: dict) -> Path:
    """Store ``result`` under ``key`` (written to a temporary file, then renamed: parallel writers never leave a
    half-written file) with ``about`` (scenario name, vehicle, parameters) for a reader.
    """
    path = cache_file(cache_dir, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f'.tmp{id(result)}')
    tmp.write_text(json.dumps({'about': about, 'result': result.to_dict()}, indent=1, sort_keys=True) + '\n')
    tmp.replace(path)
    return path


def cached_feasibility(
    scenario: Scenario,
    vehicle: VehicleParams,
    params: OracleParams,
    cache_dir: str | Path | None,
    search: Callable[[Scenario, VehicleParams, OracleParams], OracleResult] = feasibility,
) -> OracleResult:
    """:func:`feasibility` through the cache in ``cache_dir`` (None: no cache). A result cut by the wall-clock
    budget is not stored (another run may finish it); every other one is. A stored ``unknown`` (expansion budget)
    is searched again when ``params`` grants more expansions than it used.
    """
    key = oracle_key(scenario, vehicle, params)
    if cache_dir is not None:
        hit = read_cached(cache_dir, key)
        if hit is not None and not (hit.reason == 'expansion budget' and params.max_expansions > hit.expansions):
            return hit
    result = dataclasses.replace(search(scenario, vehicle, params), key=key)
    if cache_dir is not None and result.reason != 'time budget':
        about = {'scenario': scenario.name, 'vehicle': vehicle.name, 'params': dataclasses.asdict(params)}
        write_cached(cache_dir, key, result, about)
    return result


def read_scenario_file(path: str | Path) -> Scenario:
    """A simulator scenario file, parsed as ``vphmpc_sim.scenario.load_scenario`` does but with libyaml's parser
    when there is one (a BARN world's 300 cylinders take a second to parse in pure Python).
    """
    path = Path(path)
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    try:
        data = yaml.load(path.read_text(), Loader=loader)  # noqa: S506 (a safe loader)
    except (OSError, yaml.YAMLError) as exc:
        raise OracleError(f'{path}: cannot read scenario file: {exc}') from exc
    return scenario_from_dict(data, str(path), base_dir=path.resolve().parent, check_vehicle=False)


def scenario_file_feasibility(
    scenario_file: str, params: OracleParams, cache_dir: str | None
) -> tuple[str, OracleResult | str]:
    """The verdict on a simulator scenario file (its own vehicle): (file, result), or (file, error text) when the
    scenario or its vehicle does not load. For worker processes: arguments and results pickle.
    """
    try:
        scenario = read_scenario_file(scenario_file)
        vehicle = load_vehicle(scenario.vehicle)
        return scenario_file, cached_feasibility(scenario, vehicle, params, cache_dir)
    except (OSError, ValueError) as exc:  # ScenarioError, VehicleConfigError, OracleError are ValueErrors
        return scenario_file, f'{type(exc).__name__}: {exc}'


ORACLE_TABLE_FIELDS = (
    'suite',
    'scenario',
    'feasible',
    'path_length',
    'reverse_length',
    'direction_changes',
    'reason',
    'expansions',
    'passes',
    'seconds',
    'cpu_seconds',
    'cached',
    'key',
)


def write_oracle_table(path: str | Path, results: dict[tuple[str, str], OracleResult]) -> Path:
    """``oracle.csv``: one line per judged scenario ((suite, scenario) -> result), the columns of
    :data:`ORACLE_TABLE_FIELDS` (lengths [m], times [s]).
    """
    path = Path(path)
    with path.open('w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow(ORACLE_TABLE_FIELDS)
        for (suite, scenario), r in results.items():
            values = {'suite': suite, 'scenario': scenario, **dataclasses.asdict(r)}
            writer.writerow(
                ''
                if isinstance(values[f], float) and math.isnan(values[f])
                else (f'{values[f]:.6g}' if isinstance(values[f], float) else values[f])
                for f in ORACLE_TABLE_FIELDS
            )
    return path


def judge_files(
    files: list[str],
    params: OracleParams,
    cache_dir: str | None,
    jobs: int = 1,
    report: Callable[[str, OracleResult | str], None] | None = None,
) -> dict[str, OracleResult | str]:
    """The verdict on each scenario file (:func:`scenario_file_feasibility`), ``jobs`` worker processes at a time
    (in this process for 1); ``report(file, result)`` as each finishes. -> file -> result or error text.
    """
    unique = list(dict.fromkeys(files))
    results: dict[str, OracleResult | str] = {}

    def done(file: str, result: OracleResult | str) -> None:
        results[file] = result
        if report is not None:
            report(file, result)

    if jobs <= 1 or len(unique) <= 1:
        for file in unique:
            done(*scenario_file_feasibility(file, params, cache_dir))
        return results
    judge = functools.partial(scenario_file_feasibility, params=params, cache_dir=cache_dir)
    # a Pool, not a ProcessPoolExecutor: leaving the block on an interrupt (Ctrl-C, the bench's SIGTERM) terminates
    # the workers. The executor's exit waited for every search already handed to a worker, minutes on MRPB maps,
    # and a worker's own KeyboardInterrupt only failed its task, then it took the next one.
    with multiprocessing.Pool(processes=min(jobs, len(unique))) as pool:
        for result in pool.imap_unordered(judge, unique):
            done(*result)
    return results


# --- by hand ----------------------------------------------------------------------------------------------------


def plot_result(scenario: Scenario, vehicle: VehicleParams, result: OracleResult, path: str | Path) -> Path:
    """A PNG of the world (map cells, boxes, cylinders), start, goal tolerance discs and the result's path with the
    body drawn every half metre (matplotlib Agg, no display).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # here: only this by-hand tool draws
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon

    fig = Figure(figsize=(8.0, 8.0), layout='constrained')
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for box in scenario.world.all_boxes:
        ax.add_patch(Polygon(box.corners(), color='0.2'))
    for c in scenario.world.cylinders:
        ax.add_patch(Circle((c.x, c.y), c.radius, color='0.2'))
    for w in scenario.waypoints:
        ax.add_patch(Circle((w.x, w.y), w.tolerance, fill=False, color='tab:red'))
    poses = path_poses(result.path, 0.02) if result.path else np.array([[scenario.start.x, scenario.start.y, 0.0]])
    ax.plot(poses[:, 0], poses[:, 1], color='tab:blue', lw=1.0)
    for x, y, yaw in poses[:: max(1, len(poses) // max(1, int(result.path_length / 0.5) if result.path else 1))]:
        body = vehicle_footprint(Pose2D(x, y, yaw), vehicle.body_length, vehicle.body_width, vehicle.body_rear_overhang)
        ax.add_patch(Polygon(body.corners(), fill=False, color='tab:blue', lw=0.5))
    ax.plot(scenario.start.x, scenario.start.y, 'o', color='tab:green')
    ax.set_aspect('equal')
    ax.autoscale_view()
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(f'{scenario.name}: {result.feasible} ({result.reason}), {result.path_length:.2f} m')
    fig.savefig(path, dpi=120)
    return Path(path)


def main(argv: list[str] | None = None) -> int:
    """``python -m vphmpc_ros.bench.oracle SCENARIO.yaml``: the verdict on one scenario file, by hand."""
    import argparse

    p = argparse.ArgumentParser(prog='python -m vphmpc_ros.bench.oracle', description=main.__doc__)
    p.add_argument('scenario', help="a simulator scenario file (e.g. one of a bench run's scenarios/)")
    defaults = OracleParams()
    p.add_argument('--weight', type=float, default=defaults.heuristic_weight, help='heuristic weight (>= 1)')
    p.add_argument('--expansions', type=int, default=defaults.max_expansions, help='expansion budget')
    p.add_argument('--margin', type=float, default=0.0, help='body grown by this [m]')
    p.add_argument('--no-refine', action='store_true', help='no refined second pass')
    p.add_argument('--forward-only', action='store_true', help='no reversing')
    p.add_argument('--plot', default='', metavar='PNG', help='draw the world and the path found')
    args = p.parse_args(argv)
    try:
        scenario = read_scenario_file(args.scenario)
        vehicle = load_vehicle(scenario.vehicle)
        params = dataclasses.replace(
            defaults,
            heuristic_weight=args.weight,
            max_expansions=args.expansions,
            margin=args.margin,
            refine=not args.no_refine,
            allow_reverse=not args.forward_only,
        )
        result = feasibility(scenario, vehicle, params)
    except (OSError, ValueError) as exc:
        print(f'oracle: {exc}', file=sys.stderr)
        return 2
    clearance = path_clearance(scenario, vehicle, result)
    print(
        f'{scenario.name}: {result.feasible} ({result.reason}); path {result.path_length:.3f} m, reversing '
        f'{result.reverse_length:.3f} m, {result.direction_changes} direction changes, clearance {clearance:.4f} m; '
        f'{result.expansions} expansions in {result.passes} pass(es), {result.cpu_seconds:.2f} s CPU'
    )
    if args.plot:
        print(f'oracle: {plot_result(scenario, vehicle, result, args.plot)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
