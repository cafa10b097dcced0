"""The runner's pure parts: steering statistics, percentiles, command lines, configuration checks."""

import math

import numpy as np
import pytest

from vphmpc_ros.apps.runner import (
    EpisodeConfig,
    EpisodeResult,
    RunnerError,
    build_parser,
    config_from_args,
    main,
    node_command,
    percentiles_ms,
    steering_statistics,
)


def test_steering_statistics_by_hand():
    # four commands 0.05 s apart: 0, 0.05, 0.15, 0.15 rad; steps 0.05, 0.10, 0 rad
    stats = steering_statistics(np.array([0.10, 0.15, 0.20, 0.25]), np.array([0.0, 0.05, 0.15, 0.15]), max_rate=1.5)
    assert stats.commands == 4
    assert stats.max_abs_steering_deg == pytest.approx(math.degrees(0.15))
    assert stats.max_abs_steering_rate_deg_s == pytest.approx(math.degrees(0.10 / 0.05))
    assert stats.rms_delta_steering_deg == pytest.approx(math.degrees(math.sqrt((0.05**2 + 0.10**2) / 3)))
    assert stats.rate_limit_violations == 1  # 2.0 rad/s > 1.5 rad/s, 1.0 rad/s is within


def test_steering_statistics_sorts_and_deduplicates_stamps():
    # out of order, and a repeated stamp (a braking command re-sent): the later one counts
    stats = steering_statistics(np.array([0.2, 0.1, 0.2]), np.array([0.3, 0.0, 0.1]), max_rate=10.0)
    assert stats.commands == 2
    assert stats.max_abs_steering_rate_deg_s == pytest.approx(math.degrees(0.1 / 0.1))


def test_steering_statistics_of_nothing():
    assert steering_statistics(np.array([]), np.array([]), 1.0).commands == 0


def test_percentiles():
    samples = [0.001 * k for k in range(1, 101)]  # 1 .. 100 ms
    p = percentiles_ms(samples)
    assert p['p50'] == pytest.approx(50.5)
    assert p['p99'] == pytest.approx(99.01)
    assert percentiles_ms([]) == {}


def test_result_json_writes_nan_as_null():
    text = EpisodeResult(scenario='s', controller='vphmpc', vehicle='manta', seed=0, outcome='error').to_json()
    assert '"time": null' in text and 'NaN' not in text


def test_node_command_carries_the_overrides():
    cfg = EpisodeConfig(scenario='/x/paper_like.yaml', controller='vph_only', vehicle='manta', seed=3)
    cmd = node_command('mpc_node', cfg, sim_result_path=None)
    assert cmd[1:3] == ['-m', 'vphmpc_ros.nodes.mpc_node']
    assert cmd[cmd.index('--params-file') + 1].endswith('config/mpc.yaml')
    assert 'controller:="vph_only"' in cmd and 'use_sim_time:=true' in cmd
    sim = node_command('sim_node', cfg, sim_result_path='/tmp/r.json')
    assert 'use_sim_time:=false' in sim and 'seed:=3' in sim and 'result_path:="/tmp/r.json"' in sim


def test_the_simulator_waits_for_every_scan_subscriber():
    # vph_node and mpc_node (the path check and the scan baselines read /scan) always; the recorder when recording
    for controller, record, expected in (
        ('vphmpc', '', 2),
        ('vph_only', '/tmp/bag', 3),
        ('ftg', '', 2),
        ('dwa', '/tmp/bag', 3),
    ):
        cfg = EpisodeConfig(scenario='/x/s.yaml', controller=controller, vehicle='manta', record=record)
        assert f'min_scan_subscribers:={expected}' in node_command('sim_node', cfg, sim_result_path='/tmp/r.json')


def test_the_simulator_waits_for_every_goal_subscriber():
    # vph_node always; mpc_node in the scan baselines, which steer towards the goal (each node two subscriptions:
    # latched and volatile); the recorder's one when recording
    for controller, record, expected in (
        ('vphmpc', '', 2),
        ('vph_only', '/tmp/bag', 3),
        ('ftg', '', 4),
        ('dwa', '/tmp/bag', 5),
    ):
        cfg = EpisodeConfig(scenario='/x/s.yaml', controller=controller, vehicle='manta', record=record)
        assert f'min_goal_subscribers:={expected}' in node_command('sim_node', cfg, sim_result_path='/tmp/r.json')


def test_kill_option_is_parsed_and_checked():
    args = build_parser().parse_args(['--scenario', 'x', '--kill', 'vph_node@5.5'])
    assert config_from_args(args).kill == {'vph_node': 5.5}
    with pytest.raises(RunnerError, match='NODE@SECONDS'):
        config_from_args(build_parser().parse_args(['--scenario', 'x', '--kill', 'vph_node']))


@pytest.mark.parametrize(
    ('variable', 'value', 'message'),
    [
        ('ROS_DOMAIN_ID', 'seven', "ROS_DOMAIN_ID='seven': expected an integer from 0 to 232"),
        ('VPHMPC_DDS_LOCALHOST_ONLY', 'yes', "VPHMPC_DDS_LOCALHOST_ONLY='yes': expected 0"),
    ],
)
def test_a_bad_dds_variable_stops_the_runner_before_any_node(monkeypatch, capsys, variable, value, message):
    monkeypatch.setenv(variable, value)
    assert main(['--scenario', 'empty']) == 2
    assert message in capsys.readouterr().err
