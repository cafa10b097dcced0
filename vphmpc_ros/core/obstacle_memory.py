"""Beyond the paper: a local memory of obstacle points that forgets by place, not by time or odometer.

A 180° laser at the front does not see beside and behind the body, and a car that turns or reverses sweeps exactly
there. :class:`~vphmpc_ros.core.path_safety.PointMemory` keeps the scans of the last metres *travelled*; a UGV
shuttling back and forth in a tight spot runs that odometer up in place and forgets what is beside it while it is
still there. :class:`ObstacleMemory` keeps a point for as long as it lies within ``radius`` of the UGV, however long
and however far the UGV drives meanwhile, so what matters is where the UGV is, not what it did.

- Points are stored in the world (odometry) frame, at most one per grid cell of ``resolution`` [m]: the newest
  measurement of the cell, as measured (not moved to the cell's centre). A cell seen again is refreshed: its point
  replaced by the new one, its ``seen`` number set to the current scan's.
- Forgetting: every :meth:`ObstacleMemory.add` (and :meth:`ObstacleMemory.forget`) drops the points farther than
  ``radius`` from the UGV's position; beyond ``capacity`` points the farthest go first.
- :func:`default_memory_radius` derives ``radius`` from the kinematics: every point the body can touch in the
  next manoeuvres (a reverse of the recovery's distance, then a turn at minimum radius).
- :func:`virtual_scan` renders remembered points as ranges from an origin (P_r or the laser), for feeding VPH+
  beams beside and behind the UGV that its laser does not have.

Assumes a static world: a point is never removed because the laser later sees through its cell. Pure numpy.
"""

from __future__ import annotations

import math

import numpy as np

from vphmpc_ros.core.footprint import Footprint
from vphmpc_ros.core.scan_arrays import finite_points

DEFAULT_RESOLUTION = 0.05  # [m] grid cell: a wall keeps a point every ≤ 0.05·√2 m, far below the body's width
DEFAULT_CAPACITY = 8192  # [points] bound on the memory (and the work of a query); see ObstacleMemory
CELL_KEY_SPAN = 1 << 32  # cells per grid row in a cell's int64 key: |y| / resolution < 2^31


def default_memory_radius(footprint: Footprint, min_turning_radius: float, recovery_distance: float) -> float:
    """The radius [m] around base_link that holds every point the body can touch in its next manoeuvres: a reverse
    of ``recovery_distance`` d [m] (any steering) followed by a forward turn at the minimum turning radius r_min [m]
    (any angle).

    Derivation: reversing a path of length d moves base_link at most d from where it is. A turn at r_min keeps
    base_link on a circle of radius r_min through its start, so at most its diameter 2·r_min from it. The body
    (clearance included) lies within ρ = ``footprint.reach`` of base_link. Hence every body point stays within
    R_mem = d + 2·r_min + ρ of base_link's position now. The manta (r_min = 0.6 m / tan 30° = 1.039 m, footprint
    x ∈ [−0.20, 0.80], |y| ≤ 0.275 m with a 0.05 m clearance, so ρ = √(0.80² + 0.275²) = 0.846 m) and d = 0.5 m
    give R_mem = 0.5 + 2.078 + 0.846 = 3.42 m.
    """
    if not (min_turning_radius > 0.0 and math.isfinite(min_turning_radius)):
        raise ValueError(f'minimum turning radius must be finite and > 0, got {min_turning_radius!r}')
    if not (recovery_distance >= 0.0 and math.isfinite(recovery_distance)):
        raise ValueError(f'recovery distance must be finite and >= 0, got {recovery_distance!r}')
    return recovery_distance + 2.0 * min_turning_radius + footprint.reach


def cell_keys(points: np.ndarray, resolution: float) -> np.ndarray:
    """One int64 key per grid cell of ``resolution`` [m] for points (M, 2) [m]: (M,)."""
    cells = np.floor(points / resolution).astype(np.int64)
    return cells[:, 0] * CELL_KEY_SPAN + cells[:, 1]


