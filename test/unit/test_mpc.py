"""The MPC core (vphmpc_ros/core/mpc.py) without ROS. Expected values come from the kinematic model written out here,
finite differences, an independent solver, geometry and hand calculation."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.control import CommandSource, ControlInputs
from vphmpc_ros.core.controllers import paper_params
from vphmpc_ros.core.mpc import (
    MpcController,
    MpcParams,
    SteeringQp,
    VphOnlyController,
    commanded_speed,
    discrete_error_model,
    hold_matrix,
    params_for_vehicle,
    prediction_matrices,
    rollout,
    stopping_speed,
    vph_only_steering,
)
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.vehicle import load_vehicle

MANTA = load_vehicle('manta')
F1TENTH = load_vehicle('f1tenth')


def bicycle_euler(state, steering, speed, wheelbase, dt):
    """Eq. (1) with one forward-Euler step, written out independently of the module under test."""
    x, y, theta = state
    return np.array(
        [
            x + dt * speed * math.cos(theta),
            y + dt * speed * math.sin(theta),
            theta + dt * speed * math.tan(steering) / wheelbase,
        ]
    )


def bicycle_rk4(state, steering, speed, wheelbase, duration, substeps=20):
    """The continuous plant of eq. (1) at constant steering and speed, integrated with RK4."""

    def f(s):
        return np.array([speed * math.cos(s[2]), speed * math.sin(s[2]), speed * math.tan(steering) / wheelbase])

    h = duration / substeps
    s = np.array(state, dtype=float)
    for _ in range(substeps):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


# --- model ---------------------------------------------------------------------------------------------------


def test_discrete_matrices_equal_finite_differences_of_the_nonlinear_model():
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(50):
        theta_r = rng.uniform(-math.pi, math.pi)
        delta_r = rng.uniform(-0.5, 0.5)
        speed = rng.uniform(0.1, 3.0)
        wheelbase = rng.choice([0.6, 0.3302])
        dt = rng.choice([0.02, 0.05, 0.1])
        point = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), theta_r])
        a_fd = np.empty((3, 3))
        for j in range(3):
            step = np.zeros(3)
            step[j] = h
            a_fd[:, j] = (
                bicycle_euler(point + step, delta_r, speed, wheelbase, dt)
                - bicycle_euler(point - step, delta_r, speed, wheelbase, dt)
            ) / (2 * h)
        b_fd = (
            bicycle_euler(point, delta_r + h, speed, wheelbase, dt)
            - bicycle_euler(point, delta_r - h, speed, wheelbase, dt)
        ) / (2 * h)
        a, b = discrete_error_model(theta_r, delta_r, speed, wheelbase, dt)
        np.testing.assert_allclose(a, a_fd, atol=1e-8)
        np.testing.assert_allclose(b, b_fd, atol=1e-8)


def test_discrete_matrices_have_the_papers_entries():
    # eqs. (6)-(7) at θ_r = 30°, δ_r = 20°, v_r = 2 m/s, L = 0.6 m, T = 0.05 s, by hand
    a, b = discrete_error_model(math.radians(30), math.radians(20), 2.0, 0.6, 0.05)
    expected_a = np.array([[1, 0, -2 * 0.5 * 0.05], [0, 1, 2 * math.sqrt(3) / 2 * 0.05], [0, 0, 1]])
    np.testing.assert_allclose(a, expected_a, atol=1e-12)
    np.testing.assert_allclose(b, [0, 0, 2 * 0.05 / (0.6 * math.cos(math.radians(20)) ** 2)], atol=1e-12)


def test_rollout_is_the_euler_recursion():
    rng = np.random.default_rng(1)
    steering = rng.uniform(-0.5, 0.5, 25)
    state = np.array([1.0, -2.0, 0.7])
    expected = [state]
    for d in steering:
        expected.append(bicycle_euler(expected[-1], d, 1.3, 0.6, 0.05))
    np.testing.assert_allclose(rollout(state, steering, 1.3, 0.6, 0.05), np.array(expected), atol=1e-12)


def test_prediction_matrices_equal_the_linear_model_iterated():
    rng = np.random.default_rng(2)
    n_p, n_c = 12, 4
    theta_bar = rng.uniform(-1, 1, n_p)
    delta_bar = rng.uniform(-0.4, 0.4, n_p)
    a, b = discrete_error_model(theta_bar, delta_bar, 1.5, 0.6, 0.05)
    e0 = rng.normal(size=3)
    u = rng.uniform(-0.5, 0.5, n_c)
    gain, free = prediction_matrices(a[:, 0, 2], a[:, 1, 2], b[:, 2], e0, delta_bar, hold_matrix(n_p, n_c))
    e = e0
    for k in range(n_p):
        e = a[k] @ e + b[k] * (u[min(k, n_c - 1)] - delta_bar[k])  # eq. (5), input held after N_c
        np.testing.assert_allclose(free[k] + gain[k] @ u, e, atol=1e-12)


def test_linearisation_about_a_rollout_is_exact_to_first_order():
    # About the nonlinear rollout of δ̄, the linear prediction of δ̄ + ε·w misses the nonlinear one by O(ε²).
    rng = np.random.default_rng(5)
    n_p, speed, wheelbase, dt = 20, 1.5, 0.6, 0.05
    start = np.array([0.0, 0.0, 0.9])
    nominal_inputs = rng.uniform(-0.4, 0.4, n_p)
    nominal = rollout(start, nominal_inputs, speed, wheelbase, dt)
    a, b = discrete_error_model(nominal[:-1, 2], nominal_inputs, speed, wheelbase, dt)
    gain, free = prediction_matrices(a[:, 0, 2], a[:, 1, 2], b[:, 2], np.zeros(3), nominal_inputs, np.eye(n_p))
    direction = rng.uniform(-1, 1, n_p)
    misses = []
    for eps in (0.02, 0.01):
        u = nominal_inputs + eps * direction
        linear = nominal[1:] + free + gain @ u
        misses.append(np.max(np.abs(linear - rollout(start, u, speed, wheelbase, dt)[1:])))
    assert misses[1] < 0.3 * misses[0]  # halving ε quarters the miss
    np.testing.assert_allclose(free + gain @ nominal_inputs, 0.0, atol=1e-12)  # U = δ̄: on the rollout


def test_relinearisation_uses_the_previous_plan_shifted_by_one_step():
    params = params_for_vehicle(MANTA, prediction_horizon=6, control_horizon=3)
    controller = MpcController(params)
    first = controller.linearisation(np.zeros(3), 0.8, 0.1, 1.0)
    np.testing.assert_allclose(first.nominal_inputs, 0.1)  # no plan yet: the applied angle held
    controller.follow(np.zeros(3), 0.8, 0.1, math.inf)
    u = controller.plan
    lin = controller.linearisation(np.zeros(3), 0.8, float(u[0]), 1.0)
    np.testing.assert_allclose(lin.nominal_inputs, [u[1], u[2], u[2], u[2], u[2], u[2]])
    np.testing.assert_allclose(lin.nominal[0], [0.0, 0.0, -0.8])  # the vehicle, in the reference frame of m


# --- the QP against an independent solution of eq. (16) -----------------------------------------------------


def eq16_cost(u, params, heading_error, applied):
    """Eq. (16) written out directly, with the paper's linear model about the straight reference (eqs. 5-7)."""
    a, b = discrete_error_model(0.0, 0.0, params.reference_speed, params.wheelbase, params.sample_time)
    q = np.array([params.q_along, params.q_cross, params.q_heading])
    e = np.array([0.0, 0.0, heading_error])
    cost, previous = 0.0, applied
    for k in range(params.prediction_horizon):
        delta = u[min(k, params.control_horizon - 1)]
        e = a @ e + b * delta
        weight = q * (1 + params.terminal_weight) if k == params.prediction_horizon - 1 else q
        cost += weight @ e**2 + params.s_steering * delta**2
        if k < params.control_horizon:
            cost += params.r_steering_rate * (delta - previous) ** 2
            previous = delta
    return cost


