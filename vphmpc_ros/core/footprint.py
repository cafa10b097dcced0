"""Beyond the paper: the body's exact footprint, an oriented rectangle, tested against obstacle points.

The paper's UGV is a disc of radius R around P_r (§A), and :mod:`vphmpc_ros.core.path_safety` covers the body with
three discs; both are wider than the body (the manta's 0.45 m body becomes a 1.01 m strip in VPH+ and 0.64 m in
the path check), which closes gaps the body fits through. Here the body is what it is: the rectangle
x ∈ [−rear_overhang, length − rear_overhang], |y| ≤ width/2 in base_link (the rear axle's centre, x forward, y
left), every side pushed out by a clearance c. That rectangle holds every point within c of the body (the
Minkowski sum of the body and a disc of radius c) and, at its four corners only, points up to (√2 − 1)·c farther.

- :func:`points_inside`, :func:`signed_distance`: one pose against points.
- :func:`first_contact`, :func:`free_length`: a path of poses (the MPC's rollout) against points: the first pose
  that contains one, and the arc length driven before it.
- :func:`swept_free_length`, :func:`sweep_is_free`: the same for the continuous motion between the poses (the
  swept corridor of a manoeuvre, e.g. the recovery's reverse), exact to a stated tolerance: see
  :func:`swept_free_length`. :func:`arc_poses` gives the poses of a constant-steering arc.

Frames: poses (x, y, θ) [m, m, rad] of base_link and points (x, y) [m] in one world frame (the odometry's).
Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vphmpc_ros.core.scan_arrays import finite_points
from vphmpc_ros.core.vehicle import VehicleParams

RECEDING_TOLERANCE = 1e-3  # [m] with ``receding``: how much deeper a point touched at the start must get to count
DEFAULT_SWEEP_TOLERANCE = 0.01  # [m] :func:`swept_free_length`'s tolerance unless given


@dataclass(frozen=True)
class Footprint:
    """An axis-aligned rectangle in base_link: x ∈ [rear, front], |y| ≤ half_width [m], clearance included."""

    rear: float  # [m] x of the back edge (negative: behind the rear axle)
    front: float  # [m] x of the front edge
    half_width: float  # [m]

    def __post_init__(self) -> None:
        values = (self.rear, self.front, self.half_width)
        if not all(isinstance(v, (int, float, np.floating)) and math.isfinite(v) for v in values):
            raise ValueError(f'footprint: rear, front and half_width must be finite numbers, got {values}')
        if not (self.front > self.rear and self.half_width > 0.0):
            raise ValueError(f'footprint: need front > rear and half_width > 0, got {values}')

    @property
    def centre_x(self) -> float:
        """The x [m] of the rectangle's centre in base_link."""
        return 0.5 * (self.front + self.rear)

    @property
    def half_length(self) -> float:
        """Half the rectangle's length along x [m]."""
        return 0.5 * (self.front - self.rear)

    @property
    def reach(self) -> float:
        """Distance [m] of the rectangle's farthest point (a corner) from base_link."""
        return math.hypot(max(self.front, -self.rear), self.half_width)

    def inflated(self, margin: float) -> Footprint:
        """The rectangle with every side pushed out by ``margin`` [m] (≥ 0)."""
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ValueError(f'footprint margin must be finite and >= 0, got {margin!r}')
        return Footprint(self.rear - margin, self.front + margin, self.half_width + margin)


def body_footprint(length: float, width: float, rear_overhang: float, clearance: float) -> Footprint:
    """The body rectangle x ∈ [−rear_overhang, length − rear_overhang], |y| ≤ width/2 [m] in base_link, each side
    pushed out by ``clearance`` [m] (≥ 0).
    """
    if not (length > 0.0 and width > 0.0 and math.isfinite(rear_overhang)):
        raise ValueError(
            f'body footprint: need length, width > 0 and a finite rear overhang, got {length}, {width}, {rear_overhang}'
        )
    return Footprint(-rear_overhang, length - rear_overhang, 0.5 * width).inflated(clearance)


