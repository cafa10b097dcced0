"""Beyond the paper: a local planner on what the UGV has seen, giving VPH+ a sub-goal where VPH+ alone leads nowhere.

VPH+ (§III.A–E) is reactive: it chooses among the directions of one scan within ±90° of the heading (eq. 14 weighs
the goal's angle). Where the way to the goal starts behind the UGV, or round the far side of what it sees, it
leads nowhere: in BARN (`barn_163`) the UGV retraced out of the one narrow passage and circled at full lock in the
open start area until the time limit (the goal behind it, beyond the ±90° window); in the built-in `u_dead_end` it
shuttled inside the U. This guard remembers what the laser has seen and, when VPH+ needs it, plans on it:

- :class:`SeenMap`: a square grid (world frame) around the UGV, each cell unknown, seen free (a beam passed
  through it, or the body stood on it) or occupied (a beam ended in it). Static world: an occupied cell stays
  occupied; the grid re-centres on the UGV when it nears an edge (what falls off is forgotten).
- :func:`plan_path`: Dijkstra from the UGV's cell over the cells farther than ``inflation`` (the body's half width
  + a clearance) from every occupied cell, 8-connected, each step's length weighted by the mean cost of its two
  cells (1 seen, ``unknown_cost`` unseen: unseen cells are passable, the free-space assumption of D* Lite, but
  dearer), in a crop of the grid around the known region. The target is the reached cell c minimising
  g(c) + ``unknown_cost``·|c − goal| (the goal itself when it is reached more cheaply than via any other cell;
  otherwise the frontier of the known region in the goal's direction). Cells within ``comfort`` beyond the
  inflation cost more (a costmap's inflation gradient): the path keeps to the middle of a passage. The places where
  the UGV got stuck (``avoid``, vph_node's stuck marks) are obstacles of radius ``avoid_radius``, as VPH+ sees
  them: a plan that VPH+ could not follow would leave the UGV circling.
- :func:`subgoal_along`: the point ``lookahead`` metres along that path from the point of the path nearest the UGV.
- :class:`SubgoalGuard`: when to plan. It engages when VPH+ leads nowhere: no admissible direction (``blocked``),
  the goal outside VPH+'s window (|bearing| > ``max_direction_angle``), or no progress towards the goal
  (best goal distance not ``progress_distance`` shorter within ``progress_window``); it replans every
  ``replan_period`` (or when the UGV left the path) and gives the sub-goal; it releases once the path's first
  ``lookahead`` metres point at the goal (within ``release_angle``) with the goal inside VPH+'s window, no sooner
  than ``hold_time`` after engaging.

The planner ignores the car's turning radius (a grid path; VPH+, the turning mask and the MPC drive it) and never
uses the true world, only the scans. Pure numpy/scipy. Frames: world (the odometry's), positions (x, y) [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

UNKNOWN, FREE, OCCUPIED = 0, 1, 2  # cell states of SeenMap.state (OCCUPIED > FREE > UNKNOWN: see add_scan)
FREE_EVERY = 2  # [scans] the free cells of every second scan only (the UGV moves ≤ 0.1 m between two at 20 Hz)


@dataclass(frozen=True)
class PlannerParams:
    """Settings of the local planner (all beyond the paper), validated on construction."""

    inflation: float  # [m] cells nearer an occupied cell than this are closed: body half width + clearance
    resolution: float = 0.1  # [m] grid cell
    map_size: float = 24.0  # [m] side of the square grid around the UGV
    free_range: float = 5.0  # [m] beams mark the cells they pass as free up to this range
    margin: float = 1.0  # [m] the planning crop reaches this far beyond the known region
    plan_radius: float = 12.0  # [m] and no farther than this from the UGV (bounds the work of a plan)
    unknown_cost: float = 2.0  # [-] cost per metre of an unseen cell, relative to a seen free one
    comfort: float = 0.3  # [m] cells less than inflation + this from an obstacle cost more, up to 1 + comfort_cost
    comfort_cost: float = 2.0  # [-] (a path through the middle of a passage, with room for the car to turn)
    avoid_radius: float = 0.3  # [m] discs around the places the UGV got stuck are obstacles (vph_node's stuck marks)
    lookahead: float = 1.5  # [m] the sub-goal lies this far along the path
    replan_period: float = 1.0  # [s] replan this often while engaged
    max_deviation: float = 0.5  # [m] replan too when the UGV is farther than this from the path
    progress_window: float = 10.0  # [s] no progress: the goal distance not progress_distance shorter in this long
    progress_distance: float = 0.5  # [m]
    release_angle: float = 0.35  # [rad] release when the path's end is in this of the goal's bearing
    release_width: float = 0.3  # [m] and the whole path within this of the straight line to its end
    hold_time: float = 3.0  # [s] engaged at least this long
    hold_behind: float = 10.0  # [s] a sub-goal outside VPH+'s window is kept (not moved) this long at most
    max_direction_angle: float = math.pi / 2  # [rad] VPH+'s window (VphParams.max_direction_angle)
    goal_tolerance: float = 0.25  # [m] the goal this near P_r is reached: never a sub-goal (VphParams')

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f'local planner: {name!r} must be a finite number >= 0, got {value!r}')
        for name in ('resolution', 'map_size', 'lookahead'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'local planner: {name!r} must be > 0, got {getattr(self, name)!r}')
        if self.unknown_cost < 1.0:
            raise ValueError('local planner: unknown_cost must be >= 1 (a seen free cell costs 1)')
        if self.map_size < 4.0 * self.resolution:
            raise ValueError('local planner: map_size must hold at least 4 cells')


@dataclass(frozen=True)
class Plan:
    """A path on the seen map: ``path`` (K, 2) [m] world, from the UGV's cell to ``target``; ``reaches_goal``
    when the target is the goal's cell; ``cost`` [m] its weighted length.
    """

    path: np.ndarray
    target: tuple[float, float]
    reaches_goal: bool
    cost: float


class SeenMap:
    """What the laser has seen, on a grid of ``resolution`` [m] cells, ``size`` [m] square around the UGV:
    :attr:`state` (N, N) int8 of UNKNOWN / FREE / OCCUPIED, indexed [i, j] with x = x0 + (i + ½)·resolution.
    """

    def __init__(self, resolution: float, size: float, free_range: float) -> None:
        if not (resolution > 0.0 and size > 0.0 and free_range >= 0.0):
            raise ValueError(f'seen map: need resolution, size > 0 and free_range >= 0, got {resolution, size}')
        self.resolution, self.free_range = float(resolution), float(free_range)
        self.cells = max(4, int(math.ceil(size / resolution)))
        self.clear()

    def clear(self) -> None:
        """Forget everything (a new episode)."""
        self.state = np.zeros((self.cells, self.cells), dtype=np.int8)
        self.origin: np.ndarray | None = None  # (2,) [m] world corner of cell (0, 0); None before the first update
        self.known_lo: np.ndarray | None = None  # (2,) int: the smallest (i, j) of a known cell (a bound), or None
        self.known_hi: np.ndarray | None = None  # (2,) int: the largest

    def _grow_known(self, cells: np.ndarray) -> None:
        if not len(cells):
            return
        lo, hi = cells.min(axis=0), cells.max(axis=0)
        self.known_lo = lo if self.known_lo is None else np.minimum(self.known_lo, lo)
        self.known_hi = hi if self.known_hi is None else np.maximum(self.known_hi, hi)

    def cell_of(self, points) -> np.ndarray:
        """Cell indices (M, 2) int of world ``points`` (M, 2) [m] (may lie outside the grid)."""
        if self.origin is None:
            raise ValueError('seen map: no update yet, the grid has no origin')
        return np.floor((np.asarray(points, dtype=float).reshape(-1, 2) - self.origin) / self.resolution).astype(int)

    def centre_of(self, cells) -> np.ndarray:
        """World centres (M, 2) [m] of cells (M, 2)."""
        if self.origin is None:
            raise ValueError('seen map: no update yet, the grid has no origin')
        return self.origin + (np.asarray(cells, dtype=float).reshape(-1, 2) + 0.5) * self.resolution

    def _inside(self, cells: np.ndarray) -> np.ndarray:
        return np.asarray(((cells >= 0) & (cells < self.cells)).all(axis=1), dtype=bool)

    def follow(self, position) -> None:
        """Place the grid around ``position`` (x, y) [m] at the first call, and re-centre it (whole cells, what falls
        off forgotten) when the position comes within a quarter of the grid of an edge.
        """
        position = np.asarray(position, dtype=float)
        half = 0.5 * self.cells * self.resolution
        if self.origin is None:
            self.origin = np.floor((position - half) / self.resolution) * self.resolution
            return
        offset = (position - self.origin) / self.resolution  # [cells]
        if ((offset > 0.25 * self.cells) & (offset < 0.75 * self.cells)).all():
            return
        shift = np.floor(offset - 0.5 * self.cells).astype(int)  # [cells] new origin - old origin
        moved = np.zeros_like(self.state)
        n = self.cells
        src = [slice(max(0, s), min(n, n + s)) for s in shift]
        dst = [slice(max(0, -s), min(n, n - s)) for s in shift]
        if all(a.stop > a.start for a in src):
            moved[dst[0], dst[1]] = self.state[src[0], src[1]]
        self.state = moved
        self.origin = self.origin + shift * self.resolution
        if self.known_lo is not None and self.known_hi is not None:
            self.known_lo = np.clip(self.known_lo - shift, 0, n - 1)
            self.known_hi = np.clip(self.known_hi - shift, 0, n - 1)

    def mark_free(self, points) -> None:
        """Cells of world ``points`` (M, 2) [m] are free unless occupied (the body stands there, a beam passed)."""
        cells = self.cell_of(points)
        cells = cells[self._inside(cells)]
        self._grow_known(cells)
        state = self.state[cells[:, 0], cells[:, 1]]
        self.state[cells[:, 0], cells[:, 1]] = np.where(state == OCCUPIED, OCCUPIED, FREE)

    def mark_occupied(self, points) -> None:
        """Cells of world ``points`` (M, 2) [m] are occupied (for the episode: a static world)."""
        cells = self.cell_of(points)
        cells = cells[self._inside(cells)]
        self._grow_known(cells)
        self.state[cells[:, 0], cells[:, 1]] = OCCUPIED

    def add_scan(self, ranges, angles, laser_pose, range_max: float = math.inf, free: bool = True) -> None:
        """A scan (``ranges``, ``angles`` (n,) [m, rad], laser frame, REP 117) from ``laser_pose`` (x, y, θ) [m, m,
        rad]: the cells each beam passes are free up to ``free_range`` (a beam without return, +inf, passes them
        all), its end's cell occupied when the range is below ``range_max`` and ``free_range``; NaN beams are
        skipped. ``free`` False: only the occupied cells (the cheap half). Call :meth:`follow` first.
        """
        ranges = np.asarray(ranges, dtype=float).reshape(-1)
        angles = np.asarray(angles, dtype=float).reshape(-1)
        if ranges.shape != angles.shape:
            raise ValueError(f'seen map: ranges {ranges.shape} and angles {angles.shape} differ')
        x, y, theta = (float(v) for v in laser_pose)
        usable = ~np.isnan(ranges) & np.isfinite(angles)
        r, a = ranges[usable], theta + angles[usable]
        c, s = np.cos(a), np.sin(a)
        hit = np.isfinite(r) & (r < min(range_max, self.free_range))  # farther points: not needed for a local plan
        self.mark_occupied(np.column_stack((x + r[hit] * c[hit], y + r[hit] * s[hit])))
        if not free or self.origin is None:
            return
        # free up to half a cell before the end (the end's cell is the obstacle's), in cell units throughout
        reach = np.minimum(np.where(np.isfinite(r), r - 0.5 * self.resolution, np.inf), self.free_range)
        steps = np.arange(0.5, self.free_range / self.resolution, 1.0)  # [cells] along every beam
        along = steps[None, :] * self.resolution <= reach[:, None]  # (beams, steps)
        fx = (x - self.origin[0]) / self.resolution + steps[None, :] * c[:, None]  # [cells] (beams, steps)
        fy = (y - self.origin[1]) / self.resolution + steps[None, :] * s[:, None]
        i, j = np.floor(fx[along]).astype(np.intp), np.floor(fy[along]).astype(np.intp)
        inside = (i >= 0) & (i < self.cells) & (j >= 0) & (j < self.cells)
        cells = np.column_stack((i[inside], j[inside]))
        if len(cells):
            self._grow_known(cells)
            flat = cells[:, 0] * self.cells + cells[:, 1]
            state = self.state.reshape(-1)  # a view
            state[flat] = np.maximum(state[flat], FREE)  # OCCUPIED (2) stays, UNKNOWN (0) and FREE become FREE


def _crop(seen: SeenMap, start_cell: np.ndarray, goal_cell: np.ndarray, params: PlannerParams):
    """Index ranges (i0, i1, j0, j1) of the planning crop: the known cells, the start and the goal (when within
    ``plan_radius`` of the start), grown by ``margin``, no farther than ``plan_radius`` from the start, within the
    grid.
    """
    n = seen.cells
    radius = int(math.ceil(params.plan_radius / seen.resolution))  # [cells]
    lo, hi = start_cell.copy(), start_cell.copy()
    if np.abs(goal_cell - start_cell).max() <= radius:
        lo, hi = np.minimum(lo, goal_cell), np.maximum(hi, goal_cell)
    if seen.known_lo is not None and seen.known_hi is not None:
        lo, hi = np.minimum(lo, seen.known_lo), np.maximum(hi, seen.known_hi)
    grow = int(math.ceil(params.margin / seen.resolution))
    lo = np.maximum(np.maximum(lo - grow, start_cell - radius), 0)
    hi = np.minimum(np.minimum(hi + grow, start_cell + radius), n - 1)
    return int(lo[0]), int(hi[0]) + 1, int(lo[1]), int(hi[1]) + 1


def passable_cells(occupied: np.ndarray, resolution: float, inflation: float, start) -> np.ndarray:
    """:func:`clearance_and_passable`'s passable cells alone."""
    return clearance_and_passable(occupied, resolution, inflation, start)[1]


