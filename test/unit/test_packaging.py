"""The package installs the way colcon installs an ament_python package, and its manifest is complete."""

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXECUTABLES = ['vph_node', 'mpc_node', 'sim_node', 'recorder_node', 'vphmpc-run', 'vphmpc-plot', 'vphmpc-bench']


@pytest.fixture(scope='module')
def installed_prefix(tmp_path_factory):
    """``setup.py install --prefix`` into a temporary prefix, as colcon's ament_python build does."""
    work = tmp_path_factory.mktemp('colcon_like')
    prefix = work / 'install'
    result = subprocess.run(
        [
            sys.executable,
            'setup.py',
            '-q',
            'egg_info',
            '--egg-base',
            str(work),
            'build',
            '--build-base',
            str(work / 'build'),
            'install',
            '--prefix',
            str(prefix),
            '--single-version-externally-managed',
            '--record',
            str(work / 'record.txt'),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    return prefix


def test_executables_land_in_lib_package(installed_prefix):
    for name in EXECUTABLES:
        exe = installed_prefix / 'lib' / 'vphmpc_ros' / name
        assert exe.is_file() and os.access(exe, os.X_OK), f'{exe} missing'


def test_share_holds_manifest_config_and_index_marker(installed_prefix):
    share = installed_prefix / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'vphmpc_ros').is_file()
    assert (share / 'vphmpc_ros' / 'package.xml').is_file()
    for source in (ROOT / 'config').rglob('*'):
        if source.is_file():
            assert (share / 'vphmpc_ros' / source.relative_to(ROOT)).is_file(), f'{source} not installed'
    for source in (ROOT / 'launch').glob('*.py'):
        assert (share / 'vphmpc_ros' / 'launch' / source.name).is_file()


def test_installed_package_finds_its_config_through_the_ament_index(installed_prefix):
    site = next((installed_prefix / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(installed_prefix))
    code = (
        'import vphmpc_ros.core.paths as p, vphmpc_ros.core.vehicle as v; print(p.config_dir()); '
        'print(v.load_vehicle("manta").wheelbase)'
    )
    result = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True, cwd=installed_prefix)
    assert result.returncode == 0, result.stderr
    config, wheelbase = result.stdout.split()
    assert Path(config) == installed_prefix / 'share' / 'vphmpc_ros' / 'config'
    assert float(wheelbase) == 0.6


def test_manifest_declares_every_runtime_dependency():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.find('export/build_type').text == 'ament_python'
    exec_depends = {e.text for e in root.findall('exec_depend')}
    for dep in [
        'rclpy',
        'sensor_msgs',
        'nav_msgs',
        'geometry_msgs',
        'std_msgs',
        'visualization_msgs',
        'diagnostic_msgs',
        'rosgraph_msgs',
        'ackermann_msgs',
        'tf2_msgs',
        'python3-numpy',
        'python3-scipy',
        'python3-osqp-pip',
        'python3-pybullet-pip',
        'python3-rosbags-pip',
        'python3-matplotlib',
        'python3-yaml',
    ]:
        assert dep in exec_depends, dep
    assert 'python3-pytest' in {e.text for e in root.findall('test_depend')}
