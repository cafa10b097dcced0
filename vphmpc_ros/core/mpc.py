"""Model predictive steering controller of Liu, Gong and Chen (paper §II and §III.F), on OSQP.

Pure core: numpy, scipy.sparse and osqp only; inputs and outputs are arrays and small dataclasses.

Model (eqs. 1-7). State ξ = (x, y, θ) of the centre of the rear axle (``base_link``) [m, m, rad], input δ, the
front-wheel (steering) angle [rad], speed v [m/s] given. The nonlinear model (1) is linearised about a reference
trajectory (4) and discretised with forward Euler and sampling time T (5)-(7); eq. (7)'s 1/cos²δ_r is
d(tan δ)/dδ.

Reference (§III.F). N_p points along the desired direction m from the current position, spaced v_r·T, with
θ_r = m and δ_r = 0. The whole QP is written in the *reference frame*: origin at the current position, x axis along
m. There the reference is (k·v_r·T, 0, 0), Q weighs the along-track, cross-track and heading errors (a diagonal Q in
world axes would make the controller depend on the absolute direction of m), and the controller is invariant to a
rotation or translation of the world.

Optimisation (eq. 16), our reading of its indices:

    J = Σ_{k=1}^{N_p} ‖ξ_k − ξ_ref,k‖²_Q + ‖ξ_{N_p} − ξ_ref,N_p‖²_{Q_f}
      + Σ_{j=0}^{N_c−1} R·(δ_j − δ_{j−1})² + Σ_{k=0}^{N_p−1} S·(δ_k − δ_ref)²,

with δ_{−1} the steering angle applied now (so the first move is penalised and rate-limited like the others),
δ_k = δ_{N_c−1} for k ≥ N_c (input held after the control horizon), δ_ref = δ_r = 0, and Q_f = terminal_weight·Q
(0: no terminal cost, as in the paper). Subject to |δ_j| ≤ δ_max and |δ_j − δ_{j−1}| ≤ δ̇_max·T.

Linearisation trajectory ξ̄, δ̄: the straight reference itself (the paper), or (option ``relinearize``, the default
by measurement: ``tools/mpc_option_study.py``) the nonlinear rollout from the current state of the previous
solution's inputs shifted by one step; the paper names its linearisation as a weakness, and about δ_r = 0 the model
underestimates tan δ by 10 % at 30°. The QP is condensed: the deviations e_k = ξ_k − ξ̄_k are eliminated with the
linear model, leaving the N_c steering angles as variables (:class:`SteeringQp`). Its sparsity pattern depends only
on N_c: it is built and set up in OSQP once; each step updates q, l, u and, when they changed, the values of P, and
OSQP warm-starts from the previous solution.

Speed law (:func:`commanded_speed`) and fallback on a failed solve (:func:`rate_limited_steering` at reduced speed)
complete the controller (:class:`MpcController`; both are ours: the paper gives only v_r); VPH+ alone, ``vph_only``
(:func:`vph_only_steering`, our steering law: the paper does not say how its VPH+ baseline steers), is
:class:`VphOnlyController`. Both answer the interface of :mod:`vphmpc_ros.core.control`. The guards beyond the paper
(the path check against the scan and the reversing recovery) are one layer around the MPC:
:mod:`vphmpc_ros.core.guards`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np
import osqp
import scipy.sparse as sp

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.control import (
    CommandSource,
    ControlInputs,
    ControllerStats,
    ControlResult,
    brake_result,
    held_steering,
)

NX = 3  # state dimension (x, y, θ)


# --- parameters -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MpcParams:
    """Settings of the heading-following controllers (``vphmpc``, ``vph_only``) and of the guards of ``vphmpc``
    (beyond the paper, :mod:`vphmpc_ros.core.guards`), and the vehicle limits they need. Validated on construction
    (``ValueError`` naming the parameter).
    """

    wheelbase: float = 0.6  # [m] L
    max_steering_angle: float = math.radians(30.0)  # [rad] δ_max
    max_steering_rate: float = math.radians(70.0)  # [rad/s] δ̇_max
    max_speed: float = 2.0  # [m/s]
    max_acceleration: float = 1.0  # [m/s^2]
    max_deceleration: float = 2.0  # [m/s^2] braking ability, used by the stopping-distance speed law
    sample_time: float = 0.05  # [s] T, the scan period
    prediction_horizon: int = 30  # [steps] N_p
    control_horizon: int = 10  # [steps] N_c <= N_p
    q_along: float = 0.1  # [1/m^2] Q, along-track error
    q_cross: float = 0.1  # [1/m^2] Q, cross-track error
    q_heading: float = 1.0  # [1/rad^2] Q, heading error
    r_steering_rate: float = 8.0  # [1/rad^2] R, per change of δ between steps (8 by the suites: docs/benchmarks)
    s_steering: float = 0.05  # [1/rad^2] S, on δ − δ_ref
    terminal_weight: float = 0.0  # [-] Q_f = terminal_weight·Q on the last predicted state
    relinearize: bool = True  # linearise about the previous solution instead of the reference
    reference_speed: float = 1.0  # [m/s] v_r before the reductions of the speed law
    stop_margin: float = 0.3  # [m] kept free ahead when stopping along the chosen direction
    goal_deceleration: float = 0.5  # [m/s^2] deceleration planned for arriving at the goal
    min_turning_speed: float = 0.3  # [m/s] floor of the turning reduction v_r·cos(m − θ)
    path_check: bool = True  # vphmpc: check the predicted path against the scan (path_safety)
    path_deceleration: float = 0.5  # [m/s^2] planned stop before a predicted contact: v <= sqrt(2 a s)
    path_clearance: float = 0.05  # [m] added to every side of the body rectangle in the path check
    path_receding: bool = True  # vphmpc: a point already within the clearance counts only where the path nears it
    memory_radius: float = 0.0  # [m] obstacle points kept while this near; 0 = derived from the kinematics
    recovery_delay: float = 1.0  # [s] at rest with no way forward before reversing (vphmpc)
    recovery_speed: float = 0.3  # [m/s] reversing speed of the recovery
    recovery_distance: float = 0.5  # [m] retraced by the first recovery at a place (k-th: k times); 0 = none
    recovery_max_distance: float = 2.0  # [m] the most one recovery retraces
    recovery_behind_distance: float = 8.0  # [m] a retrace goes on this far while the planner's way lies behind
    stuck_radius: float = 0.5  # [m] recoveries starting this near each other are at one place
    recovery_turn_round: bool = True  # vphmpc: a k-point turn where the way lies behind (core/turn_round.py)
    turn_round_segments: int = 7  # [-] the most segments of one turn-round
    turn_round_tolerance: float = 0.35  # [rad] a turn-round is done with the sub-goal this near straight ahead
    turn_round_away: float = 0.5  # [m] driving forward with the way behind, the goal this much farther: turn round
    subgoal_steering_rate: float = 1.0  # [-] vphmpc, beyond the paper: the fraction of δ̇_max the steering may
    #   change by per step while VPH+ steers to a sub-goal (the status's subgoal_bearing finite); 1 = the full rate
    #   (the default: 0.5 meets MRPB's smoothness target but reaches fewer tests, docs/benchmarks)
    follow_reference_path: bool = True  # vphmpc, beyond the paper: where the status carries a kinematic path,
    #   the reference points lie along it (path_reference), not on §III.F's straight line along m
    fallback_speed_factor: float = 0.5  # [-] speed factor while the solver fails
    max_iterations: int = 4000  # [-] OSQP iteration limit per step
    solver_tolerance: float = 1e-4  # [-] OSQP eps_abs = eps_rel

    def __post_init__(self) -> None:
        positive = (
            'wheelbase',
            'max_steering_angle',
            'max_steering_rate',
            'max_speed',
            'max_acceleration',
            'max_deceleration',
            'sample_time',
            'goal_deceleration',
            'solver_tolerance',
            'path_deceleration',
            'subgoal_steering_rate',
        )
        non_negative = (
            'q_along',
            'q_cross',
            'q_heading',
            'r_steering_rate',
            's_steering',
            'terminal_weight',
            'reference_speed',
            'stop_margin',
            'fallback_speed_factor',
            'min_turning_speed',
            'path_clearance',
            'memory_radius',
            'stuck_radius',
            'recovery_max_distance',
            'recovery_behind_distance',
            'recovery_delay',
            'recovery_speed',
            'recovery_distance',
            'turn_round_tolerance',
            'turn_round_away',
        )
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in positive + non_negative and (
                isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            ):
                raise ValueError(f'parameter {f.name!r}: must be a finite number, got {value!r}')
            if f.name in positive and value <= 0.0:
                raise ValueError(f'parameter {f.name!r}: must be > 0, got {value}')
            if f.name in non_negative and value < 0.0:
                raise ValueError(f'parameter {f.name!r}: must be >= 0, got {value}')
        for name in ('prediction_horizon', 'control_horizon', 'max_iterations', 'turn_round_segments'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f'parameter {name!r}: must be an integer >= 1, got {value!r}')
        if self.control_horizon > self.prediction_horizon:
            raise ValueError(
                f"parameter 'control_horizon': must be <= prediction_horizon "
                f'({self.prediction_horizon}), got {self.control_horizon}'
            )
        for name in ('relinearize', 'path_check', 'recovery_turn_round', 'follow_reference_path'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'parameter {name!r}: must be a bool, got {getattr(self, name)!r}')
        if self.max_steering_angle >= math.pi / 2:
            raise ValueError(f"parameter 'max_steering_angle': must be < pi/2 rad, got {self.max_steering_angle}")
        if self.reference_speed > self.max_speed:
            raise ValueError(
                f"parameter 'reference_speed': {self.reference_speed} m/s exceeds the vehicle's "
                f'max_speed {self.max_speed} m/s'
            )
        if not (0.0 < self.subgoal_steering_rate <= 1.0):
            raise ValueError(f"parameter 'subgoal_steering_rate': must be in (0, 1], got {self.subgoal_steering_rate}")
        if self.fallback_speed_factor > 1.0:
            raise ValueError(f"parameter 'fallback_speed_factor': must be <= 1, got {self.fallback_speed_factor}")
        if self.q_heading + self.q_cross + self.q_along <= 0.0:
            raise ValueError("parameter 'q_heading': Q must not be all zero (q_along + q_cross + q_heading > 0)")

    @property
    def max_steering_step(self) -> float:
        """Largest change of δ in one sampling period, δ̇_max·T [rad]."""
        return self.max_steering_rate * self.sample_time


class VehicleLimits(Protocol):
    """The vehicle-file fields (``vphmpc_ros.core.vehicle.VehicleParams``) that :class:`MpcParams` takes over."""

    @property
    def wheelbase(self) -> float:
        """L [m]."""

    @property
    def max_steering_angle(self) -> float:
        """δ_max [rad]."""

    @property
    def max_steering_rate(self) -> float:
        """δ̇_max [rad/s]."""

    @property
    def max_speed(self) -> float:
        """[m/s]."""

    @property
    def max_acceleration(self) -> float:
        """[m/s^2]."""

    @property
    def max_deceleration(self) -> float:
        """The braking ability [m/s^2]."""


def params_for_vehicle(vehicle: VehicleLimits, **settings) -> MpcParams:
    """:class:`MpcParams` with the limits of ``vehicle`` (any :class:`VehicleLimits`, e.g. a ``VehicleParams``) and
    the controller ``settings``.
    """
    return MpcParams(
        wheelbase=float(vehicle.wheelbase),
        max_steering_angle=float(vehicle.max_steering_angle),
        max_steering_rate=float(vehicle.max_steering_rate),
        max_speed=float(vehicle.max_speed),
        max_acceleration=float(vehicle.max_acceleration),
        max_deceleration=float(vehicle.max_deceleration),
        **settings,
    )


# --- the model (eqs. 1-7) ---------------------------------------------------------------------------------------


def error_model_entries(theta_r, delta_r, speed: float, wheelbase: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (4): the non-zero entries of the continuous linear error model about a reference (θ_r, δ_r) at speed v_r.

    theta_r, delta_r (...) [rad]. Returns ∂ẋ/∂θ = −v_r·sin θ_r [m/s], ∂ẏ/∂θ = v_r·cos θ_r [m/s] and
    ∂θ̇/∂δ = v_r / (L·cos²δ_r) [1/s], each (...); every other entry of ∂f/∂ξ and ∂f/∂δ is 0.
    """
    theta_r, delta_r = np.broadcast_arrays(np.asarray(theta_r, dtype=float), np.asarray(delta_r, dtype=float))
    return -speed * np.sin(theta_r), speed * np.cos(theta_r), speed / (wheelbase * np.cos(delta_r) ** 2)


