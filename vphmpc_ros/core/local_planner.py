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
  + a clearance) from every occupied cell (the map keeps each cell's clearance as cells become occupied), on 2 × 2
  blocks of them (:func:`coarsen`: the cells' connectivity on a quarter of the nodes), 8-connected, each step's
  length weighted by the mean cost of its two cells (1 seen, ``unknown_cost`` unseen: unseen cells are passable,
  the free-space assumption of D* Lite, but dearer), in a crop of the grid around the known region no farther than
  ``plan_radius`` from the UGV (the Dijkstra's time grows with its nodes: at most (2·plan_radius / 0.2 m)²
  blocks). The target is the reached cell c minimising g(c) + ``unknown_cost``·|c − goal| (the goal itself when it
  is reached more cheaply than via any other cell; otherwise the frontier of the known region in the goal's
  direction). Cells within ``comfort`` beyond the inflation cost more (a costmap's inflation gradient): the path
  keeps to the middle of a passage. The places where the UGV got stuck (``avoid``, vph_node's stuck marks) are
  obstacles of radius ``avoid_radius``, as VPH+ sees them: a plan that VPH+ could not follow would leave the UGV
  circling.
- :func:`subgoal_along`: the point ``lookahead`` metres along that path from the point of the path nearest the UGV;
  with ``in_sight`` (:func:`subgoal_in_sight`) no farther than the last path point in sight of P_r before the first
  one hidden (the straight line to it kept ``inflation`` from every occupied cell), so that the sub-goal is never
  round a corner from the UGV: VPH+ steers straight at it, and a sub-goal round the corner of a wall drew the UGV
  past the corner the other way (measured: ``u_dead_end_0_008``, out of the U at its mouth, the sub-goal 65° to
  the right behind the U's arm; VPH+ found that direction blocked by the arm's end and led back into the U).
- :class:`SubgoalGuard`: when to plan. It engages when VPH+ leads nowhere: the goal outside VPH+'s window
  (|bearing| > ``max_direction_angle``), or no progress towards the goal (best goal distance not
  ``progress_distance`` shorter within ``progress_window``), or the UGV reversing (``engage_reversing``: mpc_node's
  recovery backs out of a place VPH+ led it into; measured: built-in ``u_dead_end_0_001``, 10 s and two recoveries
  inside the U before the no-progress rule engaged), or, with ``engage_blocked``, no admissible direction
  (``blocked``; off by default: at a dead end's base the recovery and the stuck marks turn the UGV round, and a
  sub-goal behind it drew it into the side on the path's way, u_dead_end_0_005), or, with ``engage_hidden``, the
  goal no farther than ``hidden_range`` (VPH+'s window radius) and the straight line to it within ``inflation`` of
  an occupied cell (:func:`in_sight`: a door round a corner, which VPH+ alone drives past, MRPB ``office01add_1``;
  farther goals are left out: in BARN the planner then engaged at the start and led into pockets VPH+ drives
  round); it replans every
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

from vphmpc_ros.core.kinematic_path import PathFollower, PathReference

UNKNOWN, FREE, OCCUPIED = 0, 1, 2  # cell states of SeenMap.state (OCCUPIED > FREE > UNKNOWN: see add_scan)
FREE_EVERY = 2  # [scans] the free cells of every second scan only (the UGV moves ≤ 0.1 m between two at 20 Hz)


@dataclass(frozen=True)
class PlannerParams:
    """Settings of the local planner (all beyond the paper), validated on construction."""

    inflation: float  # [m] cells nearer an occupied cell than this are closed: body half width + clearance
    resolution: float = 0.1  # [m] grid cell
    coarsening: int = 2  # [cells] 1 or 2: the planning graph's cell is this many map cells a side (see coarsen)
    map_size: float = 24.0  # [m] side of the square grid around the UGV
    free_range: float = 5.0  # [m] beams mark the cells they pass as free up to this range
    margin: float = 1.0  # [m] the planning crop reaches this far beyond the known region
    plan_radius: float = 6.0  # [m] and no farther than this from the UGV (bounds the work of a plan: see plan_path)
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
    engage_blocked: bool = False  # engage when VPH+ is blocked too (else recovery and stuck marks act there first)
    engage_reversing: bool = True  # engage when the UGV reverses (a recovery: VPH+ led it where it could not go on)
    hold_behind: float = 10.0  # [s] a sub-goal outside VPH+'s window is kept (not moved) this long at most
    max_direction_angle: float = math.pi / 2  # [rad] VPH+'s window (VphParams.max_direction_angle)
    goal_tolerance: float = 0.25  # [m] the goal this near P_r is reached: never a sub-goal (VphParams')
    in_sight: bool = True  # the sub-goal no farther along the path than its last point in sight of P_r
    engage_hidden: bool = False  # engage when the straight line to the goal passes within inflation of a seen cell
    hidden_range: float = 5.0  # [m] (engage_hidden) and the goal no farther than this (VPH+'s window radius L)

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
        if self.coarsening not in (1, 2):
            raise ValueError(f'local planner: coarsening must be 1 or 2 (cells), got {self.coarsening!r}')


@dataclass(frozen=True)
class Plan:
    """A path on the seen map: ``path`` (K, 2) [m] world, from the UGV's cell to ``target``; ``reaches_goal``
    when the target is the goal's cell; ``cost`` [m] its weighted length; ``nodes`` the graph's node count (the
    work of the plan).
    """

    path: np.ndarray
    target: tuple[float, float]
    reaches_goal: bool
    cost: float
    nodes: int = 0


class SeenMap:
    """What the laser has seen, on a grid of ``resolution`` [m] cells, ``size`` [m] square around the UGV:
    :attr:`state` (N, N) int8 of UNKNOWN / FREE / OCCUPIED, indexed [i, j] with x = x0 + (i + ½)·resolution.

    With ``clearance_range`` [m] > 0 it also keeps :attr:`clearance` (N, N) float32 [m]: each cell centre's distance
    to the nearest occupied cell's centre, capped at ``clearance_range`` (the Euclidean distance transform of the
    occupied cells, up to the cap), updated as cells become occupied (a disc of offsets stamped around each new
    one), so that a plan need not compute it anew: occupied cells only ever appear (a static world).
    """

    def __init__(self, resolution: float, size: float, free_range: float, clearance_range: float = 0.0) -> None:
        if not (resolution > 0.0 and size > 0.0 and free_range >= 0.0 and clearance_range >= 0.0):
            raise ValueError(
                'seen map: need resolution, size > 0 and free_range, clearance_range >= 0, got '
                f'{resolution, size, free_range, clearance_range}'
            )
        self.resolution, self.free_range = float(resolution), float(free_range)
        self.clearance_range = float(clearance_range)  # [m]
        self.cells = max(4, int(math.ceil(size / resolution)))
        reach = int(math.ceil(self.clearance_range / self.resolution))  # [cells]
        di, dj = np.mgrid[-reach : reach + 1, -reach : reach + 1]
        distance = np.hypot(di, dj).reshape(-1) * self.resolution  # [m] of each offset
        inside = distance < self.clearance_range
        self._disc_offsets = np.column_stack((di.reshape(-1), dj.reshape(-1)))[inside]  # (K, 2) [cells]
        self._disc_distance = distance[inside].astype(np.float32)  # (K,) [m]
        self._free_steps = np.arange(0.5, self.free_range / self.resolution, 1.0)  # [cells] samples along a beam
        self._free_step_lengths = self._free_steps * self.resolution  # [m] their distances from the laser
        self.clear()

    def clear(self) -> None:
        """Forget everything (a new episode)."""
        self.state = np.zeros((self.cells, self.cells), dtype=np.int8)
        self.clearance = np.full((self.cells, self.cells), self.clearance_range, dtype=np.float32)  # [m]
        self.origin: np.ndarray | None = None  # (2,) [m] world corner of cell (0, 0); None before the first update
        self.known_lo: np.ndarray | None = None  # (2,) int: the smallest (i, j) of a known cell (a bound), or None
        self.known_hi: np.ndarray | None = None  # (2,) int: the largest

    def _grow_known(self, cells: np.ndarray) -> None:
        if not len(cells):
            return
        i, j = cells[:, 0], cells[:, 1]  # column by column: cheaper than reducing (M, 2) along axis 0
        lo, hi = np.array((i.min(), j.min())), np.array((i.max(), j.max()))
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
        i, j = cells[:, 0], cells[:, 1]
        return (i >= 0) & (i < self.cells) & (j >= 0) & (j < self.cells)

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
        moved_clearance = np.full_like(self.clearance, self.clearance_range)
        n = self.cells
        src = [slice(max(0, s), min(n, n + s)) for s in shift]
        dst = [slice(max(0, -s), min(n, n - s)) for s in shift]
        if all(a.stop > a.start for a in src):
            moved[dst[0], dst[1]] = self.state[src[0], src[1]]
            moved_clearance[dst[0], dst[1]] = self.clearance[src[0], src[1]]
        self.state, self.clearance = moved, moved_clearance
        self.origin = self.origin + shift * self.resolution
        if self.known_lo is not None and self.known_hi is not None:
            self.known_lo = np.clip(self.known_lo - shift, 0, n - 1)
            self.known_hi = np.clip(self.known_hi - shift, 0, n - 1)

    def clearance_at(self, points) -> np.ndarray:
        """Each point's (N, 2) [m] distance [m] from the nearest occupied cell (:attr:`clearance`, less half a cell:
        its distances are between cell centres), 0 off the map or before the first scan. Unseen cells count as free.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.zeros(len(points))
        if self.origin is None:
            return out
        cells = self.cell_of(points)
        inside = ((cells >= 0) & (cells < self.cells)).all(axis=1)
        out[inside] = self.clearance[cells[inside, 0], cells[inside, 1]] - 0.5 * self.resolution
        return out

    def mark_free(self, points) -> None:
        """Cells of world ``points`` (M, 2) [m] are free unless occupied (the body stands there, a beam passed)."""
        cells = self.cell_of(points)
        cells = np.compress(self._inside(cells), cells, axis=0)
        self._grow_known(cells)
        state = self.state[cells[:, 0], cells[:, 1]]
        self.state[cells[:, 0], cells[:, 1]] = np.where(state == OCCUPIED, OCCUPIED, FREE)

    def mark_occupied(self, points) -> None:
        """Cells of world ``points`` (M, 2) [m] are occupied (for the episode: a static world)."""
        cells = self.cell_of(points)
        cells = np.compress(self._inside(cells), cells, axis=0)
        self._grow_known(cells)
        new = np.compress(self.state[cells[:, 0], cells[:, 1]] != OCCUPIED, cells, axis=0)
        self.state[cells[:, 0], cells[:, 1]] = OCCUPIED
        self._stamp_clearance(new)

    def _stamp_clearance(self, cells: np.ndarray) -> None:
        """:attr:`clearance` lowered to each cell's distance [m] from the new occupied ``cells`` (M, 2), within
        ``clearance_range`` (a cell seen twice in one scan is stamped twice: the same minimum).
        """
        if not len(cells) or not len(self._disc_offsets):
            return
        n = self.cells
        targets = (cells[:, None, :] + self._disc_offsets[None, :, :]).reshape(-1, 2)  # (M·K, 2)
        distance = np.broadcast_to(self._disc_distance, (len(cells), len(self._disc_distance))).reshape(-1)
        inside = ((targets >= 0) & (targets < n)).all(axis=1)
        flat = targets[inside, 0] * n + targets[inside, 1]
        np.minimum.at(self.clearance.reshape(-1), flat, distance[inside])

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
        steps = self._free_steps  # [cells] along every beam
        along = self._free_step_lengths[None, :] <= reach[:, None]  # (beams, steps)
        fx = steps[None, :] * c[:, None]  # [cells] (beams, steps)
        fx += (x - self.origin[0]) / self.resolution
        fy = steps[None, :] * s[:, None]
        fy += (y - self.origin[1]) / self.resolution
        # a sample is in the grid when its floor is: 0 <= f < cells, compared before rounding
        n = self.cells
        along &= fx >= 0.0
        along &= fx < n
        along &= fy >= 0.0
        along &= fy < n
        i, j = fx[along].astype(np.intp), fy[along].astype(np.intp)  # >= 0: truncation is the floor
        if len(i):
            lo, hi = np.array((i.min(), j.min())), np.array((i.max(), j.max()))
            self.known_lo = lo if self.known_lo is None else np.minimum(self.known_lo, lo)
            self.known_hi = hi if self.known_hi is None else np.maximum(self.known_hi, hi)
            flat = i * n + j
            state = self.state.reshape(-1)  # a view
            state[flat] = np.maximum(state[flat], FREE)  # OCCUPIED (2) stays, UNKNOWN (0) and FREE become FREE


def _crop(seen: SeenMap, start_cell: np.ndarray, goal_cell: np.ndarray, params: PlannerParams):
    """Index ranges (i0, i1, j0, j1) of the planning crop: the known cells, the start and the goal (when within
    ``plan_radius`` of the start), grown by ``margin``, no farther than ``plan_radius`` from the start, within the
    grid; i0 and j0 multiples of ``coarsening`` (the planning cells are whole blocks of the grid's; i1 − i0 and
    j1 − j0 need not be multiples, the last block is then cut by the grid's edge).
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
    lo = lo - lo % params.coarsening
    return int(lo[0]), int(hi[0]) + 1, int(lo[1]), int(hi[1]) + 1


def passable_cells(occupied: np.ndarray, resolution: float, inflation: float, start) -> np.ndarray:
    """:func:`clearance_and_passable`'s passable cells alone."""
    return clearance_and_passable(occupied, resolution, inflation, start)[1]


def clearance_and_passable(occupied: np.ndarray, resolution: float, inflation: float, start):
    """Cells (H, W) bool whose centre lies at least ``inflation`` [m] from every occupied cell's centre
    (``occupied`` (H, W) bool, cells of ``resolution`` [m]), with :func:`passable_near_start`'s exception at
    ``start`` (i, j). Returns (the distance [m] of each cell's centre from the nearest occupied cell's, +inf
    without any; passable) (H, W) each.
    """
    if not occupied.any():
        return np.full(occupied.shape, np.inf), np.ones(occupied.shape, dtype=bool)
    distance = ndimage.distance_transform_edt(~occupied) * resolution  # [m]
    return distance, passable_near_start(distance, occupied, resolution, inflation, start)


def passable_near_start(clearance: np.ndarray, occupied: np.ndarray, resolution: float, inflation: float, start):
    """Cells (H, W) bool whose ``clearance`` (H, W) [m] is at least ``inflation`` [m]; near ``start`` (i, j) (within
    2·inflation) the bound is the start's own clearance when that is smaller, so that a UGV already closer than
    ``inflation`` to an obstacle can still leave along cells no closer than it is (never through an ``occupied``
    (H, W) bool cell).
    """
    passable = clearance >= inflation
    i, j = int(start[0]), int(start[1])
    own = clearance[i, j]
    if own < inflation:
        reach = int(math.ceil(2.0 * inflation / resolution))
        window = (slice(max(0, i - reach), i + reach + 1), slice(max(0, j - reach), j + reach + 1))
        passable[window] |= (clearance[window] >= own) & ~occupied[window]
        passable[i, j] = True
    return passable


def _crop_clearance(seen: SeenMap, crop, params: PlannerParams, avoid: np.ndarray, centres_i, centres_j):
    """(clearance (H, W) [m], occupied (H, W) bool) of the ``crop`` (i0, i1, j0, j1) of ``seen``, the discs of
    ``avoid_radius`` [m] around the points ``avoid`` (P, 2) [m] obstacles too. The map's own clearance when it
    reaches inflation + comfort (a cell's distance to a disc: to its centre less the radius), else the crop's
    Euclidean distance transform (the cell centres within the radius occupied).
    """
    i0, i1, j0, j1 = crop
    state = seen.state[i0:i1, j0:j1]
    discs = avoid if params.avoid_radius > 0.0 else np.empty((0, 2))
    if seen.clearance_range > 0.0 and seen.clearance_range >= params.inflation + params.comfort:
        clearance = seen.clearance[i0:i1, j0:j1].astype(float)
        occupied = state == OCCUPIED
        reach = params.avoid_radius + seen.clearance_range  # [m] beyond this a disc changes nothing
        for ax, ay in zip(map(float, discs[:, 0]), map(float, discs[:, 1])):
            rows = np.flatnonzero(np.abs(centres_i - ax) <= reach)
            cols = np.flatnonzero(np.abs(centres_j - ay) <= reach)
            if not (len(rows) and len(cols)):
                continue
            window = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            centre = np.hypot(centres_i[window[0], None] - ax, centres_j[None, window[1]] - ay)  # [m]
            inside = centre <= params.avoid_radius
            occupied[window] |= inside
            clearance[window] = np.minimum(clearance[window], np.where(inside, 0.0, centre - params.avoid_radius))
        return clearance, occupied
    occupied = state == OCCUPIED
    for ax, ay in zip(map(float, discs[:, 0]), map(float, discs[:, 1])):
        occupied |= (centres_i[:, None] - ax) ** 2 + (centres_j[None, :] - ay) ** 2 <= params.avoid_radius**2
    if not occupied.any():
        return np.full(occupied.shape, np.inf), occupied
    return ndimage.distance_transform_edt(~occupied) * seen.resolution, occupied


def coarsen(passable: np.ndarray, cost: np.ndarray, k: int, prefer=(0, 0)):
    """Blocks of ``k`` × ``k`` cells (k 1 or 2) of ``passable`` (H, W) bool and ``cost`` (H, W) [-] as one planning
    cell each: a block is passable when any of its cells is (a passage one cell wide stays open), at the least cost
    of its passable cells; two neighbouring blocks are linked when a passable cell of one is 8-adjacent to a passable
    cell of the other. Every cell of a 2 × 2 block is adjacent to every other, so a path from block to linked block
    is a path of passable cells: the blocks' graph has the connectivity of the cells' own (none through the corner
    of an obstacle's closed disc), on k² times fewer nodes.

    Returns (passable (H', W') bool, cost (H', W') (+inf where impassable), the cell to stand for each block
    (H', W') int, its index k·a + b in the block: the cell at ``prefer`` (a, b) when passable and cheapest, so that a
    straight row of cells stays one, else the cheapest passable one; links (8, H', W') bool, to the neighbour
    (di, dj) in the order of :data:`STEPS`), H' = ⌈H/k⌉, W' = ⌈W/k⌉ (blocks cut by the edge padded with
    impassable cells).
    """
    if k not in (1, 2):
        raise ValueError(f'coarsen: blocks of 1 or 2 cells a side, got {k!r}')
    h, w = passable.shape
    hb, wb = -(-h // k), -(-w // k)
    open_cells = np.zeros((hb * k, wb * k), dtype=bool)
    open_cells[:h, :w] = passable
    open_cost = np.full((hb * k, wb * k), np.inf)
    open_cost[:h, :w] = np.where(passable, cost, np.inf)
    # the block's cells by their place (a, b): strided views, a·k + b in the order of the returned index
    cells = [open_cells[a::k, b::k] for a in range(k) for b in range(k)]
    costs = [open_cost[a::k, b::k] for a in range(k) for b in range(k)]
    block_passable = np.logical_or.reduce(cells)
    block_cost = np.minimum.reduce(costs)
    cheapest = np.argmin(np.stack(costs), axis=0)
    preferred = int(prefer[0]) * k + int(prefer[1])
    cell = np.where(cells[preferred] & (costs[preferred] <= block_cost), preferred, cheapest)
    last = k - 1

    def at(a: int, b: int) -> np.ndarray:
        return cells[a * k + b]

    side = {  # a passable cell on a block's side (di, dj): (H', W') bool
        (1, 0): np.logical_or.reduce([at(last, b) for b in range(k)]),
        (-1, 0): np.logical_or.reduce([at(0, b) for b in range(k)]),
        (0, 1): np.logical_or.reduce([at(a, last) for a in range(k)]),
        (0, -1): np.logical_or.reduce([at(a, 0) for a in range(k)]),
    }
    links = np.zeros((len(STEPS), hb, wb), dtype=bool)
    for n, (di, dj) in enumerate(STEPS):
        if di and dj:  # diagonal: the two corner cells facing each other
            own = at(last if di > 0 else 0, last if dj > 0 else 0)
            other = at(0 if di > 0 else last, 0 if dj > 0 else last)
        else:
            own, other = side[(di, dj)], side[(-di, -dj)]
        links[n] = own & _shifted(other, di, dj)
    return block_passable, np.where(block_passable, block_cost, np.inf), cell, links


STEPS = tuple((di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj)  # the 8 neighbours (di, dj)
GRAPH_QUANTUM = 8  # [cells] graph shapes rounded up to multiples of this: few shapes, each graph built once


def _shifted(values: np.ndarray, di: int, dj: int) -> np.ndarray:
    """``values`` (H, W) bool moved so that [i, j] holds values[i + di, j + dj] (False beyond the edge)."""
    h, w = values.shape
    out = np.zeros_like(values)
    out[max(0, -di) : h - max(0, di), max(0, -dj) : w - max(0, dj)] = values[
        max(0, di) : h + min(0, di), max(0, dj) : w + min(0, dj)
    ]
    return out


@dataclass(frozen=True)
class GridGraph:
    """The 8-connected grid graph of every cell of an (H, W) grid in CSR form: node i·W + j, each with 8 steps in
    the order of :data:`STEPS` (``indptr`` (H·W + 1,) = 0, 8, 16, ...; ``indices`` (8·H·W,) the steps' ends, a step
    off the grid pointing back to its start, weighted +inf). Built once per shape (:func:`grid_graph`); a plan only
    fills in the weights (:func:`weighted_graph`).
    """

    shape: tuple[int, int]
    indptr: np.ndarray
    indices: np.ndarray


_GRAPHS: dict[tuple[int, int], GridGraph] = {}
_GRAPHS_KEPT = 16  # [-] shapes kept (a crop grows in steps of GRAPH_QUANTUM: a handful per episode)
_STEP_LENGTHS = np.array([math.hypot(di, dj) for di, dj in STEPS])  # [cells] (8,)


def grid_graph(shape: tuple[int, int]) -> GridGraph:
    """The :class:`GridGraph` of ``shape`` (H, W), from a cache of the last :data:`_GRAPHS_KEPT` shapes."""
    graph = _GRAPHS.get(shape)
    if graph is not None:
        return graph
    h, w = shape
    i, j = np.divmod(np.arange(h * w), w)
    ends = []
    for di, dj in STEPS:
        inside = (i + di >= 0) & (i + di < h) & (j + dj >= 0) & (j + dj < w)
        ends.append(np.where(inside, (i + di) * w + (j + dj), i * w + j))
    graph = GridGraph(
        shape=(h, w),
        indptr=np.arange(0, 8 * h * w + 1, 8, dtype=np.int32),
        indices=np.column_stack(ends).reshape(-1).astype(np.int32),  # node-major, then STEPS order
    )
    if len(_GRAPHS) >= _GRAPHS_KEPT:
        _GRAPHS.pop(next(iter(_GRAPHS)))
    _GRAPHS[shape] = graph
    return graph


def weighted_graph(cost: np.ndarray, resolution: float, links: np.ndarray | None = None) -> csr_matrix:
    """The grid graph of ``cost`` (H, W) [-] (+inf: impassable) for Dijkstra: each step's weight its length [m] (cells
    of ``resolution`` [m]) times the mean cost of its two cells; +inf (no step) into or out of an impassable cell,
    off the grid, and where ``links`` (8, H, W) bool (order of :data:`STEPS`), when given, is False. Node i·W + j is
    cell (i, j).
    """
    h, w = cost.shape
    graph = grid_graph((h, w))
    padded = np.full((h + 2, w + 2), np.inf)
    padded[1:-1, 1:-1] = cost
    weights = np.empty((h, w, len(STEPS)))
    for n, (di, dj) in enumerate(STEPS):
        step = resolution * _STEP_LENGTHS[n] * 0.5 * (cost + padded[1 + di : h + 1 + di, 1 + dj : w + 1 + dj])
        weights[:, :, n] = step if links is None else np.where(links[n], step, np.inf)
    return csr_matrix((weights.reshape(-1), graph.indices, graph.indptr), shape=(h * w, h * w))


def plan_path(seen: SeenMap, start, goal, params: PlannerParams, avoid=()) -> Plan | None:
    """A path on ``seen`` from ``start`` (x, y) [m] towards ``goal`` (x, y) [m] (see the module docstring:
    Dijkstra over the passable cells of a crop, the target the reached cell minimising g + unknown_cost·|c − goal|),
    the discs of ``avoid_radius`` around the points ``avoid`` (P, 2) [m] obstacles too. None when the start
    is off the grid or no cell but the start is reached.

    The graph's cells are blocks of ``coarsening`` × ``coarsening`` map cells (:func:`coarsen`; 1: the map's own
    cells): passability and cost are the map cells' (clearance at 0.1 m, so narrow passages stay open), the
    Dijkstra runs on k² times fewer nodes (its time grows with them). Each block of the path is given by its centre
    when all its cells are passable, else by its cheapest passable cell's centre; the start's block by the start's
    cell, the goal's by the goal's cell when that is passable.
    """
    if seen.origin is None:
        return None
    k = params.coarsening
    start_cell = seen.cell_of(start)[0]
    goal_cell = seen.cell_of(goal)[0]
    if not ((start_cell >= 0) & (start_cell < seen.cells)).all():
        return None
    i0, i1, j0, j1 = _crop(seen, start_cell, goal_cell, params)
    state = seen.state[i0:i1, j0:j1]
    local_start = start_cell - (i0, j0)
    local_goal = goal_cell - (i0, j0)
    centres_i = seen.origin[0] + (np.arange(i0, i1) + 0.5) * seen.resolution  # [m] x of the crop's rows
    centres_j = seen.origin[1] + (np.arange(j0, j1) + 0.5) * seen.resolution  # [m] y of its columns
    avoid = np.asarray(avoid, dtype=float).reshape(-1, 2)
    clearance, occupied = _crop_clearance(seen, (i0, i1, j0, j1), params, avoid, centres_i, centres_j)
    passable = passable_near_start(clearance, occupied, seen.resolution, params.inflation, local_start)
    cost = np.where(state == FREE, 1.0, params.unknown_cost)
    if params.comfort > 0.0:
        # costmap inflation beyond the hard bound: 1 + comfort_cost at the bound, falling linearly to 1 at comfort
        tight = np.clip(1.0 - (clearance - params.inflation) / params.comfort, 0.0, 1.0)
        cost = cost * (1.0 + params.comfort_cost * tight)
    block_passable, block_cost, block_cell, links = coarsen(passable, cost, k, local_start % k)
    hb, wb = block_passable.shape
    # padded with impassable blocks to a shape whose graph is cached
    shape = (-(-hb // GRAPH_QUANTUM) * GRAPH_QUANTUM, -(-wb // GRAPH_QUANTUM) * GRAPH_QUANTUM)
    padded_cost = np.full(shape, np.inf)
    padded_cost[:hb, :wb] = block_cost
    padded_links = np.zeros((len(STEPS), *shape), dtype=bool)
    padded_links[:, :hb, :wb] = links
    graph = weighted_graph(padded_cost, k * seen.resolution, padded_links if k > 1 else None)
    start_block, goal_block = local_start // k, local_goal // k
    reached, padded_predecessors = dijkstra(
        graph, indices=int(start_block[0] * shape[1] + start_block[1]), return_predecessors=True
    )
    # back to the crop's blocks, flat index i·wb + j; an unreached block's predecessor is meaningless
    distance = reached.reshape(shape)[:hb, :wb].reshape(-1)
    pi, pj = np.divmod(padded_predecessors.reshape(shape)[:hb, :wb].reshape(-1), shape[1])
    predecessors = np.where(np.isfinite(distance), pi * wb + pj, -9999)
    nodes = int(np.count_nonzero(block_passable))
    block_x = seen.origin[0] + (i0 + (np.arange(hb) + 0.5) * k) * seen.resolution  # [m] block centres' x
    block_y = seen.origin[1] + (j0 + (np.arange(wb) + 0.5) * k) * seen.resolution  # [m] and y
    start_index = int(start_block[0] * wb + start_block[1])
    target = _target(distance, goal_block, (hb, wb), block_x, block_y, goal, params.unknown_cost)
    if target is None or target == start_index:
        return None
    chain = [target]
    while chain[-1] != start_index:
        chain.append(int(predecessors[chain[-1]]))
    chain.reverse()
    blocks = np.column_stack(np.divmod(np.array(chain), wb))
    # each block by the cell that stands for it, the start's by the start's cell
    cell = block_cell[blocks[:, 0], blocks[:, 1]]
    path = np.column_stack((centres_i[blocks[:, 0] * k + cell // k], centres_j[blocks[:, 1] * k + cell % k]))
    path[0] = centres_i[local_start[0]], centres_j[local_start[1]]
    reaches_goal = bool(blocks[-1, 0] == goal_block[0] and blocks[-1, 1] == goal_block[1])
    goal_inside = bool(((local_goal >= 0) & (local_goal < passable.shape)).all())
    if reaches_goal and goal_inside and passable[local_goal[0], local_goal[1]]:
        path[-1] = centres_i[local_goal[0]], centres_j[local_goal[1]]
    return Plan(path, (float(path[-1, 0]), float(path[-1, 1])), reaches_goal, float(distance[target]), nodes)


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


def in_sight(seen: SeenMap, origin, points, clearance: float) -> np.ndarray:
    """For each of ``points`` (M, 2) [m]: is the straight segment from ``origin`` (x, y) [m] to it at least
    ``clearance`` [m] from every occupied cell of ``seen`` (its samples every half cell looked up in the map's
    clearance; samples within ``clearance`` of the origin exempt, so that a UGV beside a wall still sees along it;
    samples off the grid count as clear: nothing is known there)? -> (M,) bool.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if seen.origin is None or not len(points):
        return np.ones(len(points), dtype=bool)
    start = np.asarray(origin, dtype=float)
    offsets = points - start  # (M, 2)
    lengths = np.hypot(offsets[:, 0], offsets[:, 1])
    step = 0.5 * seen.resolution  # [m]
    count = max(2, int(math.ceil(float(lengths.max()) / step)) + 1)
    fractions = np.linspace(0.0, 1.0, count)  # (S,)
    samples = start + fractions[None, :, None] * offsets[:, None, :]  # (M, S, 2)
    cells = seen.cell_of(samples.reshape(-1, 2)).reshape(len(points), count, 2)
    inside = ((cells >= 0) & (cells < seen.cells)).all(axis=2)
    ci, cj = np.clip(cells[..., 0], 0, seen.cells - 1), np.clip(cells[..., 1], 0, seen.cells - 1)
    near = fractions[None, :] * lengths[:, None] < clearance  # (M, S) the exempt samples
    clear = ~inside | near | (seen.clearance[ci, cj] >= clearance)
    return np.asarray(clear.all(axis=1), dtype=bool)


def subgoal_in_sight(
    seen: SeenMap, path: np.ndarray, position, origin, lookahead: float, clearance: float
) -> tuple[np.ndarray, float]:
    """:func:`subgoal_along`'s point, pulled back along the path to the last of its points (from the one nearest
    ``position``) in sight of ``origin`` (:func:`in_sight` with ``clearance`` [m]) before the first hidden one; the
    path's next point when none is. Returns (the point (2,) [m], the distance [m] from ``position`` to the path).
    """
    point, deviation = subgoal_along(path, position, lookahead)
    path = np.asarray(path, dtype=float).reshape(-1, 2)
    offsets = path - np.asarray(position, dtype=float)
    nearest = int(np.argmin(np.einsum('ij,ij->i', offsets, offsets)))
    ahead = path[nearest:]
    last = int(np.flatnonzero(np.all(ahead == point, axis=1))[0])  # the lookahead point's index in ``ahead``
    candidates = ahead[: last + 1]
    seen_ok = in_sight(seen, origin, candidates, clearance)
    hidden = np.flatnonzero(~seen_ok)
    if not len(hidden):
        return point, deviation
    steps = np.hypot(*np.diff(candidates, axis=0).T) if len(candidates) > 1 else np.empty(0)
    travelled = np.concatenate(([0.0], np.cumsum(steps)))  # [m] along the path from the nearest point
    # never nearer than a third of the lookahead: a sub-goal at the UGV's feet is reached at once and releases
    # the planner (measured: BARN clutter, cylinders hiding the path's next points, the UGV shuttled)
    floor = min(int(np.searchsorted(travelled, lookahead / 3.0)), len(candidates) - 1)
    index = max(int(hidden[0]) - 1, floor, min(1, len(candidates) - 1))
    return candidates[index].copy(), deviation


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

    def __init__(
        self,
        params: PlannerParams,
        body_rear: float = 0.0,
        body_front: float = 0.0,
        follower: PathFollower | None = None,
    ) -> None:
        self.params = params
        self.follower = follower  # the kinematic path along the plan (core.kinematic_path), None: VPH+ steers
        self.map = SeenMap(params.resolution, params.map_size, params.free_range, params.inflation + params.comfort)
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
        self._reversing = False  # the UGV was reversing at the last scan
        self._held: tuple[float, float, float] | None = None  # (x [m], y [m], since [s]): a sub-goal kept behind
        self.trigger = ''  # why it engaged last
        if self.follower is not None:
            self.follower.reset()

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

    def report_reversing(self, reversing: bool) -> None:
        """What the odometry said on this scan: the UGV is reversing (mpc_node's recovery) or not."""
        self._reversing = reversing

    def report_blocked(self, blocked: bool) -> None:
        """What VPH+ said for the goal on this scan: no admissible direction (``blocked``) or one."""
        self._blocked = blocked

    def _trigger(self, stamp: float, goal_bearing: float, goal_distance: float, driving: bool, origin, goal) -> str:
        if self._blocked and self.params.engage_blocked:
            return 'blocked'
        if self._reversing and self.params.engage_reversing:
            return 'reversing'
        if abs(goal_bearing) > self.params.max_direction_angle:
            return 'goal_outside_window'
        # the ray test on the map after the flags and the bearing, which cost nothing (it runs on every scan while
        # the planner is not engaged); before the progress watch, whose state a call updates
        if (
            self.params.engage_hidden
            and driving
            and goal_distance <= self.params.hidden_range
            and not in_sight(self.map, origin, [goal], self.params.inflation)[0]
        ):
            return 'goal_hidden'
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
            self.trigger = self._trigger(stamp, goal_bearing, goal_distance, driving, (ox, oy), (gx, gy))
            if not self.trigger:
                return None
            self.engaged_since, self.plan = stamp, None
        offset, due = None, stamp - self._plan_stamp >= p.replan_period or stamp < self._plan_stamp
        if self.plan is not None:
            point, deviation = self._along(self.plan.path, (ox, oy))
            offset = point
            # off the path: replan, but at most four times a replan period (each plan costs tens of ms)
            due = due or (deviation > p.max_deviation and stamp - self._plan_stamp >= 0.25 * p.replan_period)
        if offset is None or due:
            self.plan = plan_path(self.map, (ox, oy), (gx, gy), p, avoid)
            self._plan_stamp = stamp
            self.plans += 1
            offset = None if self.plan is None else self._along(self.plan.path, (ox, oy))[0]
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

    def _along(self, path: np.ndarray, origin) -> tuple[np.ndarray, float]:
        """The sub-goal on ``path`` for P_r at ``origin`` and the distance to the path [m]."""
        p = self.params
        if p.in_sight:
            return subgoal_in_sight(self.map, path, origin, origin, p.lookahead, p.inflation)
        return subgoal_along(path, origin, p.lookahead)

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
        if self.follower is not None:
            self.follower.drop()

    def follow(self, stamp: float, base_pose) -> PathReference | None:
        """Beyond the paper: while engaged, the kinematic path the car can drive along the plan
        (:class:`~vphmpc_ros.core.kinematic_path.PathFollower`, on this map's clearance) and what to follow on it,
        for base_link at ``base_pose`` (x, y, θ) [m, m, rad] at ``stamp`` [s]; None: no follower, not engaged, or no
        such path (VPH+ steers to the sub-goal).
        """
        if self.follower is None:
            return None
        grid = self.plan.path if self.engaged_since is not None and self.plan is not None else None
        return self.follower.update(stamp, base_pose, grid, self.map.clearance_at)


def _wrap(angle: float) -> float:
    """``angle`` [rad] wrapped to [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
