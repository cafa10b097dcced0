"""The executor the project's nodes spin in: rclpy's single-threaded executor without a wasted wake-up per callback.

rclpy's executors wrap each callback in a handler that triggers the executor's guard condition when the message
has been taken and again when the callback has run, so that other threads of a multi-threaded executor re-add the
entity to their wait sets. In a single-threaded executor nobody else waits: the next ``spin_once`` builds a new wait
set anyway, which then returns at once for the guard alone: every message costs two wait-set builds, one of them
for nothing (``test/node/test_ros_plumbing.py`` counts them: 200 messages, 401 waits with rclpy's executor, 201 with
this one), and a lock-step cycle has about ten callbacks over the three nodes.

:class:`SingleThreadedNoWakeExecutor` gives the handlers a guard condition whose trigger does nothing; everything
else, the wait set with the executor's own guard condition included, is rclpy's. It is only valid where no
callback awaits (an awaiting task is resumed by that trigger), as in this project's nodes. When rclpy's internals
differ from those it was written for (``_make_handler`` and ``_guard``), it behaves exactly as
:class:`rclpy.executors.SingleThreadedExecutor`.
"""

from __future__ import annotations

from rclpy.executors import SingleThreadedExecutor


class _NoWake:
    """Stands in for the executor's guard condition inside callback handlers: triggering it wakes no one."""

    def trigger(self) -> None:
        """Nothing to wake: the single thread that would wait is the one running the callback."""


_NO_WAKE = _NoWake()


class SingleThreadedNoWakeExecutor(SingleThreadedExecutor):
    """A single-threaded executor whose callback handlers do not wake it again (see the module docstring)."""

    _patchable = hasattr(SingleThreadedExecutor, '_make_handler')

    def _make_handler(self, entity, node, take_from_wait_list):
        if not self._patchable or not hasattr(self, '_guard'):
            return super()._make_handler(entity, node, take_from_wait_list)
        guard, self._guard = self._guard, _NO_WAKE  # the handler captures the guard it is created with
        try:
            return super()._make_handler(entity, node, take_from_wait_list)
        finally:
            self._guard = guard
