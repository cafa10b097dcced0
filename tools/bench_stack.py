"""Benchmark of the whole stack over DDS (prints figures, asserts nothing).

For several lock-step episodes with every node a separate process:

- scan->drive: the wall time from a scan's publication to the arrival of the /drive answering it, both at
  sim_node (one process, one clock: ``scan_to_drive_ms`` of the result), p50/p99 per run and their medians;
- the real-time factor: sim time / wall time of the episode, from its first scan to its end; of sim_node's
  lifetime (its start-up included: loading the world, waiting for its peers); and of the whole run (every process
  started and stopped).

    .venv/bin/python tools/bench_stack.py [--scenario empty] [--runs 3]
"""

import argparse
import os
import statistics

from vphmpc_ros.apps.runner import EpisodeConfig, run_episode


def main() -> None:
    """Run the episodes and print one line each, then the medians and the load."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='empty')
    parser.add_argument('--controller', default='vphmpc')
    parser.add_argument('--runs', type=int, default=3)
    args = parser.parse_args()
    figures: dict[str, list[float]] = {}
    for k in range(args.runs):
        r = run_episode(EpisodeConfig(scenario=args.scenario, controller=args.controller))
        latency = r.scan_to_drive_ms
        episode_wall = r.sim.get('episode_wall_time')
        row = {
            'p50': latency.get('p50', float('nan')),
            'p99': latency.get('p99', float('nan')),
            'rtf': r.time / episode_wall if episode_wall else float('nan'),
            'rtf sim': r.time / r.sim['wall_time'] if r.sim.get('wall_time') else float('nan'),
            'rtf all': r.real_time_factor,
        }
        for key, value in row.items():
            figures.setdefault(key, []).append(value)
        print(
            f'run {k}: {r.outcome} {r.time:.2f} s sim, {r.missed_deadlines} missed deadlines; scan->drive p50 '
            f'{row["p50"]:.2f} ms p99 {row["p99"]:.2f} ms (n={latency.get("n")}); real-time factor '
            f'{row["rtf"]:.1f}x (episode), {row["rtf sim"]:.1f}x (sim_node lifetime), {row["rtf all"]:.1f}x '
            f'(whole run); load average {os.getloadavg()[0]:.2f}',
            flush=True,
        )
    m = {key: statistics.median(values) for key, values in figures.items()}
    print(
        f'median over {args.runs} runs: scan->drive p50 {m["p50"]:.2f} ms, p99 {m["p99"]:.2f} ms; real-time factor '
        f'{m["rtf"]:.1f}x (episode), {m["rtf sim"]:.1f}x (sim_node lifetime), {m["rtf all"]:.1f}x (whole run); '
        f'load average {os.getloadavg()[0]:.2f} (1 min)'
    )


if __name__ == '__main__':
    main()
