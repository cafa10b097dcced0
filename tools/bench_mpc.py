#!/usr/bin/env python3
"""Benchmark of the MPC step: our condensed QP on OSQP (set up once, updated per step) against the same QP written
the way most Python users would write it, in cvxpy, rebuilt every step and parameterised (DPP, compiled once).

Each repetition drives the nonlinear kinematic model (manta, 1 m/s) for ``--steps`` scans toward a VPH-like sequence
of desired headings (jumps every 0.5-2 s, jitter every scan; ``tools/mpc_option_study.py``), with N_p = 30 and
N_c = 10. Timed per step:

- ``QP``: what the controller does per step for the QP: linearisation, matrix and vector update, OSQP solve
  (``MpcCommand.solve_time``, wall clock);
- ``step``: the whole ``MpcController.follow`` call (speed law, QP, predicted path), wall clock and thread CPU time
  (CPU time does not count the time the process waits for a core on this shared machine);
- cvxpy (OSQP through cvxpy, same tolerances) on exactly the same QP data, recorded during our run and replayed
  after it: ``cvxpy rebuilt`` builds the problem and solves it (on every ``--rebuilt-every``-th step: it is slow),
  ``cvxpy param`` sets the parameters of one problem and solves it, warm-started.

Prints p50/p99 per repetition and pooled, the ratio cvxpy / ours, and the largest difference between the steering
sequences the two formulations return. Asserts nothing. Usage:
``.venv/bin/python tools/bench_mpc.py [--steps 1200] [--repetitions 5] [--rebuilt-every 5]``.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import cvxpy as cp
import numpy as np
from mpc_option_study import arc_step, vph_like_sequence

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.control import CommandSource
from vphmpc_ros.core.mpc import (
    MpcController,
    discrete_error_model,
    hold_matrix,
    params_for_vehicle,
)
from vphmpc_ros.core.vehicle import load_vehicle


class CvxpyMpc:
    """Eq. (16) in cvxpy with the states as variables and the model (5)-(7) as equality constraints."""

    def __init__(self, params) -> None:
        self.params = params
        self.inaccurate = 0  # solves cvxpy reported as not optimal (e.g. 'optimal_inaccurate')
        n_p, n_c = params.prediction_horizon, params.control_horizon
        self.hold = hold_matrix(n_p, n_c)
        weights = np.tile([params.q_along, params.q_cross, params.q_heading], (n_p, 1))
        weights[-1] *= 1.0 + params.terminal_weight
        self.weights = weights
        self.a02, self.a12, self.b = (cp.Parameter(n_p) for _ in range(3))
        self.e0, self.offset = cp.Parameter(3), cp.Parameter((n_p, 3))
        self.b_nominal, self.applied = cp.Parameter(n_p), cp.Parameter()  # b_nominal = B_k·δ̄_k keeps it DPP
        self.problem, self.u = self._problem(
            self.a02, self.a12, self.b, self.e0, self.offset, self.b_nominal, self.applied
        )

    def _problem(self, a02, a12, b, e0, offset, b_nominal, applied):
        p = self.params
        n_p, n_c = p.prediction_horizon, p.control_horizon
        e = cp.Variable((n_p + 1, 3))
        u = cp.Variable(n_c)
        moves = cp.hstack([u[0] - applied, cp.diff(u)]) if n_c > 1 else u - applied
        constraints = [
            e[0] == e0,
            e[1:, 0] == e[:-1, 0] + cp.multiply(a02, e[:-1, 2]),
            e[1:, 1] == e[:-1, 1] + cp.multiply(a12, e[:-1, 2]),
            e[1:, 2] == e[:-1, 2] + cp.multiply(b, self.hold @ u) - b_nominal,
            cp.abs(u) <= p.max_steering_angle,
            cp.abs(moves) <= p.max_steering_step,
        ]
        cost = (
            cp.sum(cp.multiply(self.weights, cp.square(e[1:] + offset)))
            + p.r_steering_rate * cp.sum_squares(moves)
            + p.s_steering * cp.sum_squares(self.hold @ u)
        )
        return cp.Problem(cp.Minimize(cost), constraints), u

    def data(self, lin, speed: float) -> dict:
        """The numbers of one step's QP from the controller's linearisation."""
        p = self.params
        a, b = discrete_error_model(lin.nominal[:-1, 2], lin.nominal_inputs, speed, p.wheelbase, p.sample_time)
        offset = lin.nominal[1:] - lin.reference[1:]
        offset[:, 2] = wrap_angle(offset[:, 2])
        return dict(
            a02=a[:, 0, 2],
            a12=a[:, 1, 2],
            b=b[:, 2],
            e0=lin.start - lin.nominal[0],
            offset=offset,
            b_nominal=b[:, 2] * lin.nominal_inputs,
        )

    def solve_parameterised(self, data: dict, applied: float) -> np.ndarray:
        """Set the parameters and solve the problem compiled once (warm start); the steering angles (N_c,)."""
        for name, value in data.items():
            getattr(self, name).value = value
        self.applied.value = applied
        self.problem.solve(solver=cp.OSQP, warm_start=True, **self._settings())
        self.inaccurate += self.problem.status != cp.OPTIMAL
        return self.u.value

    def solve_rebuilt(self, data: dict, applied: float) -> np.ndarray:
        """Build the problem from the numbers and solve it; the steering angles (N_c,)."""
        problem, u = self._problem(*(data[k] for k in ('a02', 'a12', 'b', 'e0', 'offset', 'b_nominal')), applied)
        problem.solve(solver=cp.OSQP, **self._settings())
        self.inaccurate += problem.status != cp.OPTIMAL
        return u.value

    def _settings(self) -> dict:
        tol = self.params.solver_tolerance
        return dict(eps_abs=tol, eps_rel=tol, max_iter=self.params.max_iterations, polish=False)


def percentiles(samples) -> tuple[float, float]:
    """p50, p99 in µs."""
    values = 1e6 * np.asarray(samples)
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


def repetition(params, cvx: CvxpyMpc, steps: int, seed: int, rebuilt_every: int) -> dict:
    """One closed-loop run of our controller, timed and recorded; then cvxpy on every recorded QP (separate passes,
    so neither runs with the other's data in the caches).
    """
    controller = MpcController(params)
    desired = vph_like_sequence(np.random.default_rng(seed), steps, params.sample_time)
    state, steering = np.zeros(3), 0.0
    out = {k: [] for k in ('qp', 'step_wall', 'step_cpu', 'param', 'rebuilt', 'iterations', 'difference', 'fallbacks')}
    recorded = []  # (QP data, applied steering, our solution)
    speed = params.reference_speed  # the speed law gives v_r: no obstacle and no goal in this run
    for m in desired:
        data = cvx.data(controller.linearisation(state, float(m), steering, speed), speed)
        wall, cpu = time.perf_counter(), time.thread_time()
        result = controller.follow(state, float(m), steering, math.inf)
        out['step_cpu'].append(time.thread_time() - cpu)
        out['step_wall'].append(time.perf_counter() - wall)
        out['qp'].append(result.solve_time)
        out['iterations'].append(result.iterations)
        out['fallbacks'].append(int(result.source is not CommandSource.MPC))
        recorded.append((data, steering, controller.plan))
        steering = result.command.steering_angle
        state = arc_step(state, steering, result.command.speed, params.wheelbase, params.sample_time)
    for k, (data, applied, ours) in enumerate(recorded):
        t0 = time.perf_counter()
        theirs = cvx.solve_parameterised(data, applied)
        out['param'].append(time.perf_counter() - t0)
        if ours is not None and theirs is not None:
            out['difference'].append(float(np.max(np.abs(ours - theirs))))
        if k % rebuilt_every == 0:
            t0 = time.perf_counter()
            cvx.solve_rebuilt(data, applied)
            out['rebuilt'].append(time.perf_counter() - t0)
    return out


def main() -> None:
    """Print the benchmark."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--steps', type=int, default=1200, help='control steps per repetition (>= 1000)')
    parser.add_argument('--repetitions', type=int, default=5)
    parser.add_argument('--rebuilt-every', type=int, default=5, help='time cvxpy-rebuilt on every n-th step')
    args = parser.parse_args()
    warnings.filterwarnings('ignore', message='Solution may be inaccurate')  # counted instead

    vehicle = load_vehicle('manta')
    print(
        f'MPC step benchmark: manta, v_r = 1 m/s, N_p = 30, N_c = 10, {args.steps} steps x {args.repetitions} '
        f'repetitions, VPH-like desired headings; times in µs (wall clock unless "cpu")'
    )
    for relinearize in (True, False):
        params = params_for_vehicle(vehicle, prediction_horizon=30, control_horizon=10, relinearize=relinearize)
        cvx = CvxpyMpc(params)
        print(
            f'\nrelinearize={relinearize} (terminal_weight={params.terminal_weight}, '
            f'tolerance {params.solver_tolerance})'
        )
        header = (
            f'{"rep":>4} {"QP p50":>8} {"QP p99":>8} {"step p50":>8} {"step p99":>8} {"cpu p50":>8} '
            f'{"cpu p99":>8} {"iter p50":>8} {"iter p99":>8} {"cvx-param p50":>13} {"p99":>8} '
            f'{"cvx-rebuilt p50":>15} {"p99":>8} {"max |Δu|":>9}'
        )
        print(header)
        pooled = {}
        for rep in range(args.repetitions):
            out = repetition(params, cvx, args.steps, seed=rep, rebuilt_every=args.rebuilt_every)
            for key, values in out.items():
                pooled.setdefault(key, []).extend(values)
            print(_row(str(rep), out))
        print(_row('all', pooled))
        qp50, qp99 = percentiles(pooled['qp'])
        par50, par99 = percentiles(pooled['param'])
        reb50, reb99 = percentiles(pooled['rebuilt'])
        print(
            f'ratio cvxpy-parameterised / ours (QP): p50 {par50 / qp50:.1f}x, p99 {par99 / qp99:.1f}x; '
            f'cvxpy-rebuilt / ours: p50 {reb50 / qp50:.1f}x, p99 {reb99 / qp99:.1f}x '
            f'({len(pooled["qp"])} steps ours and cvxpy-param, {len(pooled["rebuilt"])} cvxpy-rebuilt); '
            f'cvxpy solves not "optimal": {cvx.inaccurate}, our fallbacks: {sum(pooled["fallbacks"])}'
        )


def _row(name: str, out: dict) -> str:
    qp, step, cpu = percentiles(out['qp']), percentiles(out['step_wall']), percentiles(out['step_cpu'])
    par, reb = percentiles(out['param']), percentiles(out['rebuilt'])
    iters = np.percentile(out['iterations'], [50, 99])
    diff = max(out['difference']) if out['difference'] else math.nan
    return (
        f'{name:>4} {qp[0]:8.0f} {qp[1]:8.0f} {step[0]:8.0f} {step[1]:8.0f} {cpu[0]:8.0f} {cpu[1]:8.0f} '
        f'{iters[0]:8.0f} {iters[1]:8.0f} {par[0]:13.0f} {par[1]:8.0f} {reb[0]:15.0f} {reb[1]:8.0f} '
        f'{diff:9.1e}'
    )


if __name__ == '__main__':
    main()