def discrete_error_model(
    theta_r, delta_r, speed: float, wheelbase: float, sample_time: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (5)-(7): forward-Euler discretisation of (4), ξ̃(k+1) = A·ξ̃(k) + B·ũ(k).

    Returns A_{k,t} = I + T·∂f/∂ξ (..., 3, 3) (eq. 6) and B_{k,t} = T·∂f/∂δ (..., 3) (eq. 7) for references
    theta_r, delta_r (...) [rad], T [s]. The QP uses the entries (:func:`error_model_entries` times T) directly.
    """
    dx_dtheta, dy_dtheta, dtheta_ddelta = error_model_entries(theta_r, delta_r, speed, wheelbase)
    a = np.zeros(dx_dtheta.shape + (NX, NX))
    a[..., [0, 1, 2], [0, 1, 2]] = 1.0
    a[..., 0, 2] = sample_time * dx_dtheta
    a[..., 1, 2] = sample_time * dy_dtheta
    b = np.zeros(dx_dtheta.shape + (NX,))
    b[..., 2] = sample_time * dtheta_ddelta
    return a, b


def rollout(state0, steering, speed: float, wheelbase: float, sample_time: float) -> np.ndarray:
    """The nonlinear model (1), ẋ = v·cos θ, ẏ = v·sin θ, θ̇ = v·tan δ / L, stepped with forward Euler as in (5),
    ξ(k+1) = ξ(k) + T·f(ξ(k), δ(k)), from ξ(0) under the inputs δ(0) … δ(N−1).

    state0 (3,) [m, m, rad]; steering (N,) [rad]; speed v [m/s]; wheelbase L [m]; T [s]. Returns ξ(0) … ξ(N)
    (N+1, 3). θ̇ depends on δ only and ẋ, ẏ on θ only, so the recursion is cumulative sums: no loop over the horizon.
    """
    state0 = np.asarray(state0, dtype=float)
    step = speed * sample_time  # [m] per sampling period
    states = np.empty((len(steering) + 1, NX))
    states[0] = state0
    theta = states[:, 2]
    theta[1:] = state0[2] + np.cumsum(step * np.tan(np.asarray(steering, dtype=float)) / wheelbase)
    states[1:, 0] = state0[0] + np.cumsum(step * np.cos(theta[:-1]))
    states[1:, 1] = state0[1] + np.cumsum(step * np.sin(theta[:-1]))
    return states


def straight_reference(speed: float, sample_time: float, horizon: int) -> np.ndarray:
    """§III.F reference points, in the reference frame (origin at the current position, x along m).

    Returns ξ_ref(0) … ξ_ref(N_p) (N_p+1, 3) = (k·v_r·T, 0, 0) [m, m, rad]; δ_ref = 0. This is a trajectory of
    eq. (5) with δ = 0, so the error model (4)-(7) about it is exact up to linearisation.
    """
    reference = np.zeros((horizon + 1, NX))
    reference[:, 0] = speed * sample_time * np.arange(horizon + 1)
    return reference


def path_reference(path, state, desired_heading: float, speed: float, sample_time: float, horizon: int) -> np.ndarray:
    """Beyond the paper (vphmpc): reference points along a curved ``path`` (K, 3) [m, m, rad] of base_link poses
    (world, from the vehicle's place on it; vph_node's kinematic path, :mod:`vphmpc_ros.core.kinematic_path`)
    instead of §III.F's straight line: the poses k·v_r·T along it (k = 0 … ``horizon``, the last pose's beyond its
    end), in the reference frame of ``state`` (3,) and ``desired_heading`` [rad], shifted so that the first lies at
    the vehicle, like the straight reference: (horizon+1, 3) [m, m, rad]. The MPC then plans the turn the path
    takes, and the path check tests that turn, not a straight line into the wall the path turns away from.
    """
    path = np.asarray(path, dtype=float).reshape(-1, 3)
    steps = np.hypot(np.diff(path[:, 0]), np.diff(path[:, 1]))
    along = np.concatenate(([0.0], np.cumsum(steps)))  # [m]
    wanted = np.minimum(speed * sample_time * np.arange(horizon + 1), along[-1])
    x = np.interp(wanted, along, path[:, 0])
    y = np.interp(wanted, along, path[:, 1])
    theta = np.interp(wanted, along, np.unwrap(path[:, 2]))
    c, s = math.cos(desired_heading), math.sin(desired_heading)
    dx, dy = x - state[0], y - state[1]
    reference = np.column_stack((c * dx + s * dy, -s * dx + c * dy, wrap_angle(theta - desired_heading)))
    reference[:, :2] -= reference[0, :2]
    return reference


def to_reference_frame(state, desired_heading: float) -> np.ndarray:
    """World state (3,) -> the reference frame of §III.F at that state: (0, 0, wrap(θ − m)) [m, m, rad]."""
    return np.array([0.0, 0.0, float(wrap_angle(state[2] - desired_heading))])


def from_reference_frame(states, origin, desired_heading: float) -> np.ndarray:
    """States (N, 3) in the reference frame at ``origin`` (the world state (3,) where it was built) -> world."""
    states = np.asarray(states, dtype=float)
    c, s = math.cos(desired_heading), math.sin(desired_heading)
    world = np.empty_like(states)
    world[:, 0] = origin[0] + c * states[:, 0] - s * states[:, 1]
    world[:, 1] = origin[1] + s * states[:, 0] + c * states[:, 1]
    world[:, 2] = wrap_angle(states[:, 2] + desired_heading)
    return world


# --- speed law and the simple steering laws ------------------------------------------------------------------


def stopping_speed(distance: float, deceleration: float, reaction_time: float) -> float:
    """Highest speed [m/s] from which the vehicle stops within ``distance`` [m]: it drives one reaction time
    [s] (a control period) before braking at ``deceleration`` [m/s^2]: v·t + v²/(2a) = d, solved for v ≥ 0.
    """
    if not distance > 0.0:  # also NaN: unknown free space, do not move
        return 0.0
    if math.isinf(distance):
        return math.inf
    return deceleration * (math.sqrt(reaction_time**2 + 2.0 * distance / deceleration) - reaction_time)


def turning_speed(reference_speed: float, heading_error: float, min_turning_speed: float) -> float:
    """Speed [m/s] while the UGV still has to turn by ``heading_error`` = m − θ [rad] (beyond the paper):
    v_r·cos(m − θ), not below ``min_turning_speed`` (a car-like UGV must roll to turn; also for |m − θ| ≥ 90°).

    Why: the steering needs δ_max/δ̇_max (0.43 s on the manta) to swing to full lock, and until the heading has
    turned the UGV runs on along θ, not along m, where VPH+ guarantees nothing. Slowing with the heading error
    shortens that distance; it is what keeps the UGV off the trees when m jumps between gaps in a forest.
    """
    return max(min_turning_speed, reference_speed * math.cos(heading_error))


def commanded_speed(params: MpcParams, free_distance: float, goal_distance: float, heading_error: float = 0.0) -> float:
    """The speed law [m/s]: v_r = reference_speed, reduced so that the UGV can stop within the free distance
    along the chosen direction (minus ``stop_margin``; NaN -> 0), so that it arrives at the goal decelerating at
    ``goal_deceleration`` (v ≤ √(2·a_goal·d_goal); NaN or inf goal distance: no reduction), and while it turns
    (:func:`turning_speed` of the heading error m − θ [rad]). Within [0, max_speed].
    """
    v_stop = stopping_speed(free_distance - params.stop_margin, params.max_deceleration, params.sample_time)
    if math.isnan(goal_distance):
        v_goal = math.inf
    else:
        v_goal = math.sqrt(2.0 * params.goal_deceleration * max(goal_distance, 0.0))
    v_turn = turning_speed(params.reference_speed, heading_error, params.min_turning_speed)
    return float(min(params.reference_speed, params.max_speed, v_stop, v_goal, v_turn))


def vph_only_steering(heading: float, desired_heading: float, max_steering_angle: float) -> float:
    """VPH+ alone (the paper's baseline of Figs. 7-9, steering by our law: the paper gives none): δ = wrap(m − θ)
    clipped to ±δ_max [rad]; no prediction, no rate limit.
    """
    return float(np.clip(wrap_angle(desired_heading - heading), -max_steering_angle, max_steering_angle))


def rate_limited_steering(target: float, applied: float, params: MpcParams, step: float | None = None) -> float:
    """``target`` [rad] clipped to ±δ_max and to within ``step`` [rad] (None: δ̇_max·T) of the ``applied`` angle
    [rad].
    """
    step = params.max_steering_step if step is None else step
    low = max(-params.max_steering_angle, applied - step)
    high = min(params.max_steering_angle, applied + step)
    return float(min(max(target, low), high))


# --- the QP -----------------------------------------------------------------------------------------------------


def shifted_inputs(previous, horizon: int, control_horizon: int) -> np.ndarray:
    """The previous solution's inputs δ(0) … δ(N_c−1) (N_c,) shifted by one step and expanded to the prediction
    horizon (N_p,) (held after the control horizon): the nominal inputs of the re-linearisation option [rad].
    """
    previous = np.asarray(previous, dtype=float)
    return previous[np.minimum(np.arange(1, horizon + 1), control_horizon - 1)]


def hold_matrix(horizon: int, control_horizon: int) -> np.ndarray:
    """(N_p, N_c) 0/1 matrix M with δ(k) = (M·U)_k: the input is held constant after the control horizon."""
    hold = np.zeros((horizon, control_horizon))
    hold[np.arange(horizon), np.minimum(np.arange(horizon), control_horizon - 1)] = 1.0
    return hold


def prediction_matrices(a02, a12, b2, e0, nominal_inputs, hold) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (5) iterated over the horizon, with the states eliminated: e(k) = free(k) + Γ(k)·U for k = 1 … N_p.

    e(k+1) = A_k·e(k) + B_k·(δ(k) − δ̄(k)), e(0) = e0 (3,), where A_k − I has only the entries (0,2) = a02 and
    (1,2) = a12 and B_k only the entry 2 = b2 (eqs. 6-7; each (N_p,), :func:`discrete_error_model`); nominal inputs
    δ̄ (N_p,) [rad], hold M (N_p, N_c), U = (δ_0 … δ_{N_c−1}) [rad]. Returns Γ (N_p, 3, N_c) and free (N_p, 3)
    [m, m, rad]. Cumulative sums instead of a loop: θ integrates δ, x and y integrate θ.
    """
    # Columns: the N_c inputs through M, then the free response (−δ̄ and e0) in the last column.
    inputs = np.concatenate([hold, -np.asarray(nominal_inputs, dtype=float)[:, None]], axis=1)
    heading = np.cumsum(b2[:, None] * inputs, axis=0)  # e_θ(1) … e_θ(N_p)
    heading[:, -1] += e0[2]
    before = np.empty_like(heading)  # e_θ(0) … e_θ(N_p−1)
    before[0] = 0.0
    before[0, -1] = e0[2]
    before[1:] = heading[:-1]
    along = np.cumsum(a02[:, None] * before, axis=0)
    along[:, -1] += e0[0]
    cross = np.cumsum(a12[:, None] * before, axis=0)
    cross[:, -1] += e0[1]
    stacked = np.stack([along, cross, heading], axis=1)  # (N_p, 3, N_c + 1)
    return stacked[:, :, :-1], stacked[:, :, -1]


class SteeringQp:
    """The QP of eq. (16), condensed: the states are eliminated with :func:`prediction_matrices`, leaving the N_c
    steering angles U. Set up in OSQP once; :meth:`solve` updates q, l, u and (when they changed) the values of P.

    OSQP minimises ½UᵀPU + qᵀU subject to l ≤ A·U ≤ u with P = 2·(ΓᵀWΓ + R·DᵀD + S·MᵀM) (dense upper triangle,
    a fixed pattern), q = 2·ΓᵀW·(free + ξ̄ − ξ_ref) with −2R·δ_now added to its first entry, and the constant
    A = [I; D] (N_c angle rows, N_c rate rows; D the first-difference matrix, its first row measured from δ_now).
    Why condensed: with the states as variables and the model as 3·N_p equality rows (100 variables, 110 rows at
    N_p = 30, N_c = 10) OSQP needed about as many iterations but each cost far more, and the step's tail (p99) grew
    most in closed loops with large heading jumps (``tools/bench_mpc.py`` times the condensed step).
    """

    def __init__(self, params: MpcParams) -> None:
        p = self.params = params
        n_p, n_c = p.prediction_horizon, p.control_horizon
        self._hold = hold_matrix(n_p, n_c)
        weights = np.tile([p.q_along, p.q_cross, p.q_heading], (n_p, 1))
        weights[-1] *= 1.0 + p.terminal_weight  # Q + Q_f on the last predicted state
        self._weights = weights  # (N_p, 3) diagonal of W
        difference = np.eye(n_c) - np.eye(n_c, k=-1)  # D: (δ_j − δ_{j−1}), δ_{−1} = δ_now
        self._input_hessian = p.r_steering_rate * difference.T @ difference + p.s_steering * self._hold.T @ self._hold
        # CSC order of the upper triangle: column by column, rows 0 … j.
        self._triu_cols, self._triu_rows = np.nonzero(np.tril(np.ones((n_c, n_c))))
        self._lower = np.concatenate([np.full(n_c, -p.max_steering_angle), np.full(n_c, -p.max_steering_step)])
        self._upper = -self._lower
        self._p_values: np.ndarray | None = None  # the values of P given to OSQP last
        p0, q0 = self._cost(
            *self._model(
                straight_reference(p.reference_speed, p.sample_time, n_p),
                np.zeros(n_p),
                np.zeros(NX),
                max(p.reference_speed, 0.1),
            ),
            np.zeros((n_p, NX)),
            0.0,
        )
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._upper_csc(p0),
            q0,
            sp.vstack([sp.eye(n_c), sp.csc_matrix(difference)], format='csc'),
            self._lower,
            self._upper,
            verbose=False,
            warm_starting=True,
            polishing=False,
            max_iter=p.max_iterations,
            eps_abs=p.solver_tolerance,
            eps_rel=p.solver_tolerance,
            check_termination=5,
        )

    def _model(self, nominal, nominal_inputs, e0, speed: float) -> tuple[np.ndarray, np.ndarray]:
        """Γ and free of :func:`prediction_matrices` about ``nominal`` (eq. 5: the entries of eq. 4 times T)."""
        t = self.params.sample_time
        x_theta, y_theta, theta_delta = error_model_entries(
            nominal[:-1, 2], nominal_inputs, speed, self.params.wheelbase
        )
        return prediction_matrices(t * x_theta, t * y_theta, t * theta_delta, e0, nominal_inputs, self._hold)

    def _cost(self, gain, free, offset, applied_steering: float) -> tuple[np.ndarray, np.ndarray]:
        """P (N_c, N_c) and q (N_c,) of the condensed eq. (16); offset (N_p, 3) = ξ̄ − ξ_ref (heading wrapped)."""
        gain = gain.reshape(-1, self.params.control_horizon)  # (3·N_p, N_c)
        weighted = self._weights.reshape(-1, 1) * gain  # W·Γ
        hessian = gain.T @ weighted + self._input_hessian
        q = 2.0 * weighted.T @ (free + offset).ravel()
        q[0] -= 2.0 * self.params.r_steering_rate * applied_steering
        return 2.0 * hessian, q

    def _upper_csc(self, hessian) -> sp.csc_matrix:
        n_c = self.params.control_horizon
        values = hessian[self._triu_rows, self._triu_cols]
        return sp.csc_matrix((values, (self._triu_rows, self._triu_cols)), shape=(n_c, n_c))

    def solve(
        self,
        nominal: np.ndarray,
        nominal_inputs: np.ndarray,
        reference: np.ndarray,
        e0: np.ndarray,
        speed: float,
        applied_steering: float,
        first_step: float | None = None,
    ):
        """Update the QP for this step and solve it.

        nominal (N_p+1, 3): the linearisation trajectory ξ̄ in the reference frame; nominal_inputs (N_p,) δ̄ [rad];
        reference (N_p+1, 3) ξ_ref; e0 (3,) = ξ(0) − ξ̄(0); speed v_r [m/s]; applied_steering δ_now [rad];
        first_step [rad] the bound on |δ_0 − δ_now| (None: δ̇_max·T; the later steps keep δ̇_max·T).
        Returns (OSQP result, U = δ_0 … δ_{N_c−1} (N_c,) [rad]).
        """
        offset = nominal[1:] - reference[1:]
        offset[:, 2] = wrap_angle(offset[:, 2])
        hessian, q = self._cost(*self._model(nominal, nominal_inputs, e0, speed), offset, applied_steering)
        n_c = self.params.control_horizon
        step = self.params.max_steering_step if first_step is None else first_step
        self._lower[n_c] = applied_steering - step
        self._upper[n_c] = applied_steering + step
        p_values = hessian[self._triu_rows, self._triu_cols]
        if self._p_values is not None and np.array_equal(p_values, self._p_values):
            self._solver.update(q=q, l=self._lower, u=self._upper)
        else:
            self._solver.update(q=q, l=self._lower, u=self._upper, Px=p_values)
            self._p_values = p_values
        result = self._solver.solve(raise_error=False)
        return result, result.x


