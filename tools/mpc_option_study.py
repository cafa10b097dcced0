#!/usr/bin/env python3
"""Closed-loop study of the two MPC options beyond the paper: re-linearisation and the terminal cost.

Runs the controller of ``vphmpc_ros.core.mpc`` against the nonlinear kinematic bicycle model (eq. 1, integrated exactly
over each sampling period: a circular arc at constant δ and v), with the steering actuator rate-limited as on the
vehicle, for every combination of ``relinearize`` and ``terminal_weight`` given, and prints figures:

- heading steps (initial error 10°…175°, several speeds, manta and f1tenth): settling time to within 2° (and
  staying), overshoot;
- VPH-like heading sequences (the desired direction jumps every 0.5-2 s by N(0, 45°) and jitters by N(0, 1°)
  each scan, as VPH+ switching between gaps does);
- for both: the RMS heading error e_θ = θ − m on the plant, the steering travel Σ|Δδ| per second of the applied
  (actuator) and of the commanded angle (the paper's Fig. 9 compares the "change of control action"), fallbacks,
  and the QP time (linearisation, update and solve) p50/p99.

The paper's own baseline, ``vph_only``, is run too, for reference.

Usage: ``.venv/bin/python tools/mpc_option_study.py [--terminal-weights 0 1 5 20] [--seeds 5]``. Asserts nothing.
"""

from __future__ import annotations

import argparse
import itertools
import math

import numpy as np

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.mpc import MpcController, MpcParams, VphOnlyController, params_for_vehicle
from vphmpc_ros.core.vehicle import load_vehicle

SETTLE_BAND = math.radians(2.0)  # [rad]
STEP_RUN = 12.0  # [s] per heading step


def arc_step(state: np.ndarray, steering: float, speed: float, wheelbase: float, duration: float) -> np.ndarray:
    """Exact solution of eq. (1) over ``duration`` [s] at constant δ [rad] and v [m/s]: a circular arc."""
    x, y, theta = state
    yaw_rate = speed * math.tan(steering) / wheelbase
    if abs(yaw_rate) < 1e-9:
        return np.array([x + speed * duration * math.cos(theta), y + speed * duration * math.sin(theta), theta])
    end = theta + yaw_rate * duration
    radius = speed / yaw_rate
    return np.array(
        [x + radius * (math.sin(end) - math.sin(theta)), y - radius * (math.cos(end) - math.cos(theta)), end]
    )


def closed_loop(
    params: MpcParams, desired: np.ndarray, initial_heading: float, speed: float, baseline: bool = False
) -> dict:
    """Drive the plant for len(desired) periods toward the desired headings (one per period) [rad]; with
    ``baseline``, the paper's vph_only instead of the MPC.
    """
    controller = VphOnlyController(params) if baseline else MpcController(params)
    state = np.array([0.0, 0.0, initial_heading])
    steering = 0.0
    errors, steerings, commanded = [], [], []
    for m in desired:
        command = controller.follow(state, float(m), steering, free_distance=math.inf).command
        commanded.append(command.steering_angle)
        # the steering actuator moves no faster than its rate limit (a no-op for MPC commands, which respect it)
        steering = float(
            np.clip(command.steering_angle, steering - params.max_steering_step, steering + params.max_steering_step)
        )
        state = arc_step(state, steering, speed, params.wheelbase, params.sample_time)
        errors.append(float(wrap_angle(state[2] - m)))
        steerings.append(steering)
    errors, steerings = np.array(errors), np.array(steerings)
    return {
        'errors': errors,
        'fallbacks': controller.stats.fallbacks,
        'steering_travel': float(np.sum(np.abs(np.diff(np.concatenate(([0.0], steerings)))))),
        'command_travel': float(np.sum(np.abs(np.diff(np.concatenate(([0.0], commanded)))))),
        'solve_times': list(controller.stats.solve_times),
    }


def step_metrics(errors: np.ndarray, initial_error: float, sample_time: float) -> tuple[float, float]:
    """Settling time [s] (last time outside ±2°) and overshoot [rad] (excursion past 0 against the initial sign)."""
    outside = np.nonzero(np.abs(errors) > SETTLE_BAND)[0]
    settle = (outside[-1] + 1) * sample_time if len(outside) else 0.0
    overshoot = max(0.0, float(-(np.sign(initial_error) * errors).min()))
    return settle, overshoot


def vph_like_sequence(rng: np.random.Generator, steps: int, sample_time: float) -> np.ndarray:
    """Desired headings [rad]: piecewise constant, jumps every U(0.5, 2) s by N(0, 45°) (±120° at most), plus
    N(0, 1°) jitter per scan.
    """
    desired = np.empty(steps)
    heading, k = 0.0, 0
    while k < steps:
        length = int(rng.uniform(0.5, 2.0) / sample_time)
        desired[k : k + length] = heading
        heading += float(np.clip(rng.normal(0.0, math.radians(45.0)), -math.radians(120), math.radians(120)))
        k += length
    return desired + rng.normal(0.0, math.radians(1.0), steps)


