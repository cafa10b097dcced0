"""Where the seconds of a cold start of the stack go (prints figures, asserts nothing).

In one fresh process, as the one-process stack (``vphmpc_ros/apps/stack.py``) starts: the CPU time [s] of loading
rclpy and each node's module, of ``rclpy.init``, and of building each node with the runner's arguments for the
scenario (sim_node builds its PyBullet world then). CPU time is what the machine's load does not inflate; the wall
time of the whole is printed too. Run it a few times: the first run after a change also compiles the byte code.

    .venv/bin/python tools/bench_startup.py [--scenario NAME_OR_YAML] [--controller vphmpc]
"""

import argparse
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    """Load, build, print one line; then destroy the nodes."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenario', default='forest')
    parser.add_argument('--controller', default='vphmpc')
    args = parser.parse_args()
    wall, cpu = time.monotonic(), time.process_time()
    marks: list[tuple[str, float]] = []

    def mark(what: str) -> None:
        marks.append((what, time.process_time()))

    import rclpy

    mark('rclpy')
    from vphmpc_sim.sim_node import SimNode

    mark('sim_node module')
    from vphmpc_ros.nodes.vph_node import VphNode

    mark('vph_node module')
    from vphmpc_ros.nodes.mpc_node import MpcNode

    mark('mpc_node module')
    from vphmpc_ros.apps.runner import EpisodeConfig, node_args, resolve_config

    cfg = resolve_config(EpisodeConfig(scenario=args.scenario, controller=args.controller))
    mark('runner module, scenario checked')
    rclpy.init(args=[])
    mark('rclpy.init')
    nodes = []
    result_path = Path(tempfile.mkdtemp(prefix='bench_startup_')) / 'sim_result.json'
    for name, cls in (('mpc_node', MpcNode), ('vph_node', VphNode), ('sim_node', SimNode)):
        nodes.append(cls(cli_args=node_args(name, cfg, result_path)))
        mark(f'build {name}')
    before = cpu
    parts = []
    for what, at in marks:
        parts.append(f'{what} {at - before:.2f}')
        before = at
    print(
        f'{args.scenario}: CPU [s] ' + ', '.join(parts) + f'; total CPU {time.process_time() - cpu:.2f} s, wall '
        f'{time.monotonic() - wall:.2f} s; load average {os.getloadavg()[0]:.2f}'
    )
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
