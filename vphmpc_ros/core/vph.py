"""VPH+ (enhanced vector polar histogram, paper §III.A–E): one laser scan + the goal -> a desired direction.

A pure numpy core: no rclpy, no message types. Arrays in, arrays and small dataclasses out. Call
:func:`compute_direction`; each of the paper's five steps is also a function of its own, named after the step:

====================  ===========================  ======================================================
paper                 function                     output
====================  ===========================  ======================================================
REP 117 input         :func:`interpret_ranges`     d_i [m], which beams are obstacle points, which are known
§A, eqs. (8)–(10)     :func:`reachable_distances`  D_i [m], the distance the UGV can travel along beam i
§B, eq. (11)          :func:`cluster_blocks`       blocks of obstacle points (beam index ranges)
§B, Fig. 3            :func:`merge_blocks`         blocks after merging those the UGV cannot pass between
§C                    :func:`symbol_function`      B(i) in {0, 1}: 0 on concave blocks
§B-§C, as printed     :func:`symbol_blocks`        blocks and B in the paper-literal variant (see below)
§D, eq. (12)          :func:`safe_distance`,       D_safe [m] from the speed; H(i) in {0, 1}
                      :func:`threshold_function`
§E, eqs. (13)–(14)    :func:`cost_function`        C(i) [m]
§E, eq. (15)          :func:`select_direction`     m = argmax C, or none
====================  ===========================  ======================================================

Frame and conventions
---------------------
Everything is in the laser frame: the laser sits on the vehicle's centre line, so its x axis is the vehicle's
heading. Beam angles are radians, 0 straight ahead, counter-clockwise positive; ranges and distances are metres.
The paper's UGV position P_r is the point VPH+ plans from, ``origin_offset`` behind the laser on its axis (vph_node's
default: the body centre; 0 puts it at the laser), and the UGV is the disc of radius R around it (§A): every beam's
point is first seen from P_r (:func:`recentre`), and the goal's bearing, distance and tolerance are measured from
P_r. Beams are used in the order given (a ``LaserScan`` orders them by angle); "adjacent" means consecutive
indices, and the scan is an open sequence (no wrap-around, even for a 360° scanner).

How the terse parts of the paper are read here (every ambiguity, and the choice made)
------------------------------------------------------------------------------------
Input (REP 117).
    ``+inf`` (no return) is free space up to ``range_max`` and not an obstacle point; ``-inf`` (an object closer
    than ``range_min``) is an obstacle point at ``range_min``; ``NaN`` is an unknown beam: no obstacle point, never
    chosen. Finite values above ``range_max`` are read as ``+inf``; finite values below ``range_min`` are read as
    ``NaN`` (drivers use 0 for failed returns; a real too-close object is ``-inf`` under REP 117). A beam whose
    angle is not finite is unknown too.
§A, eqs. (8)–(9).
    α_ij = θ_j − θ_i (wrapped); eq. (9)'s ``sin(y_ij)`` is read as sin|α_ij|, so s_ij = d_j·sin|α_ij| is the
    distance of O_j from the line P_rO_i and d_j·cos α_ij the position of its projection M along it. Only obstacle
    points in front of the UGV along direction i (|α_ij| < 90°) are considered; the others cannot block it. Then
    d'_ij = d_j·cos α_ij when s_ij ≤ R and d_j·cos α_ij ≤ d_i, else d_i (the second case of (8) keeps d_i when the
    projection lies beyond O_i), so min_j d'_ij = min(d_i, min{d_j·cos α_ij : s_ij ≤ R, |α_ij| < 90°}).
§A, eq. (10).
    D_i = min_j d'_ij − R, clipped at 0 (a negative reachable distance means "cannot move along i at all").
    R is the half-width of the strip the UGV sweeps along direction i and the margin it keeps at its end. The paper
    calls R "the minimum radius of the UGV": read as the radius of the smallest circle containing the body. For
    the manta (0.9 m × 0.45 m) that is √(0.45² + 0.225²) = 0.503 m, the default: a 1.0 m strip for a 0.45 m body,
    which leaves 0.28 m per side for the body's off-tracking behind the laser in turns.
§B, eq. (11).
    The printed (11) lost its squares: it is the law of cosines, d_{i,i+1} = √(D_i² + D_{i+1}² − 2·D_i·D_{i+1}·cos γ),
    on the *modified* distances D (as printed), with γ the actual angle between the two beams. A beam is an
    obstacle point when D_i < L (L, the rolling-window radius); consecutive obstacle points with
    d_{i,i+1} < R_Thr = R + 2Δd form one block. A non-obstacle beam always ends a block.
§B, Fig. 3 (merging).
    Generalised: whenever the distance between the last point of a block and the first point of any later block is
    below R_Thr, those two blocks and every block between them become one block spanning the whole index range
    (the gap beams inside it included). This gives each case of Fig. 3 (Δd1: obs1–obs3, Δd2: obs1–obs2,
    Δd3: obs2–obs3). Note that R_Thr = R + 2Δd is the paper's threshold; the UGV needs a gap of 2R, so choose
    Δd ≥ R/2 (the default Δd = 0.3 m gives R_Thr = 1.10 m > 2R = 1.01 m).
§C (symbol function; Fig. 4 is missing).
    A block's neighbour on each side is the beam just outside its end: the end of the adjacent block when that beam
    is an obstacle point, otherwise "no obstacle inside the window", which counts as a neighbour at distance L; the
    edges of the scan and unknown beams count as L too. A block is concave when *both* its first point is nearer
    than its left neighbour and its last point is nearer than its right neighbour (strictly): it stands in front of
    its surroundings, a dip in the polar histogram. B(i) = 0 for every beam of the index range of a concave block
    (merged gap beams included), B(i) = 1 everywhere else. Beyond the paper, beams whose D reaches the goal's
    distance keep B(i) = 1 (a goal in front of a concave block is not behind the trap).
§D, eq. (12).
    D_safe = v²/(2·a_brake) + |v|·t_react + margin with v the UGV's current speed (its magnitude: VPH+ only plans
    forward); H(i) = 1 where D_i > D_safe (strictly), 0 elsewhere and on unknown beams.
§E, eqs. (13)–(14).
    hg_i = |θ_i − goal bearing| and ho_i = |θ_i − current heading| = |θ_i| (the heading is 0 in this frame), both
    wrapped to [0, π] [rad]. The paper only asks k1, k2, k3 to be nonzero with k1 > k2; here k1 > k2 > 0 and k3 > 0,
    so S(i) ≥ k3 > 0 [1]. C(i) = B(i)·H(i)·D̂_i / S(i) [m] with D̂_i = min(D_i, L): without the cap an 80 m free beam
    would outweigh the goal. Beams beyond ``max_direction_angle`` (a 270° scanner's rear beams) and unknown beams
    get C = 0; they still count as obstacles in §A–§C.
§E, eq. (15).
    m = argmax C over beams with C > 0; no such beam is the *blocked* status. Ties (within a relative 1e-9) go to
    the beam nearest the goal direction, then to the one nearest the current heading, then to the lower index.
Goal.
    No goal (``None`` or a non-finite bearing or distance) gives the *no_goal* status and C = 0; a goal within
    ``goal_tolerance`` of P_r gives *goal_reached*. In both, and when blocked, there is no direction.

Paper-literal variant (``VphParams.variant = 'paper'``, the ``paper`` controller).
    The readings above of §B, §C and §E (the ``'ours'`` variant, the default) go beyond the printed text in three
    ways that change the chosen direction: the clustering and merging run on D, which §A already shrank by R, so R
    counts twice in the gaps between blocks; a beam whose D reaches L (a free beam), or the goal's distance, keeps
    B = 1 inside a concave block; and D is capped at L in eq. (13). With them a gap's width against R_Thr decides
    nothing a reader of §B would expect: ``puffed_distance`` barely changes the chosen direction. The paper-literal
    variant does what §B-§E print, with no exemption: the obstacle points are the returns with D_i < L; they are
    clustered (eq. 11) and merged (Fig. 3) on the raw points (d_i, θ_i) seen from P_r, so that a gap between two
    blocks is merged exactly when its physical width is below R_Thr = R + 2Δd; a block is concave when both its
    ends are nearer than the facing ends of the adjacent blocks (:func:`paper_symbol_function`; a side without a
    block counts as +inf); B = 0 over the whole index range of a concave block, gap beams included; eq. (13) uses
    D uncapped. §A, §D and eq. (15) are the same in both variants.

Smaller readings.
    §A's text says the LRF scans "every other degree from 0 to 180" but numbers the directions i = 0…180: read as
    181 beams 1° apart (Section IV agrees). The rolling-window radius L of §B is not the wheelbase L of eq. (4).
    D̂ is capped at L only, not at the goal distance. ho is measured from the current heading, as eq. (14)'s text
    says (not from the previously chosen direction, as in some VPH variants).

Speed.
    §A is vectorised over beam pairs, never looping over beams in Python. Seen from P_r behind the laser (the
    node's default), the strip test s_ij ≤ R is one comparison of the projection d_j·cos α_ij, computed from the
    points' coordinates without trigonometry, with √(d_j² − R²) (:func:`_strip_bounds`), in float64; the wide and
    the narrow strip of :func:`strip_distances` share one evaluation of the pairs, the narrow one only on the
    beams where it can decide something (:class:`_NarrowNeed`, about a tenth of them). Few pairs (the paper's 181
    beams) are one matrix product (:func:`_all_pairs_nearest`); otherwise a point O_j can only block the directions
    within asin(R/d_j) of its own, so far points are evaluated in a band of neighbouring directions and near ones
    over the few tiles of directions where they can still shorten D (:func:`_sorted_nearest` explains the bounds),
    over the beams sorted by angle. Seen from the laser (``origin_offset`` 0) the beams are evenly spaced and the
    band's trigonometry is computed once per scanner (float32 pair arithmetic, relative error ~1e-7). Every
    evaluation gives the literal double loop's result over (i, j); chunks keep temporaries small (freshly mapped
    memory costs more page faults than arithmetic). §B's merge and §C's concave test loop over the blocks in
    Python when they are few (numpy's call overhead dominates tiny arrays). ``tools/bench_vph.py``
    (``make bench-vph``) times it with vph_node's defaults.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.status import VphState
from vphmpc_ros.core.turning_mask import TurningLimits, admissible_turns

VPH_VARIANTS: tuple[str, ...] = ('ours', 'paper')  # VphParams.variant: the default first
_TIE_RTOL = 1e-9  # [1] relative tolerance under which two costs are a tie (eq. 15)
_ANGLE_TOL = 1e-6  # [rad] slack on max_direction_angle, so a +-90 deg beam built as angle_min + i*inc counts


@dataclass(frozen=True)
class VphParams:
    """Tuning of VPH+. Defaults suit the paper's manta; field names are vph_node's parameter names.

    Raises ``ValueError`` naming the parameter when a value is out of its domain.
    """

    robot_radius: float = 0.503  # [m] R, minimum radius of the UGV (eqs. 8-10)
    puffed_distance: float = 0.3  # [m] Δd, R_Thr = R + 2Δd (§B)
    window_radius: float = 5.0  # [m] L, rolling-window radius (§B), also caps D in the cost (§E)
    brake_deceleration: float = 2.0  # [m/s^2] a_brake in D_safe (§D)
    reaction_time: float = 0.2  # [s] t_react in D_safe (§D)
    safety_margin: float = 0.2  # [m] margin in D_safe (§D)
    k1: float = 1.0  # [1/rad] weight of the goal deviation hg (eq. 14)
    k2: float = 0.5  # [1/rad] weight of the heading deviation ho (eq. 14)
    k3: float = 0.5  # [1] constant of S (eq. 14)
    max_direction_angle: float = math.pi / 2  # [rad] directions with |θ| above this are never chosen
    goal_tolerance: float = 0.25  # [m] goal within this distance of P_r: goal_reached
    origin_offset: float = 0.0  # [m] P_r this far behind the laser on its axis (0: P_r is the laser)
    k_previous: float = 0.0  # [1/rad] beyond the paper: weight of the deviation hp from the previous
    #   direction in S (VFH+'s hysteresis term); 0 is the paper's eq. (14)
    variant: str = 'ours'  # 'ours': §B-§E as read above, with its exemptions; 'paper': §B-§E as printed, see the
    #   module docstring's "Paper-literal variant"
    strip_half_width: float | None = None  # [m] beyond the paper: half-width of eq. (8)'s strip through gaps, the
    #   margin at its end and R_Thr staying R (see :func:`strip_distances`); None: R, the paper's

    def __post_init__(self) -> None:
        for name in ('robot_radius', 'window_radius', 'brake_deceleration', 'k1', 'k2', 'k3', 'max_direction_angle'):
            _require(name, getattr(self, name), lambda v: v > 0.0, 'must be > 0')
        for name in (
            'puffed_distance',
            'reaction_time',
            'safety_margin',
            'goal_tolerance',
            'origin_offset',
            'k_previous',
        ):
            _require(name, getattr(self, name), lambda v: v >= 0.0, 'must be >= 0')
        _require('max_direction_angle', self.max_direction_angle, lambda v: v <= math.pi, 'must be <= pi')
        if self.strip_half_width is not None:
            _require(
                'strip_half_width', self.strip_half_width, lambda v: 0.0 < v <= self.robot_radius, 'must be in (0, R]'
            )
        if self.variant not in VPH_VARIANTS:
            raise ValueError(f"parameter 'variant' must be one of {VPH_VARIANTS}, got {self.variant!r}")
        if not self.k1 > self.k2:
            raise ValueError(
                f"parameter 'k1' must be greater than 'k2' (paper eq. 14: k1 > k2), got k1={self.k1}, k2={self.k2}"
            )
        if not self.window_radius > self.robot_radius:
            raise ValueError(
                f"parameter 'window_radius' must be greater than 'robot_radius', "
                f'got {self.window_radius} <= {self.robot_radius}'
            )

    @property
    def cluster_threshold(self) -> float:
        """R_Thr = R + 2Δd [m]: obstacle points closer than this belong to one block (§B)."""
        return self.robot_radius + 2.0 * self.puffed_distance


def _require(name: str, value: float, ok, what: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
        raise ValueError(f'parameter {name!r} {what} and finite, got {value!r}')


@dataclass(frozen=True)
class PolarScan:
    """One laser scan as arrays: what :func:`compute_direction` needs from a ``LaserScan``."""

    ranges: np.ndarray  # (n,) [m] raw ranges, REP 117 (+inf miss, -inf too close, NaN unknown)
    angles: np.ndarray  # (n,) [rad] beam angles in the laser frame
    range_min: float  # [m]
    range_max: float  # [m]


@dataclass(frozen=True)
class VphResult:
    """Everything VPH+ computed for one scan; arrays have one entry per beam (n,)."""

    status: VphState  # OK, BLOCKED, NO_GOAL or GOAL_REACHED
    direction: float | None  # [rad] chosen direction m in the laser frame (eq. 15); None unless OK
    direction_index: int | None  # beam index of m; None unless OK
    free_distance: float  # [m] D along m, 0 when there is no direction
    reachable: np.ndarray  # (n,) [m] D_i (eq. 10); NaN on unknown beams, may be +inf
    blocks: np.ndarray  # (k, 2) int, inclusive [first, last] beam index of each block after merging (§B)
    symbol: np.ndarray  # (n,) uint8, B(i) (§C)
    threshold: np.ndarray  # (n,) uint8, H(i) (eq. 12)
    cost: np.ndarray  # (n,) [m] C(i) (eq. 13), 0 where not admissible
    safe_distance: float  # [m] D_safe (§D)
    goal_bearing: float  # [rad] from P_r, NaN without a goal
    goal_distance: float  # [m] from P_r, NaN without a goal
    angles: np.ndarray  # (n,) [rad] direction of each beam's point seen from P_r (= the input angles when
    #   origin_offset is 0); ``direction`` is one of them


def _angle_magnitude(angle: np.ndarray) -> np.ndarray:
    """|wrap(angle)| [rad] in [0, π] (the sign of ±π does not matter here)."""
    return np.abs(np.mod(angle + math.pi, 2.0 * math.pi) - math.pi)


def goal_in_laser_frame(
    base_x: float, base_y: float, base_yaw: float, laser_x: float, goal_x: float, goal_y: float
) -> tuple[float, float]:
    """Bearing [rad, laser frame, (−π, π]] and distance [m] of an odom-frame goal from the laser.

    The laser sits ``laser_x`` [m] ahead of ``base_link`` on the centre line; ``base_x``, ``base_y`` [m] and
    ``base_yaw`` [rad] are the pose of ``base_link`` in odom, ``goal_x``, ``goal_y`` [m] the goal in odom.
    """
    laser_px = base_x + laser_x * math.cos(base_yaw)
    laser_py = base_y + laser_x * math.sin(base_yaw)
    dx, dy = goal_x - laser_px, goal_y - laser_py
    return wrap_angle(math.atan2(dy, dx) - base_yaw), math.hypot(dx, dy)


class _BeamGeometry:
    """Constants of one angle array (n,) [rad], computed once: a scanner's angles repeat scan after scan."""

    def __init__(self, angles: np.ndarray) -> None:
        self.size = angles.size
        self.all_finite = bool(np.isfinite(angles).all())
        # non-finite angles give NaN (never chosen); the context costs more than the arithmetic on 181 beams
        with contextlib.nullcontext() if self.all_finite else np.errstate(invalid='ignore'):
            self.heading_offset = _angle_magnitude(angles)  # ho_i = |θ_i| [rad] (eq. 14)
            self.cos_step = np.cos(angles[1:] - angles[:-1])  # cos γ_i between consecutive beams (eq. 11)
        self.step = _uniform_step(angles) if self.all_finite else None  # γ [rad], None when not evenly spaced
        self._angles = angles
        self._dense: tuple[np.ndarray, np.ndarray] | None = None
        # the band of offsets below 90° holds every pair that can block (§A) unless the scan spans more than 270°:
        # then the last beams see the first ones less than 90° away, across the ends (a 360° scanner)
        self.band_complete = self.step is not None and abs(self.step) * (self.size - 1) <= _BAND_SPAN_MAX
        if self.step is not None:
            # sin|k·γ| and cos k·γ for the offsets k = -K..K with |k·γ| < 90° and |k| < n, K = band_limit;
            # (2K + 1, 1) float32
            n = angles.size
            below_90 = (
                n - 1
                if abs(self.step) * (n - 1) < 0.5 * math.pi
                else int(math.ceil(0.5 * math.pi / abs(self.step))) - 1
            )
            self.band_limit = max(min(below_90, n - 1), 0)
            offsets = np.arange(-self.band_limit, self.band_limit + 1) * abs(self.step)
            self.band_sin = np.abs(np.sin(offsets)).astype(np.float32)[:, None]
            self.band_cos = np.cos(offsets).astype(np.float32)[:, None]
            with np.errstate(divide='ignore', over='ignore'):
                self.band_inv_sin = 1.0 / self.band_sin  # +inf at k = 0
            self.band_sin_ahead = np.ascontiguousarray(self.band_sin[self.band_limit :, 0])  # k = 0..K
            # work of a band of half-width K = 0..band_limit, in rows (see _band_width); K = 0 is no band
            self.band_cost = 2.0 * np.arange(self.band_limit + 1) + 1.0 + _FIXED_PAIRS / self.size
            self.band_cost[0] = 0.0

    @functools.cached_property
    def unit_rows(self) -> np.ndarray:
        """(2, n) float64 [1]: cos θ_i, then sin θ_i, the unit vector of each beam (NaN for a non-finite angle)."""
        rows = np.empty((2, self.size))
        with contextlib.nullcontext() if self.all_finite else np.errstate(invalid='ignore'):
            np.cos(self._angles, out=rows[0])
            np.sin(self._angles, out=rows[1])
        return rows

    @property
    def unit(self) -> tuple[np.ndarray, np.ndarray]:
        """(cos θ_i, sin θ_i), each (n,) float64 [1]: the rows of :attr:`unit_rows`."""
        return self.unit_rows[0], self.unit_rows[1]

    def dense(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, n) float32 matrices [j, i] of sin|α_ij| where |α_ij| < 90° (+inf elsewhere and for unknown angles,
        so that such pairs never block) and of cos α_ij, α_ij = θ_j − θ_i [rad]. Row j: what point j does to
        every beam i.
        """
        if self._dense is None:
            alpha = self._angles[:, None] - self._angles[None, :]
            with np.errstate(invalid='ignore'):
                cos_alpha = np.cos(alpha)
                sin_front = np.where(cos_alpha > 1e-12, np.abs(np.sin(alpha)), np.inf).astype(np.float32)
            self._dense = (sin_front, cos_alpha.astype(np.float32))
        return self._dense


def _uniform_step(angles: np.ndarray) -> float | None:
    """The constant spacing [rad] of finite ``angles``, or None when they are not evenly spaced (to 1e-6 of a
    step).
    """
    if angles.size < 2:
        return None
    step = float(angles[-1] - angles[0]) / (angles.size - 1)
    tolerance = 1e-6 * abs(step)
    # the first step first: beams seen from P_r (a new angle array every scan) fail it at once
    if step == 0.0 or abs(float(angles[1] - angles[0]) - step) > tolerance:
        return None
    if np.abs(np.diff(angles) - step).max() > tolerance:
        return None
    return step


@functools.lru_cache(maxsize=8)
def _cached_geometry(angles_key: bytes) -> _BeamGeometry:
    return _BeamGeometry(np.frombuffer(angles_key, dtype=np.float64))


def _geometry(angles: np.ndarray) -> _BeamGeometry:
    return _cached_geometry(np.ascontiguousarray(angles, dtype=np.float64).tobytes())


# --- input: REP 117 ---------------------------------------------------------------------------------------------


def interpret_ranges(
    ranges: np.ndarray, angles: np.ndarray, range_min: float, range_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """REP 117 ranges (n,) [m] -> (d, is_hit, is_known), each of shape (n,).

    ``d`` [m]: the distance used for d_i in eq. (8): the range for a return in [range_min, range_max],
    ``range_min`` for ``-inf``, ``range_max`` for ``+inf`` and for finite values above ``range_max`` (free up to
    there), NaN for unknown beams (NaN, finite values below ``range_min``, non-finite angle).
    ``is_hit``: the beam is an obstacle point O_j (a return or ``-inf``). ``is_known``: ``d`` is not NaN.
    """
    d = np.array(ranges, dtype=np.float64)
    miss = d > range_max if range_max < math.inf else d == math.inf  # +inf: no return, even when range_max is +inf
    too_close = d == -math.inf
    d[d < range_min] = math.nan  # -inf included, set to range_min next (miss and below are disjoint)
    d[too_close] = range_min
    d[miss] = range_max
    angle_ok = np.isfinite(angles)
    if not angle_ok.all():
        d[~angle_ok] = math.nan
    is_known = d == d  # not NaN
    return d, is_known & ~miss, is_known


def recentre(d: np.ndarray, angles: np.ndarray, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Move the polar origin from the laser to P_r, ``offset`` [m] behind it on its axis (our reading of §A's P_r).

    The paper's UGV is a disc of radius R around P_r; the scanner sits at the front of the body. Seen from the
    laser, a strip of half-width R covers only the body's front, and the rear cuts corners (the body swings behind
    the laser). Seen from the body centre, the disc of radius R holds the whole body. Each beam's point
    (d_i, θ_i) (n,) [m, rad] becomes (|p|, atan2 p) with p = (d_i cos θ_i + offset, d_i sin θ_i): obstacle points
    and free beams alike (a miss at ``range_max`` is the end of a free beam, moved like a hit), except that a beam
    with d = inf keeps d and its angle; NaN stays NaN, with its angle. The new angles are no longer evenly spaced,
    nor always in index order (a near point moves more towards 0 than a far neighbour); §B and §C keep the index
    order, §A does not need it.
    """
    if offset == 0.0:
        return d, angles
    cos_theta, sin_theta = _geometry(angles).unit  # the scanner's angles repeat: computed once
    finite = np.isfinite(d)
    with contextlib.nullcontext() if finite.all() else np.errstate(invalid='ignore'):  # inf·0
        x = d * cos_theta + offset
        y = d * sin_theta
    # hypot keeps +inf (hypot(±inf, NaN) is +inf) and NaN: no selection needed
    return np.hypot(x, y), np.where(finite, np.arctan2(y, x), angles)


