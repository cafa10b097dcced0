"""Beyond the paper: turning the car round where the way lies behind it, by a k-point turn planned on what it has seen.

Why: in indoor corridors (MRPB office, room, maze) the local planner's sub-goal ends up behind the UGV (it drove
past a side door, or into a pocket). VPH+ looks within ±90° of the heading only, and the recovery
(:mod:`vphmpc_ros.core.recovery`) can only back out along the trail and try forward again, which turns the car the
way it came or into the same wall (MRPB with the global path, 1962579: 7/25 reached, the failures 30-67 % of the
steps reversing). A car-like UGV in a corridor narrower than its turning circle turns round by a k-point turn:
forward at full lock one way, reverse at full lock the other way, and so on, each segment turning the heading the
same way (eq. 1: θ̇ = v·tan δ/L keeps its sign when v and δ both change sign).

- :func:`plan_turn_round`: the greedy k-point turn from a pose to a target heading, tried for both turning senses
  and both first gears; each segment drives its full-lock arc as far as the swept body (the exact footprint,
  :func:`~vphmpc_ros.core.footprint.swept_free_length`) stays clear of the obstacle points and inside space the
  laser or the body has seen (``seen``, :class:`SeenScans`), and no farther than the heading needs. The plan with
  the fewest segments wins (then the shortest); None when no candidate reaches the heading within
  ``max_segments`` (a dead end with no room).
- :class:`SeenScans`: the last scans (laser pose and ranges), to tell whether a point lay in front of a beam's
  return: space the laser saw free. With :func:`covered_by_bodies` (where the body itself stood) and
  :class:`SeenGrid` (that test on 5 cm cells, eroded by one), the manoeuvre does not sweep unseen space: the body's
  outline is tested every :data:`SAMPLE_SPACING` along it, every :data:`SEEN_STEP` of arc.

The guards (:mod:`vphmpc_ros.core.guards`) execute the first segment of a plan, replan from the pose reached, and
stop when the heading is within tolerance of the sub-goal's bearing. Pure numpy. Frames: world (the odometry's);
poses (x, y, θ) [m, m, rad] of base_link, points (x, y) [m].
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.footprint import Footprint, arc_poses, box_norms, swept_free_length

SEEN_RANGE = 5.0  # [m] a beam without return (+inf) counts as seeing free space up to this far
SEEN_MARGIN = 0.05  # [m] a point counts as seen only this far in front of the return (the return's own cell)
SAMPLE_SPACING = 0.1  # [m] spacing of the body points tested for being seen
SEEN_STEP = 0.025  # [m] arc length between the poses at which the body is tested for being seen (a corner moves
# at most 0.025·(1 + reach/r_min) between two: under 0.05 m for the cars of config/vehicles)
SEEN_CHUNK = 8  # [scans] tested together by SeenScans.covered (the newest first, stopping once all points are seen)
HEADING_EPSILON = 1e-6  # [rad] a heading need below this is reached
STRAIGHT_LENGTHS = (0.4, 0.8, 1.2)  # [m] straight first segments tried when the turn cannot begin where the car is


@dataclass(frozen=True)
class TurnRoundParams:
    """Settings of the k-point turn (all beyond the paper), validated on construction."""

    wheelbase: float  # [m] L
    max_steering_angle: float  # [rad] δ_max: every segment is driven at full lock, ±δ_max
    max_segments: int = 7  # [-] the most segments of one turn
    max_segment_length: float = 1.5  # [m] the longest segment (arc length of base_link)
    min_segment_length: float = 0.1  # [m] a segment shorter than this cannot be driven usefully: no room
    stop_margin: float = 0.05  # [m] each segment ends this far (arc length) before the body would touch
    heading_tolerance: float = 0.35  # [rad] the turn is done when the heading is within this of the target

    def __post_init__(self) -> None:
        for name in ('wheelbase', 'max_steering_angle', 'max_segment_length', 'heading_tolerance'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f'parameter {name!r} of the turn-round: must be a finite number > 0, got {value!r}')
        for name in ('min_segment_length', 'stop_margin'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f'parameter {name!r} of the turn-round: must be a finite number >= 0, got {value!r}')
        if isinstance(self.max_segments, bool) or not isinstance(self.max_segments, int) or self.max_segments < 1:
            raise ValueError(
                f"parameter 'max_segments' of the turn-round: must be an integer >= 1, got {self.max_segments!r}"
            )
        if self.max_steering_angle >= math.pi / 2:
            raise ValueError(f"parameter 'max_steering_angle': must be < pi/2 rad, got {self.max_steering_angle}")
        if self.min_segment_length > self.max_segment_length:
            raise ValueError('parameter min_segment_length of the turn-round: must be <= max_segment_length')

    @property
    def min_turning_radius(self) -> float:
        """r_min = L / tan δ_max [m] (eq. 1 at full lock)."""
        return self.wheelbase / math.tan(self.max_steering_angle)


@dataclass(frozen=True)
class Segment:
    """One arc of a turn: ``gear`` +1 forward / −1 reverse, ``steering`` δ [rad] held, ``length`` [m] ≥ 0 of
    base_link's path.
    """

    gear: int
    steering: float
    length: float


@dataclass(frozen=True)
class TurnPlan:
    """A k-point turn: its segments and the poses (k+1, 3) at their ends (the start first)."""

    segments: tuple[Segment, ...]
    poses: np.ndarray

    @property
    def length(self) -> float:
        """Total arc length [m] driven."""
        return float(sum(s.length for s in self.segments))


def heading_need(heading: float, target: float, sense: int) -> float:
    """How far [rad] ∈ [0, 2π) the heading must turn in ``sense`` (+1 counter-clockwise, −1 clockwise) to reach
    ``target`` [rad].
    """
    return float((sense * (target - heading)) % (2.0 * math.pi))


def segment_curvature(gear: int, sense: int, params: TurnRoundParams) -> tuple[float, float]:
    """(δ [rad], κ [1/m]) of a full-lock segment in ``gear`` (±1) that turns the heading in ``sense`` (±1): the
    heading changes by κ·s along the signed arc length s = gear·|s| (eq. 1), so δ = gear·sense·δ_max.
    """
    steering = gear * sense * params.max_steering_angle
    return steering, math.tan(steering) / params.wheelbase


def body_samples(footprint: Footprint, spacing: float = SAMPLE_SPACING) -> np.ndarray:
    """Points (M, 2) [m] in base_link on the footprint's outline and centre line, at most ``spacing`` apart: the
    points tested for lying in seen space (unseen space inside a seen outline cannot come from one laser).
    """
    nx = max(2, math.ceil((footprint.front - footprint.rear) / spacing) + 1)
    ny = max(2, math.ceil(2.0 * footprint.half_width / spacing) + 1)
    xs = np.linspace(footprint.rear, footprint.front, nx)
    ys = np.linspace(-footprint.half_width, footprint.half_width, ny)
    outline = np.vstack(
        (
            np.column_stack((xs, np.full(nx, -footprint.half_width))),
            np.column_stack((xs, np.full(nx, footprint.half_width))),
            np.column_stack((xs, np.zeros(nx))),
            np.column_stack((np.full(ny, footprint.rear), ys)),
            np.column_stack((np.full(ny, footprint.front), ys)),
        )
    )
    return outline


def to_world(poses: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Body points ``local`` (M, 2) [m, base_link] placed at each of ``poses`` (K, 3): (K, M, 2) [m, world]."""
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    x = poses[:, 0:1] + c * local[None, :, 0] - s * local[None, :, 1]
    y = poses[:, 1:2] + s * local[None, :, 0] + c * local[None, :, 1]
    return np.stack((x, y), axis=-1)


