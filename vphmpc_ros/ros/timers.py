"""A one-shot timer for a deadline that may move, as the pure cores ask for one (the odometry wait of
:class:`vphmpc_ros.core.stamp_sync.OdometryWait`, in vph_node and mpc_node).
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.timer import Timer


class DeadlineTimer:
    """Calls ``callback`` once when ``clock`` reaches the deadline last given to :meth:`follow`."""

    def __init__(self, node: Node, clock: Clock, callback: Callable[[], None]) -> None:
        self._node, self._clock, self._callback = node, clock, callback
        self._timer: Timer | None = None
        self._deadline: float | None = None  # [s] of ``clock``

    def follow(self, deadline: float | None) -> None:
        """Fire at ``deadline`` [s] of the clock instead of the one armed before (None: at none)."""
        if deadline == self._deadline:
            return
        self._cancel()
        if deadline is not None:
            wait = max(0.0, deadline - self._clock.now().nanoseconds * 1e-9)  # [s]
            self._timer = self._node.create_timer(wait, self._fire, clock=self._clock)
            self._deadline = deadline

    def _cancel(self) -> None:
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
        self._timer, self._deadline = None, None

    def _fire(self) -> None:
        self._cancel()
        self._callback()