def vehicle_footprint(vehicle: VehicleParams, clearance: float) -> Footprint:
    """:func:`body_footprint` of a vehicle's body_length, body_width and body_rear_overhang, plus ``clearance`` [m]."""
    return body_footprint(vehicle.body_length, vehicle.body_width, vehicle.body_rear_overhang, clearance)


def _as_poses(poses) -> np.ndarray:
    """(K, 3) float array of poses from (3,) or (K, 3); ValueError for another shape or a non-finite pose (a
    path nobody knows cannot be declared free).
    """
    poses = np.asarray(poses, dtype=float)
    poses = poses.reshape(1, 3) if poses.shape == (3,) else poses
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f'poses must have shape (3,) or (K, 3), got {poses.shape}')
    if not np.isfinite(poses).all():
        raise ValueError('poses must be finite')
    return poses


def centred_body_coordinates(footprint: Footprint, poses: np.ndarray, points: np.ndarray):
    """Each point in each pose's frame, relative to the rectangle's centre: u along x, v along y [m], both
    (K, M) float64, for poses (K, 3) and points (M, 2).
    """
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])  # (K, 1)
    dx = points[None, :, 0] - poses[:, 0:1]  # (K, M)
    dy = points[None, :, 1] - poses[:, 1:2]
    return c * dx + s * dy - footprint.centre_x, c * dy - s * dx