def seen_length(poses: np.ndarray, local: np.ndarray, seen: Callable[[np.ndarray], np.ndarray] | None) -> float:
    """Arc length [m] along ``poses`` (K, 3) up to the last pose before the first one at which a body point of
    ``local`` (M, 2) lies outside seen space (``seen``: points (N, 2) -> (N,) bool; None: everything is seen);
    inf when the body stays in seen space at every pose.
    """
    if seen is None or len(poses) == 0:
        return math.inf
    world = to_world(poses, local)  # (K, M, 2)
    ok = seen(world.reshape(-1, 2)).reshape(world.shape[:2]).all(axis=1)  # (K,)
    if ok.all():
        return math.inf
    first = int(np.argmin(ok))
    if first == 0:
        return 0.0
    return float(np.hypot(*np.diff(poses[:first, :2], axis=0).T).sum())


def drivable_length(
    pose,
    gear: int,
    curvature: float,
    footprint: Footprint,
    obstacles: np.ndarray,
    seen: Callable[[np.ndarray], np.ndarray] | None,
    params: TurnRoundParams,
    limit: float,
) -> float:
    """How far [m] (arc length, ≤ ``limit``) base_link can drive from ``pose`` in ``gear`` at ``curvature`` κ [1/m]
    with the footprint's continuous sweep touching none of ``obstacles`` (M, 2) [m] (a point it touches at the start
    counts only where it gets deeper: the car may back away from what it touches) and the body in seen space,
    ``stop_margin`` short of the first contact. 0 when it cannot move.
    """
    if limit <= 0.0:
        return 0.0
    reach = limit + params.stop_margin  # [m] checked a margin farther than driven
    arc = arc_poses(pose, curvature, gear * reach, max(2, math.ceil(reach / SEEN_STEP) + 1))
    free = swept_free_length(footprint, arc, obstacles, receding=True)
    free = min(free, seen_length(arc, body_samples(footprint), seen))
    return float(max(0.0, min(limit, free - params.stop_margin)))


