r"""Every node of a stack in one process, on one executor: the ``one-process`` layout of ``vphmpc-run`` and the bench.

    python -m vphmpc_ros.apps.stack --node sim_node '["--ros-args", "-p", "scenario:=forest"]' \
        --node vph_node '["--ros-args", ...]' --node mpc_node '["--ros-args", ...]'

Each ``--node NAME ARGS`` builds one node with ``ARGS`` (a JSON list: the ``--ros-args`` of that node alone, as
``ros2 run vphmpc_ros NAME ARGS`` would take them) in one rclpy context, and all of them spin in one
executor, the nodes' (:func:`~vphmpc_ros.ros.executor.node_executor`): a message between two nodes of the stack is
one callback of the same thread, without a process switch, and the modules (numpy, scipy, osqp, pybullet, rclpy) are
loaded once. This is the ROS 2 analogue of a component container, for rclpy nodes. Every node stays runnable alone
(``ros2 run``); the runner's ``processes`` layout starts them so. What the layout costs and saves is measured in the
README ("Process layout").

The nodes are found by module name, as the runner starts them (``NODE_CLASSES``), not imported here: the layer rules
keep ``vphmpc_ros.apps`` from importing the nodes' modules.

Exit codes: those of :func:`vphmpc_ros.ros.node_main.run_node` (0 after a normal shutdown, 2 when a node cannot be
built from its configuration, a misspelt parameter included: the message, ``invalid configuration: NODE: cause``,
names the node and the cause), 1 when a callback raised (the traceback is printed: one crashing node takes the
stack down, and whoever started it starts a fresh one).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence

#: node name -> (module, class): the nodes a one-process stack can hold, in the order the runner names them
NODE_CLASSES = {
    'sim_node': ('vphmpc_sim.sim_node', 'SimNode'),
    'vph_node': ('vphmpc_ros.nodes.vph_node', 'VphNode'),
    'mpc_node': ('vphmpc_ros.nodes.mpc_node', 'MpcNode'),
    'recorder_node': ('vphmpc_ros.nodes.recorder_node', 'RecorderNode'),
}
EXIT_OK, EXIT_CRASH, EXIT_BAD_CONFIGURATION = 0, 1, 2


def parse_nodes(pairs: Sequence[Sequence[str]]) -> list[tuple[str, list[str]]]:
    """``[[NAME, ARGS_JSON], ...]`` -> ``[(NAME, [arg, ...]), ...]``; ``ValueError`` naming a node that is unknown,
    given twice, or whose arguments are not a JSON list of strings.
    """
    nodes: list[tuple[str, list[str]]] = []
    for name, text in pairs:
        if name not in NODE_CLASSES:
            raise ValueError(f'--node {name}: not a node of the stack ({", ".join(NODE_CLASSES)})')
        if any(name == seen for seen, _ in nodes):
            raise ValueError(f'--node {name}: given twice')
        try:
            args = json.loads(text)
        except ValueError as exc:
            raise ValueError(f'--node {name}: the arguments are not JSON: {exc}') from None
        if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
            raise ValueError(f'--node {name}: the arguments must be a JSON list of strings, got {text!r}')
        nodes.append((name, args))
    if not nodes:
        raise ValueError('no --node given')
    return nodes


def node_class(name: str):
    """The node class of ``name`` (its module loaded by name)."""
    module, cls = NODE_CLASSES[name]
    return getattr(importlib.import_module(module), cls)


def run_stack(nodes: list[tuple[str, list[str]]]) -> int:
    """Build every node of ``nodes`` in one context, spin them in one executor until shutdown (SIGINT, SIGTERM) and
    return the exit code (module docstring; :func:`vphmpc_ros.ros.node_main.run_nodes`). The nodes are destroyed in
    reverse order (the recorder, built first, last).
    """
    from vphmpc_ros.ros.node_main import CONFIGURATION_ERRORS, run_nodes
    from vphmpc_sim.world import SimulatorError

    def maker(name: str, args: list[str]):
        return lambda: node_class(name)(cli_args=args)

    def close_bags(built) -> int:  # the recorder's exit code, as in its main
        failed = [n for n in built if hasattr(n, 'close_bag') and n.close_bag().error]
        return EXIT_CRASH if failed else EXIT_OK

    return run_nodes(
        [(name, maker(name, args)) for name, args in nodes],
        [],
        configuration_errors=(*CONFIGURATION_ERRORS, SimulatorError),
        finish=close_bags,
        name_errors=True,
    )


def build_parser() -> argparse.ArgumentParser:
    """The command line (module docstring)."""
    p = argparse.ArgumentParser(
        prog='python -m vphmpc_ros.apps.stack',
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        '--node',
        nargs=2,
        action='append',
        default=[],
        metavar=('NAME', 'ARGS'),
        help=f'a node ({", ".join(NODE_CLASSES)}) and its arguments as a JSON list; repeatable',
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; a callback that raises ends the process with its traceback and exit code 1."""
    args = build_parser().parse_args(argv)
    try:
        nodes = parse_nodes(args.node)
    except ValueError as exc:
        print(f'stack: {exc}', file=sys.stderr)
        return EXIT_BAD_CONFIGURATION
    return run_stack(nodes)


if __name__ == '__main__':
    sys.exit(main())
