"""The executor every node of the project spins in: rclpy's ``EventsExecutor``, polled.

rclpy's wait-set executors (``SingleThreadedExecutor`` and the like) rebuild a wait set of every subscription,
timer, service and guard condition of their nodes, in Python, for each message they take: in a lock-step cycle
(about ten callbacks over the three nodes of a stack) that was a quarter of the stack's CPU (README, "Process layout
and start-up"). ``rclpy.experimental.EventsExecutor`` (in rclpy since Jazzy's 7.1.4, C++) queues each entity as the
middleware reports it ready and runs the callbacks in that order, without a wait set.

Two of its limits in rclpy 7.1.5, both measured here, shape how the project uses it:
- its ``spin()`` keeps a core busy while there is nothing to do (3.0 s of CPU in 3 s of an idle node), while
  ``spin_once(timeout)`` sleeps until an event or the timeout: :func:`spin_until_shutdown` loops on the latter;
- a subscription callback that takes a ``MessageInfo`` fails (``SystemError: null argument to internal routine``
  on the first message), so no callback of the project takes one (:mod:`vphmpc_ros.ros.goals`).

The runner's own node, which polls rather than spins, keeps rclpy's wait-set executor (:mod:`vphmpc_ros.ros.monitor`).
"""

from __future__ import annotations

import contextlib

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor

POLL = 0.1  # [s] of wall time: how long one spin_once waits for an event before the shutdown check


def node_executor(context: rclpy.context.Context | None = None) -> Executor:
    """A new executor of the nodes' kind (module docstring) on ``context`` (default: rclpy's)."""
    return EventsExecutor(context=context)


def spin_until_shutdown(executor: Executor) -> None:
    """Run ``executor``'s callbacks until its context shuts down (Ctrl-C, SIGTERM, ``rclpy.shutdown``)."""
    with contextlib.suppress(ExternalShutdownException):  # the shutdown came while it waited
        while executor.context.ok():
            executor.spin_once(timeout_sec=POLL)


def spin_until_done(executor: Executor, future) -> None:
    """Run ``executor``'s callbacks until ``future`` is done or the context shuts down."""
    with contextlib.suppress(ExternalShutdownException):
        while executor.context.ok() and not future.done():
            executor.spin_once(timeout_sec=POLL)
