"""The one ``main()`` shape of every node: init, build the node, spin, shut down, and a defined exit code.

Exit codes (the same for every node): 0 after a normal shutdown (Ctrl-C, SIGTERM, ``rclpy.shutdown``), 2 when the
node cannot be built from its configuration (a parameter, vehicle, scenario or map file that does not validate, or
an override of a parameter the node does not declare; the message names it, without a traceback), or whatever the
node's ``finish`` hook returns (the recorder: 1 after a write error).
"""

from __future__ import annotations

from collections.abc import Callable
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
    rclpy.init(args=args)
    node: NodeT | None = None
    code = EXIT_OK
    try:
        try:
            node = make_node()
            check_overrides(node)
        except configuration_errors as exc:
            get_logger(name).fatal(f'invalid configuration: {exc}')
            return EXIT_BAD_CONFIGURATION
        spin(node, node_executor())
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
        # a signal shut the context down between the executor's check and its wait: a normal shutdown
    finally:
        if node is not None:
            if finish is not None:
                code = finish(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
