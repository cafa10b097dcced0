"""Beyond the paper: the MPC's predicted path checked against the scan, and the reversing recovery.

VPH+ (§III.A–E) checks straight strips from P_r, but a car-like UGV drives arcs: while it turns towards m at
its minimum turning radius (1.04 m on the manta) its body sweeps space no strip covered, and the paper's speed law
(stop within the free distance along m) does not see it. Two measured failures of the stack without these guards:
the office scenario (the body's side hit a wall while turning at full lock through a door) and the forest (the
UGV stopped 6 cm in front of a trunk, every direction ``blocked``, for the rest of the episode).

- :func:`path_free_length`: the arc length along a predicted path (the MPC's, rolled out at v_r) before the body,
  three discs covering its rectangle, touches a scan point. :func:`path_speed` turns it into a speed limit that
  stops the UGV before that point at a planned deceleration.
- :class:`ReverseRecovery`: a UGV held at rest (VPH+ ``blocked`` or a predicted collision at once) for
  ``delay`` reverses ``distance`` at ``speed`` with the steering *opposite* to the side it wants to turn to, so its
  nose swings towards that side (the back-and-forth turn of a car in a tight spot). Reversing is blind (the laser
  looks forward); it is kept short and only used when the UGV cannot go forward at all.

Pure numpy; frames: world (the odometry's) for poses and points, base_link x forward for the body.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyDiscs:
    """Discs covering the body rectangle: centres on base_link's x axis, one radius."""

    offsets: np.ndarray  # (k,) [m] centre positions along base_link x
    radius: float  # [m] disc radius, clearance included


def body_discs(length: float, width: float, rear_overhang: float, clearance: float, count: int = 3) -> BodyDiscs:
    """``count`` equal discs covering the rectangle x ∈ [−rear_overhang, length − rear_overhang], |y| ≤ width/2
    [m], each inflated by ``clearance`` [m]: centres at the middles of ``count`` equal slices, radius
    √((length/2k)² + (width/2)²) + clearance (the disc through the slice's corners).
    """
    if not (length > 0.0 and width > 0.0 and clearance >= 0.0 and count >= 1):
        raise ValueError(
            f'body discs need length, width > 0, clearance >= 0, count >= 1; got '
            f'{length}, {width}, {clearance}, {count}'
        )
    half_slice = length / (2 * count)  # [m]
    offsets = -rear_overhang + half_slice * (2 * np.arange(count) + 1)
    return BodyDiscs(offsets, math.hypot(half_slice, width / 2) + clearance)


def scan_points_world(ranges: np.ndarray, angles: np.ndarray, pose, laser_x: float, max_distance: float) -> np.ndarray:
    """The scan's obstacle points in the world frame, (K, 2) [m]: finite ranges up to ``max_distance`` [m] only
    (``inf`` is no return, NaN unknown), from a laser ``laser_x`` [m] ahead of base_link at ``pose`` (x, y, θ).
    """
    ranges = np.asarray(ranges, dtype=float)
    angles = np.asarray(angles, dtype=float)
    hit = np.isfinite(ranges) & np.isfinite(angles) & (ranges <= max_distance)
    r, a = ranges[hit], angles[hit]
    x, y, theta = pose
    bx, by = laser_x + r * np.cos(a), r * np.sin(a)  # base_link frame
    c, s = math.cos(theta), math.sin(theta)
    return np.column_stack((x + c * bx - s * by, y + s * bx + c * by))