def clearance_and_passable(occupied: np.ndarray, resolution: float, inflation: float, start):
    """Cells (H, W) bool whose centre lies at least ``inflation`` [m] from every occupied cell's centre
    (``occupied`` (H, W) bool, cells of ``resolution`` [m]); near ``start`` (i, j) (within 2·inflation) the bound
    is the start's own distance when that is smaller, so that a UGV already closer than ``inflation`` to an
    obstacle can still leave along cells no closer than it is. Returns (the distance [m] of each cell's centre from
    the nearest occupied cell's, +inf without any; passable) (H, W) each.
    """
    if not occupied.any():
        return np.full(occupied.shape, np.inf), np.ones(occupied.shape, dtype=bool)
    distance = ndimage.distance_transform_edt(~occupied) * resolution  # [m]
    passable = distance >= inflation
    i, j = int(start[0]), int(start[1])
    own = distance[i, j]
    if own < inflation:
        reach = int(math.ceil(2.0 * inflation / resolution))
        window = (slice(max(0, i - reach), i + reach + 1), slice(max(0, j - reach), j + reach + 1))
        passable[window] |= (distance[window] >= own) & ~occupied[window]
        passable[i, j] = True
    return distance, passable


def _grid_graph(passable: np.ndarray, cost: np.ndarray, resolution: float):
    """The 8-connected graph of the passable cells (H, W) bool, both directions of each step, its weight the step's
    length [m] times the mean ``cost`` (H, W) of its two cells: (CSR matrix over the passable cells, the node of
    each cell (H, W) int, −1 for an impassable one). Built row by row in node order, so no sorting is needed.
    """
    h, w = passable.shape
    node = np.full((h + 2, w + 2), -1, dtype=np.int64)  # a border of −1 around the crop
    count = int(np.count_nonzero(passable))
    node[1:-1, 1:-1][passable] = np.arange(count)
    padded_cost = np.zeros((h + 2, w + 2))
    padded_cost[1:-1, 1:-1] = cost
    own_cost = cost[passable]
    neighbours, weights = [], []
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == 0 and dj == 0:
                continue
            window = (slice(1 + di, h + 1 + di), slice(1 + dj, w + 1 + dj))
            neighbours.append(node[window][passable])
            weights.append(resolution * math.hypot(di, dj) * 0.5 * (own_cost + padded_cost[window][passable]))
    neighbours_a, weights_a = np.column_stack(neighbours), np.column_stack(weights)  # (count, 8)
    valid = neighbours_a >= 0
    indptr = np.concatenate(([0], np.cumsum(np.count_nonzero(valid, axis=1))))
    graph = csr_matrix((weights_a[valid], neighbours_a[valid], indptr), shape=(count, count))
    return graph, node[1:-1, 1:-1]


