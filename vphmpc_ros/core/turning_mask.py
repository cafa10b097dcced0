"""Beyond the paper: the directions a car can actually turn to, VFH+'s masked polar histogram adapted to VPH+.

VPH+ (§III.A–E) admits any direction whose straight strip from P_r is free, as if the UGV could turn on the spot.
A car turns no tighter than its minimum turning radius r_min = L / tan δ_max. VFH+ (Ulrich & Borenstein, "VFH+:
reliable obstacle avoidance for fast mobile robots", ICRA 1998, §3.3 "masked polar histogram") handles this for a
robot whose trajectories are circular arcs: an obstacle that lies in the way of the tightest left (right) turn
blocks every direction to the left (right) of its own bearing, since reaching one of them would take a turn tighter
than the robot can drive, or a path around the far side of the obstacle that a reactive step does not plan.

VFH+'s rule, for a robot disc of radius r_r+s (robot radius plus safety distance) centred on the point that
drives the arcs, turning circles of radius r centred a distance r to the left and right of that point, and the
histogram built from that same point:

- an obstacle O blocks the left circle when |O − c_left| < r + r_r+s, the right one likewise;
- φ_l starts at the heading + π (nothing blocked); for each O whose bearing β lies left of the heading and right of
  φ_l and which blocks the left circle, φ_l = β. φ_r likewise on the right (the blocking obstacle nearest the
  heading in bearing sets the limit, not the farthest);
- a direction is admissible when it lies between φ_r and φ_l through the heading.

The adaptation to a car and to VPH+, and why:

1. **Circle centres on the rear axle line.** A car with the kinematics of eq. (1) turns about a point on its rear
   axle's line; base_link, the rear axle's centre, is the point that drives circles of radius r_min. Obstacle points
   are therefore taken in base_link (x forward, y left) and the circles centred at (0, +r_min) and (0, −r_min).
2. **The body is not a disc around that point.** The body rectangle reaches ahead of base_link, so in a full-lock
   turn its outer front corner sweeps farthest from the centre, at √(front² + (r_min + half_width)²).
   :func:`sweep_safety_radius` gives the R_s for which r_min + R_s is that outer radius: the blocking test
   |O − c| < r_min + R_s is then "O lies within the outer edge of what the body sweeps at full lock" (the same
   for both sides; the body is symmetric). Obstacles nearer the centre than the inner edge block too, as in VFH+:
   the car cannot get between them and the centre.
3. **Bearings from P_r.** VPH+'s histogram is built from P_r, the body centre, ``origin_x`` ahead of base_link
   (not from the point that drives the circles, as in VFH+), so an obstacle's bearing, compared with the beams'
   angles, is measured from P_r too: β = atan2(y, x − origin_x). The left side is y > 0 (bearings in (0, π]),
   the right y < 0; a point on the centre line ahead of P_r (β = 0) belongs to both, so when it blocks both circles
   only straight ahead remains (VPH+'s strip then decides).
4. **The front swings into points just across the centre line** (optional, with ``front``). VFH+ lets an
   obstacle limit only its own side: its robot disc is centred on the turning point, so an obstacle across the
   centre line that blocks a circle is within the robot's radius, a collision anyway. A car's front lies ahead of
   its turning point and, turning left, sweeps forward over what is in front of it: a point ahead of the front
   edge (x > ``front``), just right of the centre line, that blocks the left circle is hit after a few degrees of a
   left turn, and a gentler turn meets it sooner. Such a point limits the left side at straight ahead (φ_l = 0),
   the mirror image the right side. Points across the centre line beside the body (x ≤ front) keep VFH+'s rule:
   a left turn moves the right side away from them (except for the rear overhang's tail swing, 1.5 cm on the
   manta, within its clearance).

5. **The side swings into points beside it** (optional, with ``half_width``). A point beside the body, ahead of the
   rear axle (0 < x ≤ ``front``), on the side of a turn, in the annulus the body sweeps at full lock that way
   (r_min − half_width ≤ |O − c| < r_min + R_s), is met by the body's side: turning about c keeps its distance ρ
   from c while it moves back along the body, and its distance from the centre line shrinks to r_min − ρ ≤
   half_width by the time it passes the rear axle. VFH+'s own-side rule limits that side at the point's bearing
   from P_r, which beside the body is ±90° or more: no limit at all. Here it limits its side at the heading change
   after which the full-lock turn's side meets it (:func:`contact_turn`; the full-lock turn is the one that sweeps
   farthest inwards), as VFH+'s bearing does for a disc robot. Measured: paper_like, the UGV turned at full lock
   round the thin wall's end, which then lay 4 cm inside the path check's clearance beside the rear axle; the
   path check stopped it (and, before ``path_receding``, the recovery reversed). Blocking the whole side instead
   (φ = 0) cost BARN's clutter dearly (barn_1: a timeout after 15 recoveries instead of 9 s).

VPH+'s own admissibility stays as the paper has it; this mask is an extra condition (AND) for the modes that
want it, and leaves ``vph_only`` and the paper's mode unchanged. Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vphmpc_ros.core.footprint import Footprint, vehicle_footprint
from vphmpc_ros.core.obstacle_memory import ObstacleMemory
from vphmpc_ros.core.scan_arrays import finite_points
from vphmpc_ros.core.vehicle import VehicleParams

_ANGLE_TOL = 1e-9  # [rad] a beam exactly at a limit's angle (up to rounding) stays admissible


@dataclass(frozen=True)
class TurningLimits:
    """VFH+'s φ_l and φ_r as bearings from P_r [rad, vehicle frame]: directions in [right, left] are reachable."""

    left: float  # [rad] in [0, π]; π when nothing blocks the left turn
    right: float  # [rad] in [−π, 0]; −π when nothing blocks the right turn


