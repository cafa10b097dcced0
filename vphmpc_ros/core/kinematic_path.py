"""Beyond the paper: a forward path the car can drive where the local planner's grid path turns, and its following.

Why: the local planner (:mod:`vphmpc_ros.core.local_planner`) plans on grid cells, as if the UGV turned on the spot,
and VPH+ steers at a sub-goal on that path; the MPC (§III.F) then tracks a straight reference along VPH+'s direction,
and the path check stops the UGV wherever that straight line meets a wall within the horizon. At a side door or a
junction of a narrow corridor no straight line is free at the moment the car has to begin its turn, so it drives
past the opening and turns round afterwards (MRPB ``office01add_1``: rooms off a 1 m corridor, ``stuck`` on every
seed; ``room02_2``: a left turn out of a door into a 1.2 m corridor, a timeout). Measured in-process (session 17,
``docs/benchmarks``): given the oracle's car-feasible path of each MRPB test on the true world, VPH+ steering at its
waypoints reached 41 of 75 episodes, as with the grid path (42); the MPC tracking that path as a *curved*
reference (pure pursuit for the direction, the path itself for the reference points) reached 20 of 25 (the five
others needed reversing). So:

- :func:`forward_path` is a Hybrid A* (Dolgov, Thrun, Montemerlo, Diebel, "Practical search techniques in path
  planning for autonomous driving", 2008) restricted to forward motion: states (x, y, θ) of base_link, successors
  the arcs of eq. (1) of length ``step`` at a few steering angles up to δ_max (curvature tan δ / L), closed per
  (x, y, θ) bin so that each bin is expanded once, cost = arc length plus a small price on each change of steering,
  heuristic the straight-line distance to the goal (weighted A*). A state is admissible when every disc of the
  body's cover (:func:`body_discs`) keeps its radius + ``margin`` from every occupied cell: ``clearance`` gives that
  distance per point (the seen map's distance field; unseen cells count as free, the planner's assumption). The
  goal is a position within ``goal_radius`` with a heading within ``goal_heading_tolerance`` of the goal's.
- :class:`PathFollower` plans it from the UGV's pose to the grid path's point ``reach`` metres along, headed along
  the grid path there, again every ``replan_period`` or when the UGV is farther than ``max_deviation`` from it, and
  gives :class:`PathReference`: the direction to the point ``lookahead`` along it (pure pursuit), the length left
  and the poses from the UGV's place on it, which mpc_node's MPC tracks (:func:`vphmpc_ros.core.mpc.path_reference`).

Pure numpy. Frames: world; poses (x, y, θ) [m, m, rad] of base_link (the rear axle's centre).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

STEERING_FRACTIONS = (-1.0, -0.5, 0.0, 0.5, 1.0)  # [-] of δ_max: the arcs tried from each state


@dataclass(frozen=True)
class KinematicParams:
    """Settings of :func:`forward_path` (all beyond the paper), validated on construction."""

    wheelbase: float  # [m] L of eq. (1)
    max_steering_angle: float  # [rad] δ_max
    step: float = 0.2  # [m] arc length of one successor
    cell: float = 0.1  # [m] side of a closed-set bin in x and y
    heading_bins: int = 72  # [-] closed-set bins of θ over 2π (5° each)
    goal_radius: float = 0.3  # [m] the path ends within this of the goal position
    goal_heading_tolerance: float = 0.5  # [rad] with a heading this near the goal's
    margin: float = 0.05  # [m] each body disc keeps this beyond its radius from occupied cells
    steering_change_cost: float = 0.1  # [m] added per unit change of the steering fraction between two arcs
    max_expansions: int = 600  # [-] states expanded before giving up (a failing search costs 55 ms CPU at p99)
    heuristic_weight: float = (
        2.0  # [-] ε of weighted A*: paths within ε of the shortest, found with far fewer expansions
    )

    def __post_init__(self) -> None:
        positive = ('wheelbase', 'step', 'cell', 'goal_radius')
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'KinematicParams.{name} must be finite and > 0, got {value!r}')
        if not (0.0 < self.max_steering_angle < 0.5 * math.pi):
            raise ValueError(
                f'KinematicParams.max_steering_angle must lie in (0, π/2) rad, got {self.max_steering_angle!r}'
            )
        if self.heading_bins < 4 or self.max_expansions < 1:
            raise ValueError('KinematicParams: heading_bins >= 4 and max_expansions >= 1 are needed')
        if not (math.isfinite(self.heuristic_weight) and self.heuristic_weight >= 1.0):
            raise ValueError(f'KinematicParams.heuristic_weight must be finite and >= 1, got {self.heuristic_weight!r}')
        for name in ('goal_heading_tolerance', 'margin', 'steering_change_cost'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'KinematicParams.{name} must be finite and >= 0, got {value!r}')


def body_discs(rear: float, front: float, half_width: float, count: int = 3) -> tuple[np.ndarray, float]:
    """Discs covering the body rectangle x ∈ [−``rear``, ``front``], |y| ≤ ``half_width`` [m, base_link]: ``count``
    centres (count, 2) [m] on the centre line, evenly spaced, and their common radius [m], the half diagonal of one
    of the ``count`` equal slices of the rectangle (so every point of the body lies in a disc).
    """
    length = rear + front
    if not (length > 0.0 and half_width > 0.0 and count >= 1):
        raise ValueError('body_discs: the body needs a length > 0, a half width > 0 and count >= 1')
    slice_length = length / count
    xs = -rear + (np.arange(count) + 0.5) * slice_length
    return np.column_stack((xs, np.zeros(count))), math.hypot(0.5 * slice_length, half_width)


def arc_end(pose: np.ndarray, curvature: np.ndarray, length: float) -> np.ndarray:
    """Poses (K, 3) after driving ``length`` [m] forward from ``pose`` (3,) on arcs of ``curvature`` (K,) [1/m]
    (eq. 1 at constant steering: θ' = θ + κ·s; the chord for κ ≠ 0, the straight line for κ = 0).
    """
    x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
    kappa = np.asarray(curvature, dtype=float)
    turn = kappa * length
    straight = np.abs(kappa) < 1e-9
    safe = np.where(straight, 1.0, kappa)
    dx = np.where(straight, length * math.cos(theta), (np.sin(theta + turn) - math.sin(theta)) / safe)
    dy = np.where(straight, length * math.sin(theta), (math.cos(theta) - np.cos(theta + turn)) / safe)
    return np.column_stack((x + dx, y + dy, theta + turn))


def _disc_points(poses: np.ndarray, discs: np.ndarray) -> np.ndarray:
    """The disc centres (K·D, 2) [m, world] of ``discs`` (D, 2) [m, base_link] at each of ``poses`` (K, 3)."""
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    x = poses[:, 0:1] + c * discs[:, 0] - s * discs[:, 1]
    y = poses[:, 1:2] + s * discs[:, 0] + c * discs[:, 1]
    return np.column_stack((x.reshape(-1), y.reshape(-1)))


def forward_path(
    start,
    goal,
    clearance: Callable[[np.ndarray], np.ndarray],
    discs: np.ndarray,
    disc_radius: float,
    params: KinematicParams,
) -> np.ndarray | None:
    """A forward path (M, 3) of base_link poses [m, m, rad] every ``step`` / 2 from ``start`` (x, y, θ) to within
    ``goal_radius`` and ``goal_heading_tolerance`` of ``goal`` (x, y, θ), the body's ``discs`` (D, 2) [m, base_link]
    of ``disc_radius`` [m] kept ``margin`` from obstacles: ``clearance`` maps points (N, 2) [m] to their distance
    [m] from the nearest occupied cell (0 where nothing is known to be free of them, e.g. off the map). None when
    the start itself is not admissible or no path is found within ``max_expansions``. See the module docstring.
    """
    p = params
    start = np.asarray(start, dtype=float).reshape(3)
    goal = np.asarray(goal, dtype=float).reshape(3)
    discs = np.asarray(discs, dtype=float).reshape(-1, 2)
    need = disc_radius + p.margin  # [m]
    fractions = np.array(STEERING_FRACTIONS)
    curvatures = np.tan(fractions * p.max_steering_angle) / p.wheelbase  # [1/m]
    n = len(fractions)
    bin_width = 2.0 * math.pi / p.heading_bins
    eps = p.heuristic_weight

    def key(pose) -> tuple[int, int, int]:
        return (
            math.floor(pose[0] / p.cell),
            math.floor(pose[1] / p.cell),
            math.floor((pose[2] % (2.0 * math.pi)) / bin_width) % p.heading_bins,
        )

    def at_goal(pose) -> bool:
        heading_error = abs((pose[2] - goal[2] + math.pi) % (2.0 * math.pi) - math.pi)
        return math.hypot(pose[0] - goal[0], pose[1] - goal[1]) <= p.goal_radius and (
            heading_error <= p.goal_heading_tolerance
        )

    if np.min(clearance(_disc_points(start[None, :], discs))) < need:
        return None
    # node table: pose, parent index, the half-step pose before it, steering fraction index
    poses = [start]
    halves = [start]
    parents = [-1]
    steer = [n // 2]
    cost = [0.0]
    heap = [(math.hypot(*(goal[:2] - start[:2])), 0)]
    closed: set[tuple[int, int, int]] = set()
    expansions = 0
    found = -1
    while heap and expansions < p.max_expansions:
        _, index = heapq.heappop(heap)
        pose = poses[index]
        k = key(pose)
        if k in closed:
            continue
        closed.add(k)
        if at_goal(pose):
            found = index
            break
        expansions += 1
        ends = arc_end(pose, curvatures, p.step)
        mids = arc_end(pose, curvatures, 0.5 * p.step)
        both = np.concatenate((mids, ends))  # (2n, 3)
        free = clearance(_disc_points(both, discs)).reshape(2 * n, len(discs)).min(axis=1) >= need
        admissible = free[:n] & free[n:]
        for j in np.flatnonzero(admissible):
            end = ends[j]
            if key(end) in closed:
                continue
            g = cost[index] + p.step + p.steering_change_cost * abs(int(j) - steer[index]) * 0.5
            poses.append(end)
            halves.append(mids[j])
            parents.append(index)
            steer.append(int(j))
            cost.append(g)
            heapq.heappush(heap, (g + eps * math.hypot(goal[0] - end[0], goal[1] - end[1]), len(poses) - 1))
    if found < 0:
        return None
    chain = []
    index = found
    while index > 0:
        chain.append(poses[index])
        chain.append(halves[index])
        index = parents[index]
    chain.append(start)
    return np.array(chain[::-1])


@dataclass(frozen=True)
class FollowParams:
    """Settings of :class:`PathFollower` (all beyond the paper), validated on construction."""

    lookahead: float = 1.0  # [m] the direction given is to the path's point this far along from the UGV's place
    reach: float = 3.0  # [m] the forward path's target: the grid path's point this far along
    replan_period: float = 0.5  # [s] planned again this often
    max_deviation: float = 0.3  # [m] and when the UGV is farther than this from every pose of the path
    min_remaining: float = 0.3  # [m] a path with less than this left is done (VPH+ steers again)
    min_grid_length: float = 0.5  # [m] no forward path towards a grid path shorter than this
    search_window: int = 30  # [poses] the UGV's place is looked for among this many poses on from the last one

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f'path follower: {name!r} must be a finite number > 0, got {value!r}')


@dataclass(frozen=True)
class PathReference:
    """What the UGV is to follow now: ``heading`` [rad, world] to the pure-pursuit point, ``remaining`` [m] of path
    left from the UGV's place, ``poses`` (K, 3) [m, m, rad] of base_link along the path from that place on.
    """

    heading: float
    remaining: float
    poses: np.ndarray


def point_along(path: np.ndarray, start: int, length: float) -> int:
    """Index of the first vertex of ``path`` (M, 2+) [m] at least ``length`` [m] along from vertex ``start`` (the
    last one when the path is shorter).
    """
    steps = np.hypot(*np.diff(path[start:, :2], axis=0).T)
    if not len(steps):
        return start
    along = np.cumsum(steps)
    return start + 1 + min(int(np.searchsorted(along, length)), len(steps) - 1)


def grid_target(grid_path: np.ndarray, position, reach: float) -> tuple[np.ndarray, float, float] | None:
    """The point ``reach`` [m] along ``grid_path`` (K, 2) [m] from its vertex nearest ``position`` (its end when
    shorter), the path's direction there [rad] and the length of path left from that vertex [m]; None for a path
    of fewer than two vertices.
    """
    if len(grid_path) < 2:
        return None
    nearest = int(np.argmin(np.hypot(grid_path[:, 0] - position[0], grid_path[:, 1] - position[1])))
    rest = grid_path[min(nearest, len(grid_path) - 2) :]
    steps = np.hypot(*np.diff(rest, axis=0).T)
    along = np.concatenate(([0.0], np.cumsum(steps)))
    length = min(reach, float(along[-1]))
    segment = int(np.clip(np.searchsorted(along, length) - 1, 0, len(steps) - 1))
    fraction = 0.0 if steps[segment] <= 0.0 else min(1.0, (length - along[segment]) / steps[segment])
    a, b = rest[segment], rest[segment + 1]
    return a + fraction * (b - a), math.atan2(b[1] - a[1], b[0] - a[0]), float(along[-1])


class PathFollower:
    """Plans :func:`forward_path` towards the grid path and says what to follow on it (module docstring)."""

    def __init__(self, params: KinematicParams, follow: FollowParams, discs: np.ndarray, disc_radius: float) -> None:
        self.params, self.follow = params, follow
        self.discs, self.disc_radius = np.asarray(discs, dtype=float).reshape(-1, 2), float(disc_radius)
        self.plans = 0  # searches run this episode
        self.failures = 0  # of them, those that found no path
        self.reset()

    def reset(self) -> None:
        """Forget the path and when it was planned (a new episode)."""
        self.drop()
        self._plan_stamp = -math.inf  # [s]

    def drop(self) -> None:
        """Forget the path (the local planner released); the next one is planned no sooner than ``replan_period``
        after the last.
        """
        self.path: np.ndarray | None = None  # (M, 3) [m, m, rad] base_link poses
        self._index = 0  # the UGV's place on it: the pose nearest it, searched forward only

    def update(self, stamp: float, pose, grid_path: np.ndarray | None, clearance: Callable[[np.ndarray], np.ndarray]):
        """One scan: ``pose`` (x, y, θ) [m, m, rad] of base_link at ``stamp`` [s]; ``grid_path`` (K, 2) [m] the local
        planner's path (None: not engaged, the path is dropped); ``clearance`` as for :func:`forward_path`.
        Replans when due; returns the :class:`PathReference` to follow, or None (VPH+ steers).
        """
        if grid_path is None or len(grid_path) < 2:
            self.drop()
            return None
        x, y, yaw = (float(v) for v in pose)
        f = self.follow
        due = stamp - self._plan_stamp >= f.replan_period
        if self.path is not None:
            due = due or float(np.min(np.hypot(self.path[:, 0] - x, self.path[:, 1] - y))) > f.max_deviation
        if due:
            self._plan_stamp = stamp
            self._plan((x, y, yaw), grid_path, clearance)
        return self.reference((x, y))

    def _plan(self, pose, grid_path: np.ndarray, clearance) -> None:
        target = grid_target(grid_path, pose[:2], self.follow.reach)
        if target is None or target[2] < self.follow.min_grid_length:
            self.path = None
            return
        point, direction, _ = target
        self.plans += 1
        path = forward_path(pose, (point[0], point[1], direction), clearance, self.discs, self.disc_radius, self.params)
        if path is None:
            self.failures += 1
        self.path, self._index = path, 0

    def reference(self, position) -> PathReference | None:
        """The :class:`PathReference` at ``position`` (x, y) [m] of base_link on the current path, or None (no path,
        or less than ``min_remaining`` of it left: the path is then dropped).
        """
        path = self.path
        if path is None:
            return None
        f = self.follow
        window = path[self._index : self._index + f.search_window, :2]
        self._index += int(np.argmin(np.hypot(window[:, 0] - position[0], window[:, 1] - position[1])))
        remaining = float(np.sum(np.hypot(*np.diff(path[self._index :, :2], axis=0).T)))
        if remaining <= f.min_remaining:
            self.path = None
            return None
        target = path[point_along(path, self._index, f.lookahead)]
        heading = math.atan2(target[1] - position[1], target[0] - position[0])
        return PathReference(heading, remaining, path[self._index :].copy())
