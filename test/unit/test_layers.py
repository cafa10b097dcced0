"""The layer rules of docs/architecture.md, read from the imports of every module (top level and inside functions).

Layers, lowest first; each may import itself and the layers listed for it, never one above:

- ``vphmpc_ros.core``: pure algorithms. Standard library, numpy, scipy, osqp, yaml only (ament_index_python for
  the installed config folder); no rclpy, no message package, no simulator, no pybullet.
- ``vphmpc_ros.ros``: ROS plumbing (conversions, parameters, events, executor, environment, processes): core.
- ``vphmpc_ros.recording``: bag I/O with rosbags: core.
- ``vphmpc_ros.nodes``: core, ros, recording.
- ``vphmpc_sim``: core and ros only; of its modules only ``sim_node`` and ``conversions`` touch ROS.
- ``vphmpc_ros.apps``: core, ros, recording, vphmpc_sim (the runner starts nodes as processes, by module name); none
  of its modules touches rclpy or message types: their nodes and the one-process stack's run live in
  ``vphmpc_ros.ros`` (``monitor``, ``polled_reader``, ``node_main.run_nodes``).
- ``vphmpc_ros.bench``: everything but the nodes.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

CORE, ROS, RECORDING, NODES, SIM, APPS, BENCH = (
    'vphmpc_ros.core',
    'vphmpc_ros.ros',
    'vphmpc_ros.recording',
    'vphmpc_ros.nodes',
    'vphmpc_sim',
    'vphmpc_ros.apps',
    'vphmpc_ros.bench',
)
#: layer -> the project layers it may import (besides itself)
ALLOWED = {
    CORE: set(),
    ROS: {CORE},
    RECORDING: {CORE},
    NODES: {CORE, ROS, RECORDING},
    SIM: {CORE, ROS},
    APPS: {CORE, ROS, RECORDING, SIM},
    BENCH: {CORE, ROS, RECORDING, SIM, APPS},
}
#: third-party top-level packages the pure core may use
CORE_THIRD_PARTY = {'numpy', 'scipy', 'osqp', 'yaml', 'ament_index_python'}
#: third-party packages that mean "ROS or a simulator": never in the core, nor in the simulator's pure modules
ROS_OR_SIM = {'rclpy', 'rosbags', 'pybullet', 'launch', 'launch_ros', 'rosidl_runtime_py', 'builtin_interfaces'}
SIM_ROS_MODULES = {'vphmpc_sim.sim_node', 'vphmpc_sim.conversions'}
PROJECT = ('vphmpc_ros', 'vphmpc_sim')


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def layer_of(module: str) -> str | None:
    for layer in sorted(ALLOWED, key=len, reverse=True):
        if module == layer or module.startswith(layer + '.'):
            return layer
    return None


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) of every import statement of a file, wherever it is."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
    return found


def is_message_package(name: str) -> bool:
    top = name.split('.')[0]
    return top.endswith('_msgs') or top.endswith('_srvs') or top in ('rcl_interfaces', 'rosgraph_msgs')


def violations(path: Path) -> list[str]:
    """Every import of ``path`` that breaks a layer rule, as 'file:line: reason'."""
    module = module_name(path)
    if module == 'vphmpc_ros':  # the root package only holds the layers
        return [f'{path.name}:{line}: the root package imports nothing' for line, _ in imports_of(path)]
    layer = layer_of(module)
    if layer is None:
        return [f'{module}: in no layer (add it to one, see docs/architecture.md)']
    found = []
    for line, imported in imports_of(path):
        where = f'{path.relative_to(ROOT)}:{line}: {imported}'
        top = imported.split('.')[0]
        target = layer_of(imported) if top in PROJECT else None
        if top in PROJECT and target is None:
            found.append(f'{where}: not in a layer')
        elif target is not None and target != layer and target not in ALLOWED[layer]:
            found.append(f'{where}: {layer} may not import {target}')
        if layer == CORE and top not in PROJECT and top not in sys.stdlib_module_names and top not in CORE_THIRD_PARTY:
            found.append(f'{where}: the core imports only the standard library and {sorted(CORE_THIRD_PARTY)}')
        pure_sim = layer == SIM and module not in SIM_ROS_MODULES
        if (layer == CORE or pure_sim) and (top in ROS_OR_SIM - ({'pybullet'} if pure_sim else set())):
            found.append(f'{where}: {module} is pure (no ROS)')
        if (layer == CORE or pure_sim) and is_message_package(imported):
            found.append(f'{where}: {module} is pure (no message types)')
        if layer == APPS and (top == 'rclpy' or is_message_package(imported)):
            found.append(f'{where}: {module} leaves rclpy to vphmpc_ros.ros')
    return found


def project_files() -> list[Path]:
    return sorted(p for package in PROJECT for p in (ROOT / package).rglob('*.py'))


def test_every_module_keeps_to_its_layer():
    broken = [v for path in project_files() for v in violations(path)]
    assert not broken, '\n'.join(broken)


def test_every_layer_has_modules():
    layers = {layer_of(module_name(p)) for p in project_files() if module_name(p) != 'vphmpc_ros'}
    assert layers == set(ALLOWED)


@pytest.mark.parametrize(
    ('module', 'source', 'reason'),
    [
        ('vphmpc_ros/core/example.py', 'import rclpy\n', 'the core imports only'),
        ('vphmpc_ros/core/example.py', 'def f():\n    from sensor_msgs.msg import LaserScan\n', 'no message types'),
        ('vphmpc_ros/core/example.py', 'from vphmpc_sim.geometry import Box\n', 'may not import vphmpc_sim'),
        ('vphmpc_ros/core/example.py', 'from vphmpc_ros.ros.conversions import stamp_key\n', 'may not import'),
        ('vphmpc_ros/ros/example.py', 'from vphmpc_sim.actuators import DriveCommand\n', 'may not import vphmpc_sim'),
        ('vphmpc_ros/ros/example.py', 'from vphmpc_ros.nodes.mpc_node import MpcNode\n', 'may not import'),
        ('vphmpc_ros/nodes/example.py', 'from vphmpc_ros.apps.runner import run_episode\n', 'may not import'),
        ('vphmpc_sim/example.py', 'from vphmpc_ros.nodes.vph_node import VphNode\n', 'may not import'),
        ('vphmpc_sim/example.py', 'import rclpy\n', 'is pure'),
        ('vphmpc_ros/apps/example.py', 'from vphmpc_ros.bench.cli import main\n', 'may not import'),
        ('vphmpc_ros/apps/example.py', 'def f():\n    from rclpy.parameter import Parameter\n', 'leaves rclpy'),
        ('vphmpc_ros/apps/example.py', 'from std_srvs.srv import Trigger\n', 'leaves rclpy'),
    ],
)
def test_a_broken_rule_is_reported(tmp_path, monkeypatch, module, source, reason):
    """The rules fail where they should: a fake module in a layer's folder, importing across the rule."""
    fake_root = tmp_path / 'repo'
    path = fake_root / module
    path.parent.mkdir(parents=True)
    path.write_text(source)
    monkeypatch.setattr(sys.modules[__name__], 'ROOT', fake_root)
    found = violations(path)
    assert any(reason in v for v in found), found


def test_allowed_imports_are_not_reported(tmp_path, monkeypatch):
    fake_root = tmp_path / 'repo'
    cases = {
        'vphmpc_ros/core/example.py': 'import math\nimport numpy as np\nfrom vphmpc_ros.core.vph import VphParams\n',
        'vphmpc_ros/nodes/example.py': 'import rclpy\nfrom vphmpc_ros.ros.conversions import stamp_key\n',
        'vphmpc_sim/example.py': 'import pybullet\nfrom vphmpc_ros.core.command import DriveCommand\n',
        'vphmpc_sim/sim_node.py': 'import rclpy\nfrom sensor_msgs.msg import LaserScan\n',
    }
    monkeypatch.setattr(sys.modules[__name__], 'ROOT', fake_root)
    for module, source in cases.items():
        path = fake_root / module
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(source)
        assert violations(path) == [], module