def greedy_turn(
    pose,
    target: float,
    sense: int,
    first_gear: int,
    footprint: Footprint,
    obstacles: np.ndarray,
    seen: Callable[[np.ndarray], np.ndarray] | None,
    params: TurnRoundParams,
) -> TurnPlan | None:
    """The k-point turn from ``pose`` to the heading ``target`` [rad] turning in ``sense`` (±1), the first segment
    in ``first_gear`` (±1), the gears alternating: each segment as long as :func:`drivable_length` allows and the
    heading needs (|Δθ| = |κ|·s). None when a segment cannot drive ``min_segment_length`` before the heading is
    within ``heading_tolerance`` of the target, or after ``max_segments`` segments.
    """
    current = np.asarray(pose, dtype=float).copy()
    poses, segments = [current.copy()], []
    gear = first_gear
    for _ in range(params.max_segments):
        need = heading_need(float(current[2]), target, sense)
        if need <= params.heading_tolerance:
            break
        steering, curvature = segment_curvature(gear, sense, params)
        needed = need / abs(curvature)  # [m] the arc that turns the heading onto the target
        length = drivable_length(
            current, gear, curvature, footprint, obstacles, seen, params, min(needed, params.max_segment_length)
        )
        if length < params.min_segment_length:
            return None
        current = arc_poses(current, curvature, gear * length, 2)[-1]
        segments.append(Segment(gear, steering, length))
        poses.append(current.copy())
        gear = -gear
    if heading_need(float(current[2]), target, sense) > params.heading_tolerance + HEADING_EPSILON:
        return None
    return TurnPlan(tuple(segments), np.array(poses))


def plan_turn_round(
    pose,
    target: float,
    footprint: Footprint,
    obstacles,
    seen: Callable[[np.ndarray], np.ndarray] | None,
    params: TurnRoundParams,
    straight: bool = True,
) -> TurnPlan | None:
    """The k-point turn that brings base_link at ``pose`` (x, y, θ) to within ``heading_tolerance`` of the heading
    ``target`` [rad, world]: :func:`greedy_turn` for both senses and both first gears, the one with the fewest
    segments (then the shortest), and when none reaches it and ``straight``, those beginning with a straight segment
    (:func:`straight_first`, six times the work); an empty plan when the heading is already within tolerance; None
    when none reaches it. ``obstacles`` (M, 2) [m]; ``seen`` as in :func:`seen_length`.
    """
    pose = np.asarray(pose, dtype=float).reshape(-1)
    if pose.shape != (3,) or not np.isfinite(pose).all() or not math.isfinite(target):
        raise ValueError(f'turn-round: need a finite pose (x, y, theta) and target heading, got {pose!r}, {target!r}')
    if abs(wrap_angle(target - pose[2])) <= params.heading_tolerance:
        return TurnPlan((), pose.reshape(1, 3).copy())
    points = np.asarray(obstacles, dtype=float).reshape(-1, 2)
    plans = [
        plan
        for sense in (1, -1)
        for first_gear in (1, -1)
        if (plan := greedy_turn(pose, target, sense, first_gear, footprint, points, seen, params)) is not None
    ]
    if not plans and straight and params.max_segments > 1:
        plans = straight_first(pose, target, footprint, points, seen, params)
    if not plans:
        return None
    return min(plans, key=lambda p: (len(p.segments), p.length))


