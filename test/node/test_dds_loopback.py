"""DDS stays on this machine: vph_node and mpc_node as separate processes, and this process's own participant, bind
every socket to the loopback interface (the profile ``config/dds/loopback_only.xml``, applied by the test suite as
by the runner). A socket on 0.0.0.0 or on an external interface would take datagrams from the network.
"""

import os

import rclpy
from proc_sockets import sockets_of

from vphmpc_ros.apps.runner import EpisodeConfig, node_command, resolve_config
from vphmpc_ros.ros.processes import spin_until

NODES = ('vph_node', 'mpc_node')


def test_nodes_and_this_process_bind_loopback_only(ros_context, executor, node_processes, tmp_path):
    cfg = resolve_config(EpisodeConfig(scenario='empty'))
    procs = {name: node_processes(name, node_command(name, cfg, tmp_path / 'sim_result.json')) for name in NODES}
    node = rclpy.create_node('socket_probe', context=ros_context)
    executor.add_node(node)

    def discovered() -> bool:
        for name, proc in procs.items():
            assert proc.returncode is None, f'{name} exited:\n{proc.log()}'
        return node.count_publishers('/drive') > 0 and node.count_publishers('/vph/status') > 0

    # both nodes matched with this process: every participant has opened its discovery and data sockets
    spin_until(executor, discovered, timeout=30.0, what='the publishers of vph_node and mpc_node')
    pids = {'test process': os.getpid(), **{name: proc.popen.pid for name, proc in procs.items()}}
    sockets = sockets_of(pids.values())
    for name, pid in pids.items():
        assert sum(s.pid == pid and s.protocol == 'udp' for s in sockets) >= 2, f'{name}: no DDS sockets'
    outside = [(name, s) for name, pid in pids.items() for s in sockets if s.pid == pid and not s.loopback]
    assert outside == []
