"""Follow-the-gap (FTG), the F1TENTH classic, as a baseline controller mode (``controller: ftg``).

Pure core: numpy only; inputs are scan arrays and a few scalars, output a small dataclass.

Sources. The F1TENTH course's "Follow the Gap" lab (University of Pennsylvania, F1TENTH lab 4): preprocess the
ranges (mean over a window, reject high values), find the closest point, put a *safety bubble* around it (every range
inside it set to zero), find the *largest gap* (longest run of consecutive free beams), choose the *best point* of
that gap and steer towards it. Goal-directed selection follows the follow-the-gap method of Sezer and Gokasan
("A novel obstacle avoidance algorithm: Follow the Gap Method", Robotics and Autonomous Systems 60, 2012), whose
final heading blends the gap-centre angle and the goal angle, eq. (8) there:
``phi = (alpha / d_min * phi_gap + beta * phi_goal) / (alpha / d_min + beta)``.

Choices where the descriptions are loose (each is a parameter or documented here, and tested):

- REP 117 preprocessing: ``+inf`` (no return) reads as ``max_range``; ``-inf`` (closer than the sensor's minimum
  range) reads as 0, a real obstacle touching the sensor, so its bubble covers every beam and the vehicle brakes;
  ``NaN`` (erroneous, no information) can never be part of a gap, but is not taken as the nearest point either (a
  single glitch would otherwise blank the whole scan).
- The bubble is *angular*: every beam whose direction passes within ``bubble_radius`` of the nearest point is
  zeroed, i.e. ``|a - a_near| <= asin(bubble_radius / r_near)`` (all beams when ``r_near <= bubble_radius``). The
  lab's "ranges inside the bubble" read literally would keep beams that pass through the bubble and end far behind.
- Smoothing: the lab's moving mean is available (``smoothing_window``) but off by default: a mean dilutes a thin
  obstacle seen by few beams (a BARN pole, 0.15 m across, covers 3 beams of 1 degree at 3 m).
- A beam is free when its preprocessed range exceeds ``gap_threshold``; the lab's "non-zero" would make a wall one
  metre away part of the gap once it is not the nearest point.
- Best point: the gap's *centre* (mean of its first and last beam angles), not its furthest point. With the bubble
  padding only the nearest obstacle, the furthest point may sit next to a gap's edge (cutting corners) and in a forest
  jumps from gap to gap between scans; the centre keeps equal angular room to both edges. With ``use_goal`` the centre
  is blended with the goal bearing by eq. (8) of Sezer and Gokasan and clipped into the gap.
- Goal: classic FTG ignores the goal (``use_goal=False``: the largest gap). With ``use_goal`` (default) the chosen gap
  is, among the gaps *wide enough* for the vehicle (the chord between the two obstacle points bounding it is at least
  ``2 * bubble_radius``), the one whose angular interval is nearest to the goal bearing (0 when it contains it; ties
  go to the larger gap); when no gap is wide enough, the largest gap.
- Steering: the lab steers at the best point's angle. We steer at the bearing of the aim point seen from
  ``base_link`` (the laser sits ``laser_x`` ahead), saturated at ``max_steering_angle``. Speed: ``max_speed`` falling
  linearly to ``min_speed`` at full steering lock (the lab's speed-by-angle schedule, made continuous), capped so the
  vehicle can stop within the free range along the aim beam less ``stop_margin`` and at the goal
  (``v <= sqrt(2 * max_deceleration * d)``). The steering-rate limit is left to the actuator, as in the lab.

Angles are in the laser frame (vehicle orientation, counter-clockwise positive) [rad]; the goal bearing and distance
are measured from ``base_link``. See :func:`ftg_command` for the call shared with
:func:`vphmpc_ros.core.dwa.dwa_command`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from vphmpc_ros.core.scan_arrays import validated_scan

FTG_OK = 'ok'  # a gap was found; the command drives
FTG_BLOCKED = 'blocked'  # no free beam: the command brakes


@dataclass(frozen=True)
class FtgParams:
    """Follow-the-gap settings and the vehicle limits it needs. Validated on construction (``ValueError`` naming
    the parameter).
    """

    max_steering_angle: float = 0.4189  # [rad] steering saturation
    max_speed: float = 2.0  # [m/s] speed when driving straight
    min_speed: float = 0.5  # [m/s] speed at full steering lock
    max_deceleration: float = 4.0  # [m/s^2] braking ability, for the stopping-distance speed cap
    laser_x: float = 0.275  # [m] laser ahead of base_link
    bubble_radius: float = 0.255  # [m] safety bubble around the nearest point (vehicle half width + margin)
    max_range: float = 3.0  # [m] ranges are clipped to this ("reject high values")
    gap_threshold: float = 1.2  # [m] a beam is free when its preprocessed range exceeds this
    smoothing_window: int = 1  # [beams] odd width of the lab's moving mean (1: none, see below)
    use_goal: bool = True  # choose the gap nearest the goal bearing (False: classic largest gap)
    gap_weight: float = 1.0  # [m] alpha of Sezer and Gokasan eq. (8)
    goal_weight: float = 1.0  # [-] beta of Sezer and Gokasan eq. (8)
    stop_margin: float = 0.3  # [m] kept free ahead when capping the speed

    def __post_init__(self) -> None:
        positive = ('max_steering_angle', 'max_speed', 'max_deceleration', 'bubble_radius', 'max_range')
        non_negative = ('min_speed', 'gap_threshold', 'gap_weight', 'goal_weight', 'stop_margin', 'laser_x')
        for name in positive + non_negative:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f'parameter {name!r}: must be a finite number, got {value!r}')
            if name in positive and value <= 0.0:
                raise ValueError(f'parameter {name!r}: must be > 0, got {value}')
            if name in non_negative and value < 0.0:
                raise ValueError(f'parameter {name!r}: must be >= 0, got {value}')
        if self.max_steering_angle >= math.pi / 2:
            raise ValueError(f"parameter 'max_steering_angle': must be < pi/2 rad, got {self.max_steering_angle}")
        if self.min_speed > self.max_speed:
            raise ValueError(f"parameter 'min_speed': {self.min_speed} m/s exceeds max_speed {self.max_speed} m/s")
        if self.gap_threshold >= self.max_range:
            raise ValueError(
                f"parameter 'gap_threshold': must be < max_range ({self.max_range} m), got {self.gap_threshold}"
            )
        window = self.smoothing_window
        if isinstance(window, bool) or not isinstance(window, int) or window < 1 or window % 2 == 0:
            raise ValueError(f"parameter 'smoothing_window': must be an odd integer >= 1, got {window!r}")
        if not isinstance(self.use_goal, bool):
            raise ValueError(f"parameter 'use_goal': must be a bool, got {self.use_goal!r}")
        if self.use_goal and self.gap_weight + self.goal_weight <= 0.0:
            raise ValueError("parameter 'gap_weight': gap_weight + goal_weight must be > 0 with use_goal")

    @classmethod
    def from_vehicle(cls, vehicle, margin: float = 0.1, **overrides) -> FtgParams:
        """Settings for a :class:`vphmpc_ros.core.vehicle.VehicleParams`: its steering, speed and braking limits, its
        laser position and a bubble of half its width plus ``margin`` [m]; ``overrides`` replace any field.
        """
        base = cls(
            max_steering_angle=vehicle.max_steering_angle,
            max_speed=vehicle.max_speed,
            min_speed=min(cls.min_speed, vehicle.max_speed),
            max_deceleration=vehicle.max_deceleration,
            laser_x=vehicle.laser_x,
            bubble_radius=vehicle.half_width + margin,
        )
        unknown = set(overrides) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f'parameter {sorted(unknown)[0]!r}: unknown FTG parameter')
        return replace(base, **overrides)


@dataclass(frozen=True)
class FtgCommand:
    """One follow-the-gap decision. Angles [rad], distances [m], indices into the scan (-1 when none)."""

    steering_angle: float  # [rad] command, |.| <= max_steering_angle
    speed: float  # [m/s] command, >= 0
    status: str  # FTG_OK or FTG_BLOCKED
    heading: float  # [rad] bearing of the aim point from base_link (vehicle frame); NaN when blocked
    aim_angle: float  # [rad] aim direction in the laser frame; NaN when blocked
    aim_range: float  # [m] preprocessed range along the aim beam; 0 when blocked
    gap_start: int  # first beam of the chosen gap
    gap_end: int  # last beam of the chosen gap (inclusive)
    gap_count: int  # number of gaps found
    nearest_index: int  # beam of the bubble's centre
    nearest_range: float  # [m] its range (inf when the scan holds no obstacle within max_range)
    free_ranges: np.ndarray  # (N,) [m] preprocessed ranges after the bubble (0 = not free)


def preprocess_ranges(ranges: np.ndarray, max_range: float, window: int) -> tuple[np.ndarray, np.ndarray]:
    """F1TENTH lab step 1: REP 117 special values, clipping to ``max_range`` [m] and a moving mean of ``window``
    beams (edge beams repeated). ``ranges`` (N,) [m] -> (processed (N,) [m], valid (N,) bool).

    ``+inf`` -> ``max_range``; ``-inf`` -> 0 (an obstacle closer than the minimum range); ``NaN`` -> 0 and
    ``valid = False`` (no information: never free, never the nearest point). ``NaN`` and ``-inf`` beams stay 0 after
    smoothing.
    """
    valid = ~np.isnan(ranges)
    r = np.where(np.isneginf(ranges), 0.0, np.where(valid, ranges, 0.0))
    r = np.minimum(r, max_range)
    if window > 1:
        half = window // 2
        padded = np.pad(r, half, mode='edge')
        r = np.convolve(padded, np.full(window, 1.0 / window), mode='valid')
    return np.where(valid & ~np.isneginf(ranges), r, 0.0), valid


def nearest_beam(processed: np.ndarray, valid: np.ndarray, max_range: float) -> int:
    """F1TENTH lab step 2: index of the nearest valid point, or -1 when no valid beam is below ``max_range`` [m]
    (nothing to put a bubble around). Ties go to the lowest index.
    """
    candidates = np.where(valid, processed, np.inf)
    index = int(np.argmin(candidates))
    return index if candidates[index] < max_range else -1


def apply_bubble(processed: np.ndarray, angles: np.ndarray, nearest: int, bubble_radius: float) -> np.ndarray:
    """F1TENTH lab step 3, the safety bubble: zero every beam whose direction passes within ``bubble_radius`` [m]
    of the nearest point, ``|a - a_near| <= asin(R / r_near)`` (all beams when ``r_near <= R``).
    ``processed``, ``angles`` (N,) -> (N,) [m]; a copy.
    """
    out = processed.copy()
    if nearest < 0:
        return out
    r_near = processed[nearest]
    half_angle = math.pi if r_near <= bubble_radius else math.asin(bubble_radius / r_near)
    out[np.abs(angles - angles[nearest]) <= half_angle + 1e-12] = 0.0
    return out


def find_gaps(free_ranges: np.ndarray, gap_threshold: float) -> np.ndarray:
    """F1TENTH lab step 4: runs of consecutive beams with range > ``gap_threshold`` [m].
    (N,) [m] -> (G, 2) int array of (first, last) beam indices, inclusive, in increasing order.
    """
    free = np.concatenate(([False], free_ranges > gap_threshold, [False]))
    edges = np.flatnonzero(np.diff(free.astype(np.int8)))
    return np.column_stack((edges[0::2], edges[1::2] - 1)).astype(int)


def gap_widths(gaps: np.ndarray, edge_ranges: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Metric width of each gap [m]: the distance between the two obstacle points bounding it, the beams just
    outside the gap (the gap's own first/last beam at the scan's ends). ``gaps`` (G, 2), ``edge_ranges`` (N,) [m]
    (preprocessed, with bubble beams at the bubble's range), ``angles`` (N,) [rad] -> (G,) [m].
    """
    n = len(angles)
    left = np.maximum(gaps[:, 0] - 1, 0)
    right = np.minimum(gaps[:, 1] + 1, n - 1)
    p_left = edge_ranges[left, None] * np.column_stack((np.cos(angles[left]), np.sin(angles[left])))
    p_right = edge_ranges[right, None] * np.column_stack((np.cos(angles[right]), np.sin(angles[right])))
    return np.linalg.norm(p_right - p_left, axis=1)