# --- the controllers --------------------------------------------------------------------------------------------


def acceleration_limit(params: MpcParams, speed: float, measured_speed: float) -> float:
    """Acceleration magnitude [m/s^2] allowed to reach ``speed`` [m/s] from the measured one [m/s]: the braking
    ability when slowing down, else ``max_acceleration``.
    """
    if math.isfinite(measured_speed) and speed < measured_speed:
        return params.max_deceleration
    return params.max_acceleration


def plan_path(params: MpcParams, state, desired_heading: float, plan: np.ndarray, speed: float) -> np.ndarray:
    """The path of a steering plan δ_0 … δ_{N_c−1} (N_c,) [rad] (held after N_c) driven at ``speed`` [m/s] from the
    world ``state`` (3,), by the nonlinear model (1) in the reference frame of ``desired_heading`` [rad]:
    (N_p+1, 3) world poses [m, m, rad].
    """
    held = plan[np.minimum(np.arange(params.prediction_horizon), params.control_horizon - 1)]
    start = to_reference_frame(state, desired_heading)
    return from_reference_frame(
        rollout(start, held, speed, params.wheelbase, params.sample_time), state, desired_heading
    )


@dataclass(frozen=True)
class Linearisation:
    """One step's reference and linearisation trajectory, in the reference frame (origin at the vehicle, x along m)."""

    reference: np.ndarray  # (N_p+1, 3) ξ_ref [m, m, rad]
    nominal: np.ndarray  # (N_p+1, 3) ξ̄, the trajectory the model is linearised about
    nominal_inputs: np.ndarray  # (N_p,) δ̄ [rad]
    start: np.ndarray  # (3,) the vehicle's state ξ(0)