def straight_first(
    pose: np.ndarray,
    target: float,
    footprint: Footprint,
    obstacles: np.ndarray,
    seen: Callable[[np.ndarray], np.ndarray] | None,
    params: TurnRoundParams,
) -> list[TurnPlan]:
    """The k-point turns that begin with a straight segment (δ = 0) of :data:`STRAIGHT_LENGTHS` in either gear (out
    of a corridor too narrow to turn in, into the junction behind or ahead), the shortest straight that lets
    :func:`greedy_turn` reach the heading with the segments left; [] when none does.
    """
    rest = replace(params, max_segments=params.max_segments - 1)
    for length in STRAIGHT_LENGTHS:
        plans = []
        for gear in (-1, 1):
            if drivable_length(pose, gear, 0.0, footprint, obstacles, seen, params, length) < length:
                continue
            start = arc_poses(pose, 0.0, gear * length, 2)[-1]
            for sense in (1, -1):
                for first_gear in (1, -1):
                    plan = greedy_turn(start, target, sense, first_gear, footprint, obstacles, seen, rest)
                    if plan is not None:
                        segments = (Segment(gear, 0.0, length), *plan.segments)
                        plans.append(TurnPlan(segments, np.vstack((pose.reshape(1, 3), plan.poses))))
        if plans:
            return plans
    return []


