"""One ``vphmpc-run`` episode, recorded, watched from this process, in each layout: every process of the stack (the
runner with its monitor and, in one process or each in its own, sim_node, vph_node, mpc_node, recorder_node) binds
its sockets to the loopback interface only, from start-up to shutdown, and the run uses the ``ROS_DOMAIN_ID`` it was
given, so that another terminal can watch it.
"""

import json
import os
import sys
import time

import pytest
import rclpy
from proc_sockets import descendants, sockets_of

from vphmpc_ros.ros.processes import NodeProcess

pytestmark = pytest.mark.stack
# layout -> processes with DDS sockets: the runner (its monitor), the recorder, the other three nodes in one or three
STACK = {'one-process': 3, 'processes': 5}
SAMPLE_PERIOD = 0.2  # [s] wall, between two readings of /proc: light on a loaded machine


@pytest.mark.parametrize('layout', sorted(STACK))
def test_a_run_binds_loopback_only_on_the_domain_it_was_given(ros_context, executor, tmp_path, layout):
    domain = int(os.environ['ROS_DOMAIN_ID'])  # the test session's: stands for the user's domain
    argv = [sys.executable, '-m', 'vphmpc_ros.apps.runner', '--scenario', 'empty', '--timeout', '120']
    argv += ['--layout', layout]
    argv += ['--record', str(tmp_path / 'bag'), '--out', str(tmp_path / 'result.json')]
    argv += ['--log-dir', str(tmp_path / 'logs')]
    runner = NodeProcess('runner', argv, dict(os.environ), tmp_path)
    watcher = rclpy.create_node('watcher', context=ros_context)
    executor.add_node(watcher)
    seen, drive_seen = set(), False
    deadline = time.monotonic() + 180.0
    try:
        while runner.returncode is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=SAMPLE_PERIOD)
            drive_seen = drive_seen or watcher.count_publishers('/drive') > 0
            pid = runner.popen.pid
            seen.update(sockets_of({pid} | descendants(pid)))  # the nodes: the runner's children
    finally:
        code = runner.stop(grace=15.0)  # SIGINT: the runner stops its nodes
    log = runner.log()
    assert code == 0, log
    assert f'ROS_DOMAIN_ID={domain} (from the environment)' in log
    assert json.loads((tmp_path / 'result.json').read_text())['outcome'] == 'reached'
    assert drive_seen, 'the stack was not visible on its domain'
    assert len({s.pid for s in seen}) >= STACK[layout], seen  # sampled every process, not just the runner
    assert [s for s in seen if not s.loopback] == []