def choose_gap(
    gaps: np.ndarray, widths: np.ndarray, angles: np.ndarray, goal_bearing: float, min_width: float, use_goal: bool
) -> int:
    """Index of the gap to follow. Classic (``use_goal=False``): the largest (most beams; ties: the first).
    Goal-directed: among gaps at least ``min_width`` [m] wide, the one whose angular interval is nearest the
    ``goal_bearing`` [rad] (ties: the larger); the largest gap when none is wide enough.
    """
    sizes = gaps[:, 1] - gaps[:, 0] + 1
    largest = int(np.argmax(sizes))
    if not use_goal:
        return largest
    wide = np.flatnonzero(widths >= min_width)
    if wide.size == 0:
        return largest
    lo, hi = angles[gaps[wide, 0]], angles[gaps[wide, 1]]
    distance = np.maximum(0.0, np.maximum(lo - goal_bearing, goal_bearing - hi))
    order = np.lexsort((-sizes[wide], distance))
    return int(wide[order[0]])


def aim_angle(gap_lo: float, gap_hi: float, goal_bearing: float, d_min: float, params: FtgParams) -> float:
    """Aim direction in the chosen gap [rad]: its centre, or with ``use_goal`` the blend of Sezer and Gokasan
    eq. (8), ``(alpha/d_min * phi_gap + beta * phi_goal) / (alpha/d_min + beta)`` with ``d_min`` [m] the nearest
    obstacle, clipped into the gap ``[gap_lo, gap_hi]`` [rad].
    """
    centre = 0.5 * (gap_lo + gap_hi)
    if not params.use_goal or not math.isfinite(goal_bearing):
        return centre
    gap_term = params.gap_weight / max(d_min, 1e-6)
    blended = (gap_term * centre + params.goal_weight * goal_bearing) / (gap_term + params.goal_weight)
    return float(np.clip(blended, gap_lo, gap_hi))


