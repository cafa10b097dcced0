"""Launch the whole stack in simulation on a real ROS 2 Jazzy install.

    ros2 launch vphmpc_ros sim.launch.py scenario:=paper_like controller:=vphmpc [record:=/tmp/bag] [seed:=0]

Starts sim_node, vph_node and mpc_node (and recorder_node when ``record`` is not empty) with the parameter files
of share/vphmpc_ros/config, exactly as ``vphmpc-run`` does. The standalone environment has no launch library:
there ``vphmpc-run`` is the way (README).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from launch import LaunchDescription

PACKAGE = 'vphmpc_ros'


def generate_launch_description():
    config = os.path.join(get_package_share_directory(PACKAGE), 'config')
    scenario = LaunchConfiguration('scenario')
    controller = LaunchConfiguration('controller')
    vehicle = LaunchConfiguration('vehicle')
    record = LaunchConfiguration('record')
    seed = LaunchConfiguration('seed')
    real_time_factor = LaunchConfiguration('real_time_factor')
    vph_variant = PythonExpression(["'paper' if '", controller, "' == 'paper' else 'ours'"])
    return LaunchDescription(
        [
            DeclareLaunchArgument('scenario', default_value='paper_like', description='scenario name or YAML path'),
            DeclareLaunchArgument('controller', default_value='vphmpc', description='vphmpc|paper|vph_only|ftg|dwa'),
            DeclareLaunchArgument('vehicle', default_value='manta', description='vehicle name or YAML path'),
            DeclareLaunchArgument('record', default_value='', description='rosbag2 output folder; empty: none'),
            DeclareLaunchArgument('seed', default_value='0', description='random seed of the simulator'),
            DeclareLaunchArgument('real_time_factor', default_value='1.0', description='0 = lock-step'),
            Node(
                package=PACKAGE,
                executable='sim_node',
                name='sim_node',
                output='screen',
                parameters=[
                    os.path.join(config, 'sim.yaml'),
                    {'scenario': scenario, 'vehicle': vehicle, 'seed': seed, 'real_time_factor': real_time_factor},
                ],
            ),
            Node(
                package=PACKAGE,
                executable='vph_node',
                name='vph_node',
                output='screen',
                parameters=[
                    os.path.join(config, 'vph.yaml'),
                    # the paper controller runs on the paper-literal VPH+ (vphmpc_ros.core.registry.VPH_VARIANTS)
                    {'use_sim_time': True, 'vehicle': vehicle, 'variant': vph_variant},
                ],
            ),
            Node(
                package=PACKAGE,
                executable='mpc_node',
                name='mpc_node',
                output='screen',
                parameters=[
                    os.path.join(config, 'mpc.yaml'),
                    {'use_sim_time': True, 'controller': controller, 'vehicle': vehicle},
                ],
            ),
            Node(
                package=PACKAGE,
                executable='recorder_node',
                name='recorder_node',
                output='screen',
                parameters=[os.path.join(config, 'recorder.yaml'), {'use_sim_time': True, 'output': record}],
                condition=IfCondition(PythonExpression(["'", record, "' != ''"])),
            ),
        ]
    )