def heading_free_distance(reachable: np.ndarray, angles: np.ndarray, half_width: float = math.radians(5.0)) -> float:
    """Smallest D [m] over the known beams within ``half_width`` [rad] of straight ahead (+inf when none): how far
    the UGV can go on its current heading, which it keeps while it turns towards m.
    """
    with np.errstate(invalid='ignore'):
        ahead = (np.abs(angles) <= half_width) & ~np.isnan(reachable)
    return float(reachable[ahead].min()) if ahead.any() else math.inf


def recentre_goal(goal_bearing: float, goal_distance: float, offset: float) -> tuple[float, float]:
    """Bearing [rad] and distance [m] of the goal from P_r, given them from the laser (see :func:`recentre`)."""
    x = goal_distance * math.cos(goal_bearing) + offset
    y = goal_distance * math.sin(goal_bearing)
    return math.atan2(y, x), math.hypot(x, y)


# --- §A: modification of original information ---------------------------------------------------------------------


def strip_distances(
    d: np.ndarray,
    is_hit: np.ndarray,
    angles: np.ndarray,
    robot_radius: float,
    strip_half_width: float | None = None,
    reach: float = math.inf,
) -> np.ndarray:
    """Beyond the paper: eqs. (8)–(10), with a strip narrower than R through gaps. D_i [m], (n,).

    Why: the paper's disc of radius R (the circle round the body, 0.503 m on the manta) sweeps a 1.01 m strip,
    which closes gaps the 0.45 m body drives straight through. But its extra width is also the slack a car needs
    beside an obstacle it turns past (its body off-tracks, and the laser does not see beside it): measured with a
    narrow strip everywhere, paper_like and wall_gap got stuck at corners VPH+ led the UGV past. So the narrow strip
    counts in gaps only: D is the paper's (:func:`reachable_distances` with R), except on every run of adjacent
    beams whose strip of half-width w = ``strip_half_width`` [m] reaches ``reach`` [m] (the window radius L, or the
    goal if nearer) while the paper's does not, and which is bounded on both sides by a beam whose w-strip does not
    reach it either (a gap, not the side of a single obstacle). There D_i = max(D_i(w) − (R − w), 0): the w-strip's
    obstacles block it, and the margin kept at its end stays R (eq. 10). None or w ≥ R: the paper's D.
    """
    if strip_half_width is None or strip_half_width >= robot_radius or d.size < 3:
        return reachable_distances(d, is_hit, angles, robot_radius)
    # both strips from one evaluation of the pairs (the narrow strip's blocking pairs are among the wide one's), the
    # narrow one exactly only where it can decide something (_NarrowNeed)
    need = _NarrowNeed(d, robot_radius, strip_half_width, reach)
    wide, narrow_w = _reachable(d, is_hit, angles, (robot_radius, strip_half_width), need)
    narrow = np.maximum(narrow_w - (robot_radius - strip_half_width), 0.0)
    opens = narrow >= reach  # NaN (unknown): False
    only_narrow = opens & ~(wide >= reach)
    if not only_narrow.any():
        return wide
    padded = np.zeros(wide.size + 2, dtype=np.int8)  # the runs' edges: where the padded flags change
    padded[1:-1] = only_narrow
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    result = wide.copy()
    for first, end in zip(edges[::2], edges[1::2], strict=True):  # runs [first, end) of narrow-only beams
        bounded = first > 0 and end < wide.size and not opens[first - 1] and not opens[end]
        if bounded:
            result[first:end] = narrow[first:end]
    return result


