"""Beyond the paper: a recovery that backs out the way the UGV came, escalates, and gives up.

The paper's UGV stops when VPH+ finds no direction. Our first recovery reversed a fixed 0.5 m with opposite lock,
blind (the laser looks forward), and tried again: in dead ends and dense clutter it shuttled in place until the time
limit (built-in suite: u_dead_end, mixed_boxes; BARN: 21 of 50 timeouts), and in BARN every collision happened while
reversing, the rear corner hitting a cylinder nobody had seen (docs/benchmarks, "Where and why the controllers fail").
This recovery:

- **reverses only along the path the body has just swept** (:class:`SweptTrail`, the poses base_link drove
  forward): space the body itself occupied is free in a static world, so it never backs into space neither the
  laser nor the memory has seen. It steers by pure pursuit of the trail in reverse (:func:`reverse_pursuit_steering`),
  within the steering rate limit like any other command;
- **escalates**: the k-th recovery that starts within ``stuck_radius`` of earlier ones retraces k times
  ``distance`` (:class:`StuckPlaces`), at most ``max_distance``, so that VPH+ sees the place from farther back;
- **backs out of a dead end**: while vph_node's local planner has its sub-goal where the UGV cannot drive to
  forward (:func:`way_behind`: behind it, outside VPH+'s ±90° window, or beyond the turning mask's limits), the
  status says ``way_behind`` and the retrace goes on past its distance, up to ``behind_distance``. Measured: in
  the built-in ``u_dead_end`` worlds 4.7-4.9 m deep the retraces of 0.5-2 m left the UGV inside the U, VPH+ led it
  back to the base, and it shuttled until the time limit (``u_dead_end_0_001``: 9 recoveries, a timeout);
- is **seen by VPH+** in the odometry (:class:`StuckObstacles`, in vph_node): the place becomes a virtual obstacle,
  so VPH+ leads elsewhere, and after ``stuck_attempts`` recoveries near one place vph_node reports ``stuck``: the UGV
  stops and says so, instead of shuttling until the time limit.

Pure numpy. Frames: world (the odometry's) for poses (x, y, θ) [m, m, rad] of base_link.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

TRAIL_SPACING = 0.05  # [m] between two poses of the trail (the MPC's step at 1 m/s)
PURSUIT_LOOKAHEAD = 0.3  # [m] along the trail behind the UGV: the point reverse pure pursuit aims at
PASSED_MARGIN = 0.02  # [m] a trail pose less than this behind base_link (x > −margin, base_link frame) is passed


class RecoveryPhase(enum.Enum):
    """What the recovery is doing."""

    FORWARD = 'forward'  # normal driving (or at rest, counting how long)
    REVERSING = 'reversing'  # retracing the trail


@dataclass(frozen=True)
class RecoveryParams:
    """Settings of :class:`Recovery`, validated on construction."""

    delay: float  # [s] at rest with no way forward before a recovery starts
    speed: float  # [m/s] reversing speed (> 0; the command is −speed)
    distance: float  # [m] retraced by the first recovery at a place; the k-th near it retraces k·distance
    max_distance: float = 2.0  # [m] the most one recovery retraces
    stuck_radius: float = 0.5  # [m] recoveries starting within this of each other are at one place
    behind_distance: float = 0.0  # [m] a retrace goes on up to this while the way lies behind; 0 = never

    def __post_init__(self) -> None:
        for name in ('delay', 'speed', 'distance', 'max_distance', 'stuck_radius', 'behind_distance'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f'parameter {name!r} of the recovery: must be a finite number >= 0, got {value!r}')

    @property
    def enabled(self) -> bool:
        """False when ``distance`` or ``speed`` is 0: the UGV only ever brakes."""
        return self.distance > 0.0 and self.speed > 0.0


class SweptTrail:
    """The poses (x, y, θ) base_link drove forward through, oldest first, one every :data:`TRAIL_SPACING` metres,
    at most ``max_length`` metres of them (the oldest dropped first).
    """

    def __init__(self, max_length: float) -> None:
        if not (math.isfinite(max_length) and max_length > 0.0):
            raise ValueError(f'trail length must be finite and > 0, got {max_length!r}')
        self._poses: deque[tuple[float, float, float]] = deque(maxlen=max(2, math.ceil(max_length / TRAIL_SPACING)))

    def __len__(self) -> int:
        return len(self._poses)

    def clear(self) -> None:
        """Forget the trail (a new episode)."""
        self._poses.clear()

    def add(self, pose) -> None:
        """Append ``pose`` (x, y, θ) if it is at least :data:`TRAIL_SPACING` from the newest one."""
        x, y, theta = (float(v) for v in pose)
        if self._poses and math.dist(self._poses[-1][:2], (x, y)) < TRAIL_SPACING:
            return
        self._poses.append((x, y, theta))

    @property
    def poses(self) -> np.ndarray:
        """(K, 3) [m, m, rad], oldest first."""
        return np.array(self._poses, dtype=float).reshape(-1, 3)

    @property
    def length(self) -> float:
        """Arc length [m] of the trail."""
        poses = self.poses
        return float(np.hypot(*np.diff(poses[:, :2], axis=0).T).sum()) if len(poses) > 1 else 0.0

    def pursuit_target(self, pose, lookahead: float = PURSUIT_LOOKAHEAD) -> np.ndarray | None:
        """Drop the newest poses the reversing UGV at ``pose`` has passed (not behind base_link by
        :data:`PASSED_MARGIN`), then return the point (x, y) [m] of the trail to aim at: the newest remaining pose
        at least ``lookahead`` [m] from base_link, else the oldest; None when the trail is used up.
        """
        x, y, theta = (float(v) for v in pose)
        cos_t, sin_t = math.cos(theta), math.sin(theta)
        while self._poses and (self._poses[-1][0] - x) * cos_t + (self._poses[-1][1] - y) * sin_t > -PASSED_MARGIN:
            self._poses.pop()
        if not self._poses:
            return None
        for px, py, _ in reversed(self._poses):
            if math.hypot(px - x, py - y) >= lookahead:
                return np.array([px, py])
        return np.array(self._poses[0][:2])


def reverse_pursuit_steering(pose, target, wheelbase: float, max_steering_angle: float) -> float:
    """Steering angle [rad] that reverses base_link at ``pose`` (x, y, θ) along the circle through ``target``
    (x, y) [m] tangent to the body's axis: κ = 2·y_t/(x_t² + y_t²) with the target in base_link, δ = atan(κ·L)
    clipped to ±``max_steering_angle``. Eq. (1) gives θ̇ = v·tan δ/L, so with v < 0 the same κ as forward
    driving traces the circle backwards (pure pursuit, Coulter 1992, driven in reverse).
    """
    x, y, theta = (float(v) for v in pose)
    dx, dy = float(target[0]) - x, float(target[1]) - y
    local_x = dx * math.cos(theta) + dy * math.sin(theta)
    local_y = -dx * math.sin(theta) + dy * math.cos(theta)
    distance2 = local_x * local_x + local_y * local_y
    if distance2 <= 0.0:
        return 0.0
    curvature = 2.0 * local_y / distance2  # [1/m]
    return float(np.clip(math.atan(curvature * wheelbase), -max_steering_angle, max_steering_angle))


class StuckPlaces:
    """Where recoveries started (x, y) [m], world frame: how many started near a place."""

    def __init__(self, radius: float) -> None:
        self.radius = radius
        self._places: list[tuple[float, float]] = []

    def __len__(self) -> int:
        return len(self._places)

    def clear(self) -> None:
        """Forget every place (a new episode)."""
        self._places.clear()

    @property
    def places(self) -> np.ndarray:
        """(P, 2) [m] in the order they were added."""
        return np.array(self._places, dtype=float).reshape(-1, 2)

    def count_near(self, position) -> int:
        """Recoveries started within ``radius`` of ``position`` (x, y) [m]."""
        return sum(math.dist(p, (float(position[0]), float(position[1]))) <= self.radius for p in self._places)

    def add(self, position) -> int:
        """Record a recovery starting at ``position``; returns how many (this one included) started near it."""
        self._places.append((float(position[0]), float(position[1])))
        return self.count_near(position)


class Recovery:
    """When the UGV has had no way forward for ``delay`` seconds of the stamps it is given, it retraces its trail
    (``level``·``distance`` metres, at most ``max_distance``, ``level`` the number of recoveries started near here),
    then tries forward again.
    """

    def __init__(self, params: RecoveryParams) -> None:
        self.params = params
        self.places = StuckPlaces(params.stuck_radius)
        self.phase = RecoveryPhase.FORWARD
        self.count = 0  # recoveries started
        self.level = 0  # recoveries near the place of the current one (this one included)
        self._stuck_since: float | None = None  # [s] stamp since when there was no way forward
        self._start: tuple[float, float] | None = None  # [m] where the reversing began

    @property
    def target_distance(self) -> float:
        """[m] to retrace in the current recovery."""
        return min(self.level * self.params.distance, self.params.max_distance)

    def end_reversing(self) -> None:
        """Back to forward driving (the retrace is done or cannot go on), the stuck time forgotten."""
        if self.phase is RecoveryPhase.REVERSING:
            self.phase = RecoveryPhase.FORWARD
        self._stuck_since, self._start = None, None

    def update(self, stamp: float, position, blocked: bool, way_behind: bool = False) -> RecoveryPhase:
        """One step at ``stamp`` [s] and ``position`` (x, y) [m]; ``blocked`` = no way forward now; ``way_behind``
        = the way to go lies behind the UGV (:func:`way_behind`). Returns the phase to act on: REVERSING while the
        retrace goes on, else FORWARD.
        """
        if not self.params.enabled:
            return self.phase
        if self.phase is RecoveryPhase.REVERSING:
            if self._start is None:  # set together with the phase below; None only if someone broke that
                raise RuntimeError('recovery: reversing without the position where it began')
            retraced = math.dist(position, self._start)  # [m]
            if retraced < self.target_distance or (way_behind and retraced < self.params.behind_distance):
                return self.phase
            self.end_reversing()
            return self.phase
        if not blocked:
            self._stuck_since = None
            return self.phase
        if self._stuck_since is None:
            self._stuck_since = stamp
        if stamp - self._stuck_since < self.params.delay:
            return self.phase
        start = (float(position[0]), float(position[1]))
        self.count += 1
        self.level = self.places.add(start)
        self.phase, self._start = RecoveryPhase.REVERSING, start
        return self.phase


def way_behind(subgoal_bearing: float, window: float, left: float = math.pi, right: float = -math.pi) -> bool:
    """True when the local planner's sub-goal, at ``subgoal_bearing`` [rad] from P_r (vehicle frame; NaN: none),
    is no direction the UGV can drive to forward: outside VPH+'s window (±``window`` [rad], eq. 14's candidates)
    or beyond the turning mask's limits ``left`` ∈ [0, π] and ``right`` ∈ [−π, 0] [rad] (VFH+'s φ_l, φ_r,
    :mod:`vphmpc_ros.core.turning_mask`: reaching it would take a turn tighter than full lock past an obstacle).
    """
    if not math.isfinite(subgoal_bearing):
        return False
    return not max(-window, right) <= subgoal_bearing <= min(window, left)


REVERSING_SPEED = 0.05  # [m/s] measured speed below −this: the UGV is reversing (a recovery)


class StuckObstacles:
    """Beyond the paper, for ``vphmpc``'s VPH+: where the UGV got stuck, as virtual obstacles, so that VPH+ does not
    lead it back there after a recovery.

    VPH+ sees only the scan: after the recovery has retraced the path, the scan from a few decimetres back looks like
    the one that led the UGV in, and VPH+ chooses the same way again (measured: BARN and built-in dead ends, the
    recovery shuttling until the time limit). VPH+ is told nothing by mpc_node; it sees the recovery in the odometry:
    when the UGV starts reversing (speed below −:data:`REVERSING_SPEED` after not), :meth:`observe` marks the point
    ``front`` [m] ahead of base_link (the front of the body, where it was blocked) and :meth:`ranges` shortens
    every beam that meets a disc of ``radius`` [m] around a marked point, as if an obstacle stood there. The marks
    stay for the episode (at most ``capacity``, the oldest dropped first). The UGV is :attr:`stuck` after
    ``attempts`` recoveries that began within ``place_radius`` [m] of one another (base_link positions; 0: never),
    or once it has stayed within ``place_radius`` of one place for ``timeout`` [s] of stamps (0: never; a
    recovery that finds no way back, or a UGV that creeps in place, reverses too little to be counted), or after
    ``futile`` recoveries begun at any places without the goal distance getting ``progress`` [m] shorter than it
    was when the first of them began (0: never; measured: BARN, after the retraces backed out of dead ends, the
    worlds still failed shuttled between places up to 1.5 m apart, 6-12 recoveries until the 100 s limit, while
    every reached episode needed at most 4); without ``marks`` only these counts are kept (no virtual obstacles).
    """

    def __init__(
        self,
        front: float,
        radius: float,
        attempts: int = 0,
        place_radius: float = 0.5,
        capacity: int = 32,
        marks: bool = True,
        timeout: float = 0.0,
        futile: int = 0,
        progress: float = 1.0,
    ) -> None:
        if not (math.isfinite(front) and math.isfinite(radius) and radius > 0.0):
            raise ValueError(f'stuck obstacles: need a finite front and a radius > 0, got {front!r}, {radius!r}')
        self.front, self.radius, self.attempts, self.marks = front, radius, attempts, marks
        self._points: deque[tuple[float, float]] = deque(maxlen=capacity)
        self.places = StuckPlaces(place_radius)
        self._reversing = False
        self.stuck = False  # given up: the status says so for the rest of the episode
        self.timeout = timeout  # [s]
        self._anchor: tuple[float, float, float] | None = None  # (x [m], y [m], stamp [s]) where the UGV stays
        self.futile, self.progress = futile, progress  # [-], [m]
        self.futile_count = 0  # recoveries begun since the goal distance last got ``progress`` shorter
        self._reference = math.inf  # [m] the goal distance when the first of them began
        self._closest = math.inf  # [m] the shortest goal distance since

    def __len__(self) -> int:
        return len(self._points)

    @property
    def points(self) -> np.ndarray:
        """The marked points (P, 2) [m], world frame, oldest first."""
        return np.array(self._points, dtype=float).reshape(-1, 2)

    def clear(self) -> None:
        """Forget every mark (a new episode)."""
        self._points.clear()
        self.places.clear()
        self._reversing = False
        self.stuck = False
        self._anchor = None
        self.new_goal()

    def new_goal(self) -> None:
        """Progress counts towards a new goal: the futile recoveries and the goal distances are forgotten."""
        self.futile_count, self._reference, self._closest = 0, math.inf, math.inf

    def observe(self, pose, speed: float, stamp: float | None = None, goal_distance: float = math.nan) -> None:
        """The odometry of a scan at ``stamp`` [s]: base_link ``pose`` (x, y, θ) [m, m, rad] and forward ``speed``
        [m/s]; ``stamp`` None while the UGV is not meant to move (no goal, or at it); ``goal_distance`` [m] from
        base_link to the goal (NaN: unknown, no progress counted).
        """
        if math.isfinite(goal_distance):
            self._closest = min(self._closest, goal_distance)
            if self._closest <= self._reference - self.progress:  # progress: the recoveries so far were not futile
                self.futile_count, self._reference = 0, math.inf
        x, y = float(pose[0]), float(pose[1])
        if stamp is None:  # the UGV is not meant to move (no goal, or at it): no time at one place counts
            self._anchor = None
        elif self.timeout > 0.0:
            anchor = self._anchor
            if anchor is None or math.dist((x, y), anchor[:2]) > self.places.radius or stamp < anchor[2]:
                self._anchor = (x, y, stamp)
            elif stamp - anchor[2] >= self.timeout:
                self.stuck = True
        reversing = speed < -REVERSING_SPEED
        if reversing and not self._reversing:
            x, y, theta = (float(v) for v in pose)
            if self.marks:
                self._points.append((x + self.front * math.cos(theta), y + self.front * math.sin(theta)))
            if self.places.add((x, y)) > self.attempts > 0:
                self.stuck = True
            if self.futile_count == 0:
                self._reference = self._closest
            self.futile_count += 1
            if self.futile_count >= self.futile > 0:
                self.stuck = True
        self._reversing = reversing

    def ranges(self, ranges, angles, laser_pose) -> np.ndarray:
        """``ranges`` (n,) [m] of beams at ``angles`` (n,) [rad, laser frame] from a laser at ``laser_pose``
        (x, y, θ) [m, m, rad, world], each shortened to its first meeting with a marked disc: along a beam of unit
        direction u from the laser L, a disc of centre c meets it at t = (c − L)·u − √(ρ² − d²) where
        d² = |c − L|² − ((c − L)·u)² ≤ ρ² and t > 0. A disc that holds the laser is ignored (the UGV is at the place
        again: VPH+ must still see). A copy; the input is returned unchanged without marks.
        """
        ranges = np.asarray(ranges, dtype=float)
        if not self._points:
            return ranges
        x, y, theta = (float(v) for v in laser_pose)
        offsets = self.points - (x, y)  # (P, 2)
        distance2 = np.einsum('ij,ij->i', offsets, offsets)
        outside = distance2 > self.radius * self.radius
        if not outside.any():
            return ranges
        offsets, distance2 = offsets[outside], distance2[outside]
        world = theta + np.asarray(angles, dtype=float)  # (n,)
        along = np.cos(world)[:, None] * offsets[:, 0] + np.sin(world)[:, None] * offsets[:, 1]  # (n, P)
        miss2 = distance2[None, :] - along * along
        with np.errstate(invalid='ignore'):
            meet = along - np.sqrt(np.maximum(self.radius * self.radius - miss2, 0.0))
        hits = (miss2 <= self.radius * self.radius) & (along > 0.0)
        nearest = np.where(hits, meet, np.inf).min(axis=1)  # (n,)
        shortened = ranges.copy()
        closer = nearest < np.where(np.isnan(shortened), np.inf, shortened)
        shortened[closer] = nearest[closer]
        return shortened
