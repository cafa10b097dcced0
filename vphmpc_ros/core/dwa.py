"""The dynamic window approach (DWA) adapted to a car-like vehicle, as a baseline controller mode
(``controller: dwa``).

Pure core: numpy only; inputs are scan arrays and a few scalars, output a small dataclass.

Source: D. Fox, W. Burgard, S. Thrun, "The Dynamic Window Approach to Collision Avoidance", IEEE Robotics &
Automation Magazine 4(1), 1997. Their search space is the set of velocities (v, omega) (i) reachable within one
control period given the acceleration limits, the *dynamic window* (their eq. for V_d), (ii) *admissible*: the robot
can stop before the nearest obstacle on the trajectory, ``v <= sqrt(2 * dist(v, omega) * v_b)`` (their V_a); over it
they maximise ``G(v, omega) = sigma(alpha * heading + beta * dist + gamma * velocity)`` (their eq. 1).

Car-like adaptation (our choices, each documented and tested):

- Search space: steering angle delta and speed v instead of (v, omega); the window is what one control period
  ``dt`` reaches under the steering-rate and acceleration/deceleration limits,
  ``delta in [delta_0 - rate*dt, delta_0 + rate*dt] ∩ [-delta_max, delta_max]``,
  ``v in [v_0 - a_dec*dt, v_0 + a_acc*dt] ∩ [0, v_max]`` (no reversing), sampled on an ``n_steering x n_speed``
  grid (:func:`dynamic_window`).
- Trajectories: constant (delta, v) held over ``horizon``, the kinematic bicycle model about the rear axle
  (``x' = v cos psi, y' = v sin psi, psi' = v tan(delta) / L``), integrated exactly: circular arcs of curvature
  ``tan(delta) / L``, like the original's circular trajectories (:func:`rollout`).
- Footprint: circles of ``vehicle_radius`` centred ``footprint_offsets`` ahead of base_link along the heading (one
  circle gives the original's round robot; :meth:`DwaParams.from_vehicle` covers the chassis rectangle with two).
  Clearance = distance from the circles to the scan's points minus the radius (:func:`footprint_clearance`).
- Path of a sample: in the original, ``dist(v, omega)`` is measured along the *curvature* the velocities define.
  A car's curvature ``tan(delta) / L`` depends on the steering angle alone, so collisions, clearance and heading are
  evaluated along the steering angle's arc over the length ``v_max * horizon``, the same for every speed
  (:func:`sample_paths`); the speed only enters admissibility and the velocity term. Evaluated along the distance
  each speed covers in the horizon instead, standing still keeps both the clearance and the heading of now, and
  the vehicle stopped for good in front of any obstacle nearer than ``clearance_cap`` plus that distance (BARN
  worlds, forests).
- Admissible: the vehicle can stop before the first collision on its path, counting the period it travels before
  the next command: ``v*dt + v^2 / (2 a_dec) <= s_free``, ``s_free`` the arc length to the last collision-free
  pose of the path (:func:`admissible`). The horizon must cover that stopping distance at ``v_max`` (validated),
  so no collision beyond the path can make a sample inadmissible.
- Objective, each term fixed-normalised to [0, 1] (not relative to the sample set, so weights keep their meaning):
  heading = ``1 - |theta| / pi`` with theta the bearing of the goal from the pose at the *end* of the path (the
  original evaluates it after one period plus braking; a car-like vehicle changes heading too slowly in that
  distance for the term to tell steering angles apart); clearance = the path's smallest clearance capped at
  ``clearance_cap``, divided by it (0 for a path that collides; the original's ``dist`` is the arc length to that
  collision); velocity = ``v / v_max``. Ties go to the sample nearest the current steering angle. The returned
  trajectory is the rollout at the chosen speed (what the vehicle drives in the horizon).
- No admissible sample: speed 0 (brake) with the steering angle held, status ``blocked``.

Scan points: as :func:`vphmpc_ros.core.scan_arrays.scan_points` (``NaN`` and ``+inf`` beams give no
point, ``-inf`` a point at the laser). See :func:`dwa_command` for the call shared
with :func:`vphmpc_ros.core.ftg.ftg_command`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from vphmpc_ros.core.scan_arrays import scan_points, validated_scan

DWA_OK = 'ok'  # an admissible sample was chosen
DWA_BLOCKED = 'blocked'  # no admissible sample: the command brakes


@dataclass(frozen=True)
class DwaParams:
    """Dynamic-window settings and the vehicle limits they need. Validated on construction (``ValueError`` naming
    the parameter).
    """

    wheelbase: float = 0.3302  # [m] L
    max_steering_angle: float = 0.4189  # [rad] delta_max
    max_steering_rate: float = 3.2  # [rad/s]
    max_speed: float = 2.0  # [m/s]
    max_acceleration: float = 3.0  # [m/s^2]
    max_deceleration: float = 4.0  # [m/s^2] braking ability, a_dec
    laser_x: float = 0.275  # [m] laser ahead of base_link
    vehicle_radius: float = 0.262  # [m] radius of each footprint circle (margin included)
    footprint_offsets: tuple[float, ...] = (0.02, 0.31)  # [m] circle centres ahead of base_link
    control_period: float = 0.1  # [s] dt, the time one command is applied
    horizon: float = 2.0  # [s] rollout duration
    rollout_step: float = 0.05  # [s] time between rollout poses
    n_steering: int = 11  # [-] steering samples in the window
    n_speed: int = 5  # [-] speed samples in the window
    heading_weight: float = 1.0  # [-] alpha
    clearance_weight: float = 0.5  # [-] beta
    speed_weight: float = 0.3  # [-] gamma
    clearance_cap: float = 1.0  # [m] clearance counted up to this

    def __post_init__(self) -> None:
        positive = (
            'wheelbase',
            'max_steering_angle',
            'max_steering_rate',
            'max_speed',
            'max_acceleration',
            'max_deceleration',
            'vehicle_radius',
            'control_period',
            'horizon',
            'rollout_step',
            'clearance_cap',
        )
        non_negative = ('laser_x', 'heading_weight', 'clearance_weight', 'speed_weight')
        for name in positive + non_negative:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f'parameter {name!r}: must be a finite number, got {value!r}')
            if name in positive and value <= 0.0:
                raise ValueError(f'parameter {name!r}: must be > 0, got {value}')
            if name in non_negative and value < 0.0:
                raise ValueError(f'parameter {name!r}: must be >= 0, got {value}')
        for name in ('n_steering', 'n_speed'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f'parameter {name!r}: must be an integer >= 1, got {value!r}')
        offsets = self.footprint_offsets
        if (
            not isinstance(offsets, tuple)
            or not offsets
            or not all(isinstance(o, (int, float)) and not isinstance(o, bool) and math.isfinite(o) for o in offsets)
        ):
            raise ValueError(
                f"parameter 'footprint_offsets': must be a non-empty tuple of finite numbers [m], got {offsets!r}"
            )
        if self.max_steering_angle >= math.pi / 2:
            raise ValueError(f"parameter 'max_steering_angle': must be < pi/2 rad, got {self.max_steering_angle}")
        if self.rollout_step > self.horizon:
            raise ValueError(
                f"parameter 'rollout_step': must be <= horizon ({self.horizon} s), got {self.rollout_step}"
            )
        stop_time = self.control_period + self.max_speed / (2.0 * self.max_deceleration)
        if self.horizon < stop_time:
            raise ValueError(
                f"parameter 'horizon': must cover the stopping distance at max_speed, i.e. be >= "
                f'control_period + max_speed / (2 max_deceleration) = {stop_time:.3f} s, '
                f'got {self.horizon}'
            )
        if self.heading_weight + self.clearance_weight + self.speed_weight <= 0.0:
            raise ValueError("parameter 'heading_weight': the weights must not all be zero")

    @classmethod
    def from_vehicle(cls, vehicle, margin: float = 0.05, **overrides) -> DwaParams:
        """Settings for a :class:`vphmpc_ros.core.vehicle.VehicleParams`: its limits and laser position, and two
        footprint circles that cover its chassis rectangle (centred at the front and rear quarter of the body, of
        radius ``hypot(length/4, width/2)``) grown by ``margin`` [m]; ``overrides`` replace any field.
        """
        centre = 0.5 * vehicle.body_length - vehicle.body_rear_overhang  # [m] chassis centre ahead of base_link
        quarter = 0.25 * vehicle.body_length
        base = cls(
            wheelbase=vehicle.wheelbase,
            max_steering_angle=vehicle.max_steering_angle,
            max_steering_rate=vehicle.max_steering_rate,
            max_speed=vehicle.max_speed,
            max_acceleration=vehicle.max_acceleration,
            max_deceleration=vehicle.max_deceleration,
            laser_x=vehicle.laser_x,
            vehicle_radius=math.hypot(quarter, vehicle.half_width) + margin,
            footprint_offsets=(centre - quarter, centre + quarter),
        )
        unknown = set(overrides) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f'parameter {sorted(unknown)[0]!r}: unknown DWA parameter')
        return replace(base, **overrides)


@dataclass(frozen=True)
class DwaCommand:
    """One dynamic-window decision. Angles [rad], speeds [m/s], lengths [m], frame base_link."""

    steering_angle: float  # [rad] command, within the window
    speed: float  # [m/s] command, within the window (0 when blocked)
    status: str  # DWA_OK or DWA_BLOCKED
    score: float  # [-] objective of the chosen sample (NaN when blocked)
    trajectory: np.ndarray  # (K+1, 3) chosen rollout (x [m], y [m], psi [rad]); (0, 3) when blocked
    min_clearance: float  # [m] smallest clearance along its path (inf without obstacle points; NaN when blocked)
    admissible_count: int  # [-] admissible samples
    sample_count: int  # [-] samples evaluated


def dynamic_window(steering_angle: float, speed: float, params: DwaParams) -> tuple[np.ndarray, np.ndarray]:
    """The (delta, v) samples reachable in one ``control_period`` (Fox et al. 1997, V_d, with V_s the limits
    ``|delta| <= delta_max``, ``0 <= v <= v_max``). Current ``steering_angle`` [rad] and ``speed`` [m/s] (clipped
    into the limits first) -> (delta (S,) [rad], v (S,) [m/s]), S = n_steering * n_speed, delta-major.
    """
    dt = params.control_period
    d0 = float(np.clip(steering_angle, -params.max_steering_angle, params.max_steering_angle))
    v0 = float(np.clip(speed, 0.0, params.max_speed))
    d_lo = max(-params.max_steering_angle, d0 - params.max_steering_rate * dt)
    d_hi = min(params.max_steering_angle, d0 + params.max_steering_rate * dt)
    v_lo = max(0.0, v0 - params.max_deceleration * dt)
    v_hi = min(params.max_speed, v0 + params.max_acceleration * dt)
    deltas = np.linspace(d_lo, d_hi, params.n_steering) if params.n_steering > 1 else np.array([d0])
    speeds = np.linspace(v_lo, v_hi, params.n_speed) if params.n_speed > 1 else np.array([v_hi])
    d_grid, v_grid = np.meshgrid(deltas, speeds, indexing='ij')
    return d_grid.ravel(), v_grid.ravel()


def rollout(deltas: np.ndarray, speeds: np.ndarray, params: DwaParams) -> np.ndarray:
    """Kinematic bicycle model (rear axle) under constant (delta, v), integrated exactly (circular arcs of
    curvature ``kappa = tan(delta) / L``) from the origin of base_link at times ``0, h, ..., K h`` (h =
    ``rollout_step``, K = ceil(horizon / h)). (S,) [rad], (S,) [m/s] -> poses (S, K+1, 3): x [m], y [m], psi [rad].
    """
    steps = math.ceil(params.horizon / params.rollout_step - 1e-9)
    t = np.arange(steps + 1) * params.rollout_step  # (K+1,) [s]
    s = speeds[:, None] * t[None, :]  # (S, K+1) [m] arc length
    kappa = (np.tan(deltas) / params.wheelbase)[:, None]  # (S, 1) [1/m]
    psi = kappa * s
    straight = np.abs(kappa) < 1e-9
    safe = np.where(straight, 1.0, kappa)
    x = np.where(straight, s, np.sin(psi) / safe)
    y = np.where(straight, 0.5 * kappa * s * s, (1.0 - np.cos(psi)) / safe)
    return np.stack((x, y, psi), axis=-1)


def footprint_clearance(poses: np.ndarray, points: np.ndarray, params: DwaParams) -> np.ndarray:
    """Clearance of the footprint circles at each pose: smallest distance from any circle centre to any point,
    minus ``vehicle_radius``; negative when overlapping. poses (S, K+1, 3), points (P, 2) [m] -> (S, K+1) [m]
    (+inf without points).
    """
    if len(points) == 0:
        return np.full(poses.shape[:2], np.inf)
    offsets = np.asarray(params.footprint_offsets, dtype=float)  # (C,)
    cos_psi, sin_psi = np.cos(poses[..., 2:3]), np.sin(poses[..., 2:3])  # (S, K+1, 1)
    cx = poses[..., 0:1] + offsets * cos_psi  # (S, K+1, C)
    cy = poses[..., 1:2] + offsets * sin_psi
    d2 = (cx[..., None] - points[:, 0]) ** 2 + (cy[..., None] - points[:, 1]) ** 2  # (S, K+1, C, P)
    return np.sqrt(d2.min(axis=(2, 3))) - params.vehicle_radius


def sample_paths(deltas: np.ndarray, params: DwaParams) -> tuple[np.ndarray, np.ndarray]:
    """The arc of each steering sample, ``v_max * horizon`` long, sampled like a rollout at ``v_max``: the path
    along which its collisions and clearance are measured, whatever its speed. (S,) [rad] -> (poses (U, K+1, 3) of
    the U distinct steering angles, index (S,) of each sample's arc).
    """
    unique, index = np.unique(deltas, return_inverse=True)
    return rollout(unique, np.full(unique.shape, params.max_speed), params), index


def free_arc_length(clearance: np.ndarray, speeds: np.ndarray, params: DwaParams) -> np.ndarray:
    """Arc length [m] to the last collision-free pose before the first collision of each rollout (inf when the
    rollout never collides; 0 when it starts in collision). clearance (S, K+1) [m], speeds (S,) [m/s] -> (S,).
    """
    colliding = clearance < 0.0
    first = np.argmax(colliding, axis=1)  # (S,)
    s_free = speeds * np.maximum(first - 1, 0) * params.rollout_step
    return np.where(colliding.any(axis=1), s_free, np.inf)


def admissible(speeds: np.ndarray, s_free: np.ndarray, params: DwaParams) -> np.ndarray:
    """Fox et al. 1997, V_a, with one period of travel before braking: ``v*dt + v^2/(2 a_dec) <= s_free``.
    (S,) [m/s], (S,) [m] -> (S,) bool.
    """
    stop = speeds * params.control_period + speeds**2 / (2.0 * params.max_deceleration)
    return stop <= s_free


def objective(
    poses: np.ndarray, clearance: np.ndarray, speeds: np.ndarray, goal_xy: np.ndarray, params: DwaParams
) -> np.ndarray:
    """Fox et al. 1997 eq. 1 with fixed normalisation: ``alpha*heading + beta*clearance + gamma*velocity``, each in
    [0, 1] (see the module docstring). poses (S, K+1, 3) and clearance (S, K+1) [m] along each sample's path
    (:func:`sample_paths`), speeds (S,) [m/s], goal (2,) [m] in base_link -> (S,) [-].
    """
    end = poses[:, -1, :]
    bearing = np.arctan2(goal_xy[1] - end[:, 1], goal_xy[0] - end[:, 0]) - end[:, 2]
    theta = np.abs(np.arctan2(np.sin(bearing), np.cos(bearing)))
    heading = 1.0 - theta / math.pi
    clear = np.clip(clearance.min(axis=1), 0.0, params.clearance_cap) / params.clearance_cap
    velocity = speeds / params.max_speed
    return params.heading_weight * heading + params.clearance_weight * clear + params.speed_weight * velocity


def dwa_command(
    ranges, angles, *, goal_bearing: float, goal_distance: float, speed: float, steering_angle: float, params: DwaParams
) -> DwaCommand:
    """One dynamic-window step: scan, goal and current state -> steering angle [rad] and speed [m/s].

    ``ranges`` (N,) [m] and ``angles`` (N,) [rad, laser frame] as :func:`vphmpc_ros.core.scan_arrays.validated_scan`;
    ``goal_bearing`` [rad] and ``goal_distance`` [m] of the goal from ``base_link`` in the vehicle frame;
    ``speed`` [m/s] and ``steering_angle`` [rad] now, the centre of the dynamic window. Raises ``ValueError`` for a
    malformed scan or a non-finite goal or state.
    """
    ranges, angles = validated_scan(ranges, angles)
    for name, value in (
        ('goal_bearing', goal_bearing),
        ('goal_distance', goal_distance),
        ('speed', speed),
        ('steering_angle', steering_angle),
    ):
        if not math.isfinite(value):
            raise ValueError(f'dwa_command: {name} must be finite, got {value!r}')
    points = scan_points(ranges, angles, params.laser_x)
    goal_xy = goal_distance * np.array([math.cos(goal_bearing), math.sin(goal_bearing)])
    deltas, speeds = dynamic_window(steering_angle, speed, params)
    poses = rollout(deltas, speeds, params)
    paths, path_of = sample_paths(deltas, params)
    path_clearance = footprint_clearance(paths, points, params)
    s_free = free_arc_length(path_clearance, np.full(len(paths), params.max_speed), params)[path_of]
    clearance = path_clearance[path_of]
    ok = admissible(speeds, s_free, params)
    if not ok.any():
        held = float(np.clip(steering_angle, -params.max_steering_angle, params.max_steering_angle))
        return DwaCommand(held, 0.0, DWA_BLOCKED, math.nan, np.zeros((0, 3)), math.nan, 0, len(deltas))
    score = np.where(ok, objective(paths[path_of], clearance, speeds, goal_xy, params), -np.inf)
    best_score = score.max()
    tied = np.flatnonzero(score >= best_score - 1e-12)
    best = int(tied[np.argmin(np.abs(deltas[tied] - steering_angle))])
    return DwaCommand(
        float(deltas[best]),
        float(speeds[best]),
        DWA_OK,
        float(score[best]),
        poses[best],
        float(clearance[best].min()),
        int(ok.sum()),
        len(deltas),
    )
