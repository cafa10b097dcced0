"""vphmpc-run as the user runs it (a process of its own, its own ROS domain): --timeout and Ctrl-C end the episode
with a partial result in --out (outcomes wall_timeout and interrupted), and --kill of a time the episode never
reaches is reported as not done. The path checks before any process starts: test/unit/test_runner.py.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from vphmpc_ros.ros.processes import python_module_command

pytestmark = pytest.mark.stack
SLOW = ['--scenario', 'empty', '--real-time-factor', '0.5']  # 20 m at 1 m/s: 40 s of wall time, never reached here


def start_runner(tmp_path: Path, *args: str) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}  # the runner reserves a free domain
    log = open(tmp_path / 'runner.log', 'wb')  # noqa: SIM115 - closed with the test's tmp_path
    command = python_module_command(
        'vphmpc_ros.apps.runner', *args, '--out', str(tmp_path / 'result.json'), '--log-dir', str(tmp_path / 'logs')
    )
    return subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def wait_for_sim_time(tmp_path: Path, proc: subprocess.Popen, seconds: float) -> None:
    """Until the simulator has run for ``seconds`` of wall time after its start-up line (it starts after the
    controller, and its clock once the controller is connected).
    """
    log = tmp_path / 'logs' / 'sim_node.log'
    deadline = time.monotonic() + 90.0
    while not (log.exists() and 'real-time factor' in log.read_text()):
        assert proc.poll() is None, (tmp_path / 'runner.log').read_text()
        assert time.monotonic() < deadline, 'the simulator never started'
        time.sleep(0.1)
    time.sleep(seconds)


def test_ctrl_c_writes_the_partial_result_and_exits_130(tmp_path):
    proc = start_runner(tmp_path, *SLOW, '--kill', 'vph_node@300')
    try:
        wait_for_sim_time(tmp_path, proc, 8.0)  # the clock starts once the controller is connected: seconds more
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    result = json.loads((tmp_path / 'result.json').read_text())
    assert result['outcome'] == 'interrupted' and result['error'] == 'interrupted by SIGINT'
    # what the episode did before Ctrl-C: it ran (a loaded machine connects the controller late, so little sim time
    # may have passed: 0.3 s once in CI after 4 s of wall time) and the vehicle moved
    assert result['time'] > 0.1 and result['path_length'] > 0.0
    (kill,) = result['kills']
    assert kill['node'] == 'vph_node' and not kill['killed'] and 'before 300.0 s' in kill['reason']
    assert '--kill vph_node@300 not done' in (tmp_path / 'runner.log').read_text()


def test_the_wall_clock_timeout_writes_the_partial_result(tmp_path):
    # --timeout counts from the runner's start, the nodes' start-up included (25 s on a machine loaded 20-fold)
    # at a fifth of real time the 20 m take at least 100 s of wall time: never reached within the 60 s
    proc = start_runner(tmp_path, '--scenario', 'empty', '--real-time-factor', '0.2', '--timeout', '60')
    try:
        assert proc.wait(timeout=180) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    result = json.loads((tmp_path / 'result.json').read_text())
    assert result['outcome'] == 'wall_timeout' and '--timeout' in result['error']
    # the simulator ran for part of the 60 s at a fifth of real time (less than 12 s of sim time), not to the goal
    assert 0.0 < result['time'] < 12.0 and result['path_length'] < 19.0