def sweep_safety_radius(footprint: Footprint, min_turning_radius: float) -> float:
    """R_s [m] such that r_min + R_s is the outer radius of the footprint's sweep in a full-lock turn: the distance
    √(front² + (r_min + half_width)²) of the outer front corner from the turning centre (0, ±r_min), minus r_min
    (``front`` ≥ |``rear``| for a car; else the rear corner's distance).
    """
    if not (min_turning_radius > 0.0 and math.isfinite(min_turning_radius)):
        raise ValueError(f'minimum turning radius must be finite and > 0, got {min_turning_radius!r}')
    farthest_x = max(footprint.front, -footprint.rear)
    return math.hypot(farthest_x, min_turning_radius + footprint.half_width) - min_turning_radius


def _checked(points, min_turning_radius: float, safety_radius: float) -> np.ndarray:
    """(M, 2) finite points; ValueError for a bad shape, r_min or R_s (origin and front: :func:`turning_limits`)."""
    if not (min_turning_radius > 0.0 and math.isfinite(min_turning_radius)):
        raise ValueError(f'minimum turning radius must be finite and > 0, got {min_turning_radius!r}')
    if not (safety_radius >= 0.0 and math.isfinite(safety_radius)):
        raise ValueError(f'safety radius must be finite and >= 0, got {safety_radius!r}')
    return finite_points(points)


