"""launch/sim.launch.py cannot run here (no launch library in the standalone venv): check what can be checked."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / 'launch' / 'sim.launch.py'


def _calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == name]


def _keyword(call, key):
    return next(k.value for k in call.keywords if k.arg == key)


def test_launch_file_parses_and_defines_generate_launch_description():
    tree = ast.parse(LAUNCH.read_text())
    assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description' for n in tree.body)


def test_every_executable_it_names_is_a_console_script():
    tree = ast.parse(LAUNCH.read_text())
    setup = (ROOT / 'setup.py').read_text()
    executables = [_keyword(c, 'executable').value for c in _calls(tree, 'Node')]
    assert sorted(executables) == ['mpc_node', 'recorder_node', 'sim_node', 'vph_node']
    for exe in executables:
        assert f"'{exe} = " in setup, exe


def test_every_parameter_file_it_names_is_shipped():
    tree = ast.parse(LAUNCH.read_text())
    names = [
        c.args[1].value
        for c in ast.walk(tree)
        if isinstance(c, ast.Call)
        and getattr(c.func, 'attr', '') == 'join'
        and len(c.args) == 2
        and isinstance(c.args[1], ast.Constant)
        and c.args[1].value.endswith('.yaml')
    ]
    assert sorted(names) == ['mpc.yaml', 'recorder.yaml', 'sim.yaml', 'vph.yaml']
    for name in names:
        assert (ROOT / 'config' / name).is_file(), name


def test_launch_arguments_match_the_runner():
    tree = ast.parse(LAUNCH.read_text())
    declared = {c.args[0].value for c in _calls(tree, 'DeclareLaunchArgument')}
    assert {'scenario', 'controller', 'vehicle', 'record', 'seed'} <= declared