def box_norms(footprint: Footprint, poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """max(|u| / half_length, |v| / half_width) of each point in each pose's centred body frame (see
    :func:`centred_body_coordinates`), (K, M) float32 for poses (K, 3) and points (M, 2) [m]: ≤ 1 inside.

    Why float32 and one matrix product ([x, y, 1] against (2K, 3) weights, u and v stacked): the (K, M) arrays
    are the whole cost, and in float64, or as two arrays, they cost several times more (twice the memory, and
    fresh pages on each call).
    Coordinates are taken relative to the first pose first (in float64), so float32 keeps ~1e-6 m near the path
    wherever the odometry frame's origin is.
    """
    origin = poses[0, :2]
    x, y = poses[:, 0] - origin[0], poses[:, 1] - origin[1]
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    scale_u, scale_v = 1.0 / footprint.half_length, 1.0 / footprint.half_width
    weights_u = np.column_stack((c, s, -(x * c + y * s) - footprint.centre_x)) * scale_u  # (K, 3)
    weights_v = np.column_stack((-s, c, x * s - y * c)) * scale_v
    homogeneous = np.empty((3, len(points)), dtype=np.float32)  # (3, M): x, y relative to the origin, and 1
    homogeneous[0] = points[:, 0] - origin[0]
    homogeneous[1] = points[:, 1] - origin[1]
    homogeneous[2] = 1.0
    both = np.vstack((weights_u, weights_v)).astype(np.float32) @ homogeneous
    np.abs(both, out=both)
    k = len(poses)
    return np.maximum(both[:k], both[k:], out=both[:k])


def _inside(footprint: Footprint, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Closed-rectangle test on centred body coordinates [m] (any shape): the boundary counts as inside."""
    return (np.abs(u) <= footprint.half_length) & (np.abs(v) <= footprint.half_width)


def _signed(footprint: Footprint, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Signed distance [m] to the rectangle of centred body coordinates: the box distance, < 0 inside."""
    du = np.abs(u) - footprint.half_length
    dv = np.abs(v) - footprint.half_width
    outside = np.hypot(np.maximum(du, 0.0), np.maximum(dv, 0.0))
    return outside + np.minimum(np.maximum(du, dv), 0.0)


def points_inside(footprint: Footprint, pose, points) -> np.ndarray:
    """Which of ``points`` (M, 2) [m] the footprint at ``pose`` (x, y, θ) [m, m, rad] contains: (M,) bool, the
    boundary included; False for a non-finite point.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    finite = np.isfinite(points).all(axis=1)
    inside = np.zeros(len(points), dtype=bool)
    u, v = centred_body_coordinates(footprint, _as_poses(pose), points[finite])
    inside[finite] = _inside(footprint, u[0], v[0])
    return inside


def signed_distance(footprint: Footprint, pose, points) -> np.ndarray:
    """Signed distance [m] of ``points`` (M, 2) [m] to the footprint at ``pose`` (3,): (M,), negative inside (minus
    the distance to the nearest side), 0 on the boundary, the Euclidean distance to the rectangle outside.
    NaN for a non-finite point.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    finite = np.isfinite(points).all(axis=1)
    distance = np.full(len(points), math.nan)
    u, v = centred_body_coordinates(footprint, _as_poses(pose), points[finite])
    distance[finite] = _signed(footprint, u[0], v[0])
    return distance


def _near_path(footprint: Footprint, poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The points inside the path's bounding box grown by the footprint's reach [m]: only they can touch."""
    reach = footprint.reach
    px, py = poses[:, 0], poses[:, 1]  # column by column: cheaper than reducing (K, 2) along axis 0
    x, y = points[:, 0], points[:, 1]
    near = (x >= px.min() - reach) & (x <= px.max() + reach) & (y >= py.min() - reach) & (y <= py.max() + reach)
    return points if near.all() else np.compress(near, points, axis=0)


def contacts(footprint: Footprint, poses, points, receding: bool = False) -> np.ndarray:
    """Which poses (K, 3) of a path touch one of ``points`` (M, 2) [m]: (K,) bool.

    With ``receding``, a point the footprint contains at the first pose counts only at the poses where it lies
    deeper (its signed distance lower by :data:`RECEDING_TOLERANCE`) than there: a UGV that touches something
    may move away from it (the recovery's reverse), not further into it.
    """
    poses = _as_poses(poses)
    if len(poses) == 0:
        return np.zeros(0, dtype=bool)
    points = _near_path(footprint, poses, finite_points(points))
    if len(points) == 0:
        return np.zeros(len(poses), dtype=bool)
    norms = box_norms(footprint, poses, points)  # (K, M), <= 1 inside
    start = norms[0] <= 1.0
    deeper = np.zeros(len(poses), dtype=bool)
    if receding and start.any():
        u, v = centred_body_coordinates(footprint, poses, points[start])
        depth = _signed(footprint, u, v)  # (K, m) of the points touched at the start
        deeper = (depth < depth[0] - RECEDING_TOLERANCE).any(axis=1)
        norms[:, start] = np.inf  # these count only where deeper
    return (norms.min(axis=1) <= 1.0) | deeper


def first_contact(footprint: Footprint, poses, points, receding: bool = False) -> int | None:
    """Index of the first of ``poses`` (K, 3) whose footprint contains one of ``points`` (M, 2) [m], None when
    none does (``receding``: see :func:`contacts`).
    """
    touching = contacts(footprint, poses, points, receding)
    return int(np.argmax(touching)) if touching.any() else None


def _free_length_to(poses: np.ndarray, first: int | None) -> float:
    """Arc length [m] of the (x, y) path ``poses`` (K, 3) up to the pose before ``first`` (inf for None)."""
    if first is None:
        return math.inf
    if first == 0:
        return 0.0
    steps = np.hypot(np.diff(poses[:first, 0]), np.diff(poses[:first, 1]))
    return float(steps.sum())


def free_length(footprint: Footprint, poses, points, receding: bool = False) -> float:
    """Arc length [m] along ``poses`` (K, 3) (base_link's path) up to the last pose before the first contact
    (:func:`first_contact`) with ``points`` (M, 2) [m]: 0 when the first pose touches, inf when none does.
    Only the poses are tested, not the motion between them (:func:`swept_free_length` does).
    """
    poses = _as_poses(poses)
    return _free_length_to(poses, first_contact(footprint, poses, points, receding))


def densify(poses, max_step: float, reach: float) -> np.ndarray:
    """``poses`` (K, 3) with poses interpolated linearly in (x, y, θ) inserted, so that no point within ``reach``
    [m] of base_link moves more than ``max_step`` [m] from one pose to the next: (K', 3), K' ≥ K, the given
    poses among them. A body point at distance ρ from base_link moves at most |Δp| + ρ·|Δθ| along the
    interpolated motion of a step (Δp [m], Δθ [rad]), so each step is cut into ⌈(|Δp| + reach·|Δθ|)/max_step⌉.
    θ is unwrapped first: a step from 3.1 to −3.1 rad turns 0.08 rad, not 6.2.
    """
    poses = _as_poses(poses).copy()
    poses[:, 2] = np.unwrap(poses[:, 2])
    if not (max_step > 0.0 and math.isfinite(reach) and reach >= 0.0):
        raise ValueError(f'densify: need max_step > 0 and a finite reach >= 0, got {max_step!r}, {reach!r}')
    if len(poses) < 2:
        return poses
    delta = np.diff(poses, axis=0)
    travel = np.hypot(delta[:, 0], delta[:, 1]) + reach * np.abs(delta[:, 2])  # [m] per step, bound
    pieces = np.maximum(1, np.ceil(travel / max_step)).astype(np.intp)  # (K-1,)
    start = np.repeat(np.arange(len(delta)), pieces)  # the step each new pose lies on
    fraction = (np.arange(pieces.sum()) - np.repeat(np.cumsum(pieces) - pieces, pieces)) / np.repeat(pieces, pieces)
    dense = poses[start] + fraction[:, None] * delta[start]
    return np.vstack((dense, poses[-1:]))


def swept_free_length(
    footprint: Footprint, poses, points, tolerance: float = DEFAULT_SWEEP_TOLERANCE, receding: bool = False
) -> float:
    """Arc length [m] along ``poses`` (K, 3) before the footprint, moving continuously between the poses
    (linear interpolation in x, y, θ), touches one of ``points`` (M, 2) [m]: inf when the whole motion is free.

    Exact to ``tolerance`` t [m]: the poses are densified (:func:`densify`) so that no footprint point moves more
    than 2t between samples, and each sample's footprint is grown by t. Every point the moving footprint sweeps
    lies within t of the footprint at the nearest sample, so it is reported (none missed); a point reported lies
    within √2·t of the swept corridor (the grown rectangle's corners). The length is short by at most 3t (t from
    the growth, 2t from the spacing of the samples), never long.
    ``receding``: see :func:`contacts`.
    """
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise ValueError(f'sweep tolerance must be finite and > 0, got {tolerance!r}')
    grown = footprint.inflated(tolerance)
    return free_length(grown, densify(poses, 2.0 * tolerance, footprint.reach), points, receding)


def sweep_is_free(
    footprint: Footprint, poses, points, tolerance: float = DEFAULT_SWEEP_TOLERANCE, receding: bool = True
) -> bool:
    """Whether the footprint's continuous motion along ``poses`` (K, 3) sweeps none of ``points`` (M, 2) [m]
    (:func:`swept_free_length`); by default ``receding``, as the recovery needs (it backs away from what it
    touches).
    """
    return math.isinf(swept_free_length(footprint, poses, points, tolerance, receding))


def arc_poses(start, curvature: float, length: float, count: int) -> np.ndarray:
    """``count`` ≥ 2 poses (count, 3) of base_link driving ``length`` [m] (negative: reversing) from ``start``
    (x, y, θ) at constant ``curvature`` κ = tan δ / L [1/m] (paper eq. 1 integrated exactly): θ(s) = θ0 + κs,
    x(s) = x0 + (sin θ(s) − sin θ0)/κ, y(s) = y0 − (cos θ(s) − cos θ0)/κ; a straight line for κ = 0.
    """
    x0, y0, theta0 = (float(v) for v in start)
    if count < 2 or not (math.isfinite(curvature) and math.isfinite(length)):
        raise ValueError(f'arc poses: need count >= 2 and a finite curvature and length, got {count}, {curvature}')
    s = np.linspace(0.0, length, count)
    theta = theta0 + curvature * s
    if abs(curvature) < 1e-12:
        x, y = x0 + s * math.cos(theta0), y0 + s * math.sin(theta0)
    else:
        x = x0 + (np.sin(theta) - math.sin(theta0)) / curvature
        y = y0 - (np.cos(theta) - math.cos(theta0)) / curvature
    return np.column_stack((x, y, theta))