class _NarrowNeed:
    """Where :func:`strip_distances` needs the narrow strip's x_i = min(d_i, min_j d'_ij) [m] (eq. 8) exactly.

    The narrow strip's blocking pairs are among the wide one's, with the same projections, so its x_i lies between
    the wide strip's and d_i. The narrow D that strip_distances compares with ``reach`` [m], max(max(x − w, 0) −
    (R − w), 0) [m], is computed by operations that never decrease as x grows, so it lies between the same
    expression of the wide strip's x and that of d_i, to the last bit. Where the one of d_i is below ``reach`` the
    narrow strip surely does not open; where the one of the wide strip's x reaches it and the wide strip's D does
    too, it surely opens and is not the only one to. There the wide strip's x in place of the narrow one's decides
    the same (it opens, or not), and the narrow strip's value is not used.
    """

    def __init__(self, d: np.ndarray, robot_radius: float, half_width: float, reach: float) -> None:
        self.d = d  # (n,) [m] the beams' own distances
        self.robot_radius = robot_radius  # [m] R, the wide strip's half-width
        self.half_width = half_width  # [m] w, the narrow strip's
        self.reach = reach  # [m]
        self.possible = self._opens(d)  # (n,) bool: where it may be needed, whatever the wide strip's result
        self.possible_share = float(np.count_nonzero(self.possible)) / max(d.size, 1)  # [1]

    def _opens(self, x: np.ndarray) -> np.ndarray:
        """(n,) bool: the narrow D of x (n,) [m] reaches ``reach`` (as strip_distances computes it; NaN: False)."""
        narrow = np.maximum(x - self.half_width, 0.0)
        narrow -= self.robot_radius - self.half_width
        return np.maximum(narrow, 0.0, out=narrow) >= self.reach

    def given(self, wide_nearest: np.ndarray) -> np.ndarray:
        """(n,) bool: the beams where it is needed, given the wide strip's nearest projection (n,) [m] (+inf: none)."""
        x = np.minimum(self.d, wide_nearest)
        return self.possible & ~(self._opens(x) & (np.maximum(x - self.robot_radius, 0.0) >= self.reach))


def reachable_distances(d: np.ndarray, is_hit: np.ndarray, angles: np.ndarray, robot_radius: float) -> np.ndarray:
    """Eqs. (8)–(10): the farthest distance D_i [m] the UGV (radius R [m]) can travel along each beam, (n,).

    ``d`` (n,) [m] from :func:`interpret_ranges`, ``is_hit`` (n,) the obstacle points O_j, ``angles`` (n,) [rad].
    s_ij = d_j·sin|α_ij| (9); d'_ij = d_j·cos α_ij where s_ij ≤ R, |α_ij| < 90° and d_j·cos α_ij ≤ d_i, else d_i (8);
    D_i = max(min_j d'_ij − R, 0) (10). NaN where ``d`` is NaN.

    Vectorised over pairs (i, j), never over all n² pairs unless every point is close. A point O_j can only block
    the directions within w_j = asin(R/d_j) of it, so points with a narrow w_j are evaluated in a band of
    neighbouring directions, the others against every direction: the same pairs as eq. (8), far less work when
    the obstacles are not all close. On evenly spaced beams spanning at most 270° (a ``LaserScan`` seen from the
    laser) the band is one of index offsets, with the trigonometry of the offsets computed once per scanner
    (:func:`_uniform_nearest`); otherwise (beams recentred on P_r, a 360° scanner) every pair at once when they are
    few (:func:`_all_pairs_nearest`), else the band runs over the beams sorted by angle, circularly
    (:func:`_sorted_nearest`).
    """
    return _reachable(d, is_hit, angles, (robot_radius,))[0]


def _reachable(
    d: np.ndarray,
    is_hit: np.ndarray,
    angles: np.ndarray,
    radii: tuple[float, ...],
    need: _NarrowNeed | None = None,
) -> list[np.ndarray]:
    """:func:`reachable_distances` for each strip half-width R of ``radii`` [m], the widest first: one D (n,) [m]
    per radius. Seen from P_r, one evaluation of the pairs serves every radius: a pair that blocks a narrower strip
    blocks the widest one too, so the widest strip's pairs hold them all, and each pair's projection is computed
    once and compared with one bound per radius (:func:`_strip_bounds`). ValueError unless the radii decrease.

    ``need`` (two radii, beams seen from P_r): the narrow strip's D is exact only where ``need`` says it is needed,
    and elsewhere that of the wide strip's min(d_i, min_j d'_ij), which decides the same in strip_distances.
    """
    if any(wider < narrower for wider, narrower in zip(radii, radii[1:])):
        raise ValueError(f'strip half-widths must be given widest first, got {radii}')
    geometry = _geometry(angles)
    if geometry.band_complete:  # every radius everywhere: cheap on evenly spaced beams
        d32 = _to_float32(d)
        nearests = [_uniform_nearest(d, d32, is_hit, geometry, radius) for radius in radii]
    else:
        nearests = _sorted_nearest(d, is_hit, angles, geometry, radii, need)
    return [_strip_end(d, nearest, radius) for nearest, radius in zip(nearests, radii, strict=True)]


def _strip_end(d: np.ndarray, nearest: np.ndarray | None, radius: float) -> np.ndarray:
    """Eq. (10): D_i = max(min(d_i, nearest_i) − R, 0) [m], (n,), from the nearest blocking projection (n,) [m]
    (None: no point).
    """
    return np.maximum(d - radius, 0.0) if nearest is None else np.maximum(np.minimum(d, nearest) - radius, 0.0)