class SeenScans:
    """The last ``capacity`` scans (laser pose (x, y, θ) [m, m, rad, world], beam angles [rad, laser frame] and
    ranges [m]) kept to answer whether a point lay in free space one of them saw: in front of its beam's return.
    """

    def __init__(self, capacity: int) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 1:
            raise ValueError(f'seen scans: capacity must be an integer >= 1, got {capacity!r}')
        self._scans: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque(maxlen=capacity)
        self._stack: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # see _stacked

    def __len__(self) -> int:
        return len(self._scans)

    def clear(self) -> None:
        """Forget every scan (a new episode)."""
        self._scans.clear()
        self._stack = None

    def add(self, ranges, angles, laser_pose) -> None:
        """Keep one scan (angles increasing); NaN ranges see nothing, +inf ones see :data:`SEEN_RANGE` free."""
        ranges = np.asarray(ranges, dtype=float).reshape(-1)
        angles = np.asarray(angles, dtype=float).reshape(-1)
        pose = np.asarray(laser_pose, dtype=float).reshape(-1)
        if ranges.shape != angles.shape or len(ranges) < 2 or pose.shape != (3,) or not np.isfinite(pose).all():
            raise ValueError('seen scans: need ranges and angles of one shape (>= 2 beams) and a finite laser pose')
        free = np.where(np.isnan(ranges), 0.0, np.minimum(ranges, SEEN_RANGE)) - SEEN_MARGIN  # [m]
        # a point between two beams is seen only in front of both returns: an edge between them is not missed
        between = np.minimum(free[:-1], free[1:])
        self._scans.append((pose.copy(), angles.copy(), between))
        self._stack = None

    def _stacked(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The kept scans as (poses (S, 3), angles (B,), between (S, B − 1)) when they share their beam angles (one
        laser), else None; cached until the next :meth:`add`.
        """
        if self._stack is None and self._scans:
            angles = self._scans[0][1]
            if all(a.shape == angles.shape and np.array_equal(a, angles) for _, a, _ in self._scans):
                poses = np.array([pose for pose, _, _ in self._scans])
                between = np.array([b for _, _, b in self._scans])
                self._stack = (poses, angles, between)
        return self._stack

    def covered(self, points) -> np.ndarray:
        """Which of ``points`` (N, 2) [m] lie in space a kept scan saw free: within its field of view and nearer
        the laser than the returns of the two beams either side of the point's bearing. (N,) bool.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if not self._scans or not len(points):
            return np.zeros(len(points), dtype=bool)
        stack = self._stacked()
        if stack is not None:  # the newest scans first, a chunk at a time, on the points none has seen yet
            poses, angles, between = stack
            chunks = [
                (poses[max(0, k - SEEN_CHUNK) : k], angles, between[max(0, k - SEEN_CHUNK) : k])
                for k in range(len(poses), 0, -SEEN_CHUNK)
            ]
        else:
            chunks = [(pose.reshape(1, 3), angles, b.reshape(1, -1)) for pose, angles, b in reversed(self._scans)]
        seen = np.zeros(len(points), dtype=bool)
        for poses, angles, between in chunks:
            todo = np.flatnonzero(~seen)
            if not len(todo):
                break
            dx = points[None, todo, 0] - poses[:, 0:1]  # (S, n) [m]
            dy = points[None, todo, 1] - poses[:, 1:2]
            c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
            bearing = np.arctan2(c * dy - s * dx, c * dx + s * dy)  # [rad] in each laser's frame, (−π, π]
            index = np.searchsorted(angles, bearing) - 1  # the beam pair (index, index + 1) around the bearing
            inside = (index >= 0) & (index < between.shape[1])
            limit = np.take_along_axis(between, np.clip(index, 0, between.shape[1] - 1), axis=1)  # (S, n) [m]
            seen[todo] = (inside & (limit > 0.0) & (dx * dx + dy * dy < limit * limit)).any(axis=0)
        return seen


class SeenGrid:
    """Seen space rasterised for a plan, lazily: cells of ``resolution`` [m] in the square of half side ``radius``
    [m] around ``centre`` (x, y) [m]. A cell centre is evaluated by ``seen`` (points (N, 2) -> (N,) bool) the first
    time a query needs it; a point counts as seen when the centres of its cell and of the cell's 8 neighbours are
    (an erosion by one cell: every point of a seen cell lies within one cell of seen centres on all sides).
    :meth:`__call__` looks points up, False outside the square (its border cells included).
    """

    def __init__(self, seen: Callable[[np.ndarray], np.ndarray], centre, radius: float, resolution: float) -> None:
        if not (radius > 0.0 and resolution > 0.0):
            raise ValueError(f'seen grid: radius and resolution must be > 0, got {radius!r}, {resolution!r}')
        self._seen = seen
        self.resolution = float(resolution)
        self.cells = max(3, math.ceil(2.0 * radius / resolution))
        self.origin = np.asarray(centre, dtype=float).reshape(-1)[:2] - 0.5 * self.cells * self.resolution
        self._state = np.full((self.cells, self.cells), -1, dtype=np.int8)  # −1 not evaluated, 0 unseen, 1 seen

    def _evaluate(self, flat: np.ndarray) -> None:
        """Evaluate the cells of flat indices ``flat`` not evaluated yet."""
        state = self._state.reshape(-1)
        todo = np.unique(flat[state[flat] < 0])
        if len(todo):
            i, j = np.divmod(todo, self.cells)
            centres = self.origin + (np.column_stack((i, j)) + 0.5) * self.resolution
            state[todo] = self._seen(centres).astype(np.int8)

    def __call__(self, points) -> np.ndarray:
        """Whether each of ``points`` (N, 2) [m] lies in a seen cell: (N,) bool."""
        cells = np.floor((np.asarray(points, dtype=float).reshape(-1, 2) - self.origin) / self.resolution)
        inner = ((cells >= 1) & (cells < self.cells - 1)).all(axis=1)  # the border's cells lack neighbours
        result = np.zeros(len(cells), dtype=bool)
        if not inner.any():
            return result
        index = cells[inner].astype(np.intp)
        unique, inverse = np.unique(index[:, 0] * self.cells + index[:, 1], return_inverse=True)
        offsets = (np.arange(-1, 2)[:, None] * self.cells + np.arange(-1, 2)[None, :]).reshape(-1)  # (9,)
        neighbourhood = unique[:, None] + offsets[None, :]  # (U, 9)
        self._evaluate(neighbourhood.reshape(-1))
        seen = (self._state.reshape(-1)[neighbourhood] == 1).all(axis=1)  # (U,)
        result[inner] = seen[inverse.reshape(-1)]
        return result


def covered_by_bodies(footprint: Footprint, poses, points) -> np.ndarray:
    """Which of ``points`` (N, 2) [m] lie inside the footprint at one of ``poses`` (K, 3): space the body itself
    stood on (free in a static world). (N,) bool.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(points) == 0 or len(poses) == 0:
        return np.zeros(len(points), dtype=bool)
    return np.asarray((box_norms(footprint, poses, points) <= 1.0).any(axis=0), dtype=bool)