@pytest.mark.parametrize(
    'heading_error, applied, terminal_weight',
    [
        (0.05, 0.0, 0.0),  # small error: no constraint active
        (0.04, 0.02, 0.0),  # no constraint active, the first move measured from a non-zero angle
        (0.04, -0.01, 5.0),  # and with a terminal cost
        (0.8, 0.1, 0.0),  # large error: angle and rate limits active
        (-1.2, -0.2, 5.0),  # and with a terminal cost
    ],
)
def test_qp_solution_minimises_eq16(heading_error, applied, terminal_weight):
    params = MpcParams(
        prediction_horizon=15,
        control_horizon=5,
        terminal_weight=terminal_weight,
        relinearize=False,
        solver_tolerance=1e-7,
    )
    qp = SteeringQp(params)
    n_p = params.prediction_horizon
    reference = np.zeros((n_p + 1, 3))
    reference[:, 0] = params.reference_speed * params.sample_time * np.arange(n_p + 1)
    result, u = qp.solve(
        reference, np.zeros(n_p), reference, np.array([0.0, 0.0, heading_error]), params.reference_speed, applied
    )
    assert result.info.status == 'solved'
    step = params.max_steering_step
    constraints = [
        {'type': 'ineq', 'fun': lambda v: params.max_steering_angle - np.abs(v)},
        {'type': 'ineq', 'fun': lambda v: step - np.abs(np.diff(np.concatenate(([applied], v))))},
    ]
    start = np.clip(applied + step * np.sign(-heading_error) * np.arange(1, 6), -0.5, 0.5)
    reference_solution = minimize(
        eq16_cost,
        start,
        args=(params, heading_error, applied),
        method='SLSQP',
        constraints=constraints,
        options={'ftol': 1e-12, 'maxiter': 500},
    )
    assert reference_solution.success
    np.testing.assert_allclose(u, reference_solution.x, atol=2e-4)
    assert eq16_cost(u, params, heading_error, applied) == pytest.approx(reference_solution.fun, rel=1e-4, abs=1e-8)


