"""Every command the README shows works as written: the README cannot drift from the code.

Commands come from the README's ``sh`` code blocks and from inline code spans that start like a command. Each is
checked as far as this machine allows without running a whole episode:

- ``make T``: the target exists (``make -n T``, a dry run);
- console scripts (``vphmpc-run``, ``.venv/bin/vphmpc-plot``, ...) and ``python -m`` / ``python tools/...``: the
  executable is on the venv's PATH (``source .venv/bin/activate``) and in ``.venv/bin``, ``--help`` exits 0, and
  every ``--option`` the README passes is one it accepts;
- ``ros2 run vphmpc_ros NODE``: NODE is an installed executable, the ``--params-file`` exists in ``config/`` and
  every ``-p name:=value`` names a parameter of that node's file; ``ros2 launch``: the launch file declares every
  argument given;
- the workspace set-up lines (``cd``, ``git clone``, ``rosdep``, ``colcon``) of the ROS 2 workspace section are
  recognised and not run (they need a ROS install). A command of any other form fails the test: add a rule.
"""

from __future__ import annotations

import configparser
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / 'README.md'
VENV_BIN = Path(sys.prefix) / 'bin'
WORKSPACE_SETUP = ('cd', 'git', 'rosdep', 'colcon', 'source')
COMMAND_START = re.compile(r'^(?:[A-Z_]+=\S+ )*(?:make |\.venv/bin/|python -m |vphmpc-|ros2 )')


def readme_commands() -> list[str]:
    """Shell commands of the README: lines of ``sh`` blocks (comments stripped) and command-like code spans."""
    text = README.read_text()
    commands = []
    for block in re.findall(r'```sh\n(.*?)```', text, flags=re.S):
        for line in block.splitlines():
            line = line.split('  #')[0].strip()
            if line:
                commands.extend(part.strip() for part in line.split('&&'))
    prose = re.sub(r'```.*?```', '', text, flags=re.S)
    for span in re.findall(r'`([^`\n]+)`', prose):
        if COMMAND_START.match(span) and '<' not in span and span not in ('ros2 run', 'ros2 launch'):
            # (a span with <placeholders> is a template, 'ros2 run' alone a mention)
            commands.append(re.sub(r'\s*\[[^]]*\]', '', span).strip())  # '[--scenario NAME]': optional
    return list(dict.fromkeys(commands))


def console_scripts() -> set[str]:
    text = (ROOT / 'setup.py').read_text()
    return set(re.findall(r"'([\w-]+) = [\w.]+:main'", text))


def options_of(argv: list[str]) -> list[str]:
    return [a.split('=')[0] for a in argv if a.startswith('--')]


def check_help_accepts(argv: list[str], options: list[str]) -> None:
    env = dict(os.environ, PATH=f'{VENV_BIN}{os.pathsep}{os.environ.get("PATH", "")}')
    result = subprocess.run([*argv, '--help'], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert result.returncode == 0, f'{argv} --help: {result.stderr}'
    for option in options:
        assert option in result.stdout, f'{shlex.join(argv)}: {option} is not an option ({result.stdout})'


def node_parameters(params_file: str) -> set[str]:
    """Parameters a node's YAML file names (set, or commented out as a documented default), and use_sim_time."""
    path = ROOT / 'config' / Path(params_file).name
    assert path.is_file(), f'--params-file {params_file}: no {path.relative_to(ROOT)}'
    data = yaml.safe_load(path.read_text())
    (node_section,) = data.values()
    names = set(node_section['ros__parameters'])
    names |= set(re.findall(r'^\s*# (\w+): ', path.read_text(), flags=re.M))
    return names | {'use_sim_time'}


def check_ros2(argv: list[str]) -> None:
    verb, package, target, *rest = argv[1:]
    assert package == 'vphmpc_ros'
    if verb == 'launch':
        launch = (ROOT / 'launch' / target).read_text()
        for argument in rest:
            name = argument.split(':=')[0]
            assert f"DeclareLaunchArgument('{name}'" in launch, f'{target} declares no argument {name!r}'
        return
    assert verb == 'run' and target in console_scripts(), f'{shlex.join(argv)}: no executable {target}'
    files = [rest[i + 1] for i, a in enumerate(rest) if a == '--params-file']
    assert len(files) == 1, f'{shlex.join(argv)}: name one --params-file'
    declared = node_parameters(files[0])
    for i, a in enumerate(rest):
        if a == '-p':
            name = rest[i + 1].split(':=')[0]
            assert name in declared, f'{shlex.join(argv)}: {target} has no parameter {name!r}'


def check_command(command: str) -> str:
    """Check one README command; returns how it was checked."""
    # $(ros2 pkg prefix ...) only exists on a ROS install: keep the path's tail
    argv = shlex.split(re.sub(r'\$\([^)]*\)', '', command))
    while argv and re.match(r'^[A-Z_]+=', argv[0]):
        argv = argv[1:]  # environment assignments
    head = argv[0]
    if head == 'make':
        result = subprocess.run(['make', '-n', *argv[1:]], capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert result.returncode == 0, f'{command}: {result.stderr}'
        return 'make -n'
    if head == 'ros2':
        check_ros2(argv)
        return 'ros2, statically'
    if head in WORKSPACE_SETUP:
        return 'workspace set-up, not run'
    if head in ('python', '.venv/bin/python'):
        check_help_accepts(
            [sys.executable, *argv[1:3]] if argv[1] == '-m' else [sys.executable, argv[1]], options_of(argv)
        )
        return '--help'
    name = head.removeprefix('.venv/bin/')
    assert name in console_scripts(), f'{command}: {name} is not a console script of setup.py'
    assert (VENV_BIN / name).exists(), f'{command}: not in {VENV_BIN} (make venv links the console scripts)'
    check_help_accepts([name], options_of(argv))
    return '--help'


def test_the_readme_shows_commands():
    commands = readme_commands()
    assert any(c.startswith('make demo') for c in commands) and any('vphmpc-run' in c for c in commands)


@pytest.mark.parametrize('command', readme_commands())
def test_readme_command_works_as_written(command):
    check_command(command)


def test_console_scripts_are_on_the_venv_path_and_in_lib_package():
    """``make venv`` links every console script from lib/vphmpc_ros (where ros2 run looks) into the venv's bin."""
    develop = configparser.ConfigParser()
    develop.read(ROOT / 'setup.cfg')
    assert develop['develop']['script_dir'] == '$base/lib/vphmpc_ros'
    for name in console_scripts():
        linked = VENV_BIN / name
        assert linked.is_symlink(), f'{linked}: not a link (run make venv)'
        assert linked.resolve() == (Path(sys.prefix) / 'lib' / 'vphmpc_ros' / name).resolve()


def test_an_unknown_option_fails_the_check():
    with pytest.raises(AssertionError, match='--no-such-option'):
        check_command('.venv/bin/vphmpc-run --scenario empty --no-such-option 1')


def test_an_undeclared_node_parameter_fails_the_check():
    with pytest.raises(AssertionError, match='no parameter'):
        check_command('ros2 run vphmpc_ros vph_node --ros-args --params-file .../config/vph.yaml -p no_such:=1')