def _uniform_nearest(
    d: np.ndarray, d32: np.ndarray, is_hit: np.ndarray, geometry: _BeamGeometry, robot_radius: float
) -> np.ndarray | None:
    """§A on evenly spaced beams that span at most 270°: for every beam i, the nearest projection d_j·cos α_ij [m]
    of the points j that block it; (n,) float32, +inf where none does, None when there is no point.

    Pairs more than 90° apart cannot block (cos α_ij ≤ 0), and no two beams of such a scan are less than 90° apart
    across its ends, so a point O_j can only block the beams k with sin|k·γ| ≤ R/d_j, |k·γ| < 90° (γ [rad] the
    step): ``span`` offsets each side (one more for float rounding). Points within a band of K offsets are
    evaluated there, the others against every beam; K minimises the work (:func:`_band_width`).
    """
    hits = is_hit.nonzero()[0]
    nearest = None  # min over blocking j of d_j·cos α_ij [m]
    if hits.size * d.size > _BAND_MIN_PAIRS:
        # offsets k that point j can block: sin|k·γ| <= R/d_j; span = how many (k = 0..span-1 each side), plus one
        # for float rounding; d_j <= R blocks every offset below 90° and is left to the dense evaluation
        span = np.searchsorted(geometry.band_sin_ahead, robot_radius / np.maximum(d[hits], 1e-9), side='right')
        band = _band_width(span, geometry)
        if band > 0:
            in_band = span <= band
            nearest = _banded_nearest(d32, hits[in_band], geometry, band, robot_radius)
            hits = hits[~in_band]
    if hits.size:
        dense = _dense_nearest(d32, hits, geometry, robot_radius)
        nearest = dense if nearest is None else np.minimum(nearest, dense)
    return nearest


# Work model of the banded evaluation, in rows of n pairs: a band row costs 1, a dense row 1.4 (it is gathered
# first), n dense rows at most (all rows, no gather), and each evaluation ~8000 pairs of fixed numpy overhead.
_DENSE_ROW_COST = 1.4
_BAND_SPAN_MAX = 1.5 * math.pi + 1e-12  # [rad] widest scan (first to last beam) whose ends are >= 90° apart
_FIXED_PAIRS = 8000
_BAND_MIN_PAIRS = 20000  # fewer pairs than this: the dense evaluation is cheaper than choosing a band


def _band_width(span: np.ndarray, geometry: _BeamGeometry) -> int:
    """The band half-width K [beams] that minimises the work of §A (see the work model above) for points that
    block ``span`` beams each side. 0 means no band, every point dense.
    """
    limit = geometry.band_limit
    counts = np.bincount(np.minimum(span, limit + 1), minlength=limit + 2)
    beyond = span.size - np.cumsum(counts[: limit + 1])  # points with span > K, for K = 0..limit
    cost = (
        geometry.band_cost
        + np.minimum(_DENSE_ROW_COST * beyond, geometry.size)
        + (beyond > 0) * (_FIXED_PAIRS / geometry.size)
    )
    return int(np.argmin(cost))


_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _to_float32(values: np.ndarray) -> np.ndarray:
    """float64 -> float32, distances beyond float32's range [m] clipped to its maximum instead of overflowing."""
    return np.minimum(values, _FLOAT32_MAX).astype(np.float32)