def plan_path(seen: SeenMap, start, goal, params: PlannerParams, avoid=()) -> Plan | None:
    """A path on ``seen`` from ``start`` (x, y) [m] towards ``goal`` (x, y) [m] (see the module docstring:
    Dijkstra over the passable cells of a crop, the target the reached cell minimising g + unknown_cost·|c − goal|),
    the discs of ``avoid_radius`` around the points ``avoid`` (P, 2) [m] obstacles too. None when the start
    is off the grid or no cell but the start is reached.
    """
    if seen.origin is None:
        return None
    start_cell = seen.cell_of(start)[0]
    goal_cell = seen.cell_of(goal)[0]
    if not ((start_cell >= 0) & (start_cell < seen.cells)).all():
        return None
    i0, i1, j0, j1 = _crop(seen, start_cell, goal_cell, params)
    state = seen.state[i0:i1, j0:j1]
    local_start = start_cell - (i0, j0)
    centres_i = seen.origin[0] + (np.arange(i0, i1) + 0.5) * seen.resolution  # [m] x of the crop's rows
    centres_j = seen.origin[1] + (np.arange(j0, j1) + 0.5) * seen.resolution  # [m] y of its columns
    occupied = state == OCCUPIED
    avoid = np.asarray(avoid, dtype=float).reshape(-1, 2)
    for ax, ay in avoid if params.avoid_radius > 0.0 else ():
        occupied |= (centres_i[:, None] - ax) ** 2 + (centres_j[None, :] - ay) ** 2 <= params.avoid_radius**2
    clearance, passable = clearance_and_passable(occupied, seen.resolution, params.inflation, local_start)
    cost = np.where(state == FREE, 1.0, params.unknown_cost)
    if params.comfort > 0.0:
        # costmap inflation beyond the hard bound: 1 + comfort_cost at the bound, falling linearly to 1 at comfort
        tight = np.clip(1.0 - (clearance - params.inflation) / params.comfort, 0.0, 1.0)
        cost = cost * (1.0 + params.comfort_cost * tight)
    h, w = state.shape
    graph, node = _grid_graph(passable, cost, seen.resolution)
    start_node = int(node[local_start[0], local_start[1]])
    reached = np.full(h * w, np.inf)
    predecessors = np.full(h * w, -9999, dtype=np.int64)
    node_distance, node_predecessors = dijkstra(graph, indices=start_node, return_predecessors=True)
    cell_of_node = np.flatnonzero(node.reshape(-1) >= 0)  # flat cell index of each node
    reached[cell_of_node] = node_distance
    known = node_predecessors >= 0
    predecessors[cell_of_node[known]] = cell_of_node[node_predecessors[known]]
    distance = reached
    start_index = int(local_start[0] * w + local_start[1])
    target = _target(distance, goal_cell - (i0, j0), (h, w), centres_i, centres_j, goal, params.unknown_cost)
    if target is None or target == start_index:
        return None
    chain = [target]
    while chain[-1] != start_index:
        chain.append(int(predecessors[chain[-1]]))
    chain.reverse()
    cells = np.column_stack(np.divmod(np.array(chain), w))
    path = np.column_stack((centres_i[cells[:, 0]], centres_j[cells[:, 1]]))
    goal_local = goal_cell - (i0, j0)
    reaches_goal = bool(cells[-1, 0] == goal_local[0] and cells[-1, 1] == goal_local[1])
    return Plan(path, (float(path[-1, 0]), float(path[-1, 1])), reaches_goal, float(distance[target]))


