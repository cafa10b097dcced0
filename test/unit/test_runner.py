"""The runner's pure parts: steering statistics, percentiles, command lines, configuration checks, the output paths
checked before any process starts, the --kill report and the partial result of an interrupted episode."""

import json
import math
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from vphmpc_ros.apps import runner
from vphmpc_ros.apps.runner import (
    EpisodeConfig,
    EpisodeInterrupted,
    EpisodeResult,
    KillSchedule,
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


def test_steering_travel_and_forward_tracking_steps_by_hand():
    # six commands 0.05 s apart: forward, forward, stop, reverse, reverse, forward
    # steering 0, 0.1, 0.1, -0.2, -0.2, 0 rad: steps +0.1, 0, -0.3, 0, +0.2 (travel 0.6 rad)
    stats = steering_statistics(
        np.arange(6) * 0.05,
        np.array([0.0, 0.1, 0.1, -0.2, -0.2, 0.0]),
        max_rate=10.0,
        speed=np.array([1.0, 1.0, 0.0, -0.3, -0.3, 0.5]),
    )
    assert stats.steering_travel_deg == pytest.approx(math.degrees(0.6))
    assert stats.reversing_steps == 2
    # only the first step runs between two forward commands
    assert stats.forward_steps == 1
    assert stats.rms_delta_steering_forward_deg == pytest.approx(math.degrees(0.1))
    assert stats.steering_travel_forward_deg == pytest.approx(math.degrees(0.1))
    assert stats.rms_delta_steering_deg == pytest.approx(math.degrees(math.sqrt((0.01 + 0.09 + 0.04) / 5)))


def test_steering_statistics_without_speeds_has_no_forward_metrics():
    stats = steering_statistics(np.array([0.0, 0.05]), np.array([0.0, 0.1]), max_rate=10.0)
    assert stats.steering_travel_deg == pytest.approx(math.degrees(0.1))
    assert stats.forward_steps == 0 and stats.rms_delta_steering_forward_deg == 0.0
    assert stats.reversing_steps == 0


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


def test_vph_node_runs_the_paper_literal_variant_only_for_the_paper_controller():
    for controller, variant in (('paper', 'paper'), ('vphmpc', 'ours'), ('vph_only', 'ours'), ('ftg', 'ours')):
        cfg = EpisodeConfig(scenario='/x/paper_like.yaml', controller=controller, vehicle='manta')
        assert f'variant:="{variant}"' in node_command('vph_node', cfg, sim_result_path=None)


def test_the_simulator_waits_for_every_scan_subscriber():
    # vph_node and mpc_node (the path check and the scan baselines read /scan) always; the recorder when recording;
    # the live view when served (it reads /scan from its start)
    for controller, record, foxglove_port, expected in (
        ('vphmpc', '', None, 2),
        ('vph_only', '/tmp/bag', None, 3),
        ('ftg', '', None, 2),
        ('dwa', '/tmp/bag', None, 3),
        ('vphmpc', '', 0, 3),
        ('dwa', '/tmp/bag', 8765, 4),
    ):
        cfg = EpisodeConfig(
            scenario='/x/s.yaml', controller=controller, vehicle='manta', record=record, foxglove_port=foxglove_port
        )
        assert f'min_scan_subscribers:={expected}' in node_command('sim_node', cfg, sim_result_path='/tmp/r.json')


def test_the_simulator_waits_for_every_goal_subscriber():
    # vph_node always; mpc_node in the scan baselines, which steer towards the goal (each node two subscriptions:
    # latched and volatile); the recorder's one when recording; the live view's one when served
    for controller, record, foxglove_port, expected in (
        ('vphmpc', '', None, 2),
        ('vph_only', '/tmp/bag', None, 3),
        ('ftg', '', None, 4),
        ('dwa', '/tmp/bag', None, 5),
        ('vphmpc', '', 0, 3),
        ('ftg', '/tmp/bag', 8765, 6),
    ):
        cfg = EpisodeConfig(
            scenario='/x/s.yaml', controller=controller, vehicle='manta', record=record, foxglove_port=foxglove_port
        )
        assert f'min_goal_subscribers:={expected}' in node_command('sim_node', cfg, sim_result_path='/tmp/r.json')


def test_the_simulator_waits_for_every_episode_subscriber():
    # vph_node, mpc_node and the runner's monitor always; the recorder when recording; not the live view (it
    # subscribes /sim/episode only while a client watches it)
    for controller, record, foxglove_port, expected in (
        ('vphmpc', '', None, 3),
        ('dwa', '/tmp/bag', None, 4),
        ('ftg', '', 8765, 3),
    ):
        cfg = EpisodeConfig(
            scenario='/x/s.yaml', controller=controller, vehicle='manta', record=record, foxglove_port=foxglove_port
        )
        assert f'min_episode_subscribers:={expected}' in node_command('sim_node', cfg, sim_result_path='/tmp/r.json')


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


def test_a_lock_step_deadline_is_for_a_hung_controller_not_a_slow_step(tmp_path):
    """The runner's lock-step runs wait up to 30 s of wall time for each /drive (a step advanced without it changes
    the run), but under fault injection, where the simulator must go on after a kill, and in real time."""

    def sim_args(**changes):
        cfg = EpisodeConfig(scenario='/x/s.yaml', vehicle='manta', **changes)
        return node_command('sim_node', cfg, sim_result_path=tmp_path / 'r.json')

    assert 'lockstep_timeout:=30.0' in sim_args()
    assert not any('lockstep_timeout' in a for a in sim_args(kill={'vph_node': 5.0}))
    assert not any('lockstep_timeout' in a for a in sim_args(real_time_factor=1.0))
    mine = sim_args(params={'sim_node': {'lockstep_timeout': '2.0'}})  # the user's still wins: it comes last
    assert mine.index('lockstep_timeout:=30.0') < mine.index('lockstep_timeout:=2.0')


# --- parameter overrides: --param NODE:NAME=VALUE, --params-file NODE=FILE -----------------------------------


def test_param_overrides_reach_their_node_after_the_config_and_the_runners_own():
    args = build_parser().parse_args(
        ['--scenario', 'x', '--param', 'vph_node:k_previous=0.5', '--param', 'mpc_node:q_heading=4.0']
        + ['--param', 'vph_node:k_previous=0.25', '--param', 'vph_node:odom_wait=0.2']
    )
    cfg = config_from_args(args)
    assert cfg.params == {'vph_node': {'k_previous': '0.25', 'odom_wait': '0.2'}, 'mpc_node': {'q_heading': '4.0'}}
    cfg.scenario, cfg.vehicle = '/x/s.yaml', 'manta'
    vph = node_command('vph_node', cfg, sim_result_path=None)
    # after the runner's lock-step odom_wait: of two -p for one name ROS takes the last, so the user's wins
    assert vph.index('odom_wait:=1.0') < vph.index('odom_wait:=0.2')
    assert vph[-4:] == ['-p', 'k_previous:=0.25', '-p', 'odom_wait:=0.2']
    assert 'q_heading:=4.0' in node_command('mpc_node', cfg, sim_result_path=None)
    assert not any('k_previous' in a for a in node_command('mpc_node', cfg, sim_result_path=None))


@pytest.mark.parametrize(
    'item, message',
    [
        ('vph_node:k1', 'expected NODE:NAME=VALUE'),
        ('k1=2.0', 'expected NODE:NAME=VALUE'),
        ('vph_node:k1=', 'expected NODE:NAME=VALUE'),
        ('vhp_node:k1=2.0', "unknown node 'vhp_node'"),
        ('vph_node:2k=2.0', "'2k' is not a parameter name"),
        ('mpc_node:controller=dwa', 'vphmpc-run sets mpc_node:controller itself, from --controller'),
        ('sim_node:seed=4', 'from --seed'),
        ('vph_node:use_sim_time=false', 'vphmpc-run sets vph_node:use_sim_time itself'),
    ],
)
def test_a_bad_param_is_refused_before_any_node_starts(capsys, item, message):
    assert main(['--scenario', 'paper_like', '--param', item]) == 2
    assert message in capsys.readouterr().err


def test_params_files_are_checked_and_passed_in_order(tmp_path, capsys):
    first, second = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    first.write_text('vph_node:\n  ros__parameters:\n    k_previous: 0.5\n    vehicle: f1tenth\n')
    second.write_text('/**:\n  ros__parameters:\n    window_radius: 4.0\n')
    args = build_parser().parse_args(
        ['--scenario', 'x', '--params-file', f'vph_node={first}', '--params-file', f'vph_node={second}']
    )
    cfg = config_from_args(args)
    assert 'vph_node:vehicle is set by vphmpc-run from --vehicle' in capsys.readouterr().err
    cfg.scenario, cfg.vehicle = '/x/s.yaml', 'manta'
    cmd = node_command('vph_node', cfg, sim_result_path=None)
    files = [cmd[i + 1] for i, a in enumerate(cmd) if a == '--params-file']
    assert files[0].endswith('config/vph.yaml') and files[1:] == [str(first), str(second)]
    assert cmd.index(str(second)) < cmd.index('vehicle:="manta"')  # the runner's -p after every file


@pytest.mark.parametrize(
    'content, message',
    [
        (None, 'cannot read'),
        ('mpc_node:\n  ros__parameters:\n    q_heading: 1.0\n', 'has no parameters for vph_node'),
        ('vph_node:\n  k1: 1.0\n', 'has no parameters for vph_node'),
        ('[1, 2', 'cannot read'),
    ],
)
def test_a_params_file_without_parameters_for_its_node_is_refused(tmp_path, capsys, content, message):
    path = tmp_path / 'p.yaml'
    if content is not None:
        path.write_text(content)
    assert main(['--scenario', 'paper_like', '--params-file', f'vph_node={path}']) == 2
    assert message in capsys.readouterr().err


def test_recorder_parameters_need_a_recording(capsys):
    assert main(['--scenario', 'paper_like', '--param', 'recorder_node:max_cache_size=0']) == 2
    assert 'the recorder runs only with --record' in capsys.readouterr().err


# --- hygiene: paths, --kill, interrupted episodes ----------------------------------------------------------------


@pytest.fixture
def nothing_starts(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError('a process was started before the arguments were checked')

    monkeypatch.setattr(runner, 'NodeProcess', refuse)
    monkeypatch.setattr(runner, 'EpisodeMonitor', refuse)
    monkeypatch.setattr(runner, 'domain_for_run', refuse)


@pytest.mark.parametrize(
    ('option', 'where', 'message'),
    [
        ('--out', 'missing/result.json', 'missing/result.json: the folder {tmp}/missing does not exist'),
        ('--out', '.', '--out {tmp}: is a folder'),
        ('--record', 'missing/bag', 'missing/bag: the folder {tmp}/missing does not exist'),
        ('--record', 'existing', 'existing: exists already'),
        ('--log-dir', 'a_file/logs', '--log-dir {tmp}/a_file/logs: cannot create it'),
        ('--log-dir', 'a_file', '--log-dir {tmp}/a_file: is a file, not a folder'),
    ],
)
def test_output_paths_are_checked_before_any_process_starts(
    tmp_path, monkeypatch, capsys, nothing_starts, option, where, message
):
    (tmp_path / 'existing').mkdir()
    (tmp_path / 'a_file').write_text('')
    monkeypatch.chdir(tmp_path)
    assert main(['--scenario', 'empty', option, where]) == 2
    assert message.format(tmp=tmp_path) in capsys.readouterr().err


def test_an_output_folder_without_write_permission_is_refused(tmp_path, monkeypatch, capsys, nothing_starts):
    locked = tmp_path / 'locked'
    locked.mkdir()
    # the permission check says no for `locked`, as for a user without write permission there (set here rather
    # than by the folder's mode: root, as in CI, may write into any folder whatever its mode)
    real_access = os.access
    monkeypatch.setattr(os, 'access', lambda p, mode: False if Path(p) == locked else real_access(p, mode))
    assert main(['--scenario', 'empty', '--out', str(locked / 'r.json')]) == 2
    assert f'--out {locked}/r.json: the folder {locked} is not writable' in capsys.readouterr().err


def test_a_new_log_folder_is_created_with_its_parents(tmp_path):
    cfg = EpisodeConfig(scenario='empty', log_dir=str(tmp_path / 'a' / 'b'), out=str(tmp_path / 'r.json'))
    runner.resolve_config(cfg)
    assert (tmp_path / 'a' / 'b').is_dir() and cfg.out == str(tmp_path / 'r.json')


@pytest.mark.parametrize(
    ('kills', 'record', 'message'),
    [
        (['recorder_node@1'], '', 'the recorder runs only with --record'),
        (['vph_node@-1'], '', 'vph_node@-1.0: the sim time must be'),
        (['vph_node@nan'], '', 'vph_node@nan: the sim time must be'),
        (['vph_node@1', 'vph_node@2'], '', '--kill vph_node: given twice'),
        (['planner@1'], '', '--kill planner: not a node of the stack'),
    ],
)
def test_kills_that_cannot_be_done_are_refused_before_the_episode(capsys, nothing_starts, kills, record, message):
    args = ['--scenario', 'empty'] + [a for k in kills for a in ('--kill', k)]
    assert main(args) == 2
    assert message in capsys.readouterr().err


class FakeProcess:
    def __init__(self, returncode=None):
        self.returncode, self.signals = returncode, []
        self.popen = self

    def send_signal(self, signum):
        self.signals.append(signum)


def test_the_kill_schedule_kills_on_time_or_says_why_not():
    procs = {'vph_node': FakeProcess(), 'mpc_node': FakeProcess(returncode=1), 'sim_node': FakeProcess()}
    kills = KillSchedule({'vph_node': 5.0, 'mpc_node': 2.0, 'sim_node': 30.0})
    kills.due(procs, 1.9)
    assert kills.report == [] and procs['vph_node'].signals == []
    kills.due(procs, 5.0)  # both due: vph_node killed, mpc_node had died on its own
    assert procs['vph_node'].signals == [signal.SIGKILL]
    by_node = {k['node']: k for k in kills.report}
    assert by_node['vph_node']['killed'] and by_node['vph_node']['sim_time'] == 5.0
    assert not by_node['mpc_node']['killed'] and 'had exited already (exit code 1)' in by_node['mpc_node']['reason']
    kills.finish(12.5, 'episode reached')  # sim_node@30 never came
    last = kills.report[-1]
    assert last['node'] == 'sim_node' and not last['killed'] and procs['sim_node'].signals == []
    assert last['reason'] == 'the episode ended (episode reached) at sim time 12.50 s, before 30.0 s'


def test_an_interrupted_episode_writes_its_partial_result_and_exits_128_plus_the_signal(tmp_path, monkeypatch, capsys):
    partial = EpisodeResult(
        scenario='s', controller='vphmpc', vehicle='manta', seed=0, outcome='interrupted', time=3.5, error='by SIGINT'
    )

    def interrupted(cfg):
        raise EpisodeInterrupted(partial, signal.SIGINT)

    monkeypatch.setattr(runner, 'run_episode', interrupted)
    out = tmp_path / 'r.json'
    assert main(['--scenario', 'empty', '--out', str(out)]) == 130
    written = json.loads(out.read_text())
    assert written['outcome'] == 'interrupted' and written['time'] == 3.5
    assert 'interrupted' in capsys.readouterr().err
