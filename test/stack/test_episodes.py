"""One long-lived stack, episode after episode: vph_node and mpc_node drop every piece of state at a new episode.

sim_node, vph_node and mpc_node run as processes, in lock-step (deterministic), for the whole test. Episode 0 is
scenario B on fresh processes; then scenario A (loaded by setting sim_node's ``scenario`` parameter), which ends by
timeout while the vehicle drives among obstacles (pairing, warm start, point memory, steering held: all full); then
B again. The second B must drive the same trajectory as the first, bit for bit, in every controller mode.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from vphmpc_ros.apps.runner import EpisodeConfig, node_command, resolve_config
from vphmpc_ros.core.registry import CONTROLLER_NAMES
from vphmpc_ros.ros.executor import node_executor
from vphmpc_ros.ros.processes import spin_until

pytestmark = pytest.mark.stack

# B: a goal 3 m ahead and 1 m left, a trunk on the right of the way (seen by the laser, remembered by the path
# check); short, so that each controller ends it (reached or timeout) within a few seconds of sim time
SCENARIO_B = """
name: episode_b
time_limit: 4.0
vehicle: manta
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 3.0, y: 1.0, tolerance: 0.5}
world:
  obstacles:
    - {type: cylinder, x: 1.6, y: -0.7, radius: 0.3}
"""
# A: a goal to the right behind a wall across the way; it times out while the vehicle drives towards the wall
SCENARIO_A = """
name: episode_a
time_limit: 2.0
vehicle: manta
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 8.0, y: -4.0, tolerance: 0.5}
world:
  obstacles:
    - {type: wall, x1: 2.5, y1: -1.5, x2: 2.5, y2: 3.0, thickness: 0.2}
    - {type: cylinder, x: 1.2, y: 1.0, radius: 0.3}
"""
EPISODE_TIMEOUT = 60.0  # [s] wall, per episode (start-up included), far beyond the few seconds one takes


def wait_for_episode(path: Path, episode: int, procs) -> dict:
    """The simulator's result of ``episode``, once it has ended (sim_node writes it then)."""
    deadline = time.monotonic() + EPISODE_TIMEOUT
    while time.monotonic() < deadline:
        for proc in procs:
            assert proc.returncode is None, f'{proc.name} exited ({proc.returncode}):\n{proc.log()[-3000:]}'
        try:
            result = json.loads(path.read_text())
        except (OSError, ValueError):
            result = {}
        if result.get('episode') == episode and result.get('outcome') != 'running':
            return result
        time.sleep(0.05)
    raise AssertionError(f'episode {episode} did not end within {EPISODE_TIMEOUT} s')


def set_scenario(executor, client: AsyncParameterClient, scenario: str) -> None:
    """Load ``scenario`` in sim_node (its first episode begins) through its ``scenario`` parameter."""
    assert client.wait_for_services(timeout_sec=10.0)
    future = client.set_parameters([Parameter('scenario', value=scenario)])
    spin_until(executor, future.done, 20.0, f'sim_node loading {scenario}')
    (result,) = future.result().results
    assert result.successful, result.reason


def driven(result: dict) -> dict:
    """What must be identical: the outcome, the trajectory and every command the simulator acted on. Not the
    commands received: the answer to the last scan of the episode before may arrive after this one began (on a
    loaded machine), and is counted, then dropped (sim_node's commands_before_first_scan).
    """
    keys = ('scenario', 'outcome', 'time', 'path_length', 'min_clearance', 'collision')
    return {key: result[key] for key in keys} | {
        'trajectory': result['trajectory']['rows'],
        'commands': result['commands']['rows'],
    }


@pytest.mark.parametrize('controller', CONTROLLER_NAMES)
def test_an_episode_after_another_drives_as_on_fresh_processes(tmp_path, node_processes, ros_context, controller):
    scenario_a, scenario_b = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    scenario_a.write_text(SCENARIO_A)
    scenario_b.write_text(SCENARIO_B)
    cfg = resolve_config(EpisodeConfig(scenario=str(scenario_b), controller=controller))
    result_path = tmp_path / 'sim_result.json'
    procs = [node_processes(name, node_command(name, cfg, result_path)) for name in ('mpc_node', 'vph_node')]
    node = rclpy.create_node('episode_switcher', context=ros_context)
    executor = node_executor(context=ros_context)
    executor.add_node(node)
    try:
        # as vphmpc-run: the simulator once the controller's topics are up (it waits for its own subscribers, not for
        # mpc_node's match with vph_node: a first status sent before it is lost, a missed deadline)
        topics = ('/drive', '/vph/status')
        spin_until(executor, lambda: all(node.count_publishers(t) for t in topics), 60.0, 'the controller nodes')
        settled = time.monotonic() + 0.5
        spin_until(executor, lambda: time.monotonic() > settled, 5.0)
        # node_command gives the runner's lock-step deadline, far beyond any step (a missed one changes the run)
        sim = node_command('sim_node', cfg, result_path)
        sim += ['-p', 'min_episode_subscribers:=2']  # vph_node's and mpc_node's: no runner's monitor here
        procs.append(node_processes('sim_node', sim))
        client = AsyncParameterClient(node, 'sim_node')
        fresh = wait_for_episode(result_path, 0, procs)
        set_scenario(executor, client, str(scenario_a))
        between = wait_for_episode(result_path, 1, procs)
        set_scenario(executor, client, str(scenario_b))
        again = wait_for_episode(result_path, 2, procs)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()

    # a missed lock-step deadline changes a run by itself: not what this test is about
    assert [r['missed_deadlines'] for r in (fresh, between, again)] == [0, 0, 0]
    # A left state behind: it ended by timeout, having driven among its obstacles
    assert between['outcome'] == 'timeout' and between['path_length'] > 0.3
    assert len(fresh['commands']['rows']) > 20
    assert driven(again) == driven(fresh)
