"""Shared fixtures. Every test session gets its own ROS domain and the loopback-only DDS profile, whatever the
user's environment says (``VPHMPC_DDS_LOCALHOST_ONLY``, a profile of their own), before rclpy loads.
"""

from __future__ import annotations

import os

import pytest

from vphmpc_ros.ros.env import configure_process_dds, isolated_env, reserve_domain

_RESERVATION = reserve_domain()
configure_process_dds(loopback_only=True)  # the suite's own rclpy contexts
os.environ['ROS_DOMAIN_ID'] = str(_RESERVATION.domain_id)


@pytest.fixture
def ros_context():
    """A fresh, initialised rclpy ``Context`` for one test; shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context):
    """The nodes' executor (:func:`~vphmpc_ros.ros.executor.node_executor`) on the test's own context; its nodes
    are destroyed afterwards.
    """
    from vphmpc_ros.ros.executor import node_executor

    ex = node_executor(context=ros_context)
    try:
        yield ex
    finally:
        for node in list(ex.get_nodes()):
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()


@pytest.fixture
def node_processes(tmp_path):
    """Start processes with ``start(name, argv)`` in the isolated DDS environment; all are reaped afterwards."""
    from vphmpc_ros.ros.processes import NodeProcess

    started: list[NodeProcess] = []

    def start(name: str, argv, extra_env: dict[str, str] | None = None) -> NodeProcess:
        env = isolated_env(_RESERVATION.domain_id, loopback_only=True)
        env.update(extra_env or {})
        proc = NodeProcess(name, argv, env, tmp_path)
        started.append(proc)
        return proc

    try:
        yield start
    finally:
        for proc in started:
            proc.stop()