class PointMemory:
    """The obstacle points of the scans of the last ``distance`` [m] travelled, in the world frame, at most one per
    grid cell of ``resolution`` [m] (the newest point of the cell, as measured, not moved to the cell's centre).

    Why: a 180° laser at the front no longer sees what is beside the body's rear, and a turning car sweeps exactly
    there (measured: the office run's rear side hit a door post seen a second earlier). Forgetting by distance, not
    by time, keeps what a UGV at rest has beside it (measured: after 3 s at rest a time-limited memory had dropped the
    corridor corner the UGV then drove into). Scans are merged into slots of ``slot_length`` [m] of travel, so the
    memory stays ~distance/slot_length scans deep however long the UGV stands. Assumes a static world.
    """

    def __init__(self, distance: float, resolution: float, slot_length: float = 0.1) -> None:
        if not (distance >= 0.0 and resolution > 0.0 and slot_length > 0.0):
            raise ValueError(
                f'point memory: distance >= 0, resolution > 0 and slot_length > 0 needed, got '
                f'{distance}, {resolution}, {slot_length}'
            )
        self.distance, self.resolution, self.slot_length = distance, resolution, slot_length
        self._slots: list[tuple[float, np.ndarray]] = []  # (odometer at the slot's start [m], points (K, 2) [m])

    def add(self, odometer: float, points: np.ndarray) -> None:
        """Remember ``points`` (K, 2) [m] of a scan taken at ``odometer`` [m] (distance travelled), forget the
        slots more than ``distance`` behind it (all of them if the odometer went back).
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        self._forget(odometer)
        if self._slots and odometer - self._slots[-1][0] < self.slot_length:
            start, previous = self._slots.pop()
            self._slots.append((start, self._unique(np.concatenate((points, previous)))))
        else:
            self._slots.append((odometer, self._unique(points)))

    def recall(self, odometer: float, centre, radius: float) -> np.ndarray:
        """The points remembered at ``odometer`` [m] within ``radius`` [m] of ``centre`` (x, y) [m], (M, 2) [m]:
        selecting first keeps the union (and the path check after it) small.
        """
        self._forget(odometer)
        if not self._slots:
            return np.empty((0, 2))
        every = np.concatenate([p for _, p in reversed(self._slots)])  # newest first: _unique keeps the first
        near = (every[:, 0] - centre[0]) ** 2 + (every[:, 1] - centre[1]) ** 2 <= radius * radius
        return self._unique(every[near])

    def _forget(self, odometer: float) -> None:
        self._slots = [(o, p) for o, p in self._slots if 0.0 <= odometer - o <= self.distance + self.slot_length]

    def _unique(self, points: np.ndarray) -> np.ndarray:
        """One point per cell, the first given (callers put the newest first)."""
        cells = np.floor(points / self.resolution).astype(np.int64)
        keys = cells[:, 0] * CELL_KEY_SPAN + cells[:, 1]  # one int64 per cell: a 1-D unique is fast
        _, first = np.unique(keys, return_index=True)
        return points[np.sort(first)]


CELL_KEY_SPAN = 1 << 32  # cells per grid row in the key: |y| / resolution < 2^31 (100 000 km at 5 cm)


def path_free_length(poses: np.ndarray, points: np.ndarray, discs: BodyDiscs, receding: bool = False) -> float:
    """Arc length [m] along ``poses`` (N+1, 3) [m, m, rad] (world, the first the UGV's pose now) before the body
    discs first contain one of ``points`` (K, 2) [m]: the length up to the last pose free of points, 0 when
    the first pose already touches one, ``inf`` when the whole path is free. With ``receding``, a point the body
    touches at the first pose only counts where it comes closer (by 1 mm) than it was there: a stuck UGV may
    back away from what it touches.
    """
    poses = np.asarray(poses, dtype=float)
    # only points within reach of some disc can touch: a box around the path first (cheap), then the pairs
    reach = float(np.max(np.abs(discs.offsets))) + discs.radius
    low, high = poses[:, :2].min(axis=0) - reach, poses[:, :2].max(axis=0) + reach
    points = points[np.all((points >= low) & (points <= high), axis=1)]
    if points.size == 0:
        return math.inf
    cx = poses[:, None, 0] + np.cos(poses[:, None, 2]) * discs.offsets[None, :]  # (N+1, k) disc centres
    cy = poses[:, None, 1] + np.sin(poses[:, None, 2]) * discs.offsets[None, :]
    dx = cx[:, :, None] - points[None, None, :, 0]
    dy = cy[:, :, None] - points[None, None, :, 1]
    nearest = np.sqrt((dx * dx + dy * dy).min(axis=1))  # (N+1, K) to the nearest disc
    inside = nearest <= discs.radius
    if receding:
        inside &= ~inside[0] | (nearest < nearest[0] - RECEDING_TOLERANCE)
    touching = inside.any(axis=1)  # (N+1,)
    if not touching.any():
        return math.inf
    first = int(np.argmax(touching))
    steps = np.hypot(np.diff(poses[: first + 1, 0]), np.diff(poses[: first + 1, 1]))
    return float(steps[:-1].sum()) if first > 0 else 0.0


RECEDING_TOLERANCE = 1e-3  # [m]


def path_speed(free_length: float, deceleration: float) -> float:
    """Speed [m/s] from which the UGV stops within ``free_length`` [m] braking at ``deceleration`` [m/s²]:
    √(2·a·s) (0 for s ≤ 0, inf for s = inf).
    """
    if not free_length > 0.0:
        return 0.0
    return math.sqrt(2.0 * deceleration * free_length)


class RecoveryPhase(enum.Enum):
    """What the recovery is doing."""

    FORWARD = 'forward'  # normal driving (or at rest, counting how long)
    REVERSING = 'reversing'


@dataclass(frozen=True)
class RecoveryParams:
    """Settings of :class:`ReverseRecovery`, validated on construction."""

    delay: float  # [s] at rest with no way forward before reversing
    speed: float  # [m/s] reversing speed (> 0; the command is −speed)
    distance: float  # [m] reversed per recovery

    def __post_init__(self) -> None:
        for name in ('delay', 'speed', 'distance'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f'parameter {name!r} of the recovery: must be a finite number >= 0, got {value!r}')

    @property
    def enabled(self) -> bool:
        """False when ``distance`` or ``speed`` is 0: the UGV only ever brakes."""
        return self.distance > 0.0 and self.speed > 0.0


class ReverseRecovery:
    """When the UGV has had no way forward for ``delay`` seconds of the stamps it is given, it reverses
    ``distance`` metres (measured by its odometry), then tries forward again. Time is the scans' stamps [s].
    """

    def __init__(self, params: RecoveryParams) -> None:
        self.params = params
        self.phase = RecoveryPhase.FORWARD
        self.count = 0  # recoveries started
        self._stuck_since: float | None = None  # [s] stamp since when there was no way forward
        self._start: tuple[float, float] | None = None  # [m] where the reversing began
        self.turn_side = 0.0  # +1 left, −1 right, 0 unknown: where the UGV wants to go

    def reset(self) -> None:
        """Back to forward driving, the stuck time forgotten."""
        self.phase, self._stuck_since, self._start = RecoveryPhase.FORWARD, None, None

    def update(self, stamp: float, position, blocked: bool, turn_side: float) -> bool:
        """One step: ``blocked`` = no way forward now; ``turn_side`` the sign of the wanted turn (used only when
        nonzero); ``position`` (x, y) [m]. Returns True while the UGV should reverse.
        """
        if turn_side != 0.0:
            self.turn_side = math.copysign(1.0, turn_side)
        if not self.params.enabled:
            return False
        if self.phase is RecoveryPhase.REVERSING:
            if self._start is None:  # set together with the phase below; None only if someone broke that
                raise RuntimeError('recovery: reversing without the position where it began')
            if math.dist(position, self._start) < self.params.distance:
                return True
            self.reset()
            return False
        if not blocked:
            self._stuck_since = None
            return False
        if self._stuck_since is None:
            self._stuck_since = stamp
        if stamp - self._stuck_since >= self.params.delay:
            self.phase, self._start, self.count = (
                RecoveryPhase.REVERSING,
                (float(position[0]), float(position[1])),
                self.count + 1,
            )
            return True
        return False

    def reverse_steering_target(self, max_steering_angle: float) -> float:
        """Steering [rad] while reversing: full lock opposite to the wanted turn (nose swings towards it)."""
        return -self.turn_side * max_steering_angle
