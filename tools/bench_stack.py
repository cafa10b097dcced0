"""Benchmark of the whole stack over DDS (prints figures, asserts nothing).

For several lock-step episodes of ``vphmpc-run``'s stack (``--layout``: each node a process of its own, the
default, or every node in one process on one executor):

- scan->drive: the wall time from a scan's publication to the arrival of the /drive answering it, both at
  sim_node (one process, one clock: ``scan_to_drive_ms`` of the result), p50/p99 per run and their medians;
- the real-time factor: sim time / wall time of the episode, from its first scan to its end; of sim_node's
  lifetime (its start-up included: loading the world, waiting for its peers); and of the whole run (every process
  started and stopped);
- the CPU time of the run (user + system, of every process: the nodes, the runner and, with ``--foxglove``, the
  live view and the viewer), per lock-step cycle: start-up included, but less sensitive to the machine's load
  than wall times.

    .venv/bin/python tools/bench_stack.py [--scenario empty] [--runs 3] [--layout one-process|processes]
        [--foxglove [watched|idle]]

``--foxglove`` serves each run's live view (``vphmpc-run --foxglove``); ``watched`` (the default) also connects a
headless viewer that subscribes every topic of ``config/foxglove_layout.json``, as the Foxglove app showing that
layout does; ``idle`` serves the view with nobody watching.
"""

import argparse
import json
import os
import resource
import socket
import statistics

from vphmpc_ros.apps.foxglove_viewer import FoxgloveViewer, layout_topics
from vphmpc_ros.apps.runner import LAYOUTS, RUN_LAYOUT, EpisodeConfig, run_episode
from vphmpc_ros.core.paths import config_dir


def cpu_seconds() -> float:
    """User + system CPU time [s] of this process and of every child it has reaped."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def free_port() -> int:
    """A TCP port that is free on 127.0.0.1 now."""
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def main() -> None:
    """Run the episodes and print one line each, then the medians and the load."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='empty')
    parser.add_argument('--controller', default='vphmpc')
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--layout', default=RUN_LAYOUT, choices=LAYOUTS)
    parser.add_argument('--foxglove', nargs='?', const='watched', choices=('watched', 'idle'), default=None)
    args = parser.parse_args()
    viewed = sorted(layout_topics(json.loads((config_dir() / 'foxglove_layout.json').read_text())))
    figures: dict[str, list[float]] = {}
    for k in range(args.runs):
        cfg = EpisodeConfig(scenario=args.scenario, controller=args.controller, layout=args.layout)
        viewer = None
        if args.foxglove:
            cfg.foxglove_port = free_port()
            if args.foxglove == 'watched':  # connects once the runner serves the view, before the nodes start
                viewer = FoxgloveViewer(f'ws://127.0.0.1:{cfg.foxglove_port}', viewed).start()
        cpu_start = cpu_seconds()
        r = run_episode(cfg)
        cpu = cpu_seconds() - cpu_start
        if viewer is not None:
            viewer.close()
            print(f'  viewer received {sum(viewer.counts.values())} messages: {viewer.counts}', flush=True)
        latency = r.scan_to_drive_ms
        episode_wall = r.sim.get('episode_wall_time')
        row = {
            'p50': latency.get('p50', float('nan')),
            'p99': latency.get('p99', float('nan')),
            'rtf': r.time / episode_wall if episode_wall else float('nan'),
            'rtf sim': r.time / r.sim['wall_time'] if r.sim.get('wall_time') else float('nan'),
            'rtf all': r.real_time_factor,
            'cpu': cpu / latency['n'] * 1e3 if latency.get('n') else float('nan'),
        }
        for key, value in row.items():
            figures.setdefault(key, []).append(value)
        print(
            f'run {k}: {r.outcome} {r.time:.2f} s sim, {r.missed_deadlines} missed deadlines; scan->drive p50 '
            f'{row["p50"]:.2f} ms p99 {row["p99"]:.2f} ms (n={latency.get("n")}); real-time factor '
            f'{row["rtf"]:.1f}x (episode), {row["rtf sim"]:.1f}x (sim_node lifetime), {row["rtf all"]:.1f}x '
            f'(whole run); CPU {cpu:.2f} s, {row["cpu"]:.2f} ms per cycle; load average {os.getloadavg()[0]:.2f}',
            flush=True,
        )
    m = {key: statistics.median(values) for key, values in figures.items()}
    print(
        f'{args.layout}, median over {args.runs} runs: scan->drive p50 {m["p50"]:.2f} ms, p99 {m["p99"]:.2f} ms; '
        f'real-time factor {m["rtf"]:.1f}x (episode), {m["rtf sim"]:.1f}x (sim_node lifetime), '
        f'{m["rtf all"]:.1f}x (whole run); CPU {m["cpu"]:.2f} ms per cycle; '
        f'load average {os.getloadavg()[0]:.2f} (1 min)'
    )


if __name__ == '__main__':
    main()
