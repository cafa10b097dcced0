"""The one-process stack's command line (vphmpc_ros/apps/stack.py) and the runner's command of each layout."""

import json

import pytest

from vphmpc_ros.apps.runner import EpisodeConfig, RunnerError, node_args, resolve_config, stack_command, stack_nodes
from vphmpc_ros.apps.stack import NODE_CLASSES, main, parse_nodes


def test_nodes_and_their_arguments_are_parsed_in_order():
    nodes = parse_nodes([['mpc_node', '["--ros-args", "-p", "a:=1"]'], ['sim_node', '[]']])
    assert nodes == [('mpc_node', ['--ros-args', '-p', 'a:=1']), ('sim_node', [])]


@pytest.mark.parametrize(
    ('pairs', 'message'),
    [
        ([['planner_node', '[]']], 'planner_node: not a node of the stack'),
        ([['sim_node', '[]'], ['sim_node', '[]']], 'sim_node: given twice'),
        ([['vph_node', '--ros-args']], 'vph_node: the arguments are not JSON'),
        ([['vph_node', '{"a": 1}']], 'vph_node: the arguments must be a JSON list of strings'),
        ([['vph_node', '[1, 2]']], 'vph_node: the arguments must be a JSON list of strings'),
        ([], 'no --node given'),
    ],
)
def test_bad_node_arguments_are_refused_with_the_node_named(pairs, message):
    with pytest.raises(ValueError, match=message):
        parse_nodes(pairs)


def test_bad_arguments_exit_2_before_rclpy_starts(capsys):
    assert main(['--node', 'nobody', '[]']) == 2
    assert 'nobody: not a node of the stack' in capsys.readouterr().err


def test_every_node_of_the_runner_has_a_class_by_module_name():
    from vphmpc_ros.apps.runner import NODE_MODULES

    assert {name: module for name, (module, _) in NODE_CLASSES.items()} == NODE_MODULES


def test_the_stack_command_carries_each_node_with_the_arguments_of_its_own_process(tmp_path):
    cfg = resolve_config(EpisodeConfig(scenario='empty', controller='ftg', record=str(tmp_path / 'bag')))
    cmd = stack_command(cfg, tmp_path / 'r.json')
    assert cmd[1:3] == ['-m', 'vphmpc_ros.apps.stack']
    triples = cmd[3:]
    assert stack_nodes(cfg) == ['recorder_node', 'mpc_node', 'vph_node', 'sim_node']
    assert triples[0::3] == ['--node'] * 3
    assert triples[1::3] == ['mpc_node', 'vph_node', 'sim_node']  # the recorder in its own process, stopped last
    for name, args in zip(triples[1::3], triples[2::3]):
        assert json.loads(args) == node_args(name, cfg, tmp_path / 'r.json')


def test_a_kill_needs_processes_and_an_unknown_layout_is_refused():
    assert resolve_config(EpisodeConfig(scenario='empty', kill={'vph_node': 5.0})).layout == 'processes'
    assert resolve_config(EpisodeConfig(scenario='empty')).layout == 'one-process'  # vphmpc-run's default
    assert resolve_config(EpisodeConfig(scenario='empty', layout='processes')).layout == 'processes'
    with pytest.raises(RunnerError, match="unknown layout 'threads'"):
        resolve_config(EpisodeConfig(scenario='empty', layout='threads'))