def _banded_nearest(
    d32: np.ndarray, points: np.ndarray, geometry: _BeamGeometry, band: int, robot_radius: float
) -> np.ndarray:
    """For every beam i, the nearest projection d_j·cos α_ij [m] of the ``points`` j within ``band`` beams of i
    that block i; (n,) float32, +inf where none does. ``d32`` (n,) [m] float32.
    """
    n = d32.size
    padded = np.full(n + 2 * band, np.inf, dtype=np.float32)
    padded[band + points] = d32[points]
    # (2K+1, n) overlapping view, row k + K holds d_{i+k} (the constructor is ~20x cheaper than sliding_window_view)
    window: np.ndarray = np.ndarray((2 * band + 1, n), dtype=np.float32, buffer=padded, strides=(4, 4))
    offset = geometry.band_limit - band  # row 0 of the window is offset k = -K
    max_distance = np.float32(robot_radius) * geometry.band_inv_sin  # s_ij <= R  <=>  d_j <= R / sin|α_ij|
    nearest = np.full(n, np.inf, dtype=np.float32)
    chunk = max(1, _CHUNK_PAIRS // n)
    for first in range(0, 2 * band + 1, chunk):
        rows = window[first : first + chunk]
        offsets = slice(offset + first, offset + first + rows.shape[0])
        projection = rows * geometry.band_cos[offsets]  # d_j cos α_ij: where M lies along direction i
        np.putmask(projection, rows > max_distance[offsets], np.inf)  # O_j off the strip: does not block i
        np.minimum(nearest, projection.min(axis=0), out=nearest)
    return nearest


def _dense_nearest(d32: np.ndarray, points: np.ndarray, geometry: _BeamGeometry, robot_radius: float) -> np.ndarray:
    """For every beam i, the nearest projection d_j·cos α_ij [m] of the ``points`` j that block i, all pairs
    evaluated; (n,) float32, +inf where none does. ``d32`` (n,) [m] float32.
    """
    sin_front, cos_alpha = geometry.dense()
    n = d32.size
    gather = 2 * points.size < n  # few points: gather their rows
    if gather:
        d_points = d32[points][:, None]
    else:  # many: all rows, the others as far as float32 goes (blocking nothing)
        d_points = np.full((n, 1), _FLOAT32_MAX, dtype=np.float32)
        d_points[points, 0] = d32[points]
    # s_ij <= R  <=>  sin|α_ij| <= R / d_j: ~0 for the far rows (only their own ray, where the projection is
    # beyond any d_i), finite for d_j = 0 so that the pairs behind (+inf) stay excluded
    max_sin = np.float32(robot_radius) / np.maximum(d_points, np.float32(1e-6))
    nearest = np.full(n, np.inf, dtype=np.float32)
    chunk = max(1, _CHUNK_PAIRS // n)
    for first in range(0, d_points.shape[0], chunk):
        rows = slice(first, first + chunk)
        select = points[rows] if gather else rows
        projection = cos_alpha[select] * d_points[rows]  # d_j cos α_ij: where M lies along direction i
        np.putmask(projection, sin_front[select] > max_sin[rows], np.inf)  # O_j off the strip or behind
        np.minimum(nearest, projection.min(axis=0), out=nearest)
    return nearest


def _sorted_nearest(
    d: np.ndarray,
    is_hit: np.ndarray,
    angles: np.ndarray,
    geometry: _BeamGeometry,
    radii: tuple[float, ...],
    need: _NarrowNeed | None = None,
) -> list[np.ndarray | None]:
    """§A on any beam angles (recentred on P_r, unevenly spaced, a 360° scanner): for every beam i and each strip
    half-width R of ``radii`` [m] (the widest first), the nearest projection d_j·cos α_ij [m] of the points j that
    block it; one (n,) float64 per radius, +inf where none does (and on unknown beams), None when there is no point.
    ``need`` (two radii): the narrow strip's result is exact only where it is needed (the same pairs and
    arithmetic) and the wide one's elsewhere; evaluated in a second pass when it may be needed in few places.

    Few pairs (the paper's 181 beams): all of them at once (:func:`_all_pairs_nearest`). Otherwise the known beams
    are sorted by their angle wrapped to [−π, π); "positions" below are indices in that order, taken circularly
    (the last beam's neighbour is the first, so a 360° scanner's seam is no edge). Which pairs are looked at, and
    why no other pair can matter:

    - O_j blocks direction i only if cos α_ij > 0 and s_ij = d_j·sin|α_ij| ≤ R, i.e. only if |α_ij| ≤ w_j =
      asin(min(1, R/d_j)) [rad] (R, d_j [m]). The directions within w_j of θ_j are one circular run of positions,
      at most ``span_j`` positions each side of j's own (:func:`_sorted_reach`; w_j is widened to cover the float
      rounding of the test).
    - Every point is evaluated in a band of K positions each side of every direction
      (:func:`_circular_band_nearest`): it holds every pair of the points with span_j ≤ K.
    - The others (near points: wide strips) are evaluated against every direction (:func:`_rows_nearest`), or, when
      they are many, by tiles of ``_TILE`` consecutive directions, only on the tiles their run touches and only
      where they can still lower the result (:func:`_tile_pairs`): a point cannot give direction i less than
      d_j·cos(max |α_ij| over the tile) [m], and direction i's result cannot exceed its own d_i, what the band
      found, nor d_j of a point that surely blocks the whole tile.

    The pair test itself is the same everywhere and the same as eq. (8) (:func:`_strip_bounds`); K is chosen per
    scan to minimise the work (:func:`_sorted_plan`). The runs, the band and the tiles are those of the widest strip.
    """
    known = ~np.isnan(d)
    if not geometry.all_finite:
        known &= np.isfinite(angles)
    hits = (is_hit & known).nonzero()[0]
    if hits.size == 0:
        return [None] * len(radii)
    if hits.size * d.size <= _ALL_PAIRS_MAX:
        return _all_pairs_nearest(d, hits, geometry, radii, need)
    cos_theta, sin_theta = geometry.unit
    directions = known.nonzero()[0]
    hit = is_hit[directions]
    wrapped = np.mod(angles[directions] + math.pi, 2.0 * math.pi) - math.pi  # [−π, π): one turn, any start
    order = np.argsort(wrapped, kind='stable')
    beams = directions[order]  # (m,) the beam at each sorted position
    sorted_angles = wrapped[order]  # (m,) [rad], ascending
    points = hit[order].nonzero()[0]  # (p,) sorted positions of the obstacle points
    c, s = cos_theta[beams], sin_theta[beams]  # (m,) unit vector of each direction
    d_points = _clip_distance(d[beams[points]])  # (p,) [m]
    # at each sorted position: the point's x, y [m] in the frame of P_r, then its bound q_j [m] for each radius;
    # 0, 0 and +inf where there is no point (no projection reaches +inf: it blocks nothing)
    table = np.zeros((2 + len(radii), beams.size))
    table[2:] = np.inf
    table[0, points] = d_points * c[points]
    table[1, points] = d_points * s[points]
    table[2:, points] = _strip_bounds(d_points, radii)
    reach = _sorted_reach(sorted_angles, points, d_points, radii[0])
    band, tiled = _sorted_plan(reach.span, beams.size)
    wide = reach.span > band
    if band > 0:
        nearests = _circular_band_nearest(c, s, table, band)  # by sorted position
    else:
        nearests = list(np.full((len(radii), beams.size), np.inf))
    # every point blocks its own direction (its projection on it is ~d_j >= q_j), whichever evaluation holds it:
    # counted here once more, so that the result does not depend on the plan (a point whose run is its own
    # position alone is in no evaluation when the band is empty)
    own = _projections(table[0, points], table[1, points], c[points], s[points])
    for nearest in nearests:
        nearest[points] = np.minimum(nearest[points], own)
    by_beam = np.full((len(radii), d.size), np.inf)
    mask = None
    if wide.any():
        wide_reach = reach if wide.all() else reach.subset(wide)

        def lower(rows: list[int], positions: np.ndarray | None = None) -> None:  # the wide points, in place
            sub = table[[0, 1, *(2 + row for row in rows)]]
            if positions is not None:  # a few directions: each pair of a point and a direction of its run
                found = _run_pairs_nearest(c, s, sub, wide_reach, positions)
            elif tiled:
                # [m] no result exceeds it: the own range, what the band found for the narrowest strip (the largest)
                upper = np.minimum(d[beams], nearests[rows[-1]])
                found = _tiled_nearest(c, s, sub, _tile_pairs(upper, wide_reach, tuple(radii[row] for row in rows)))
            else:
                found = _rows_nearest(c, s, sub[:, points[wide]])
            for row, more in zip(rows, found, strict=True):
                np.minimum(nearests[row], more, out=nearests[row])

        if need is None or len(radii) != 2 or need.possible_share > _TWO_PASS_SHARE:
            lower(list(range(len(radii))))
        else:  # the wide strip first, then the narrow one where it is needed
            lower([0])
            by_beam[0, beams] = nearests[0]
            mask = need.given(by_beam[0])
            positions = mask[beams].nonzero()[0]
            if positions.size:
                lower([1], positions)
    by_beam[:, beams] = nearests
    if mask is not None:
        by_beam[1, ~mask] = by_beam[0, ~mask]
    return list(by_beam)


def _clip_distance(d: np.ndarray) -> np.ndarray:
    """Distances [m] clipped to float32's maximum, so that their squares stay finite in float64."""
    return np.minimum(d, _FLOAT32_MAX)


def _strip_bounds(d_points: np.ndarray, radii: tuple[float, ...]) -> np.ndarray:
    """Eq. (8)'s pair test as one comparison: O_j blocks direction i exactly when its projection d_j·cos α_ij [m]
    is at least q_j [m], for each strip half-width R of ``radii`` [m]; (len(radii), p) float64 for the distances
    ``d_points`` (p,) [m].

    The projection and s_ij = d_j·sin|α_ij| [m] (eq. 9) are the legs of a right triangle with hypotenuse d_j, so
    s_ij ≤ R with the point ahead (cos α_ij > 0) holds exactly when d_j·cos α_ij ≥ q_j = √(max(d_j² − R², 0)); q_j
    is at least 1e-12·d_j, so that a point beside the direction (cos α_ij ≈ 0) or behind it stays out. No
    trigonometry per pair, and in float64 the test's rounding is ~1e-15 relative.
    """
    squared = np.square(d_points)
    bounds = np.empty((len(radii), d_points.size))
    for row, radius in zip(bounds, radii, strict=True):
        np.sqrt(np.maximum(squared - radius * radius, 0.0), out=row)
        np.maximum(row, 1e-12 * d_points, out=row)
    return bounds


def _all_pairs_nearest(
    d: np.ndarray,
    hits: np.ndarray,
    geometry: _BeamGeometry,
    radii: tuple[float, ...],
    need: _NarrowNeed | None = None,
) -> list[np.ndarray | None]:
    """§A with every pair at once, for scans with few pairs: for every beam i and each strip half-width R of
    ``radii`` [m], the nearest projection d_j·cos α_ij [m] of the obstacle points j (beam indices ``hits`` (p,))
    that block i; one (n,) float64 per radius, +inf where none does. ``need``: see :func:`_sorted_nearest` (the
    narrow strip on the needed beams' columns only, when they are few).

    The (p, n) projections d_j·cos α_ij = x_j cos θ_i + y_j sin θ_i [m] are one matrix product of the points in
    the frame of P_r, (x_j, y_j) = d_j (cos θ_j, sin θ_j) [m], and the directions' unit vectors (its fused
    multiply-adds round the last bit otherwise than :func:`_projections`); then for each radius the pairs off
    its strip set to +inf (:func:`_off_strip_to_inf`) and the minimum over the points.
    """
    unit = geometry.unit_rows  # (2, n)
    if not geometry.all_finite:  # a direction of unknown angle is blocked by nothing: unit vector 0
        unit = np.nan_to_num(unit, nan=0.0)
    d_points = _clip_distance(d[hits])
    projection = (unit[:, hits] * d_points).T @ unit  # (p, n) [m]
    bounds = _strip_bounds(d_points, radii)
    _off_strip_to_inf(projection, bounds[0][:, None])
    widest = projection.min(axis=0)
    nearests: list[np.ndarray | None] = [widest]
    columns = None
    if need is not None and len(radii) == 2 and need.possible_share <= _GATHER_SHARE:
        columns = need.given(widest).nonzero()[0]
        if columns.size > _GATHER_SHARE * d.size:
            columns = None  # many: all of them, without the gather
        else:
            projection = projection[:, columns]  # the same projections, on the needed beams only
    for bound in bounds[1:]:
        _off_strip_to_inf(projection, bound[:, None])
        if columns is None:
            nearests.append(projection.min(axis=0))
        else:
            nearest = widest.copy()
            nearest[columns] = projection.min(axis=0)
            nearests.append(nearest)
    return nearests


def _off_strip_to_inf(projection: np.ndarray, bound: np.ndarray) -> None:
    """Set to +inf, in place, the ``projection`` [m] of every pair whose point does not block the direction:
    below its bound q_j [m] (``bound``, broadcast; :func:`_strip_bounds`). Done for the radii widest first on
    one array, each pass leaves exactly the pairs that block its strip: those of a narrower strip are among those
    of a wider one (q_j grows as R shrinks), and the +inf of an earlier pass stays.
    """
    np.putmask(projection, projection < bound, np.inf)


def _projections(x: np.ndarray, y: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Eq. (8)'s d_j·cos α_ij [m] = x_j cos θ_i + y_j sin θ_i: the projection of the point (x_j, y_j) = d_j (cos θ_j,
    sin θ_j) [m] (frame of P_r) on direction i, unit vector (``c``, ``s``); float64, of the broadcast shape. The
    same two products and sum, element by element, in every evaluation of the sorted directions (the band, the
    rows, the tiles): a pair's value does not depend on which of them holds it, nor on the plan.
    """
    projection = x * c
    projection += y * s
    return projection


_SIN_SLACK = 1e-6  # [1] relative widening (narrowing) of R/d_j: covers the rounding of the strip test
_ANGLE_SLACK = 1e-9  # [rad] widening (narrowing) of w_j: covers the float64 rounding of angles, their wrap and asin
_TILE = 32  # [directions] consecutive sorted positions per tile of _tiled_nearest
_TILE_KEPT = 0.5  # [1] work model: share of a wide point's tile pairs that survive the bounds of _tiled_nearest
_TILE_COST = 1.4  # [1] work model: cost of a tile pair against a band pair (the gathers and the scatter)
_TILE_FIXED_PAIRS = 15000  # work model: the fixed cost of _tiled_nearest, in band pairs (its bookkeeping)
_WHOLE_BAND_PAIRS = 32000  # a band holding every point is used up to this many pairs (all of the paper's laser:
#   181², the fastest there in tools/bench_vph.py)
_ALL_PAIRS_MAX = 40000  # at most this many pairs (points x directions): every pair at once (181 beams: 181²)
_TWO_PASS_SHARE = 0.5  # [1] the tiles' narrow strip gets a pass of its own when it may be needed on fewer beams
_GATHER_SHARE = 0.6  # [1] every pair at once: the narrow strip on the needed beams' columns when fewer than this
_CHUNK_PAIRS = 12288  # pairs per evaluation chunk: float64 temporaries of 96 kB stay in the cache and on the heap
#   (larger ones are mapped fresh by malloc at every call, and their page faults cost more than the arithmetic)


@dataclass(frozen=True)
class _Reach:
    """What each obstacle point can block, over the sorted directions (see :func:`_sorted_reach`); (p,) each."""

    position: np.ndarray  # int, the point's own sorted position
    d: np.ndarray  # [m] float64, its distance d_j
    angle: np.ndarray  # [rad] its wrapped angle
    ratio: np.ndarray  # [1] R/d_j (d_j at least 1e-12 m)
    width: np.ndarray  # [rad] w_j, widened
    first: np.ndarray  # int, first position of its run, on the three-turn circle (own position + m)
    last: np.ndarray  # int, last position of its run, same
    span: np.ndarray  # int, max(own − first, last − own) [positions]
    circle: np.ndarray  # (3m,) [rad] the sorted angles over three turns (shared)

    def subset(self, keep: np.ndarray) -> _Reach:
        """The points selected by ``keep`` (p,) bool."""
        per_point = {f.name: getattr(self, f.name)[keep] for f in dataclasses.fields(self)[:-1]}
        return _Reach(**per_point, circle=self.circle)


def _sorted_reach(sorted_angles: np.ndarray, points: np.ndarray, d_points: np.ndarray, robot_radius: float) -> _Reach:
    """For each obstacle point (sorted position ``points`` (p,), distance ``d_points`` (p,) [m]), the run of sorted
    positions it may block: those whose angle is within w_j = asin(min(1, R/d_j)) [rad] of its own
    (``sorted_angles`` (m,) [rad] ascending in [−π, π)), circularly.

    The positions are indices into the angles repeated over three turns (θ − 2π, θ, θ + 2π), so that a run across
    ±π is one range of indices; the point itself is at its position + m. w_j is widened by a relative 1e-6 on R/d_j
    and by 1e-9 rad, far more than the rounding of the strip test (~1e-15 relative) and of the float64 angles, so a
    pair that the test finds blocking is never outside the run.
    """
    m = sorted_angles.size
    ratio = robot_radius / np.maximum(d_points, 1e-12)  # d_j ≈ 0: huge, w_j = 90°: it blocks a half-plane
    width = np.arcsin(np.minimum(ratio * (1.0 + _SIN_SLACK), 1.0)) + _ANGLE_SLACK
    circle = np.concatenate((sorted_angles - 2.0 * math.pi, sorted_angles, sorted_angles + 2.0 * math.pi))
    # ascending because the angles lie within one turn, [−π, π)
    angle = sorted_angles[points]
    own = points + m
    first = np.searchsorted(circle, angle - width, side='left')
    last = np.searchsorted(circle, angle + width, side='right') - 1
    span = np.maximum(own - first, last - own)
    return _Reach(points, d_points, angle, ratio, width, first, last, span, circle)


def _sorted_plan(span: np.ndarray, size: int) -> tuple[int, bool]:
    """How :func:`_sorted_nearest` evaluates points that may block ``span`` (p,) positions each side among ``size``
    directions: the band half-width K [positions], and whether the points beyond it go to tiles (True) or are
    evaluated against every direction (False). Chosen to minimise the work, in pairs: (2K + 1)·size for the band;
    for the points of span > K, size each against every direction, or for tiles their runs of 2·span + 1
    directions plus a partial tile, of which a share ``_TILE_KEPT`` survives the bounds, each pair ``_TILE_COST``
    band pairs (gathered and scattered); plus a fixed cost per evaluation. K is at most (size − 1)/2, so that a
    column of the circular band never holds a position twice.
    """
    limit = min((size - 1) // 2, int(span.max()))
    if (2 * limit + 1) * size <= _WHOLE_BAND_PAIRS:  # small enough: one evaluation beats choosing
        return limit, False
    clipped = np.minimum(span, limit + 1)
    beyond = span.size - np.cumsum(np.bincount(clipped, minlength=limit + 2)[: limit + 1])  # span > K, K = 0..limit
    run_pairs = np.bincount(clipped, weights=2.0 * span + 1.0 + _TILE, minlength=limit + 2)
    tile_pairs = (run_pairs.sum() - np.cumsum(run_pairs[: limit + 1])) * (_TILE_KEPT * _TILE_COST) + _TILE_FIXED_PAIRS
    dense_pairs = beyond * float(size) + _FIXED_PAIRS
    half_width = np.arange(limit + 1)
    cost = np.where(half_width > 0, (2.0 * half_width + 1.0) * size + _FIXED_PAIRS, 0.0)
    cost += np.where(beyond > 0, np.minimum(tile_pairs, dense_pairs), 0.0)
    band = int(np.argmin(cost))
    return band, bool(tile_pairs[band] < dense_pairs[band])


def _rows_nearest(c: np.ndarray, s: np.ndarray, table: np.ndarray) -> list[np.ndarray]:
    """For every sorted position i and each radius, the nearest projection d_j·cos α_ij [m] of the points j of
    ``table`` (2 + radii, q) (x_j, y_j [m], then q_j [m] per radius, see :func:`_sorted_nearest`) that block i,
    each against every direction; one (m,) float64 per radius, +inf where none does. ``c``, ``s`` (m,) the unit
    vectors of the directions.
    """
    x, y = table[0][:, None], table[1][:, None]  # (q, 1) [m]
    nearests = list(np.full((table.shape[0] - 2, c.size), np.inf))
    rows = max(1, _CHUNK_PAIRS // c.size)
    for first in range(0, x.shape[0], rows):
        projection = _projections(x[first : first + rows], y[first : first + rows], c, s)  # (rows, m) [m]
        for nearest, bound in zip(nearests, table[2:, first : first + rows], strict=True):
            _off_strip_to_inf(projection, bound[:, None])
            np.minimum(nearest, projection.min(axis=0), out=nearest)
    return nearests


def _circular_band_nearest(c: np.ndarray, s: np.ndarray, table: np.ndarray, band: int) -> list[np.ndarray]:
    """For every sorted position i and each radius, the nearest projection d_j·cos α_ij [m] of the points j within
    ``band`` positions of i, circularly, that block i; one (m,) float64 per radius, +inf where none does. ``c``,
    ``s`` (m,) the unit vectors of the directions, ``table`` (2 + radii, m) the points by sorted position (see
    :func:`_sorted_nearest`).
    """
    m = c.size
    padded = table.take(_circular_index(m, band), axis=1)  # (2 + radii, m + 2K): each row padded circularly
    nearests = list(np.full((table.shape[0] - 2, m), np.inf))
    rows = max(1, _CHUNK_PAIRS // m)
    for first in range(0, 2 * band + 1, rows):
        count = min(rows, 2 * band + 1 - first)
        # (count, m) overlapping views: row k holds the point at position i + first + k - band (mod m)
        views: list[np.ndarray] = [
            np.ndarray((count, m), dtype=row.dtype, buffer=row[first:], strides=(row.itemsize, row.itemsize))
            for row in padded
        ]
        x, y, bounds = views[0], views[1], views[2:]
        projection = _projections(x, y, c, s)  # (count, m) [m]
        for nearest, bound in zip(nearests, bounds, strict=True):
            _off_strip_to_inf(projection, bound)
            np.minimum(nearest, projection.min(axis=0), out=nearest)
    return nearests


@functools.lru_cache(maxsize=64)
def _circular_index(size: int, band: int) -> np.ndarray:
    """Positions −K … size − 1 + K modulo ``size``: the circular padding of a band of half-width K = ``band``."""
    index = np.arange(-band, size + band) % size
    index.flags.writeable = False  # shared by every caller
    return index


@dataclass(frozen=True)
class _TilePairs:
    """The (point, tile) pairs :func:`_tiled_nearest` evaluates, sorted by tile (see :func:`_tile_pairs`)."""

    position: np.ndarray  # (q,) int, sorted position of each pair's point
    tile: np.ndarray  # (q,) int, its tile on the three-turn circle, ascending
    tiles: int  # tiles on the circle
    size: int  # m, sorted positions (directions) per turn


def _tile_pairs(upper: np.ndarray, reach: _Reach, radii: tuple[float, ...]) -> _TilePairs:
    """The (point, tile) pairs of the points of ``reach`` where they may lower the nearest projection of some
    direction below ``upper`` (m,) [m] (a bound of the final result of every radius of ``radii`` [m], the widest
    first, none wider than that of ``reach``: larger values do not matter), for :func:`_tiled_nearest`.

    Directions are grouped in tiles of ``_TILE`` consecutive positions on the three-turn circle of ``reach``. A point
    is evaluated on the tiles its run touches, where it may lower the result: its projection on any direction i of
    tile t that it blocks is at least d_j·cos x_jt [m], x_jt [rad] the largest |α_ij| over the tile, capped at w_j;
    here bounded below by d_j·max(1 − x²/2, cos w_j) less a rounding margin (cos x ≥ 1 − x²/2). The tile's result
    cannot exceed the largest ``upper`` over its directions, nor d_j (with a margin) of a point whose strip surely
    covers the whole tile (the run of w_j narrowed by the slack). A point whose bound is not below the tile's is
    skipped there: it can lower no direction of the tile. The lowest projection is bounded with the w_j of
    ``reach`` and the covering with the narrowest strip's, so that both bounds hold for every radius.
    """
    m = upper.size
    turns = 3 * m
    tiles = -(-turns // _TILE)
    padding = np.zeros(tiles * _TILE - turns)  # directions that are not there: unit vector 0 (blocked by nothing)
    tile_bound = np.concatenate((upper, upper, upper, padding)).reshape(tiles, _TILE).max(axis=1)  # [m] (tiles,)
    angle = np.concatenate((reach.circle, padding + np.inf))  # [rad] padding: infinitely far from any point

    # per point: w_j narrowed by the slack (within it every direction surely passes the strip test), the tile
    # bound it gives a tile it covers whole [m], and the lowest projection it can give any direction [m]
    narrowest_ratio = radii[-1] / np.maximum(reach.d, 1e-12)  # [1] R/d_j of the narrowest strip
    width_in = np.arcsin(np.minimum(narrowest_ratio * (1.0 - _SIN_SLACK), 1.0)) - _ANGLE_SLACK
    cover = reach.d * (1.0 + _SIN_SLACK)
    d_low = reach.d * (1.0 - _SIN_SLACK)
    floor = d_low * (np.sqrt(1.0 - np.square(np.minimum(reach.ratio * (1.0 + _SIN_SLACK), 1.0))) - _ANGLE_SLACK)

    # (point, tile) pairs over each point's run: tiles first//T .. last//T
    first_tile = reach.first // _TILE
    count = reach.last // _TILE - first_tile + 1
    j = np.repeat(np.arange(count.size), count)
    tile = np.arange(j.size) - np.repeat(np.cumsum(count) - count - first_tile, count)
    start = tile * _TILE

    # the largest |α| [rad] between the point and the tile's directions: at one of its ends (they are sorted)
    angle_j = reach.angle[j]
    farthest = np.maximum(np.abs(angle[start] - angle_j), np.abs(angle[start + _TILE - 1] - angle_j))
    covered = farthest <= width_in[j]
    np.minimum.at(tile_bound, tile[covered], cover[j[covered]])
    # lowest projection of the point on the tile's directions: d_j·cos x ≥ d_j·(1 − x²/2), x capped at w_j
    x = np.minimum(farthest, reach.width[j])
    lowest = np.maximum(d_low[j] * (1.0 - 0.5 * x * x), floor[j])
    keep = (lowest < tile_bound[tile]).nonzero()[0]
    # the kept pairs by tile (a radix sort of small integers), so that each tile's minimum is one reduction
    keep = keep[np.argsort(tile[keep].astype(np.uint16 if tiles <= 0xFFFF else np.intp), kind='stable')]
    return _TilePairs(reach.position[j[keep]], tile[keep], tiles, m)


def _tiled_nearest(c: np.ndarray, s: np.ndarray, table: np.ndarray, pairs: _TilePairs) -> list[np.ndarray]:
    """For every sorted position i and each bound row of ``table`` (2 + radii, m) (x_j, y_j [m], then q_j [m] per
    radius: the points by sorted position, see :func:`_sorted_nearest`), the nearest projection d_j·cos α_ij [m] of
    the points of the (point, tile) ``pairs`` (:func:`_tile_pairs`) that block i, wherever it can be below the
    bound the pairs were chosen with; one (m,) float64 per radius, +inf where none is.
    """
    m, tiles = pairs.size, pairs.tiles
    turns = 3 * m
    nearest = np.full((table.shape[0] - 2, tiles * _TILE), np.inf)  # by radius, by position on the circle
    if pairs.tile.size == 0:
        return list(nearest[:, :m])
    padding = np.zeros(tiles * _TILE - turns)
    c_all, s_all = np.concatenate((c, c, c, padding)), np.concatenate((s, s, s, padding))
    _evaluate_tile_pairs(nearest, c_all, s_all, table[:, pairs.position], pairs.tile)
    return list(nearest[:, :turns].reshape(table.shape[0] - 2, 3, m).min(axis=1))


def _run_pairs_nearest(
    c: np.ndarray, s: np.ndarray, table: np.ndarray, reach: _Reach, positions: np.ndarray
) -> list[np.ndarray]:
    """For the sorted positions ``positions`` (k,) (ascending) and each bound row of ``table`` (2 + radii, m) (the
    points by sorted position, see :func:`_sorted_nearest`), the nearest projection d_j·cos α_ij [m] of the points
    of ``reach`` that block i; one (m,) float64 per radius, +inf where none does and at the other positions.

    Every pair of a point and a direction of ``positions`` inside the point's run (:func:`_sorted_reach`) is
    evaluated, one by one, and the minima are a scatter (``minimum.at``): for a few directions scattered over the
    scan (the narrow strip where it is needed), where the tiles' 32 directions a pair would be mostly others.
    """
    m = c.size
    circle = np.concatenate((positions, positions + m, positions + 2 * m))  # on the three-turn circle, ascending
    first = np.searchsorted(circle, reach.first, side='left')  # each point's first direction there
    count = np.searchsorted(circle, reach.last, side='right') - first
    point = np.repeat(reach.position, count)  # (q,) sorted position of each pair's point
    direction = np.tile(positions, 3)[np.arange(point.size) - np.repeat(np.cumsum(count) - count - first, count)]
    projection = _projections(table[0, point], table[1, point], c[direction], s[direction])  # (q,) [m]
    nearests = []
    for bound in table[2:]:
        nearest = np.full(m, np.inf)
        np.minimum.at(nearest, direction, np.where(projection >= bound[point], projection, np.inf))
        nearests.append(nearest)
    return nearests


def _evaluate_tile_pairs(
    nearest: np.ndarray, c_all: np.ndarray, s_all: np.ndarray, pair_points: np.ndarray, tile: np.ndarray
) -> None:
    """Lower ``nearest`` (radii, circle positions) [m] in place, one row per strip half-width, by the projections of
    the points of ``pair_points`` (2 + radii, q) (x_j, y_j [m], q_j [m] per radius, see :func:`_sorted_nearest`) on
    the _TILE directions of their ``tile`` (q,) of the circle, sorted by tile (unit vectors ``c_all``, ``s_all``
    over the circle).

    One row per pair, the tile's directions along it: the directions' unit vectors are gathered a tile (a row) at a
    time, and as the pairs of one tile are consecutive rows, each chunk's minimum per tile is one
    ``minimum.reduceat`` over its rows (a scatter with ``minimum.at`` costs several times more per pair); the tiles
    of a chunk are distinct, so one assignment stores them.
    """
    x, y = pair_points[0][:, None], pair_points[1][:, None]
    bounds = pair_points[2:, :, None]
    by_tile = nearest.reshape(nearest.shape[0], -1, _TILE)  # views: [r, t] holds the directions of tile t
    c_tiles, s_tiles = c_all.reshape(-1, _TILE), s_all.reshape(-1, _TILE)
    new_tile = np.empty(tile.size, dtype=bool)  # the first pair of each tile
    new_tile[0] = True
    np.not_equal(tile[1:], tile[:-1], out=new_tile[1:])
    rows = max(1, _CHUNK_PAIRS // _TILE)
    for first in range(0, tile.size, rows):
        part = slice(first, first + rows)
        tiles = tile[part]
        # (pairs, _TILE): row k holds pair k's point against each direction of its tile, d_j cos α_ij [m]
        projection = _projections(x[part], y[part], c_tiles[tiles], s_tiles[tiles])
        starts = new_tile[part]  # a view
        starts[0] = True  # the chunk's first tile may continue from the previous chunk
        group = starts.nonzero()[0]
        touched = tiles[group]
        for of_radius, bound in zip(by_tile, bounds[:, part], strict=True):
            _off_strip_to_inf(projection, bound)
            of_radius[touched] = np.minimum(of_radius[touched], np.minimum.reduceat(projection, group, axis=0))


# --- §B: obstacle clustering and environment modelling -----------------------------------------------------------


def obstacle_points(reachable: np.ndarray, window_radius: float) -> np.ndarray:
    """§B: beams with an obstacle inside the rolling window, D_i < L [m]; (n,) bool (False on NaN)."""
    return reachable < window_radius


def cluster_blocks(
    reachable: np.ndarray, angles: np.ndarray, window_radius: float, cluster_threshold: float
) -> np.ndarray:
    """§B, eq. (11): runs of consecutive obstacle points (D_i < L) with d_{i,i+1} < R_Thr [m].

    ``reachable`` (n,) D [m], ``angles`` (n,) [rad]. Returns (k, 2) int: inclusive [first, last] beam index of each
    block, in index order. d_{i,i+1}² = D_i² + D_{i+1}² − 2·D_i·D_{i+1}·cos γ_i (the law of cosines: the printed
    eq. lost its squares), γ_i = θ_{i+1} − θ_i. The polar points are (D_i, θ_i): eq. (11) as printed (the
    ``'ours'`` variant); :func:`cluster_points` takes any distances.
    """
    return cluster_points(reachable, obstacle_points(reachable, window_radius), angles, cluster_threshold)


def cluster_points(
    distances: np.ndarray, is_obstacle: np.ndarray, angles: np.ndarray, cluster_threshold: float
) -> np.ndarray:
    """§B, eq. (11) on any polar points: runs of consecutive beams with ``is_obstacle`` (n,) bool whose points
    (``distances`` (n,) [m], ``angles`` (n,) [rad]) are less than R_Thr = ``cluster_threshold`` [m] apart (law of
    cosines, :func:`_distance_squared`). Returns (k, 2) int inclusive [first, last] beam indices, in index order; a
    beam that is not an obstacle point always ends a block.
    """
    r = np.where(is_obstacle, distances, 0.0)
    squared = r * r
    # d_{i,i+1}² as _distance_squared computes it, the squares shared by the two gaps of each beam
    gap2 = squared[:-1] + squared[1:]
    gap2 -= 2.0 * r[:-1] * r[1:] * _geometry(angles).cos_step
    unlinked = ~((gap2 < cluster_threshold * cluster_threshold) & is_obstacle[:-1] & is_obstacle[1:])
    starts = is_obstacle.copy()
    starts[1:] &= unlinked
    ends = is_obstacle.copy()
    ends[:-1] &= unlinked
    return _index_pairs(starts.nonzero()[0], ends.nonzero()[0])


def paper_obstacle_points(reachable: np.ndarray, is_hit: np.ndarray, window_radius: float) -> np.ndarray:
    """§B, paper-literal variant: the laser's returns O_i (``is_hit`` (n,) bool) inside the rolling window,
    D_i < L [m] (``reachable`` (n,) D [m]); (n,) bool. A beam without a return has no point to cluster.
    """
    return is_hit & (reachable < window_radius)


def _index_pairs(first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """(k,) and (k,) beam indices -> (k, 2) [first, last] (faster than np.stack on small arrays)."""
    pairs = np.empty((first.size, 2), dtype=np.intp)
    pairs[:, 0] = first
    pairs[:, 1] = last
    return pairs


def _distance_squared(r1: np.ndarray, r2: np.ndarray, cos_dtheta: np.ndarray) -> np.ndarray:
    """Squared distance [m²] between polar points (r1, θ) and (r2, θ + Δθ), law of cosines."""
    return r1 * r1 + r2 * r2 - 2.0 * r1 * r2 * cos_dtheta


def merge_blocks(blocks: np.ndarray, reachable: np.ndarray, angles: np.ndarray, cluster_threshold: float) -> np.ndarray:
    """§B, Fig. 3: merge blocks the UGV cannot pass between. (k, 2) -> (k', 2) inclusive index ranges.

    For blocks a < b, when the last point of a and the first point of b are closer than R_Thr [m] (law of cosines on
    the polar points (``reachable``, ``angles``) (n,) [m, rad]: D in the ``'ours'`` variant, the raw d in the
    paper-literal one), a, b and every block between them become one block [first_a, last_b].
    """
    k = len(blocks)
    if k < 2:
        return blocks
    first, last = blocks[:, 0], blocks[:, 1]
    if k <= _FEW_BLOCKS:
        return _merge_few_blocks(first, last, reachable, angles, cluster_threshold)
    gap2 = _distance_squared(
        reachable[last][:, None], reachable[first][None, :], np.cos(angles[first][None, :] - angles[last][:, None])
    )
    index = np.arange(k)
    closes = (gap2 < cluster_threshold * cluster_threshold) & (index[None, :] > index[:, None])  # pairs a < b
    reach = np.where(closes, index[None, :], index[:, None]).max(axis=1)  # the last block each one merges with
    group_last = (np.maximum.accumulate(reach) == index).nonzero()[0]  # a group ends where no merge spans on
    group_first = np.empty_like(group_last)
    group_first[0] = 0
    group_first[1:] = group_last[:-1] + 1
    return _index_pairs(first[group_first], last[group_last])


_FEW_BLOCKS = 16  # up to this many blocks, §B's merge and §C's concave test loop over them in Python: cheaper
#   than a dozen numpy calls on tiny arrays (the paper's laser sees a few blocks)


def _merge_few_blocks(
    first: np.ndarray, last: np.ndarray, reachable: np.ndarray, angles: np.ndarray, cluster_threshold: float
) -> np.ndarray:
    """:func:`merge_blocks` for few blocks (first and last beam indices (k,) each), by a loop over the pairs of
    blocks: the same gaps (law of cosines, the cosines from numpy, the products and sums in the order of
    :func:`_distance_squared`), so the same merged blocks (k', 2).
    """
    k = first.size
    r_last, r_first = reachable[last].tolist(), reachable[first].tolist()
    cos_gap = np.cos(angles[first][None, :] - angles[last][:, None]).tolist()  # [a][b]: γ between a's end, b's start
    threshold2 = cluster_threshold * cluster_threshold
    group_first, group_last = [0], []
    spans_to = 0  # the last block the current group reaches so far
    for a in range(k):
        r1, cos_row = r_last[a], cos_gap[a]
        for b in range(k - 1, max(a, spans_to), -1):  # the farthest block a merges with, beyond the group's reach
            r2 = r_first[b]
            if r1 * r1 + r2 * r2 - 2.0 * r1 * r2 * cos_row[b] < threshold2:
                spans_to = b
                break
        if spans_to <= a:  # no merge spans on: the group ends with a
            group_last.append(a)
            if a + 1 < k:
                group_first.append(a + 1)
            spans_to = a + 1
    return _index_pairs(first[group_first], last[group_last])


# --- §C: symbol function -----------------------------------------------------------------------------------------


def symbol_function(
    reachable: np.ndarray, blocks: np.ndarray, window_radius: float, goal_distance: float = math.inf
) -> np.ndarray:
    """§C: B(i) (n,) uint8, 0 on the obstacle points of concave blocks, 1 elsewhere.

    ``reachable`` (n,) D [m], ``blocks`` (k, 2) merged blocks, ``window_radius`` L [m], ``goal_distance`` [m] from
    P_r. Beyond the paper: a beam with D_i ≥ the goal distance keeps B(i) = 1 too, since its strip is clear up to
    the goal, so the obstacle behind the goal cannot be the trap the concave rule avoids (measured: a goal 1.5 m
    before the closed end of a corridor made the whole scan one concave block, ``blocked`` in front of the goal).
    A block is concave when its
    first point is nearer than the beam before it and its last point nearer than the beam after it, a neighbour
    beam with D ≥ L, an unknown beam or the scan's edge counting as L (see the module docstring).
    As the paper says, B(i) = 0 "if obstacle point belongs to a concave block": a beam inside a merged block's index
    range whose D_i ≥ L is no obstacle point (§B) and keeps B(i) = 1. Its whole strip of half-width R is clear up
    to the window's edge (§A), so it is a passage whatever the merge of the blocks around it says; zeroing it
    deadlocked the UGV in forests, where trees beside it merged the whole scan into one concave block.
    """
    n = reachable.size
    symbol = np.ones(n, dtype=np.uint8)
    if len(blocks) == 0:
        return symbol
    if len(blocks) <= _FEW_BLOCKS:  # a loop over the blocks: the same comparisons, on their end beams only
        for first_beam, last_beam in blocks.tolist():
            left = window_radius if first_beam == 0 else _capped(float(reachable[first_beam - 1]), window_radius)
            right = window_radius if last_beam == n - 1 else _capped(float(reachable[last_beam + 1]), window_radius)
            if reachable[first_beam] < left and reachable[last_beam] < right:
                inside = reachable[first_beam : last_beam + 1]
                symbol[first_beam : last_beam + 1][(inside < window_radius) & ~(inside >= goal_distance)] = 0
        return symbol
    first, last = blocks[:, 0], blocks[:, 1]
    # neighbour distance: D capped at L, and L for unknown beams (fmin skips NaN) and beyond the scan's edges
    neighbour = np.empty(n + 2)
    neighbour[0] = neighbour[-1] = window_radius
    np.fmin(reachable, window_radius, out=neighbour[1:-1])
    concave = (reachable[first] < neighbour[first]) & (reachable[last] < neighbour[last + 2])
    if concave.any():
        # +1 at each concave block's first beam, -1 just after its last (0 where one ends and the next starts):
        # the running sum is 1 exactly on the concave blocks' beams
        edges = np.zeros(n + 1, dtype=np.int8)
        edges[first[concave]] = 1
        edges[last[concave] + 1] -= 1
        in_concave = np.cumsum(edges[:-1]) > 0
        symbol[in_concave & obstacle_points(reachable, window_radius) & ~(reachable >= goal_distance)] = 0
    return symbol


def _capped(value: float, window_radius: float) -> float:
    """A neighbour's distance [m] for §C's concave test: D capped at L, and L for an unknown beam (NaN)."""
    return window_radius if not value < window_radius else value


def paper_symbol_function(distances: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """§C as printed (the paper-literal variant): B(i) (n,) uint8, 0 over the whole index range of every concave
    block (merged gap beams included), 1 elsewhere; no exemption.

    ``distances`` (n,) [m]: the raw d of the points, seen from P_r; ``blocks`` (k, 2) merged blocks. A block is
    concave when "the distance of both ends of the block to the UGV are shorter than that of their adjacent
    block's ends": its first point is nearer (strictly) than the last point of the block before it, and its last
    point nearer than the first point of the block after it. A side without a block (the scan's edge, or no other
    block in the window) has no obstacle end: it counts as +inf, so a lone block is concave.
    """
    n = distances.size
    symbol = np.ones(n, dtype=np.uint8)
    if len(blocks) == 0:
        return symbol
    first, last = blocks[:, 0], blocks[:, 1]
    before = np.concatenate(([math.inf], distances[last[:-1]]))  # the end of the adjacent block before each
    after = np.concatenate((distances[first[1:]], [math.inf]))  # the end of the adjacent block after each
    concave = (distances[first] < before) & (distances[last] < after)
    edges = np.zeros(n + 1, dtype=np.int8)  # +1 at a concave block's first beam, -1 after its last
    edges[first[concave]] = 1
    edges[last[concave] + 1] -= 1
    symbol[np.cumsum(edges[:-1]) > 0] = 0
    return symbol


def symbol_blocks(
    d: np.ndarray,
    is_hit: np.ndarray,
    reachable: np.ndarray,
    angles: np.ndarray,
    params: VphParams,
    goal_distance: float,
) -> tuple[np.ndarray, np.ndarray]:
    """§B and §C in the variant of ``params``: (merged blocks (k, 2), B (n,) uint8).

    ``d`` (n,) raw distances [m] and ``is_hit`` (n,) the returns, both seen from P_r, ``reachable`` (n,) D [m],
    ``angles`` (n,) [rad], ``goal_distance`` [m] from P_r (inf without a goal). ``'ours'``: clustering and merging
    on (D_i, θ_i), :func:`symbol_function` with its exemptions. ``'paper'``: clustering and merging on the raw
    points (d_i, θ_i), :func:`paper_symbol_function`.
    """
    threshold = params.cluster_threshold
    if params.variant == 'paper':
        blocks = cluster_points(d, paper_obstacle_points(reachable, is_hit, params.window_radius), angles, threshold)
        blocks = merge_blocks(blocks, d, angles, threshold)
        return blocks, paper_symbol_function(d, blocks)
    blocks = merge_blocks(
        cluster_blocks(reachable, angles, params.window_radius, threshold), reachable, angles, threshold
    )
    return blocks, symbol_function(reachable, blocks, params.window_radius, goal_distance)


# --- §D: threshold function --------------------------------------------------------------------------------------


def safe_distance(speed: float, brake_deceleration: float, reaction_time: float, safety_margin: float) -> float:
    """§D: D_safe = v²/(2·a_brake) + |v|·t_react + margin [m] for speed v [m/s], a_brake [m/s²], t_react [s],
    margin [m]: the distance the UGV covers before it stands still, plus a margin.
    """
    v = abs(speed)
    return v * v / (2.0 * brake_deceleration) + v * reaction_time + safety_margin


def threshold_function(reachable: np.ndarray, d_safe: float) -> np.ndarray:
    """Eq. (12): H(i) = 1 where D_i > D_safe [m], else 0 (also on unknown beams); (n,) uint8."""
    return (reachable > d_safe).view(np.uint8)


# --- §E: cost function and direction -----------------------------------------------------------------------------


def admissible_directions(angles: np.ndarray, is_known: np.ndarray, max_direction_angle: float) -> np.ndarray:
    """Beams that may be chosen at all: known, and |θ_i| ≤ ``max_direction_angle`` [rad]; (n,) bool."""
    return is_known & (_geometry(angles).heading_offset <= max_direction_angle + _ANGLE_TOL)


def cost_function(
    reachable: np.ndarray,
    angles: np.ndarray,
    symbol: np.ndarray,
    threshold: np.ndarray,
    admissible: np.ndarray,
    goal_bearing: float,
    params: VphParams,
    previous_direction: float | None = None,
) -> np.ndarray:
    """Eqs. (13)–(14): C(i) = B(i)·H(i)·D̂_i / S(i) [m], S(i) = k1·hg_i + k2·ho_i + k3 [1]; (n,).

    hg_i = |θ_i − goal_bearing| and ho_i = |θ_i| [rad] (wrapped; the heading is 0 in the laser frame),
    D̂_i = min(D_i, L) [m] (the ``'ours'`` variant) or D̂_i = D_i, uncapped (``'paper'``; +inf for a free beam of a
    scanner without ``range_max`` gives C = +inf, and the ties of eq. 15 decide). C = 0 where not ``admissible``.
    Beyond the paper, with ``k_previous`` > 0 and a
    ``previous_direction`` [rad] (the last chosen m in this scan's frame), S gains k_previous·hp_i with
    hp_i = |θ_i − previous_direction|: the hysteresis term of VFH+, which keeps m from jumping between gaps of
    nearly equal cost from one scan to the next.
    """
    geometry = _geometry(angles)
    if geometry.all_finite:
        hg = _angle_magnitude(angles - goal_bearing)
    else:
        with np.errstate(invalid='ignore'):  # non-finite angles give NaN here and are not admissible
            hg = _angle_magnitude(angles - goal_bearing)
    s = params.k1 * hg + params.k2 * geometry.heading_offset + params.k3
    if params.k_previous > 0.0 and previous_direction is not None and math.isfinite(previous_direction):
        with np.errstate(invalid='ignore'):
            s = s + params.k_previous * _angle_magnitude(angles - previous_direction)
    gain = (symbol & threshold).view(bool) & admissible
    distance = reachable if params.variant == 'paper' else np.fmin(reachable, params.window_radius)
    # S > 0; NaN (unknown) beams are not admissible
    return np.divide(distance, s, out=np.zeros(distance.shape), where=gain)


def concave_fallback_cost(
    reachable: np.ndarray,
    angles: np.ndarray,
    threshold: np.ndarray,
    admissible: np.ndarray,
    goal_bearing: float,
    params: VphParams,
    previous_direction: float | None = None,
) -> np.ndarray:
    """Beyond the paper: eq. (13) with B ≡ 1, the cost when every direction with D > D_safe lies on a concave
    block. §C's concave rule keeps the UGV out of traps; but in clutter denser than the window (a BARN field seen
    from its edge: every beam meets a cylinder within L, the gaps between them narrower than R_Thr) the whole scan
    is one concave block and the paper's UGV stops for good (measured: barn_145, ``blocked`` at the start for the
    whole episode). Then the concave rule only ranks: the strips that reach farthest, nearest the goal, are the
    candidates, and the recovery and the stuck places (:mod:`vphmpc_ros.core.recovery`) handle a trap entered so.
    (n,) [m].
    """
    return cost_function(
        reachable,
        angles,
        np.ones(reachable.size, dtype=np.uint8),
        threshold,
        admissible,
        goal_bearing,
        params,
        previous_direction,
    )


def select_direction(cost: np.ndarray, angles: np.ndarray, goal_bearing: float) -> int | None:
    """Eq. (15): index m of the maximum of C [m], or None when no C(i) > 0.

    Ties (relative 1e-9) go to the beam nearest ``goal_bearing`` [rad], then nearest the heading (θ = 0), then to
    the lowest index.
    """
    if cost.size == 0:
        return None
    best = float(cost.max())
    if not best > 0.0:
        return None
    tied = (cost >= best * (1.0 - _TIE_RTOL)).nonzero()[0]
    if tied.size == 1:
        return int(tied[0])
    hg = _angle_magnitude(angles[tied] - goal_bearing)
    ho = _angle_magnitude(angles[tied])
    return int(tied[np.lexsort((tied, ho, hg))[0]])


# --- the whole step ----------------------------------------------------------------------------------------------


def compute_direction(
    ranges,
    angles,
    goal_bearing: float | None,
    goal_distance: float | None,
    speed: float,
    params: VphParams,
    *,
    range_min: float = 0.0,
    range_max: float = math.inf,
    previous_direction: float | None = None,
    turning: TurningLimits | None = None,
    concave_fallback: bool = False,
) -> VphResult:
    """VPH+ on one scan: §A–§E in order, eqs. (8)–(15).

    ``ranges`` (n,) [m] (REP 117) and ``angles`` (n,) [rad] per beam in the laser frame; ``goal_bearing`` [rad] and
    ``goal_distance`` [m] of the goal from the laser (None or NaN: no goal); ``speed`` [m/s] the UGV's current
    speed; ``range_min``/``range_max`` [m] the scanner's limits; ``previous_direction`` [rad] the last
    chosen direction in this scan's frame (used only with ``k_previous`` > 0, see :func:`cost_function`);
    ``turning`` (beyond the paper, :mod:`vphmpc_ros.core.turning_mask`): only the directions between its limits
    (bearings from P_r) are admissible, the car's masked histogram of VFH+; None: the paper's VPH+.
    ``concave_fallback`` (beyond the paper): when no direction has C > 0 but some would with B ≡ 1, those are the
    candidates (:func:`concave_fallback_cost`); False: the paper's VPH+, ``blocked``.
    Raises ``ValueError`` for arrays of different shapes or more than one dimension, a non-finite speed, a
    negative goal distance or invalid range limits; any range values (NaN, ±inf, out of range) and any beam count,
    including none, are handled.
    """
    ranges = np.asarray(ranges, dtype=np.float64)
    angles = np.asarray(angles, dtype=np.float64)
    if ranges.ndim != 1 or ranges.shape != angles.shape:
        raise ValueError(
            f'ranges and angles must be 1-D arrays of one length, got shapes {ranges.shape} and {angles.shape}'
        )
    if not (math.isfinite(range_min) and range_min >= 0.0):
        raise ValueError(f'range_min must be finite and >= 0, got {range_min!r}')
    if not range_max > range_min:  # may be +inf
        raise ValueError(f'range_max must be greater than range_min, got {range_max!r} <= {range_min!r}')
    if not math.isfinite(speed):
        raise ValueError(f'speed must be finite, got {speed!r}')
    goal_bearing = math.nan if goal_bearing is None else goal_bearing
    goal_distance = math.nan if goal_distance is None else goal_distance
    has_goal = math.isfinite(goal_bearing) and math.isfinite(goal_distance)
    if has_goal and goal_distance < 0.0:
        raise ValueError(f'goal_distance must be >= 0, got {goal_distance!r}')

    d, is_hit, is_known = interpret_ranges(ranges, angles, range_min, range_max)
    d, angles = recentre(d, angles, params.origin_offset)
    if has_goal and params.origin_offset > 0.0:
        goal_bearing, goal_distance = recentre_goal(goal_bearing, goal_distance, params.origin_offset)
    reach = min(params.window_radius, goal_distance) if has_goal else params.window_radius
    reachable = strip_distances(d, is_hit, angles, params.robot_radius, params.strip_half_width, reach)
    blocks, symbol = symbol_blocks(d, is_hit, reachable, angles, params, goal_distance if has_goal else math.inf)
    d_safe = safe_distance(speed, params.brake_deceleration, params.reaction_time, params.safety_margin)
    threshold = threshold_function(reachable, d_safe)

    index = None
    if not has_goal:
        status, goal_bearing, goal_distance = VphState.NO_GOAL, math.nan, math.nan
        cost = np.zeros(ranges.shape)
    else:
        goal_bearing = wrap_angle(goal_bearing)
        admissible = admissible_directions(angles, is_known, params.max_direction_angle)
        if turning is not None:
            admissible &= admissible_turns(angles, turning)
        cost = cost_function(reachable, angles, symbol, threshold, admissible, goal_bearing, params, previous_direction)
        if concave_fallback and not cost.any():
            cost = concave_fallback_cost(
                reachable, angles, threshold, admissible, goal_bearing, params, previous_direction
            )
        if goal_distance <= params.goal_tolerance:
            status = VphState.GOAL_REACHED
        else:
            index = select_direction(cost, angles, goal_bearing)
            status = VphState.BLOCKED if index is None else VphState.OK
    return VphResult(
        status=status,
        direction=None if index is None else wrap_angle(angles[index]),
        direction_index=index,
        free_distance=0.0 if index is None else float(reachable[index]),
        reachable=reachable,
        blocks=blocks,
        symbol=symbol,
        threshold=threshold,
        cost=cost,
        safe_distance=d_safe,
        goal_bearing=float(goal_bearing),
        goal_distance=float(goal_distance),
        angles=angles,
    )
