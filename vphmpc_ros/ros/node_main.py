"""The one ``main()`` shape of every node: init, build the node, spin, shut down, and a defined exit code; the same
for several nodes in one process (:func:`run_nodes`, the one-process stack of ``vphmpc_ros/apps/stack.py``).

Exit codes (the same for every node): 0 after a normal shutdown (Ctrl-C, SIGTERM, ``rclpy.shutdown``), 2 when the
node cannot be built from its configuration (a parameter, vehicle, scenario or map file that does not validate, or
an override of a parameter the node does not declare; the message names it, without a traceback), or whatever the
node's ``finish`` hook returns (the recorder: 1 after a write error).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.logging import get_logger
from rclpy.node import Node

from vphmpc_ros.ros.executor import node_executor, spin_until_shutdown
from vphmpc_ros.ros.params import check_overrides

EXIT_OK = 0
EXIT_BAD_CONFIGURATION = 2

#: Errors that mean "this configuration cannot run" (ParameterError, VehicleConfigError, ... are ValueErrors).
CONFIGURATION_ERRORS: tuple[type[BaseException], ...] = (ValueError, ParameterException)

NodeT = TypeVar('NodeT', bound=Node)


def spin_forever(node: Node, executor: Executor) -> None:
    """Spin ``node`` until shutdown (the default of :func:`run_node`)."""
    executor.add_node(node)
    spin_until_shutdown(executor)


def spin_all(nodes: Sequence[Node], executor: Executor) -> None:
    """Spin every node of ``nodes`` in ``executor`` until shutdown (the default of :func:`run_nodes`)."""
    for node in nodes:
        executor.add_node(node)
    spin_until_shutdown(executor)


def run_node(
    name: str,
    make_node: Callable[[], NodeT],
    args: list[str] | None = None,
    *,
    configuration_errors: tuple[type[BaseException], ...] = CONFIGURATION_ERRORS,
    spin: Callable[[NodeT, Executor], None] = spin_forever,
    finish: Callable[[NodeT], int] | None = None,
) -> int:
    """Run one node in the nodes' executor (:func:`~vphmpc_ros.ros.executor.node_executor`) and return its exit code.

    ``make_node`` raising one of ``configuration_errors`` logs ``invalid configuration: <message>`` as fatal and
    returns :data:`EXIT_BAD_CONFIGURATION`; ``finish`` (called before the node is destroyed) gives the exit code of a
    normal shutdown (default :data:`EXIT_OK`).
    """
    return run_nodes(
        [(name, make_node)],
        args,
        configuration_errors=configuration_errors,
        spin=lambda nodes, executor: spin(nodes[0], executor),
        finish=None if finish is None else lambda nodes: finish(nodes[0]),
    )


def run_nodes(
    makers: Sequence[tuple[str, Callable[[], NodeT]]],
    args: list[str] | None = None,
    *,
    configuration_errors: tuple[type[BaseException], ...] = CONFIGURATION_ERRORS,
    spin: Callable[[list[NodeT], Executor], None] = spin_all,
    finish: Callable[[list[NodeT]], int] | None = None,
    name_errors: bool = False,
) -> int:
    """Build each node of ``makers`` ((name, make_node) in order) in one context, spin them in the nodes' executor
    until shutdown and return the exit code: :func:`run_node` for several nodes (the one-process stack).

    A configuration error of any node stops the start (``invalid configuration: <message>``, with ``name_errors``
    ``invalid configuration: <name>: <message>``). ``finish(nodes)`` is called with the nodes built, before they are
    destroyed in reverse order, and gives the exit code of a normal shutdown.
    """
    rclpy.init(args=args)
    built: list[NodeT] = []
    code = EXIT_OK
    try:
        for name, make_node in makers:
            try:
                node = make_node()
                built.append(node)
                check_overrides(node)  # a misspelt parameter is an error, not ignored
            except configuration_errors as exc:
                get_logger(name).fatal(f'invalid configuration: {f"{name}: " if name_errors else ""}{exc}')
                return EXIT_BAD_CONFIGURATION
        spin(built, node_executor())
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RCLError, RuntimeError):
        if rclpy.ok():
            raise
        # a signal shut the context down while the executor waited or took a message: a normal shutdown
    finally:
        if built and finish is not None:
            code = finish(built)
        for node in reversed(built):
            node.destroy_node()
        rclpy.try_shutdown()
    return code