# --- closed loop on the nonlinear model -------------------------------------------------------------------------

SETTLE_BAND = math.radians(2.0)  # [rad] settled: within ±2° of the desired direction, and staying there
MAX_OVERSHOOT = math.radians(2.0)  # [rad] an overshoot smaller than the settle band
SETTLE_SLACK = 0.25  # [s] five scans


def settle_time_bound(heading_error, vehicle, speed):
    """A time-optimal turn cannot be faster than turning at the largest yaw rate v·tan(δ_max)/L for the whole
    angle outside the band; in addition the steering must ramp from 0 to δ_max and back at δ̇_max. We require the MPC
    to settle within that bound plus both ramps plus five scans.
    """
    yaw_rate = speed * math.tan(vehicle.max_steering_angle) / vehicle.wheelbase
    ramps = 2 * vehicle.max_steering_angle / vehicle.max_steering_rate
    return (abs(heading_error) - SETTLE_BAND) / yaw_rate + ramps + SETTLE_SLACK


def heading_step_response(params, heading_error, steps):
    controller = MpcController(params)
    state = np.array([2.0, -1.0, 0.3 + heading_error])  # desired direction 0.3 rad, from an arbitrary place
    steering, errors, commands = 0.0, [], []
    for _ in range(steps):
        result = controller.follow(state, 0.3, steering, free_distance=math.inf)
        commands.append(result)
        steering = result.command.steering_angle
        state = bicycle_rk4(state, steering, result.command.speed, params.wheelbase, params.sample_time)
        errors.append(float(wrap_angle(state[2] - 0.3)))
    return np.array(errors), commands