def gap_speed(steering_angle: float, free_distance: float, goal_distance: float, params: FtgParams) -> float:
    """Speed [m/s]: ``max_speed`` falling linearly to ``min_speed`` at full lock, capped by
    ``sqrt(2 * max_deceleration * d)`` for the free distance along the aim less ``stop_margin`` and for the goal
    distance (both [m]), so the vehicle can stop in either.
    """
    lock = min(abs(steering_angle) / params.max_steering_angle, 1.0)
    v = params.max_speed - (params.max_speed - params.min_speed) * lock
    for distance in (free_distance - params.stop_margin, goal_distance):
        if math.isfinite(distance):
            v = min(v, math.sqrt(2.0 * params.max_deceleration * max(distance, 0.0)))
    return v


def ftg_command(
    ranges, angles, *, goal_bearing: float, goal_distance: float, speed: float, steering_angle: float, params: FtgParams
) -> FtgCommand:
    """One follow-the-gap step: scan -> steering angle [rad] and speed [m/s].

    ``ranges`` (N,) [m] and ``angles`` (N,) [rad, laser frame] as :func:`vphmpc_ros.core.scan_arrays.validated_scan`;
    ``goal_bearing`` [rad] and ``goal_distance`` [m] of the goal from ``base_link`` in the vehicle frame (NaN
    bearing: no goal, the gap centre is followed; ``inf`` distance: no goal-approach speed cap); ``speed`` [m/s] and
    ``steering_angle`` [rad] now (FTG is memoryless: only a blocked scan uses them, holding the steering angle while
    braking). Raises ``ValueError`` for a malformed scan.
    """
    ranges, angles = validated_scan(ranges, angles)
    processed, valid = preprocess_ranges(ranges, params.max_range, params.smoothing_window)
    nearest = nearest_beam(processed, valid, params.max_range)
    free_ranges = apply_bubble(processed, angles, nearest, params.bubble_radius)
    nearest_range = float(processed[nearest]) if nearest >= 0 else math.inf
    gaps = find_gaps(free_ranges, params.gap_threshold)
    held = float(np.clip(steering_angle, -params.max_steering_angle, params.max_steering_angle))
    if not math.isfinite(held):
        held = 0.0
    if gaps.size == 0:
        return FtgCommand(
            held, 0.0, FTG_BLOCKED, math.nan, math.nan, 0.0, -1, -1, 0, nearest, nearest_range, free_ranges
        )
    edge_ranges = np.where(free_ranges == 0.0, np.minimum(processed, nearest_range), processed)
    widths = gap_widths(gaps, edge_ranges, angles)
    k = choose_gap(gaps, widths, angles, goal_bearing, 2.0 * params.bubble_radius, params.use_goal)
    first, last = int(gaps[k, 0]), int(gaps[k, 1])
    aim = aim_angle(float(angles[first]), float(angles[last]), goal_bearing, nearest_range, params)
    aim_index = first + int(np.argmin(np.abs(angles[first : last + 1] - aim)))
    aim_range = float(free_ranges[aim_index])
    heading = math.atan2(aim_range * math.sin(aim), params.laser_x + aim_range * math.cos(aim))
    steer = float(np.clip(heading, -params.max_steering_angle, params.max_steering_angle))
    v = gap_speed(steer, aim_range, goal_distance, params)
    return FtgCommand(
        steer, v, FTG_OK, heading, aim, aim_range, first, last, len(gaps), nearest, nearest_range, free_ranges
    )