def _distance2(points: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Squared distances (M,) [m²] of ``points`` (M, 2) [m] from ``position`` (2,) [m]: dx² + dy², the value
    ``np.sum((points - position) ** 2, axis=1)`` gives, column by column (a quarter of its time on few rows).
    """
    dx = points[:, 0] - position[0]
    dy = points[:, 1] - position[1]
    return dx * dx + dy * dy


def _members(keys: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """Which of ``keys`` (N,) are in ``sorted_keys`` (M,) (ascending, unique, M ≥ 1): (N,) bool. A binary search of
    each key: cheaper than ``np.isin``, which sorts both arrays together.
    """
    at = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return sorted_keys[at] == keys


def _position(position) -> np.ndarray:
    """(2,) finite position [m]; ValueError otherwise (the memory cannot forget around an unknown place)."""
    position = np.asarray(position, dtype=float).reshape(-1)[:2]
    if position.shape != (2,) or not np.isfinite(position).all():
        raise ValueError(f'the UGV position must be a finite (x, y), got {position!r}')
    return position


def _pose(pose) -> tuple[float, float, float]:
    """(x, y, θ) [m, m, rad] as finite floats; ValueError otherwise (no query around an unknown pose)."""
    values = np.asarray(pose, dtype=float).reshape(-1)
    if values.shape != (3,) or not np.isfinite(values).all():
        raise ValueError(f'the pose must be a finite (x, y, theta), got {pose!r}')
    return float(values[0]), float(values[1]), float(values[2])


class ObstacleMemory:
    """Obstacle points (world frame) kept while within ``radius`` [m] of the UGV, one per grid cell of
    ``resolution`` [m], at most ``capacity`` (the farthest from the UGV dropped first).

    ``capacity`` bounds the memory whatever the surroundings: the default 8192 is over half the cells of the
    manta's 3.42 m disc at 5 cm (π·3.42²/0.05² ≈ 14 700), while surfaces fill few of them (a wall across the whole
    disc takes 2·3.42/0.05 ≈ 137 cells).
    """

    def __init__(self, radius: float, resolution: float = DEFAULT_RESOLUTION, capacity: int = DEFAULT_CAPACITY) -> None:
        if not (math.isfinite(radius) and radius > 0.0 and math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(
                f'obstacle memory: radius and resolution must be finite and > 0, got {radius}, {resolution}'
            )
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise ValueError(f'obstacle memory: capacity must be an integer >= 1, got {capacity!r}')
        self.radius, self.resolution, self.capacity = float(radius), float(resolution), int(capacity)
        self.clear()

    def clear(self) -> None:
        """Forget everything (an episode's reset, or a relocalisation that moves the odometry frame)."""
        self._keys: np.ndarray = np.empty(0, dtype=np.int64)  # (N,) cell keys
        self._points: np.ndarray = np.empty((0, 2))  # (N, 2) [m] world frame
        self._seen: np.ndarray = np.empty(0, dtype=np.int64)  # (N,) the scan number in which each cell was last seen
        self._distance2: np.ndarray | None = None  # (N,) [m²] squared distances of the points from _distance_from
        self._distance_from: tuple[float, float] | None = None  # (x, y) [m] where _distance2 was measured
        self.scans = 0  # add() calls since the last clear()

    def __len__(self) -> int:
        return len(self._keys)

    @property
    def points(self) -> np.ndarray:
        """Every remembered point (N, 2) [m], world frame (a copy)."""
        return self._points.copy()

    @property
    def seen(self) -> np.ndarray:
        """For each of :attr:`points`, the number (1, 2, …) of the :meth:`add` in which it was last seen, (N,)."""
        return self._seen.copy()

    def add(self, points, position) -> None:
        """Remember a scan's obstacle ``points`` (M, 2) [m] (world frame; non-finite rows ignored) seen from
        ``position`` (x, y) [m] of base_link, then forget around that position (:meth:`forget`). A cell already
        remembered takes the new point; within the scan, the first point of each cell is kept; points beyond
        ``radius`` are not stored.
        """
        position = _position(position)
        points = finite_points(points)
        radius2 = self.radius * self.radius  # [m²]
        new_distance2 = _distance2(points, position)
        near = new_distance2 <= radius2
        points, new_distance2 = np.compress(near, points, axis=0), new_distance2[near]
        self.scans += 1
        old_distance2 = self._distance2_from(position)
        keep = old_distance2 <= radius2  # the old points forget() would keep
        if len(points):
            keys, first = np.unique(cell_keys(points, self.resolution), return_index=True)
            refreshed = _members(self._keys, keys)  # refreshed cells leave their old point
            if np.count_nonzero(keep & ~refreshed) + len(keys) > self.capacity:
                # the farthest go first, chosen among every point as forget() sees them: the rare case, done in full
                kept = ~refreshed
                self._set(
                    np.concatenate((self._keys[kept], keys)),
                    np.concatenate((np.compress(kept, self._points, axis=0), points[first])),
                    np.concatenate((self._seen[kept], np.full(len(keys), self.scans, dtype=np.int64))),
                )
                self.forget(position)
                return
            # old points kept in their order, then the new ones (all within the radius): as forget() would leave them
            keep &= ~refreshed
            self._set(
                np.concatenate((self._keys[keep], keys)),
                np.concatenate((np.compress(keep, self._points, axis=0), points[first])),
                np.concatenate((self._seen[keep], np.full(len(keys), self.scans, dtype=np.int64))),
                np.concatenate((old_distance2[keep], new_distance2[first])),
                position,
            )
            return
        self._drop(keep, old_distance2, position)

    def forget(self, position) -> None:
        """Drop the points farther than ``radius`` from ``position`` (x, y) [m], then the farthest beyond
        ``capacity``. No time or distance travelled enters: a UGV that stays near a point keeps it.
        """
        position = _position(position)
        distance2 = self._distance2_from(position)
        keep = distance2 <= self.radius * self.radius
        if np.count_nonzero(keep) > self.capacity:
            nearest = np.argpartition(distance2, self.capacity - 1)[: self.capacity]
            keep = np.zeros_like(keep)
            keep[nearest] = True
        self._drop(keep, distance2, position)

    def within(self, centre, radius: float) -> np.ndarray:
        """The remembered points within ``radius`` [m] of ``centre`` (x, y) [m], (K, 2) [m]."""
        if not radius >= 0.0:
            raise ValueError(f'query radius must be >= 0, got {radius!r}')
        return np.compress(self._distance2_from(_position(centre)) <= radius * radius, self._points, axis=0)

    def _distance2_from(self, position: np.ndarray) -> np.ndarray:
        """Squared distances (N,) [m²] of the points from ``position`` (2,) [m]: those the last change measured
        when it was at the same place (the guards add a scan, then ask what lies around the same pose), else anew.
        """
        if self._distance2 is not None and self._distance_from == (position[0], position[1]):
            return self._distance2
        distance2 = _distance2(self._points, position)
        self._distance2, self._distance_from = distance2, (position[0], position[1])
        return distance2

    def _drop(self, keep: np.ndarray, distance2: np.ndarray, position: np.ndarray) -> None:
        """Keep only the points of the mask ``keep`` (N,), whose squared distances from ``position`` are
        ``distance2`` (N,) [m²].
        """
        if not keep.all():
            self._set(
                self._keys[keep], np.compress(keep, self._points, axis=0), self._seen[keep], distance2[keep], position
            )

    def _set(self, keys, points, seen, distance2=None, position=None) -> None:
        """New contents (N,), (N, 2) [m], (N,), with their squared distances (N,) [m²] from ``position`` (2,) [m]
        when known (None: measured at the next query).
        """
        self._keys, self._points, self._seen = keys, points, seen
        self._distance2 = distance2
        self._distance_from = None if position is None else (position[0], position[1])

    def in_box(self, pose, x_min: float, x_max: float, y_min: float, y_max: float) -> np.ndarray:
        """The remembered points (K, 2) [m, world frame] inside the box x ∈ [x_min, x_max], y ∈ [y_min, y_max]
        [m] of the frame of ``pose`` (x, y, θ) [m, m, rad] (e.g. base_link's: x forward, y left).
        """
        x, y, theta = _pose(pose)
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = self._points[:, 0] - x, self._points[:, 1] - y
        bx, by = c * dx + s * dy, -s * dx + c * dy
        return self._points[(bx >= x_min) & (bx <= x_max) & (by >= y_min) & (by <= y_max)]

    def virtual_scan(self, pose, angles, max_range: float) -> np.ndarray:
        """:func:`virtual_scan` of the remembered points."""
        return virtual_scan(self._points, pose, angles, max_range)


def virtual_scan(points, pose, angles, max_range: float) -> np.ndarray:
    """Ranges (n,) [m] a scanner at ``pose`` (x, y, θ) [m, m, rad] would measure along beams at ``angles`` (n,)
    [rad, its frame, any order] if ``points`` (M, 2) [m, world] were all there is: for each beam, the distance of
    the nearest point whose bearing is nearer to this beam than to any other and within half a beam spacing of it
    (the median spacing of the sorted angles, the last and first beams neighbours across ±π); ``+inf`` (REP 117: no
    return) where no point within ``max_range`` [m] falls on the beam, NaN for a non-finite angle.

    A point is drawn at its beam's angle, off its own bearing by at most half a spacing. ``pose`` is the origin
    the ranges are to be measured from: P_r (the body centre) for VPH+'s histogram, or the laser, whose frame
    :func:`~vphmpc_ros.core.vph.compute_direction` takes. At least two finite angles are needed.
    """
    angles = np.asarray(angles, dtype=float).reshape(-1)
    ranges = np.full(angles.shape, math.inf)
    known = np.isfinite(angles)
    ranges[~known] = math.nan
    if not known.any():
        return ranges
    if np.count_nonzero(known) < 2:
        raise ValueError('virtual scan: at least two finite beam angles are needed (their spacing is the beam width)')
    beam = known.nonzero()[0]
    wrapped = _wrap(angles[beam])
    order = np.argsort(wrapped)
    beam, sorted_angles = beam[order], wrapped[order]
    half_width = 0.5 * float(np.median(np.diff(sorted_angles)))
    if not max_range > 0.0:
        raise ValueError(f'virtual scan: max_range must be > 0, got {max_range!r}')
    points = finite_points(points)
    x, y, theta = _pose(pose)
    dx, dy = points[:, 0] - x, points[:, 1] - y
    distance = np.hypot(dx, dy)
    near = distance <= max_range
    distance, bearing = distance[near], _wrap(np.arctan2(dy[near], dx[near]) - theta)
    # the nearest beam: one of the two sorted angles around the bearing (indices taken cyclically)
    upper = np.searchsorted(sorted_angles, bearing) % len(sorted_angles)
    lower = (upper - 1) % len(sorted_angles)
    off_upper = np.abs(_wrap(bearing - sorted_angles[upper]))
    off_lower = np.abs(_wrap(bearing - sorted_angles[lower]))
    nearest = np.where(off_lower <= off_upper, lower, upper)
    on_beam = np.minimum(off_lower, off_upper) <= half_width * (1.0 + 1e-9)
    np.minimum.at(ranges, beam[nearest[on_beam]], distance[on_beam])
    return ranges


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to [−π, π)."""
    return np.mod(np.asarray(angle, dtype=float) + math.pi, 2.0 * math.pi) - math.pi
