"""``make demo``: the main job. Runs the paper-like scenario (our reconstruction of the paper's Fig. 6) with
``vph_only`` (VPH+ alone), ``paper`` (the paper's method as printed) and ``vphmpc`` (ours), records each run as a
rosbag2 bag, writes the paper's Figs. 7-9 and prints a comparison table.

The table (:func:`format_table`) is the one the README shows: ``make demo`` passes ``--readme README.md``, which
rewrites the README's table between :data:`TABLE_START` and :data:`TABLE_END`, and ``--results
docs/demo/results.json``, the metrics the table was made from (``test/unit/test_demo_table.py`` checks that the
README's table is theirs). Steering metrics: :class:`~vphmpc_ros.apps.runner.SteeringStats` (forward-tracking steps:
both commands with speed > 0).

Every run uses the user's ``ROS_DOMAIN_ID`` when it is set, else one domain reserved for the demo, printed at
start: ``ROS_DOMAIN_ID=N ros2 topic echo /drive`` in another terminal watches them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import sys
from pathlib import Path

from vphmpc_ros.apps.runner import EpisodeConfig, EpisodeResult, RunnerError, SteeringStats, run_episode
from vphmpc_ros.core.registry import PAPER_CONTROLLERS
from vphmpc_ros.ros.env import domain_for_run

CONTROLLERS = PAPER_CONTROLLERS  # VPH+ alone, the paper's method, ours
TABLE_START = '<!-- demo table: written by make demo (vphmpc_ros/apps/demo.py), do not edit -->'
TABLE_END = '<!-- end of demo table -->'
#: The fields of an :class:`EpisodeResult` the table is made of (what ``--results`` keeps).
TABLE_FIELDS = ('controller', 'outcome', 'time', 'path_length', 'min_clearance', 'steering')


def _number(value: float, digits: int) -> str:
    return '-' if value is None or not math.isfinite(value) else f'{value:.{digits}f}'


def format_table(results: list[EpisodeResult]) -> str:
    """A markdown table: outcome, time, path length, minimum clearance, max |dδ/dt|, RMS Δδ per step and total
    steering travel Σ|Δδ| (over all steps / over forward-tracking steps), reversing steps, rate-limit violations.
    """
    lines = [
        '| controller | outcome | time [s] | path [m] | min clearance [m] | max abs steering rate [deg/s] '
        '| RMS Δδ per step, all / forward [deg] | steering travel, all / forward [deg] | reversing steps '
        '| rate-limit violations |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in results:
        s = r.steering
        lines.append(
            f'| {r.controller} | {r.outcome} | {_number(r.time, 2)} | {_number(r.path_length, 2)} | '
            f'{_number(r.min_clearance, 3)} | {_number(s.max_abs_steering_rate_deg_s, 1)} | '
            f'{_number(s.rms_delta_steering_deg, 3)} / {_number(s.rms_delta_steering_forward_deg, 3)} | '
            f'{_number(s.steering_travel_deg, 1)} / {_number(s.steering_travel_forward_deg, 1)} | '
            f'{s.reversing_steps} | {s.rate_limit_violations} |'
        )
    return '\n'.join(lines)


def results_json(results: list[EpisodeResult]) -> str:
    """The :data:`TABLE_FIELDS` of each result as JSON (NaN as null): what the README's table is made of."""
    rows = [{name: value for name, value in json.loads(r.to_json()).items() if name in TABLE_FIELDS} for r in results]
    return json.dumps(rows, indent=2, sort_keys=True)


def results_from_json(text: str) -> list[EpisodeResult]:
    """The results :func:`results_json` wrote (null as NaN), enough for :func:`format_table`."""

    def number(value) -> float:
        return math.nan if value is None else float(value)

    results = []
    for row in json.loads(text):
        # null only where the JSON wrote NaN (float fields); counts are always numbers
        steering_values: dict = {k: math.nan if v is None else v for k, v in row['steering'].items()}
        steering = SteeringStats(**steering_values)
        results.append(
            EpisodeResult(
                scenario='',
                controller=row['controller'],
                vehicle='',
                seed=0,
                outcome=row['outcome'],
                time=number(row['time']),
                path_length=number(row['path_length']),
                min_clearance=number(row['min_clearance']),
                steering=steering,
            )
        )
    return results


