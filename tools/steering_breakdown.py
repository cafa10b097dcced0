#!/usr/bin/env python3
"""Where the steering changes of forward driving come from, in traces of ``tools/profile_cycle.py --trace DIR``.

The bench's smoothness figure (``vphmpc_ros.apps.runner``'s ``rms_delta_steering_forward_deg``) is the RMS of the
change of the commanded steering angle between consecutive commands that both drive forward (speed > 0). This
tool recomputes it per trace and splits the sum of the squared changes by what gave the later command of each pair
(:func:`command_class`): the MPC tracking VPH+'s direction to the goal (``tracking``) or to the local planner's
sub-goal (``tracking, sub-goal``), a turn-round's forward segments (``turn-round``), the recovery's other commands
(``recovery``), and the rest (``other``: brakes, the fallback); and by size: the share from changes within 10 % of
the steering-rate limit (δ̇_max·T of the vehicle and ``config/mpc.yaml``'s sample time), where the rate, not the
MPC's weight R, bounded the change.

    .venv/bin/python tools/steering_breakdown.py DIR [--vehicle f1tenth]
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from vphmpc_ros.core.paths import config_dir
from vphmpc_ros.core.vehicle import load_vehicle

CLASSES = ('tracking', 'tracking, sub-goal', 'turn-round', 'recovery', 'other')
AT_LIMIT = 0.9  # [-] a change of at least this fraction of δ̇_max·T counts as at the rate limit


def command_class(source: str, planner: bool, turn_round: bool) -> str:
    """The class of one command (see the module docstring) from its trace columns ``source``, ``planner`` and
    ``turn_round``.
    """
    if source == 'mpc':
        return 'tracking, sub-goal' if planner else 'tracking'
    if source == 'recovery':
        return 'turn-round' if turn_round else 'recovery'
    return 'other'


@dataclass(frozen=True)
class Breakdown:
    """Forward steering changes of one or more episodes: ``squares`` [deg²] summed per class, ``steps`` per class,
    ``at_limit_squares`` [deg²] of the changes at the rate limit, ``at_limit_steps`` their count.
    """

    squares: dict[str, float]
    steps: dict[str, int]
    at_limit_squares: float
    at_limit_steps: int

    @property
    def total_steps(self) -> int:
        """Forward steps of every class."""
        return sum(self.steps.values())

    @property
    def total_squares(self) -> float:
        """[deg²] Σ Δδ² of every class."""
        return sum(self.squares.values())

    @property
    def rms(self) -> float:
        """[deg] the bench's RMS Δδ over forward steps (NaN without any)."""
        return math.sqrt(self.total_squares / self.total_steps) if self.total_steps else math.nan


def breakdown(speed, steering, classes, limit_step: float) -> Breakdown:
    """Split the forward steering changes of one episode: ``speed`` (K,) [m/s] and ``steering`` (K,) [rad] the
    commands in order, ``classes`` (K,) each command's class (:data:`CLASSES`), ``limit_step`` [rad] δ̇_max·T.
    A pair (k − 1, k) with both speeds > 0 is a forward step; its change δ_k − δ_{k−1} is charged to command k.
    """
    speed, steering = np.asarray(speed, dtype=float), np.asarray(steering, dtype=float)
    classes = np.asarray(classes)
    if not (speed.shape == steering.shape == classes.shape) or speed.ndim != 1:
        raise ValueError('breakdown: speed, steering and classes must be 1-D arrays of one length')
    forward = (speed[:-1] > 0.0) & (speed[1:] > 0.0)
    change = np.degrees(np.diff(steering))[forward]  # [deg]
    owner = classes[1:][forward]
    squares = {c: float(np.sum(change[owner == c] ** 2)) for c in CLASSES}
    steps = {c: int(np.count_nonzero(owner == c)) for c in CLASSES}
    at_limit = np.abs(change) >= AT_LIMIT * math.degrees(limit_step)
    return Breakdown(squares, steps, float(np.sum(change[at_limit] ** 2)), int(np.count_nonzero(at_limit)))


def read_trace(path: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """A ``profile_cycle --trace`` file -> (command speeds (K,) [m/s], steering angles (K,) [rad], classes)."""
    with path.open(newline='') as handle:
        rows = list(csv.DictReader(handle, delimiter='\t'))
    speed = np.array([float(r['command_speed']) for r in rows])
    steering = np.array([float(r['command_steering']) for r in rows])
    classes = [command_class(r['source'], r['planner'] == '1', r['turn_round'] == '1') for r in rows]
    return speed, steering, classes


def limit_step_of(vehicle: str) -> float:
    """δ̇_max·T [rad] of ``vehicle`` with ``config/mpc.yaml``'s sample time."""
    mpc = yaml.safe_load((config_dir() / 'mpc.yaml').read_text())['mpc_node']['ros__parameters']
    return load_vehicle(vehicle).max_steering_rate * float(mpc['sample_time'])


def main(argv: list[str] | None = None) -> int:
    """Print one line per trace and the split over all of them."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('trace_dir', type=Path, help='the --trace DIR of tools/profile_cycle.py')
    parser.add_argument('--vehicle', default='f1tenth', help='whose steering-rate limit (config/vehicles/)')
    args = parser.parse_args(argv)
    paths = sorted(args.trace_dir.glob('*.tsv'))
    if not paths:
        print(f'no *.tsv traces in {args.trace_dir}', file=sys.stderr)
        return 2
    limit_step = limit_step_of(args.vehicle)
    parts, rms = [], []
    print(f'{"trace":<40} {"RMS Δδ fwd [deg]":>16} {"steps":>6}  share of Σ Δδ² per class')
    for path in paths:
        part = breakdown(*read_trace(path), limit_step)
        parts.append(part)
        if part.total_steps:
            rms.append(part.rms)
        shares = ' '.join(f'{c}: {part.squares[c] / part.total_squares:.2f}' for c in CLASSES if part.squares[c] > 0.0)
        print(f'{path.stem:<40} {part.rms:16.3f} {part.total_steps:6d}  {shares}')
    squares = {c: sum(p.squares[c] for p in parts) for c in CLASSES}
    steps = {c: sum(p.steps[c] for p in parts) for c in CLASSES}
    total = Breakdown(squares, steps, sum(p.at_limit_squares for p in parts), sum(p.at_limit_steps for p in parts))
    print(f"\nmean over episodes of the RMS Δδ over forward steps (the bench's mean): {np.mean(rms):.3f} deg")
    print(f'{"class":<20} {"steps":>8} {"of steps":>9} {"of Σ Δδ²":>9} {"RMS [deg]":>10}')
    for c in CLASSES:
        if steps[c]:
            print(
                f'{c:<20} {steps[c]:8d} {steps[c] / total.total_steps:9.3f} '
                f'{squares[c] / total.total_squares:9.3f} {math.sqrt(squares[c] / steps[c]):10.3f}'
            )
    print(
        f'at the rate limit (|Δδ| >= {AT_LIMIT:.0%} of {math.degrees(limit_step):.2f} deg): '
        f'{total.at_limit_steps / total.total_steps:.3f} of the steps, '
        f'{total.at_limit_squares / total.total_squares:.3f} of Σ Δδ²'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
