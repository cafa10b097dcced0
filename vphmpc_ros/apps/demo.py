"""``make demo``: the main job. Runs the paper-like scenario with ``vph_only`` and with ``vphmpc``, records both
runs as rosbag2 bags, writes the paper's Figs. 7-9 and prints a comparison table.

Both runs use the user's ``ROS_DOMAIN_ID`` when it is set, else one domain reserved for the demo, printed at start:
``ROS_DOMAIN_ID=N ros2 topic echo /drive`` in another terminal watches them.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
from pathlib import Path

from vphmpc_ros.apps.runner import EpisodeConfig, EpisodeResult, RunnerError, run_episode
from vphmpc_ros.core.registry import PAPER_CONTROLLERS
from vphmpc_ros.ros.env import domain_for_run

CONTROLLERS = PAPER_CONTROLLERS  # the paper's baseline, then its method


def format_table(results: list[EpisodeResult]) -> str:
    """A markdown table: outcome, time, path length, max |d delta/dt|, RMS d delta, rate-limit violations."""
    lines = [
        '| controller | outcome | time [s] | path [m] | max abs steering rate [deg/s] | RMS d_delta [deg] '
        '| rate-limit violations |',
        '|---|---|---|---|---|---|---|',
    ]
    for r in results:
        s = r.steering
        lines.append(
            f'| {r.controller} | {r.outcome} | {r.time:.2f} | {r.path_length:.2f} | '
            f'{s.max_abs_steering_rate_deg_s:.1f} | {s.rms_delta_steering_deg:.3f} | '
            f'{s.rate_limit_violations} |'
        )
    return '\n'.join(lines)


@contextlib.contextmanager
def demo_domain():
    """Both runs on one domain: the user's ``ROS_DOMAIN_ID``, else one reserved (and exported) for the demo.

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


def run_both(scenario: str, out: Path) -> list[EpisodeResult]:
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
    """Run the demo; exit 0 when both episodes ran."""
    parser = argparse.ArgumentParser(prog='vphmpc-demo', description=__doc__)
    parser.add_argument('--scenario', default='paper_like')
    parser.add_argument('--out', default='out/demo', help='folder for bags, results and figures (replaced)')
    args = parser.parse_args(argv)
    out = Path(args.out).resolve()
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    try:
        with demo_domain():
            results = run_both(args.scenario, out)
    except RunnerError as exc:
        print(f'demo: {exc}', file=sys.stderr)
        return 2
    from vphmpc_ros.apps.plots import write_figures  # here: matplotlib loads only once the runs are done

    figures = write_figures([out / f'bag_{c}' for c in CONTROLLERS], out)
    table = format_table(results)
    (out / 'summary.md').write_text(table + '\n')
    print('\n' + table + '\n')
    print(f'demo: bags, results and logs in {out}')
    for path in figures:
        print(f'demo: figure {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