def table_in(text: str) -> str:
    """The demo table of a README's ``text`` (between :data:`TABLE_START` and :data:`TABLE_END`, stripped);
    ``ValueError`` when the markers are missing.
    """
    start, end = text.find(TABLE_START), text.find(TABLE_END)
    if start < 0 or end < start:
        raise ValueError(f'no demo table: the README needs the lines {TABLE_START!r} and {TABLE_END!r}')
    return text[start + len(TABLE_START) : end].strip()


def with_table(text: str, table: str) -> str:
    """``text`` (a README) with its demo table replaced by ``table`` (``ValueError`` without the markers)."""
    table_in(text)  # the markers are there
    start, end = text.index(TABLE_START) + len(TABLE_START), text.index(TABLE_END)
    return f'{text[:start]}\n{table}\n{text[end:]}'


@contextlib.contextmanager
def demo_domain():
    """Every run on one domain: the user's ``ROS_DOMAIN_ID``, else one reserved (and exported) for the demo.

    Prints ``ROS_DOMAIN_ID=N`` first; raises :class:`RunnerError` for a ``ROS_DOMAIN_ID`` that is not a domain id.
    """
    try:
        reservation = domain_for_run()
    except ValueError as exc:
        raise RunnerError(str(exc)) from None
    print(f'demo: {reservation.describe()}', flush=True)
    previous = os.environ.get('ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = str(reservation.domain_id)  # the runner takes it from the environment
    try:
        yield reservation.domain_id
    finally:
        reservation.release()
        if previous is None:
            del os.environ['ROS_DOMAIN_ID']
        else:
            os.environ['ROS_DOMAIN_ID'] = previous


def run_all(scenario: str, out: Path) -> list[EpisodeResult]:
    """Run ``scenario`` with each of :data:`CONTROLLERS`, recording a bag and writing a result file each."""
    results = []
    for controller in CONTROLLERS:
        print(f'demo: running {scenario} with {controller} ...', flush=True)
        result = run_episode(
            EpisodeConfig(
                scenario=scenario,
                controller=controller,
                record=str(out / f'bag_{controller}'),
                log_dir=str(out / f'logs_{controller}'),
            )
        )
        (out / f'result_{controller}.json').write_text(result.to_json() + '\n')
        results.append(result)
    return results


def main(argv: list[str] | None = None) -> int:
    """Run the demo; exit 0 when every episode ran."""
    parser = argparse.ArgumentParser(prog='vphmpc-demo', description=__doc__)
    parser.add_argument('--scenario', default='paper_like')
    parser.add_argument('--out', default='out/demo', help='folder for bags, results and figures (replaced)')
    parser.add_argument('--readme', type=Path, help="write the table into this README's demo table")
    parser.add_argument('--results', type=Path, help="write the table's metrics here (JSON)")
    args = parser.parse_args(argv)
    if args.readme is not None:
        try:
            table_in(args.readme.read_text())  # before the runs: a README without the markers fails at once
        except (OSError, ValueError) as exc:
            print(f'demo: --readme {args.readme}: {exc}', file=sys.stderr)
            return 2
    out = Path(args.out).resolve()
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    try:
        with demo_domain():
            results = run_all(args.scenario, out)
    except RunnerError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 2
    from vphmpc_ros.apps.plots import write_figures  # here: matplotlib loads only once the runs are done

    figures = write_figures([out / f'bag_{c}' for c in CONTROLLERS], out)
    table = format_table(results)
    (out / 'summary.md').write_text(table + '\n')
    (out / 'results.json').write_text(results_json(results) + '\n')
    if args.results is not None:
        args.results.parent.mkdir(parents=True, exist_ok=True)
        args.results.write_text(results_json(results) + '\n')
    if args.readme is not None:
        args.readme.write_text(with_table(args.readme.read_text(), table))
        print(f'demo: table written into {args.readme}')
    print('\n' + table + '\n')
    print(f'demo: bags, results and logs in {out}')
    for path in figures:
        print(f'demo: figure {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