@pytest.mark.parametrize('vehicle', [MANTA, F1TENTH], ids=lambda v: v.name)
@pytest.mark.parametrize('error_deg', [10, -10, 45, -45, 90, -90])
def test_heading_converges_from_a_heading_error(vehicle, error_deg):
    # the bound assumes the UGV at v_r throughout: the turning slow-down (tested on its own) is off here
    params = params_for_vehicle(vehicle, min_turning_speed=MpcParams().reference_speed)
    error = math.radians(error_deg)
    errors, commands = heading_step_response(params, error, int(5.0 / params.sample_time))
    outside = np.nonzero(np.abs(errors) > SETTLE_BAND)[0]
    settle = (outside[-1] + 1) * params.sample_time if len(outside) else 0.0
    assert settle <= settle_time_bound(error, vehicle, params.reference_speed)
    overshoot = max(0.0, float(-(np.sign(error) * errors).min()))
    assert overshoot <= MAX_OVERSHOOT
    assert abs(errors[-1]) < math.radians(0.5)
    assert all(c.source is CommandSource.MPC for c in commands)


def test_heading_response_is_mirror_symmetric():
    params = params_for_vehicle(MANTA)
    left, _ = heading_step_response(params, math.radians(60), 40)
    right, _ = heading_step_response(params, math.radians(-60), 40)
    np.testing.assert_allclose(left, -right, atol=1e-5)


def test_mpc_moves_one_rate_step_where_vph_only_jumps_to_the_limit():
    # The MPC's first move from δ = 0 toward a 45° error is at most one rate step; vph_only jumps to δ_max at once.
    params = params_for_vehicle(MANTA)
    state = np.array([0.0, 0.0, 0.0])
    mpc = MpcController(params).follow(state, math.radians(45), 0.0, math.inf).command
    baseline = VphOnlyController(params).follow(state, math.radians(45), 0.0, math.inf)
    # 70°/s · 0.05 s = 3.5°, to the solver's tolerance (1e-4)
    assert mpc.steering_angle == pytest.approx(params.max_steering_step, abs=1e-4)
    assert mpc.steering_angle <= params.max_steering_step
    assert baseline.command.steering_angle == pytest.approx(math.radians(30))
    assert baseline.source is CommandSource.VPH_ONLY and baseline.command.steering_angle_velocity == 0.0
    assert baseline.predicted is None


def test_towards_a_sub_goal_the_first_move_is_the_fraction_of_a_rate_step():
    # F1TENTH: δ̇_max·T = 3.2 rad/s · 0.05 s = 0.16 rad; towards the planner's sub-goal at half the rate: 0.08 rad.
    # A 45° error asks for more than both, so the move is the bound itself (to the solver's tolerance, 1e-4).
    assert params_for_vehicle(F1TENTH).subgoal_steering_rate == 1.0  # off by default: the full rate
    params = params_for_vehicle(F1TENTH, subgoal_steering_rate=0.5)
    state = np.array([0.0, 0.0, 0.0])
    free = MpcController(params).follow(state, math.radians(45), 0.0, math.inf).command.steering_angle
    slow = MpcController(params).follow(state, math.radians(45), 0.0, math.inf, towards_subgoal=True)
    assert free == pytest.approx(0.16, abs=1e-4) and free <= params.max_steering_step
    assert slow.command.steering_angle == pytest.approx(0.08, abs=1e-4)
    assert slow.command.steering_angle <= 0.5 * params.max_steering_step
    # from a held angle, the other way: δ_now = 0.3 rad, a 45° error to the right: 0.3 − 0.08 = 0.22 rad
    back = MpcController(params).follow(state, -math.radians(45), 0.3, math.inf, towards_subgoal=True)
    assert back.command.steering_angle == pytest.approx(0.22, abs=1e-4)
    assert back.command.steering_angle >= 0.3 - 0.5 * params.max_steering_step
    # the interface step takes "towards a sub-goal" from the status: a finite subgoal_bearing
    with_subgoal = VphStatusReport(VphState.OK, 1.0, free_distance=5.0, goal_distance=20.0, subgoal_bearing=0.5)
    inputs = ControlInputs(1.0, (0.0, 0.0, 0.0), 0.0, 0.0, with_subgoal, desired_heading=math.radians(45))
    assert MpcController(params).step(inputs).command.steering_angle == pytest.approx(0.08, abs=1e-4)
    # the paper's MPC keeps the full rate (no guard of ours); so does the default
    assert paper_params(params).subgoal_steering_rate == 1.0
    default = MpcController(params_for_vehicle(F1TENTH)).step(inputs).command.steering_angle
    assert default == pytest.approx(0.16, abs=1e-4)