def _target(distance: np.ndarray, goal_local, shape, centres_i, centres_j, goal, unknown_cost: float) -> int | None:
    """The cell (flat index) a plan ends in, of those Dijkstra reached (finite ``distance`` (H·W,) [m]): the goal's
    cell ``goal_local`` (i, j) when reached; else the reached cell on the crop's edge (the frontier beyond which
    nothing is known) minimising g + unknown_cost·|c − goal| (the rest of the way counted as unseen and straight);
    else, no edge reached, any reached cell by that score. None when none is reached.
    """
    h, w = shape
    gi, gj = int(goal_local[0]), int(goal_local[1])
    if 0 <= gi < h and 0 <= gj < w and math.isfinite(distance[gi * w + gj]):
        return gi * w + gj
    gx, gy = float(goal[0]), float(goal[1])
    score = distance.reshape(h, w) + unknown_cost * np.hypot(centres_i[:, None] - gx, centres_j[None, :] - gy)
    edge = np.zeros((h, w), dtype=bool)
    edge[[0, -1], :] = True
    edge[:, [0, -1]] = True
    for candidates in (edge, np.ones((h, w), dtype=bool)):
        masked = np.where(candidates, score, np.inf).reshape(-1)
        best = int(np.argmin(masked))
        if math.isfinite(masked[best]):
            return best
    return None