def _rms(runs: list[np.ndarray]) -> float:
    return float(np.sqrt(np.mean(np.concatenate(runs) ** 2)))


def study(configs: list[dict], args) -> list[dict]:
    """Run every configuration (a dict of MpcParams settings) on all scenarios; one row of figures each."""
    step_errors = [math.radians(a) for a in (10.0, 45.0, 90.0, 135.0, 175.0)]
    rows = []
    for config in configs:
        baseline = config.get('controller') == 'vph_only'
        settings = dict(
            prediction_horizon=args.horizon,
            control_horizon=args.control_horizon,
            **{k: v for k, v in config.items() if k != 'controller'},
        )
        settles, overshoots, step_errors_all, seq_errors, seq_moves, seq_commands, times = [], [], [], [], [], [], []
        fallbacks = 0
        for vehicle_name in ('manta', 'f1tenth'):
            vehicle = load_vehicle(vehicle_name)
            for speed in (0.5, 1.0, 2.0):
                params = params_for_vehicle(vehicle, reference_speed=speed, **settings)
                for error in step_errors:
                    run = closed_loop(params, np.zeros(int(STEP_RUN / params.sample_time)), error, speed, baseline)
                    settle, overshoot = step_metrics(run['errors'], error, params.sample_time)
                    settles.append(settle)
                    overshoots.append(overshoot)
                    step_errors_all.append(run['errors'])
                    times += run['solve_times']
                    fallbacks += run['fallbacks']
            params = params_for_vehicle(vehicle, reference_speed=1.0, **settings)
            for seed in range(args.seeds):
                rng = np.random.default_rng(seed)
                desired = vph_like_sequence(rng, int(args.duration / params.sample_time), params.sample_time)
                run = closed_loop(params, desired, 0.0, 1.0, baseline)
                seq_errors.append(run['errors'])
                seq_moves.append(run['steering_travel'] / args.duration)
                seq_commands.append(run['command_travel'] / args.duration)
                times += run['solve_times']
                fallbacks += run['fallbacks']
        times = times or [math.nan]
        rows.append(
            dict(
                config=config,
                settle_mean=float(np.mean(settles)),
                settle_max=float(np.max(settles)),
                overshoot_max=math.degrees(float(np.max(overshoots))),
                step_rms=math.degrees(_rms(step_errors_all)),
                seq_rms=math.degrees(_rms(seq_errors)),
                seq_travel=math.degrees(float(np.mean(seq_moves))),
                seq_command=math.degrees(float(np.mean(seq_commands))),
                qp_p50=1e6 * float(np.percentile(times, 50)),
                qp_p99=1e6 * float(np.percentile(times, 99)),
                fallbacks=fallbacks,
            )
        )
    return rows


def main() -> None:
    """Print the option study."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--terminal-weights', type=float, nargs='+', default=[0.0, 1.0, 5.0, 20.0])
    parser.add_argument('--horizon', type=int, default=MpcParams.prediction_horizon, help='N_p [steps]')
    parser.add_argument('--control-horizon', type=int, default=MpcParams.control_horizon, help='N_c [steps]')
    parser.add_argument('--seeds', type=int, default=5, help='VPH-like sequences per vehicle')
    parser.add_argument('--duration', type=float, default=20.0, help='[s] of each sequence')
    args = parser.parse_args()

    configs = [
        dict(relinearize=r, terminal_weight=w) for r, w in itertools.product([False, True], args.terminal_weights)
    ]
    rows = study(configs + [dict(controller='vph_only')], args)
    print(
        f'N_p = {args.horizon}, N_c = {args.control_horizon}; other settings: MpcParams defaults. '
        f'30 heading steps of {STEP_RUN:.0f} s and {2 * args.seeds} VPH-like sequences of {args.duration:.0f} s '
        f'per configuration'
    )
    print(
        f'{"configuration":>40} {"settle mean":>11} {"settle max":>10} {"overshoot":>9} {"step RMS":>8} '
        f'{"seq RMS":>8} {"seq steer":>9} {"seq cmd":>9} {"QP p50":>8} {"QP p99":>8} {"fallbacks":>9}'
    )
    for r in rows:
        name = ', '.join(f'{k}={v}' for k, v in r['config'].items())
        print(
            f'{name:>40} {r["settle_mean"]:9.3f} s {r["settle_max"]:8.2f} s {r["overshoot_max"]:7.2f}° '
            f'{r["step_rms"]:7.3f}° {r["seq_rms"]:7.3f}° {r["seq_travel"]:6.1f}°/s {r["seq_command"]:6.1f}°/s '
            f'{r["qp_p50"]:6.0f}µs '
            f'{r["qp_p99"]:6.0f}µs {r["fallbacks"]:9d}'
        )


if __name__ == '__main__':
    main()