def test_controller_is_invariant_to_rotating_and_translating_the_world():
    params = params_for_vehicle(MANTA)
    rng = np.random.default_rng(3)
    for _ in range(5):
        heading, desired, applied = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-0.5, 0.5)
        alpha, shift = rng.uniform(-3, 3), rng.uniform(-50, 50, 2)
        a = MpcController(params).follow(np.array([1.0, 2.0, heading]), desired, applied, 5.0)
        c, s = math.cos(alpha), math.sin(alpha)
        moved = np.array([c * 1.0 - s * 2.0 + shift[0], s * 1.0 + c * 2.0 + shift[1], heading + alpha])
        b = MpcController(params).follow(moved, desired + alpha, applied, 5.0)
        assert b.command.steering_angle == pytest.approx(a.command.steering_angle, abs=1e-6)
        rotated = a.predicted[:, :2] @ np.array([[c, s], [-s, c]]) + shift
        np.testing.assert_allclose(b.predicted[:, :2], rotated, atol=1e-5)


def test_predicted_path_starts_at_the_vehicle_and_advances_v_t_per_step():
    params = params_for_vehicle(MANTA, reference_speed=1.2)
    state = np.array([3.0, 4.0, 1.0])
    result = MpcController(params).follow(state, 1.5, 0.0, math.inf)
    path, speed = result.predicted, result.command.speed
    assert path.shape == (params.prediction_horizon + 1, 3)
    np.testing.assert_allclose(path[0], state)
    # heading error 0.5 rad: the turning law slows to 1.2 · cos(0.5) = 1.0531 m/s, the path's speed
    assert speed == pytest.approx(1.2 * math.cos(0.5))
    np.testing.assert_allclose(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1), speed * 0.05, rtol=1e-9)
    # the plan turns toward the desired heading: it ends closer to it than it started
    assert abs(wrap_angle(path[-1, 2] - 1.5)) < abs(wrap_angle(1.0 - 1.5))


# --- speed law ----------------------------------------------------------------------------------------------


def test_stopping_speed_stops_within_the_distance():
    # v·t + v²/(2a) = d: d = 1 m, a = 2 m/s², t = 0.05 s -> v = 2·(sqrt(0.0025 + 1) − 0.05) = 1.902498 m/s
    assert stopping_speed(1.0, 2.0, 0.05) == pytest.approx(1.9024984, abs=1e-6)
    v = stopping_speed(3.7, 1.5, 0.1)
    assert v * 0.1 + v * v / (2 * 1.5) == pytest.approx(3.7)
    assert stopping_speed(0.0, 2.0, 0.05) == 0.0
    assert stopping_speed(-1.0, 2.0, 0.05) == 0.0
    assert stopping_speed(math.nan, 2.0, 0.05) == 0.0
    assert stopping_speed(math.inf, 2.0, 0.05) == math.inf


def test_commanded_speed_is_reduced_by_free_distance_and_goal():
    params = params_for_vehicle(MANTA, reference_speed=1.5, stop_margin=0.3, goal_deceleration=0.5)
    assert commanded_speed(params, math.inf, math.inf) == 1.5
    assert commanded_speed(params, 50.0, math.nan) == 1.5  # unknown goal distance: no reduction
    # free distance 0.8 m, margin 0.3 m, a = 2 m/s², T = 0.05 s: v = 2·(sqrt(0.0025 + 0.5) − 0.05) = 1.317745
    assert commanded_speed(params, 0.8, math.inf) == pytest.approx(1.3177447, abs=1e-6)
    assert commanded_speed(params, 0.3, math.inf) == 0.0
    assert commanded_speed(params, math.nan, math.inf) == 0.0
    # 1 m before the goal: sqrt(2 · 0.5 · 1) = 1 m/s
    assert commanded_speed(params, math.inf, 1.0) == pytest.approx(1.0)
    assert commanded_speed(params, math.inf, 0.0) == 0.0