def subgoal_along(path: np.ndarray, position, lookahead: float) -> tuple[np.ndarray, float]:
    """The point ``lookahead`` [m] along ``path`` (K, 2) [m] from the path point nearest ``position`` (x, y) [m]
    (the path's end when it is shorter), and the distance [m] from ``position`` to that nearest point.
    """
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    if not len(path):
        raise ValueError('subgoal_along: the path is empty')
    offsets = path - np.asarray(position, dtype=float)
    nearest = int(np.argmin(np.einsum('ij,ij->i', offsets, offsets)))
    deviation = float(np.hypot(*offsets[nearest]))
    rest = path[nearest:]
    steps = np.hypot(*np.diff(rest, axis=0).T) if len(rest) > 1 else np.empty(0)
    travelled = np.concatenate(([0.0], np.cumsum(steps)))
    beyond = np.flatnonzero(travelled >= lookahead)
    return (rest[beyond[0]] if len(beyond) else rest[-1]).copy(), deviation


class ProgressWatch:
    """No progress towards the goal: the best goal distance [m] has not become ``distance`` shorter within
    ``window`` [s] of stamps. ``window`` 0: never.
    """

    def __init__(self, window: float, distance: float) -> None:
        self.window, self.distance = window, distance
        self.reset()

    def reset(self) -> None:
        """Start the window anew (engaged, released, or the UGV not meant to move)."""
        self._best: float | None = None  # [m]
        self._since: float | None = None  # [s] stamp of the last improvement

    def stalled(self, stamp: float, goal_distance: float) -> bool:
        """Observe ``goal_distance`` [m] at ``stamp`` [s]; True once no improvement came within the window."""
        if self._best is None or self._since is None or stamp < self._since:
            self._best, self._since = goal_distance, stamp
            return False
        if goal_distance <= self._best - self.distance:
            self._best, self._since = goal_distance, stamp
            return False
        return self.window > 0.0 and stamp - self._since >= self.window