@dataclass(frozen=True)
class SteerStep:
    """One control step as :meth:`_HeadingFollower.follow` hands it to a controller's steering law, after the
    input checks and the speed law.
    """

    state: np.ndarray  # (3,) world pose of base_link (x [m], y [m], θ [rad])
    desired_heading: float  # [rad] world: m
    applied: float  # [rad] the steering angle applied now, clipped to δ_max
    speed: float  # [m/s] the speed law's v_r for this step
    measured_speed: float  # [m/s] (sets only the acceleration field)
    started: float  # [s] time.perf_counter() at the step's start (the solve time counts from it)
    towards_subgoal: bool = False  # m leads to the local planner's sub-goal (subgoal_steering_rate)
    reference_path: np.ndarray | None = None  # (K, 3) [m, m, rad] world poses to follow (path_reference), or None


class _HeadingFollower:
    """What the two heading-following controllers share: the speed law, the input checks, the brake."""

    def __init__(self, params: MpcParams) -> None:
        self.params = params
        self.stats = ControllerStats()

    def reset(self) -> None:
        """Forget what the last step left (nothing here)."""

    def brake(self, applied_steering: float, reason: str) -> ControlResult:
        """Speed 0 with the steering angle held (clipped to its limit; 0 if not finite)."""
        self.stats.brakes += 1
        self.reset()
        p = self.params
        return brake_result(applied_steering, reason, p.max_steering_angle, p.max_steering_rate, p.max_deceleration)

    def step(self, inputs: ControlInputs) -> ControlResult:
        """The :class:`~vphmpc_ros.core.control.Controller` step: :meth:`follow` the desired heading of ``inputs``,
        with VPH+'s free and goal distances; a brake when VPH+ found no direction.
        """
        if inputs.desired_heading is None:
            return self.brake(inputs.steering, 'blocked')
        return self.follow(
            np.asarray(inputs.pose, dtype=float),
            inputs.desired_heading,
            inputs.steering,
            inputs.status.free_distance,
            inputs.status.goal_distance,
            inputs.speed,
            towards_subgoal=math.isfinite(inputs.status.subgoal_bearing),
            reference_path=inputs.status.reference_path or None,
        )

    def follow(
        self,
        state,
        desired_heading: float,
        applied_steering: float,
        free_distance: float,
        goal_distance: float = math.inf,
        measured_speed: float = math.nan,
        towards_subgoal: bool = False,
        reference_path=None,
    ) -> ControlResult:
        """One control step towards the desired heading.

        state (3,) world pose of base_link (x [m], y [m], θ [rad]); desired_heading m [rad] (world); applied_steering
        δ now [rad]; free_distance along m [m] and goal_distance [m] from VPH+; measured_speed [m/s] (sets only the
        acceleration field); towards_subgoal: m leads to the local planner's sub-goal, not to the goal (the MPC's
        steering then changes by at most ``subgoal_steering_rate``·δ̇_max·T per step); reference_path (K, 3) [m, m,
        rad] world poses to follow (:func:`path_reference`; used with ``follow_reference_path``), None: the straight
        reference. Non-finite state or heading -> a brake (``invalid_input``). The command always satisfies
        |δ| ≤ δ_max.
        """
        started = time.perf_counter()
        self.stats.steps += 1
        state = np.asarray(state, dtype=float)
        applied = held_steering(applied_steering, self.params.max_steering_angle)
        if state.shape != (NX,) or not np.all(np.isfinite(state)) or not math.isfinite(desired_heading):
            self.stats.invalid_inputs += 1
            return self.brake(applied, 'invalid_input')
        speed = commanded_speed(
            self.params, free_distance, goal_distance, float(wrap_angle(desired_heading - state[2]))
        )
        if reference_path is not None:
            reference_path = np.asarray(reference_path, dtype=float).reshape(-1, NX)
            if len(reference_path) < 2 or not np.all(np.isfinite(reference_path)):
                reference_path = None  # nothing to follow: the straight reference
        return self._steer(
            SteerStep(state, desired_heading, applied, speed, measured_speed, started, towards_subgoal, reference_path)
        )

    def _steer(self, step: SteerStep) -> ControlResult:
        raise NotImplementedError