def blocks_turning_circles(points, min_turning_radius: float, safety_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """VFH+'s blocking test for ``points`` (M, 2) [m] in base_link: (blocks left, blocks right), each (M,) bool,
    |O − (0, ±r_min)| < r_min + R_s with ``min_turning_radius`` r_min [m] and ``safety_radius`` R_s [m].
    """
    return _blocking(_checked(points, min_turning_radius, safety_radius), min_turning_radius, safety_radius)


def _blocking(points: np.ndarray, min_turning_radius: float, safety_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`blocks_turning_circles` of checked points (M, 2) [m]."""
    reach2 = (min_turning_radius + safety_radius) ** 2
    x2 = points[:, 0] ** 2
    blocks_left = x2 + (points[:, 1] - min_turning_radius) ** 2 < reach2
    blocks_right = x2 + (points[:, 1] + min_turning_radius) ** 2 < reach2
    return blocks_left, blocks_right


def turning_limits(
    points,
    min_turning_radius: float,
    safety_radius: float,
    origin_x: float = 0.0,
    front: float | None = None,
    half_width: float | None = None,
) -> TurningLimits:
    """φ_l and φ_r (VFH+ §3.3, adapted: see the module docstring) for obstacle ``points`` (M, 2) [m] in base_link
    (x forward, y left; non-finite rows ignored), ``min_turning_radius`` r_min [m], ``safety_radius`` R_s [m]
    (:func:`sweep_safety_radius` for a footprint), P_r at (``origin_x``, 0) [m] in base_link and, optionally, the
    body's ``front`` edge at x [m] in base_link (``Footprint.front``; None: VFH+'s own-side rule only) and, with
    ``front``, its ``half_width`` [m] (``Footprint.half_width``; None: no rule 5).

    φ_l = the smallest bearing from P_r among the points with y ≥ 0 that block the left circle, 0 if a point with
    y < 0 and x > ``front`` blocks it, π if none; with rule 5 at most the heading change at which a full-lock left
    turn brings the body's side onto a blocking point with y > 0 and 0 < x ≤ ``front`` (:func:`contact_turn`);
    φ_r the mirror image, −π if none.
    """
    points = _checked(points, min_turning_radius, safety_radius)
    if not math.isfinite(origin_x) or (front is not None and not math.isfinite(front)):
        raise ValueError(f'origin_x and front must be finite, got {origin_x!r}, {front!r}')
    blocks_left, blocks_right = _blocking(points, min_turning_radius, safety_radius)
    x, y = points[:, 0], points[:, 1]
    # |bearing| from P_r: atan2 gives -0.0 or -π for y = -0.0, so the sign of y, not of atan2, decides the side
    off_axis = np.abs(np.arctan2(y, x - origin_x))  # [rad] in [0, π]
    ahead = np.zeros(len(points), dtype=bool) if front is None else x > front
    left = _limit(off_axis, blocks_left & (y >= 0.0), blocks_left & (y < 0.0) & ahead)
    right = _limit(off_axis, blocks_right & (y <= 0.0), blocks_right & (y > 0.0) & ahead)
    if half_width is not None and front is not None:  # rule 5: beside the body, ahead of the rear axle
        beside = (x > 0.0) & (x <= front)
        left_side, right_side = blocks_left & beside & (y > 0.0), blocks_right & beside & (y < 0.0)
        left = min(left, contact_turn(x[left_side], y[left_side], min_turning_radius, half_width))
        right = min(right, contact_turn(x[right_side], -y[right_side], min_turning_radius, half_width))
    return TurningLimits(left, -right)


def contact_turn(x: np.ndarray, beside: np.ndarray, min_turning_radius: float, half_width: float) -> float:
    """Rule 5: the smallest heading change ψ* [rad] of a full-lock turn towards points at ``x`` (K,) [m] ahead of
    base_link and ``beside`` (K,) [m] > 0 off the centre line on the turn's side, before the body's side (at
    ``half_width`` [m]) meets one; π if none is met. About the turning centre c, r_min to that side, a point lies
    at ρ = |O − c| and at the angle β0 = atan2(r_min − beside, x) from the axle's line; the turn rotates it on its
    circle towards the body, which it enters through the side b = r_min − half_width at β = asin((r_min −
    half_width)/ρ): ψ* = β − β0 (0 for a point already within the width), for ρ ≥ r_min − half_width (a point
    nearer c is passed outside of).
    """
    if x.size == 0:
        return math.pi
    inner = min_turning_radius - half_width  # [m] radius of the body's side at full lock, on the axle's line
    across = min_turning_radius - beside  # [m]
    rho = np.hypot(x, across)
    met = rho >= inner
    if not met.any():
        return math.pi
    turn = np.arcsin(np.minimum(inner / rho[met], 1.0)) - np.arctan2(across[met], x[met])
    return float(max(turn.min(), 0.0))


def _limit(off_axis: np.ndarray, own_side: np.ndarray, across_ahead: np.ndarray) -> float:
    """|φ| [rad] of one side: 0 if a point across the centre line ahead of the front blocks it, else the
    smallest |bearing| ``off_axis`` (M,) [rad] of the blocking points on its own side, π if none.
    """
    if across_ahead.any():
        return 0.0
    return float(off_axis[own_side].min()) if own_side.any() else math.pi


def admissible_turns(angles, limits: TurningLimits) -> np.ndarray:
    """VFH+'s masked histogram as a mask: beams at ``angles`` (n,) [rad, from P_r, vehicle frame; any
    value, wrapped] with φ_r ≤ θ ≤ φ_l are reachable, (n,) bool; False for a non-finite angle.
    """
    angles = np.asarray(angles, dtype=float)
    with np.errstate(invalid='ignore'):
        wrapped = np.mod(angles + math.pi, 2.0 * math.pi) - math.pi  # [−π, π)
        between = (wrapped >= limits.right - _ANGLE_TOL) & (wrapped <= limits.left + _ANGLE_TOL)
        # straight behind is both +π (reached turning left) and −π (turning right)
        behind = np.abs(wrapped) >= math.pi - _ANGLE_TOL
        return between | (behind & (limits.left >= math.pi - _ANGLE_TOL))


def turning_mask(
    points, angles, min_turning_radius: float, safety_radius: float, origin_x: float = 0.0, front: float | None = None
) -> np.ndarray:
    """The directions among ``angles`` (n,) [rad, from P_r] the car can turn to past the obstacle ``points`` (M, 2)
    [m, base_link]: :func:`admissible_turns` of :func:`turning_limits` (same parameters); (n,) bool.
    """
    return admissible_turns(angles, turning_limits(points, min_turning_radius, safety_radius, origin_x, front))


class TurningGuard:
    """Beyond the paper, for ``vphmpc``'s VPH+: the turning limits (:func:`turning_limits`) of each scan, from its
    points and, with a ``memory``, the points of earlier scans still near the UGV (beside and behind the body,
    where the laser does not look).

    ``footprint`` (base_link, clearance included) and ``min_turning_radius`` r_min [m] give R_s
    (:func:`sweep_safety_radius`); ``laser_x`` [m] places the laser ahead of base_link, ``origin_offset`` [m] P_r
    behind the laser (VPH+'s origin, whose bearings the limits are in).
    """

    def __init__(
        self,
        footprint: Footprint,
        min_turning_radius: float,
        laser_x: float,
        origin_offset: float,
        memory=None,
        beside: bool = True,
    ) -> None:
        self.footprint = footprint
        self.beside = beside  # rule 5 of the module docstring
        self.min_turning_radius = min_turning_radius
        self.safety_radius = sweep_safety_radius(footprint, min_turning_radius)
        self.laser_x = laser_x
        self.origin_x = laser_x - origin_offset  # [m] P_r in base_link
        self.memory = memory  # an ObstacleMemory (world frame) or None

    @classmethod
    def for_vehicle(
        cls,
        vehicle: VehicleParams,
        clearance: float,
        origin_offset: float,
        with_memory: bool = True,
        beside: bool = True,
    ):
        """The guard of ``vehicle``'s body grown by ``clearance`` [m], r_min = L / tan δ_max (eq. 1 at full lock),
        and, ``with_memory``, a memory that keeps every point within the reach of a full-lock turn either way:
        2·r_min + R_s of base_link.
        """
        footprint = vehicle_footprint(vehicle, clearance)
        r_min = vehicle.min_turning_radius  # [m]
        memory = ObstacleMemory(2.0 * r_min + sweep_safety_radius(footprint, r_min)) if with_memory else None
        return cls(footprint, r_min, vehicle.laser_x, origin_offset, memory, beside)

    def limits(self, ranges, angles, pose=None) -> TurningLimits:
        """φ_l, φ_r for a scan (``ranges``, ``angles`` (n,) [m, rad], laser frame, REP 117) taken at ``pose`` (x, y, θ)
        [m, m, rad] of base_link (world frame; needed only with a memory, which it updates).
        """
        ranges = np.asarray(ranges, dtype=float)
        angles = np.asarray(angles, dtype=float)
        hit = np.isfinite(ranges) & np.isfinite(angles)
        r, a = ranges[hit], angles[hit]
        px, py = self.laser_x + r * np.cos(a), r * np.sin(a)  # [m] base_link
        if self.memory is not None and pose is not None:
            x, y, theta = (float(v) for v in pose)
            c, s = math.cos(theta), math.sin(theta)
            self.memory.add(np.column_stack((x + c * px - s * py, y + s * px + c * py)), (x, y))
            reach = self.min_turning_radius * 2.0 + self.safety_radius
            world = self.memory.within((x, y), reach)
            dx, dy = world[:, 0] - x, world[:, 1] - y
            points = np.column_stack((c * dx + s * dy, -s * dx + c * dy))
        else:
            points = np.column_stack((px, py))
        return turning_limits(
            points,
            self.min_turning_radius,
            self.safety_radius,
            self.origin_x,
            self.footprint.front,
            self.footprint.half_width if self.beside else None,
        )