class SubgoalGuard:
    """Beyond the paper, for ``vphmpc``'s VPH+: the seen map, when to plan on it, and the sub-goal to give VPH+
    instead of the goal (see the module docstring). The body's centre line from x = ``body_rear`` to ``body_front``
    [m, base_link] is marked free wherever the UGV stands (the 180° laser does not see beside and behind it).
    """

    def __init__(self, params: PlannerParams, body_rear: float = 0.0, body_front: float = 0.0) -> None:
        self.params = params
        self.map = SeenMap(params.resolution, params.map_size, params.free_range)
        count = max(2, math.ceil((body_front - body_rear) / params.resolution) + 1)
        self.body_points = np.column_stack((np.linspace(body_rear, body_front, count), np.zeros(count)))
        self.progress = ProgressWatch(params.progress_window, params.progress_distance)
        self.plans = 0  # plans made this episode
        self.reset()

    def reset(self) -> None:
        """Forget the map and the engagement (a new episode)."""
        self.map.clear()
        self.progress.reset()
        self._scans = 0  # observed this episode
        self.engaged_since: float | None = None  # [s] stamp of engaging; None: VPH+ has the goal
        self.plan: Plan | None = None
        self._plan_stamp = -math.inf  # [s]
        self._blocked = False  # VPH+ had no direction for the goal at the last scan
        self._held: tuple[float, float, float] | None = None  # (x [m], y [m], since [s]): a sub-goal kept behind
        self.trigger = ''  # why it engaged last

    def observe(self, ranges, angles, laser_pose, base_pose, range_max: float = math.inf) -> None:
        """Add a scan taken with the laser at ``laser_pose`` and base_link at ``base_pose`` (x, y, θ) [m, m, rad,
        world] to the map, the body's cells free.
        """
        x, y, theta = (float(v) for v in base_pose)
        self.map.follow((x, y))
        c, s = math.cos(theta), math.sin(theta)
        bx, by = self.body_points[:, 0], self.body_points[:, 1]
        self.map.mark_free(np.column_stack((x + c * bx - s * by, y + s * bx + c * by)))
        self.map.add_scan(ranges, angles, laser_pose, range_max, free=self._scans % FREE_EVERY == 0)
        self._scans += 1

    def report_blocked(self, blocked: bool) -> None:
        """What VPH+ said for the goal on this scan: no admissible direction (``blocked``) or one."""
        self._blocked = blocked

    def _trigger(self, stamp: float, goal_bearing: float, goal_distance: float, driving: bool) -> str:
        if self._blocked:
            return 'blocked'
        if abs(goal_bearing) > self.params.max_direction_angle:
            return 'goal_outside_window'
        if driving and self.progress.stalled(stamp, goal_distance):
            return 'no_progress'
        if not driving:
            self.progress.reset()
        return ''

    def subgoal(self, stamp: float, origin, heading: float, goal, driving: bool = True, avoid=()):
        """The point (x, y) [m, world] VPH+ is to steer to at ``stamp`` [s] from P_r at ``origin`` (x, y) [m] with
        the UGV's ``heading`` [rad] towards ``goal`` (x, y) [m]: a sub-goal on the plan while engaged, else None
        (steer to the goal). ``driving``: the UGV is meant to move (time without progress counts). ``avoid``
        (P, 2) [m]: places where the UGV got stuck.
        """
        p = self.params
        ox, oy = float(origin[0]), float(origin[1])
        gx, gy = float(goal[0]), float(goal[1])
        goal_bearing = _wrap(math.atan2(gy - oy, gx - ox) - heading)
        goal_distance = math.hypot(gx - ox, gy - oy)
        if goal_distance <= p.goal_tolerance:  # at the goal: VPH+ says goal_reached, whatever led there
            self.release()
            return None
        if self.engaged_since is None:
            self.trigger = self._trigger(stamp, goal_bearing, goal_distance, driving)
            if not self.trigger:
                return None
            self.engaged_since, self.plan = stamp, None
        offset, due = None, stamp - self._plan_stamp >= p.replan_period or stamp < self._plan_stamp
        if self.plan is not None:
            point, deviation = subgoal_along(self.plan.path, (ox, oy), p.lookahead)
            offset = point
            # off the path: replan, but at most four times a replan period (each plan costs tens of ms)
            due = due or (deviation > p.max_deviation and stamp - self._plan_stamp >= 0.25 * p.replan_period)
        if offset is None or due:
            self.plan = plan_path(self.map, (ox, oy), (gx, gy), p, avoid)
            self._plan_stamp = stamp
            self.plans += 1
            offset = None if self.plan is None else subgoal_along(self.plan.path, (ox, oy), p.lookahead)[0]
        if offset is None:
            return None  # no path on the map: VPH+ keeps the goal; the next period replans
        offset = self._hold_behind(stamp, (ox, oy), heading, offset)
        if (
            self.plan is not None
            and stamp - self.engaged_since >= p.hold_time
            and abs(goal_bearing) <= p.max_direction_angle
            and self._straight_to_goal((ox, oy), goal_bearing, heading)
        ):
            self.release()
            return None
        return float(offset[0]), float(offset[1])

    def _hold_behind(self, stamp: float, origin, heading: float, offset) -> np.ndarray:
        """The sub-goal to give: while the one given last lies outside VPH+'s window (behind the UGV, which turns at
        full lock towards it), that one, for at most ``hold_behind``; else ``offset``. A sub-goal recomputed from
        the nearest path point moves with the turning UGV and can stay behind it for ever (measured: BARN, the UGV
        circling at full lock in the start area); a fixed point comes into the window within one turn.
        """
        held = self._held
        if held is not None:
            bearing = _wrap(math.atan2(held[1] - origin[1], held[0] - origin[0]) - heading)
            if abs(bearing) > self.params.max_direction_angle and stamp - held[2] < self.params.hold_behind:
                return np.array(held[:2])
        bearing = _wrap(math.atan2(offset[1] - origin[1], offset[0] - origin[0]) - heading)
        behind = abs(bearing) > self.params.max_direction_angle
        self._held = (float(offset[0]), float(offset[1]), stamp) if behind else None
        return offset

    def _straight_to_goal(self, origin, goal_bearing: float, heading: float) -> bool:
        """The plan is the straight way to the goal: its end lies within ``release_angle`` of the goal's bearing
        (the goal itself, or the frontier towards it) and every point of the path within ``release_width`` of
        the segment from ``origin`` to its end; VPH+ alone then does what the plan would.
        """
        p, plan = self.params, self.plan
        if plan is None:
            return False
        start = np.asarray(origin, dtype=float)
        end = np.asarray(plan.target, dtype=float)
        along = end - start
        length = float(np.hypot(*along))
        if length < 1e-9:
            return True
        end_bearing = _wrap(math.atan2(along[1], along[0]) - heading)
        if abs(_wrap(end_bearing - goal_bearing)) > p.release_angle:
            return False
        offsets = plan.path - start
        across = np.abs(offsets[:, 0] * along[1] - offsets[:, 1] * along[0]) / length  # [m] from the line
        return bool(across.max() <= p.release_width)

    def release(self) -> None:
        """Give VPH+ the goal again; the progress window starts anew."""
        self.engaged_since, self.plan, self._plan_stamp, self._held = None, None, -math.inf, None
        self.progress.reset()


def _wrap(angle: float) -> float:
    """``angle`` [rad] wrapped to [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