class VphOnlyController(_HeadingFollower):
    """VPH+ alone (the paper's baseline of Figs. 7-9, our steering law :func:`vph_only_steering`),
    the speed law of :func:`commanded_speed`; no prediction, no rate limit, none of the guards of ``vphmpc``.
    """

    def _steer(self, step: SteerStep) -> ControlResult:
        p = self.params
        steering = vph_only_steering(step.state[2], step.desired_heading, p.max_steering_angle)
        command = DriveCommand(
            speed=step.speed,
            steering_angle=steering,
            steering_angle_velocity=0.0,
            acceleration=acceleration_limit(p, step.speed, step.measured_speed),
        )
        return ControlResult(command, CommandSource.VPH_ONLY)


class MpcController(_HeadingFollower):
    """The MPC of eq. (16): the desired direction m (from VPH+) into steering and speed.

    Build once per parameter set; call :meth:`step` (or :meth:`follow`) once per scan and :meth:`brake` when the
    vehicle must stop. A failed solve gives the fallback: the heading error, rate-limited, at reduced speed. The
    guards beyond the paper (path check, recovery) wrap it: :class:`vphmpc_ros.core.guards.GuardedController`.
    """

    def __init__(self, params: MpcParams) -> None:
        super().__init__(params)
        self._qp = SteeringQp(params)
        self._previous_inputs: np.ndarray | None = None

    @property
    def plan(self) -> np.ndarray | None:
        """The last solution's steering angles δ_0 … δ_{N_c−1} (N_c,) [rad], None after a brake or fallback."""
        return self._previous_inputs

    def reset(self) -> None:
        """Forget the previous solution (after a stop, the old plan is no base for re-linearisation)."""
        self._previous_inputs = None

    def linearisation(
        self, state, desired_heading: float, applied_steering: float, speed: float, reference_path=None
    ) -> Linearisation:
        """The reference (§III.F; along ``reference_path`` (K, 3) with ``follow_reference_path``: see
        :func:`path_reference`) and the trajectory the model is linearised about, in the reference frame of
        ``state`` (3,) and ``desired_heading`` [rad], for the steering applied now [rad] and the speed v_r [m/s].
        """
        p = self.params
        if reference_path is not None and p.follow_reference_path:
            reference = path_reference(
                reference_path, state, desired_heading, speed, p.sample_time, p.prediction_horizon
            )
        else:
            reference = straight_reference(speed, p.sample_time, p.prediction_horizon)
        start = to_reference_frame(state, desired_heading)
        if not p.relinearize:
            return Linearisation(reference, reference, np.zeros(p.prediction_horizon), start)
        nominal_inputs = (
            np.full(p.prediction_horizon, applied_steering)
            if self._previous_inputs is None
            else shifted_inputs(self._previous_inputs, p.prediction_horizon, p.control_horizon)
        )
        return Linearisation(
            reference, rollout(start, nominal_inputs, speed, p.wheelbase, p.sample_time), nominal_inputs, start
        )

    def _steer(self, step: SteerStep) -> ControlResult:
        """The QP's first steering angle, and the path predicted at ``speed``; |δ − δ_now| ≤ δ̇_max·T always, and
        ≤ ``subgoal_steering_rate``·δ̇_max·T ``towards_subgoal``.
        """
        p = self.params
        applied, speed = step.applied, step.speed
        acceleration = acceleration_limit(p, speed, step.measured_speed)
        lin = self.linearisation(step.state, step.desired_heading, applied, speed, step.reference_path)
        first_step = p.subgoal_steering_rate * p.max_steering_step if step.towards_subgoal else p.max_steering_step
        result, inputs = self._qp.solve(
            lin.nominal, lin.nominal_inputs, lin.reference, lin.start - lin.nominal[0], speed, applied, first_step
        )
        solve_time = time.perf_counter() - step.started  # linearisation, matrix update and solve
        status = result.info.status
        self.stats.last_status, self.stats.last_solve_time = status, solve_time
        self.stats.last_iterations = result.info.iter
        self.stats.solve_times.append(solve_time)
        if result.info.status_val != osqp.SolverStatus.OSQP_SOLVED or not np.all(np.isfinite(inputs)):
            self.stats.fallbacks += 1
            self.reset()
            steering = rate_limited_steering(
                float(wrap_angle(step.desired_heading - step.state[2])), applied, p, first_step
            )
            command = DriveCommand(
                speed=speed * p.fallback_speed_factor,
                steering_angle=steering,
                steering_angle_velocity=p.max_steering_rate,
                acceleration=acceleration,
            )
            return ControlResult(command, CommandSource.FALLBACK, status, solve_time, result.info.iter)
        self.stats.solved += 1
        # OSQP meets the constraints to its tolerance: clip so the command meets them exactly.
        inputs = np.array([rate_limited_steering(float(inputs[0]), applied, p, first_step), *inputs[1:]])
        self._previous_inputs = inputs
        command = DriveCommand(
            speed=speed,
            steering_angle=float(inputs[0]),
            steering_angle_velocity=p.max_steering_rate,
            acceleration=acceleration,
        )
        predicted = plan_path(p, step.state, step.desired_heading, inputs, speed)
        return ControlResult(command, CommandSource.MPC, status, solve_time, result.info.iter, predicted)
