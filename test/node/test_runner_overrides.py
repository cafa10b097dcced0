"""vphmpc-run's --param and --params-file end to end: the nodes validate the overrides as at start-up, and a bad
one ends the run with exit code 2 and the node's message (the pure checks: test/unit/test_runner.py)."""

import os
import subprocess
import sys

import pytest

from vphmpc_ros.ros.env import isolated_env


@pytest.mark.parametrize(
    'param, message',
    [
        # vph_node starts first (with mpc_node): the runner sees it exit while it waits for the controller's topics
        ('vph_node:k_prevoius=0.5', ("invalid configuration of vph_node: parameter 'k_prevoius': not a parameter",)),
        # the simulator starts last, once the controller is up
        ('sim_node:laser_noise_std=2.0', ('invalid configuration of sim_node: ', 'value: 2.0', 'laser_noise_std')),
    ],
)
def test_a_bad_override_ends_the_run_with_exit_code_2_naming_it(tmp_path, param, message):
    env = isolated_env(int(os.environ['ROS_DOMAIN_ID']), loopback_only=True)
    cmd = [sys.executable, '-m', 'vphmpc_ros.apps.runner', '--scenario', 'paper_like', '--param', param]
    cmd += ['--log-dir', str(tmp_path), '--timeout', '120']
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
    assert done.returncode == 2, done.stderr[-2000:]
    assert all(part in done.stderr for part in message), done.stderr
    assert 'Traceback' not in done.stderr
