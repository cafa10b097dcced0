"""ament_python package vphmpc_ros: VPH+ and MPC collision avoidance, with a PyBullet simulator."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = 'vphmpc_ros'
HERE = Path(__file__).resolve().parent


def tree_data_files(folder: str) -> list[tuple[str, list[str]]]:
    """Every file under ``folder`` as (share/<pkg>/<subfolder>, [files]) pairs, for colcon's install layout."""
    entries: dict[str, list[str]] = {}
    for path in sorted((HERE / folder).rglob('*')):
        if path.is_file() and '__pycache__' not in path.parts:
            rel = path.relative_to(HERE)
            entries.setdefault(f'share/{PACKAGE}/{rel.parent.as_posix()}', []).append(rel.as_posix())
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=['vphmpc_ros', 'vphmpc_ros.*', 'vphmpc_sim', 'vphmpc_sim.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        *tree_data_files('config'),
        *tree_data_files('launch'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='vphmpc_ros developers',
    maintainer_email='vphmpc-ros@example.com',
    description='VPH+ and MPC combined collision avoidance for a car-like UGV, with a PyBullet simulator.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'vph_node = vphmpc_ros.nodes.vph_node:main',
            'mpc_node = vphmpc_ros.nodes.mpc_node:main',
            'sim_node = vphmpc_sim.sim_node:main',
            'recorder_node = vphmpc_ros.nodes.recorder_node:main',
            'vphmpc-run = vphmpc_ros.apps.runner:main',
            'vphmpc-plot = vphmpc_ros.apps.plots:main',
            'vphmpc-bench = vphmpc_ros.bench.cli:main',
        ],
    },
)
