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
  ``distance`` (:class:`StuckPlaces`), so that VPH+ sees the place from farther back;
- **gives up**: after ``attempts`` recoveries near one place the UGV is ``stuck``: it stops and says so, instead of
  shuttling until the time limit.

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
    STUCK = 'stuck'  # given up: stopped for the rest of the episode


@dataclass(frozen=True)
class RecoveryParams:
    """Settings of :class:`Recovery`, validated on construction."""

    delay: float  # [s] at rest with no way forward before a recovery starts
    speed: float  # [m/s] reversing speed (> 0; the command is −speed)
    distance: float  # [m] retraced by the first recovery at a place; the k-th near it retraces k·distance
    attempts: int = 4  # [-] recoveries near one place before the UGV is stuck; 0 = never stuck
    stuck_radius: float = 0.5  # [m] recoveries starting within this of each other are at one place

    def __post_init__(self) -> None:
        for name in ('delay', 'speed', 'distance', 'stuck_radius'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f'parameter {name!r} of the recovery: must be a finite number >= 0, got {value!r}')
        if isinstance(self.attempts, bool) or not isinstance(self.attempts, int) or self.attempts < 0:
            raise ValueError(f"parameter 'recovery_attempts': must be an integer >= 0, got {self.attempts!r}")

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
    (``level``·``distance`` metres, ``level`` the number of recoveries started near here), then tries forward
    again; after ``attempts`` recoveries near one place it is :attr:`RecoveryPhase.STUCK` for good.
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
        return self.level * self.params.distance

    def end_reversing(self) -> None:
        """Back to forward driving (the retrace is done or cannot go on), the stuck time forgotten."""
        if self.phase is RecoveryPhase.REVERSING:
            self.phase = RecoveryPhase.FORWARD
        self._stuck_since, self._start = None, None

    def update(self, stamp: float, position, blocked: bool) -> RecoveryPhase:
        """One step at ``stamp`` [s] and ``position`` (x, y) [m]; ``blocked`` = no way forward now. Returns the
        phase to act on: REVERSING while the retrace goes on, STUCK once given up, else FORWARD.
        """
        if self.phase is RecoveryPhase.STUCK or not self.params.enabled:
            return self.phase
        if self.phase is RecoveryPhase.REVERSING:
            if self._start is None:  # set together with the phase below; None only if someone broke that
                raise RuntimeError('recovery: reversing without the position where it began')
            if math.dist(position, self._start) < self.target_distance:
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
        if self.params.attempts and self.level > self.params.attempts:
            self.phase = RecoveryPhase.STUCK
            return self.phase
        self.phase, self._start = RecoveryPhase.REVERSING, start
        return self.phase