def test_turning_speed_is_v_r_cos_of_the_heading_error_with_a_floor():
    params = params_for_vehicle(MANTA, reference_speed=1.0, min_turning_speed=0.3)
    assert commanded_speed(params, math.inf, math.inf, 0.0) == 1.0
    assert commanded_speed(params, math.inf, math.inf, math.radians(60)) == pytest.approx(0.5)  # cos 60° = 1/2
    assert commanded_speed(params, math.inf, math.inf, math.radians(-60)) == pytest.approx(0.5)
    assert commanded_speed(params, math.inf, math.inf, math.radians(80)) == pytest.approx(0.3)  # 0.174 < floor
    assert commanded_speed(params, math.inf, math.inf, math.radians(150)) == pytest.approx(0.3)  # behind: floor
    # the stopping law still wins: free distance at the margin -> 0
    assert commanded_speed(params, 0.3, math.inf, math.radians(80)) == 0.0


def test_speed_command_follows_the_speed_law_and_acceleration_its_sign():
    params = params_for_vehicle(MANTA)
    controller = MpcController(params)
    faster = controller.follow(np.zeros(3), 0.0, 0.0, math.inf, math.inf, measured_speed=0.2).command
    assert faster.speed == params.reference_speed and faster.acceleration == MANTA.max_acceleration
    slower = controller.follow(np.zeros(3), 0.0, 0.0, 0.5, math.inf, measured_speed=1.0).command
    assert slower.speed < 1.0 and slower.acceleration == MANTA.max_deceleration


# --- vph_only, fallback, brake, bad input -----------------------------------------------------------------------


def test_vph_only_steers_the_heading_error_clipped():
    limit = math.radians(30)
    assert vph_only_steering(0.0, 0.2, limit) == pytest.approx(0.2)
    assert vph_only_steering(0.0, 1.0, limit) == pytest.approx(limit)
    assert vph_only_steering(0.5, -1.0, limit) == pytest.approx(-limit)
    # across ±π: from 170° to −170° is +20°
    assert vph_only_steering(math.radians(170), math.radians(-170), limit) == pytest.approx(math.radians(20))


def test_forced_solver_failure_takes_the_fallback():
    params = params_for_vehicle(MANTA, max_iterations=1, fallback_speed_factor=0.5)
    controller = MpcController(params)
    result = controller.follow(np.array([0.0, 0.0, 0.0]), math.radians(45), 0.1, math.inf)
    assert result.source is CommandSource.FALLBACK
    assert result.solver_status != 'solved'
    assert controller.stats.fallbacks == 1
    # rate-limited toward the heading: 0.1 rad + 70°/s · 0.05 s; half the speed law's v_r·cos 45°
    assert result.command.steering_angle == pytest.approx(0.1 + params.max_steering_step)
    assert result.command.speed == pytest.approx(0.5 * params.reference_speed * math.cos(math.radians(45)))
    assert result.predicted is None
    near = controller.follow(np.array([0.0, 0.0, 0.0]), 0.01, 0.0, math.inf)
    assert near.source is CommandSource.FALLBACK and near.command.steering_angle == pytest.approx(0.01)


def test_non_finite_inputs_give_a_brake_not_a_nan():
    controller = MpcController(params_for_vehicle(MANTA))
    for state, heading in [((0.0, math.nan, 0.0), 0.0), ((0.0, 0.0, math.inf), 0.0), ((0.0, 0.0, 0.0), math.nan)]:
        result = controller.follow(np.array(state), heading, 0.2, 10.0)
        assert result.source is CommandSource.BRAKE and result.command.speed == 0.0
        assert result.command.steering_angle == pytest.approx(0.2)  # held
        assert result.solver_status == 'invalid_input'
    assert controller.stats.invalid_inputs == 3
    steering = controller.follow(np.zeros(3), 0.3, math.nan, 10.0).command.steering_angle  # unknown applied: 0
    assert math.isfinite(steering) and abs(steering) <= MpcParams().max_steering_step


def test_brake_holds_the_steering_within_its_limit():
    controller = MpcController(params_for_vehicle(MANTA))
    result = controller.brake(0.2, 'blocked')
    assert (result.command.speed, result.command.steering_angle, result.source) == (0.0, 0.2, CommandSource.BRAKE)
    assert result.command.acceleration == MANTA.max_deceleration and result.solver_status == 'blocked'
    assert controller.brake(2.0, 'blocked').command.steering_angle == pytest.approx(math.radians(30))
    assert controller.brake(math.nan, 'blocked').command.steering_angle == 0.0


@pytest.mark.parametrize('make', [MpcController, VphOnlyController], ids=['vphmpc', 'vph_only'])
def test_the_controller_step_follows_the_status_and_brakes_without_a_direction(make):
    # the interface step: VPH+'s free and goal distances from the status; no direction (blocked) -> a brake
    controller = make(params_for_vehicle(MANTA))
    status = VphStatusReport(VphState.OK, 1.0, free_distance=0.8, goal_distance=20.0)
    inputs = ControlInputs(1.0, (0.0, 0.0, 0.0), 0.0, 0.0, status, desired_heading=0.0)
    # free 0.8 m, margin 0.3 m, a = 2 m/s², T = 0.05 s: v = 2·(sqrt(0.0025 + 0.5) − 0.05) = 1.317745 > v_r = 1 m/s
    assert controller.step(inputs).command.speed == 1.0
    short = VphStatusReport(VphState.OK, 1.0, free_distance=0.5, goal_distance=20.0)
    # free 0.5 m: v = 2·(sqrt(0.0025 + 0.2) − 0.05) = 0.8 m/s
    assert controller.step(ControlInputs(1.0, (0.0, 0.0, 0.0), 0.0, 0.0, short, 0.0)).command.speed == pytest.approx(
        0.8
    )
    blocked = ControlInputs(1.0, (0.0, 0.0, 0.0), 0.0, 0.25, VphStatusReport(VphState.BLOCKED, 1.0))
    result = controller.step(blocked)
    assert (result.source, result.command.speed, result.command.steering_angle) == (CommandSource.BRAKE, 0.0, 0.25)
    assert result.solver_status == 'blocked'


@pytest.mark.parametrize(
    'name, value',
    [
        ('sample_time', 0.0),
        ('sample_time', math.nan),
        ('prediction_horizon', 0),
        ('control_horizon', 31),
        ('control_horizon', 2.5),
        ('q_heading', -1.0),
        ('r_steering_rate', math.inf),
        ('reference_speed', 2.5),
        ('fallback_speed_factor', 1.5),
        ('max_iterations', 0),
        ('wheelbase', -0.6),
        ('max_steering_angle', 1.6),
        ('relinearize', 1),
        ('solver_tolerance', 0.0),
        ('subgoal_steering_rate', 0.0),
        ('subgoal_steering_rate', 1.5),
        ('subgoal_steering_rate', math.nan),
    ],
)
def test_invalid_parameters_are_rejected_naming_them(name, value):
    with pytest.raises(ValueError, match=repr(name)):
        MpcParams(**{name: value})


def test_all_zero_state_weights_are_rejected():
    with pytest.raises(ValueError, match='q_heading'):
        MpcParams(q_along=0.0, q_cross=0.0, q_heading=0.0)


def test_params_for_vehicle_takes_the_vehicle_limits():
    params = params_for_vehicle(F1TENTH, reference_speed=1.5)
    assert (params.wheelbase, params.max_steering_angle, params.max_steering_rate) == (0.3302, 0.4189, 3.2)
    assert params.max_speed == F1TENTH.max_speed and params.reference_speed == 1.5
