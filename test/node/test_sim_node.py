"""sim_node with rclpy executors: stamps and frames of /scan, /odom, /tf, /clock; lock-step; the goal and episode
topics; counters; parameter and scenario-file errors."""

import json
import math
import time

import numpy as np
import pytest
import rclpy
import yaml
from ackermann_msgs.msg import AckermannDriveStamped
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.ros.conversions import quaternion_to_yaw, stamp_key, stamp_to_sec
from vphmpc_ros.ros.params import ParameterError
from vphmpc_ros.ros.processes import python_module_command, spin_until
from vphmpc_sim.conversions import msg_to_episode
from vphmpc_sim.sim_node import SimNode

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
MANTA = load_vehicle('manta')
INVALID_PARAMETER = (ParameterError, InvalidParameterValueException, InvalidParameterTypeException)
PERIOD = 0.05  # [s] the default laser period (20 Hz)


class Driver:
    """A stand-in controller: answers every scan with a /drive stamped like it, and records every topic."""

    def __init__(self, context, executor, policy=lambda scan: (0.8, 0.1), answer=True):
        self.node = rclpy.create_node('test_driver', context=context)
        executor.add_node(self.node)
        self.policy, self.answer = policy, answer
        self.scans, self.odoms, self.clocks, self.tfs, self.goals, self.episodes, self.diagnostics = (
            [],
            [],
            [],
            [],
            [],
            [],
            [],
        )
        n = self.node
        n.create_subscription(LaserScan, '/scan', self.on_scan, qos_profile_sensor_data)
        n.create_subscription(Odometry, '/odom', self.odoms.append, 100)
        n.create_subscription(Clock, '/clock', self.clocks.append, 100)
        n.create_subscription(TFMessage, '/tf', self.tfs.append, 100)
        n.create_subscription(PoseStamped, '/goal_pose', self.goals.append, LATCHED)
        n.create_subscription(DiagnosticArray, '/sim/episode', self.episodes.append, LATCHED)
        n.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        self.drive_pub = n.create_publisher(AckermannDriveStamped, '/drive', 10)

    def on_scan(self, scan):
        self.scans.append(scan)
        if self.answer:
            speed, steering = self.policy(scan)
            msg = AckermannDriveStamped()
            msg.header.stamp = scan.header.stamp
            msg.drive.speed, msg.drive.steering_angle = float(speed), float(steering)
            self.drive_pub.publish(msg)

    def sim_values(self):
        """The latest /diagnostics values of sim_node."""
        for msg in reversed(self.diagnostics):
            for status in msg.status:
                if status.hardware_id == 'sim_node':
                    return {kv.key: kv.value for kv in status.values}
        return {}


def start_sim(context, executor, **params):
    params.setdefault('laser_noise_std', 0.0)
    node = SimNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(node)
    return node


def write_scenario(tmp_path, **changes):
    data = {
        'name': 'node_test',
        'time_limit': 30.0,
        'vehicle': 'manta',
        'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 50.0, 'y': 0.0, 'tolerance': 1.0},
        'world': {'obstacles': [{'type': 'wall', 'x1': 8.0, 'y1': -3.0, 'x2': 8.0, 'y2': 3.0, 'thickness': 0.2}]},
    }
    data.update(changes)
    data = {k: v for k, v in data.items() if v is not None}
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_lockstep_streams_share_stamps_and_frames(ros_context, executor, tmp_path):
    driver = Driver(ros_context, executor)
    start_sim(ros_context, executor, scenario=write_scenario(tmp_path))
    spin_until(executor, lambda: len(driver.scans) >= 20, 10.0, '20 scans')
    stamps = [stamp_to_sec(s.header.stamp) for s in driver.scans[:20]]
    assert np.allclose(stamps, PERIOD * np.arange(20), atol=1e-9)  # one laser period per answered scan
    keys = {stamp_key(s.header.stamp) for s in driver.scans[:20]}

    def all_streams_have_the_scan_stamps():
        return keys <= (
            {stamp_key(o.header.stamp) for o in driver.odoms}
            & {stamp_key(c.clock) for c in driver.clocks}
            & {stamp_key(t.transforms[0].header.stamp) for t in driver.tfs}
        )

    spin_until(executor, all_streams_have_the_scan_stamps, 5.0, 'odom, tf and clock stamped like the scans')
    odom_by_stamp = {stamp_key(o.header.stamp): o for o in driver.odoms}
    clock_keys = {stamp_key(c.clock) for c in driver.clocks}
    tf_by_stamp = {stamp_key(t.transforms[0].header.stamp): t for t in driver.tfs}
    for scan in driver.scans[:20]:
        key = stamp_key(scan.header.stamp)
        assert key in odom_by_stamp and key in clock_keys and key in tf_by_stamp
        assert scan.header.frame_id == 'laser' and len(scan.ranges) == 181
        assert scan.angle_min == pytest.approx(-math.pi / 2) and scan.angle_increment == pytest.approx(math.pi / 180)
        odom = odom_by_stamp[key]
        assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
        base, laser = tf_by_stamp[key].transforms
        assert (base.header.frame_id, base.child_frame_id, laser.header.frame_id, laser.child_frame_id) == (
            'odom',
            'base_link',
            'base_link',
            'laser',
        )
        assert base.transform.translation.x == odom.pose.pose.position.x
        assert (laser.transform.translation.x, laser.transform.translation.z) == pytest.approx(
            (MANTA.laser_x, MANTA.laser_z - MANTA.wheel_radius)
        )
        # the beam along the heading from the laser (laser_x ahead of base_link) to the wall's face at x = 7.9
        yaw = quaternion_to_yaw(odom.pose.pose.orientation)
        laser_world_x = odom.pose.pose.position.x + MANTA.laser_x * math.cos(yaw)
        assert scan.ranges[90] == pytest.approx((7.9 - laser_world_x) / math.cos(yaw), abs=1e-3)
    last = odom_by_stamp[stamp_key(driver.scans[19].header.stamp)]
    assert last.pose.pose.position.x > 0.1 and last.twist.twist.linear.x > 0.5  # the answers drive it


def test_goal_waypoints_episode_and_result(ros_context, executor, tmp_path):
    result_path = tmp_path / 'result.json'
    waypoints = [{'x': 3.0, 'y': 0.0, 'tolerance': 0.5}, {'x': 6.0, 'y': 0.0, 'tolerance': 0.5}]
    scenario = write_scenario(tmp_path, goal=None, world={}, waypoints=waypoints)
    driver = Driver(ros_context, executor, policy=lambda scan: (1.0, 0.0))
    sim = start_sim(ros_context, executor, scenario=scenario, shutdown_on_done=True, result_path=str(result_path))
    spin_until(executor, sim.finished.done, 15.0, 'the episode to end')
    spin_until(executor, lambda: msg_to_episode(driver.episodes[-1])['status'] == 'reached', 2.0, 'reached')
    assert [(g.pose.position.x, g.pose.position.y) for g in driver.goals] == [(3.0, 0.0), (6.0, 0.0)]
    assert all(g.header.frame_id == 'odom' for g in driver.goals)
    episode = msg_to_episode(driver.episodes[-1])
    # the body's front (0.75 m ahead of base_link) comes within 0.5 m of (6, 0) when base_link is at 4.75 m:
    # 1 s of ramp to 1 m/s (0.5 m), then 4.25 m at 1 m/s
    assert episode['time'] == pytest.approx(5.25, abs=0.03) and episode['waypoint'] == 1
    # /sim/episode on each change and every second of sim time, not with each of the ~106 scans: the first (t = 0),
    # t = 1..5 s, the switch to the second waypoint and the end; each change is seen
    assert len(driver.episodes) <= 8
    assert [msg_to_episode(m)['waypoint'] for m in driver.episodes].count(1) >= 2
    result = json.loads(result_path.read_text())
    assert result['outcome'] == 'reached' and result['time'] == pytest.approx(episode['time'])
    assert result['path_length'] == pytest.approx(4.75, abs=0.03) and result['missed_deadlines'] == 0
    # lock-step with no missed deadline: every advance of a 0.05 s laser period began with a scan answered by a
    # /drive; the last one stops at the physics step that reaches the goal
    answers = result['scan_to_drive_ms']
    assert answers['n'] == math.ceil(round(result['time'] / 0.05, 6)) and 0.0 < answers['p50'] <= answers['p99']
    # the commands acted on, one per answered scan, as the driver sent them (the runner's steering statistics)
    commands = np.array(result['commands']['rows'])
    assert result['commands']['columns'] == ['stamp', 'steering_angle', 'speed']
    assert np.allclose(commands[:, 0], PERIOD * np.arange(answers['n']), atol=1e-9)
    assert np.all(commands[:, 1:] == (0.0, 1.0))
    assert 0.0 < result['episode_wall_time'] < result['wall_time']
    late = rclpy.create_node('late_listener', context=ros_context)
    executor.add_node(late)
    latched = []
    late.create_subscription(PoseStamped, '/goal_pose', latched.append, LATCHED)
    spin_until(executor, lambda: latched, 5.0, 'the latched goal')
    assert latched[-1].pose.position.x == 6.0


def test_nonfinite_commands_are_ignored_and_counted(ros_context, executor, tmp_path):
    driver = Driver(ros_context, executor, policy=lambda scan: (math.nan, math.inf))
    start_sim(ros_context, executor, scenario=write_scenario(tmp_path))
    spin_until(
        executor,
        lambda: int(driver.sim_values().get('commands_ignored_nonfinite', 0)) >= 10,
        5.0,
        'ignored commands in /diagnostics',
    )
    assert int(driver.sim_values()['missed_deadlines']) == 0  # an ignored command still answers its scan
    assert all(abs(o.pose.pose.position.x) < 1e-3 for o in driver.odoms)  # and the vehicle stays put


def test_unanswered_scans_are_missed_deadlines(ros_context, executor, tmp_path):
    driver = Driver(ros_context, executor, answer=False)
    start_sim(ros_context, executor, scenario=write_scenario(tmp_path), lockstep_timeout=0.05, startup_timeout=0.0)
    spin_until(executor, lambda: int(driver.sim_values().get('missed_deadlines', 0)) >= 5, 5.0, 'missed deadlines')
    stamps = [stamp_to_sec(s.header.stamp) for s in driver.scans]
    assert stamps[:5] == pytest.approx(PERIOD * np.arange(5))  # it advanced anyway, one period per timeout


def test_real_time_factor_paces_against_the_wall_clock(ros_context, executor, tmp_path):
    driver = Driver(ros_context, executor, answer=False)
    start_sim(ros_context, executor, scenario=write_scenario(tmp_path), real_time_factor=4.0)
    spin_until(executor, lambda: len(driver.clocks) >= 2, 5.0, 'the clock')
    first = (stamp_to_sec(driver.clocks[-1].clock), time.monotonic())
    spin_until(executor, lambda: stamp_to_sec(driver.clocks[-1].clock) >= first[0] + 2.0, 5.0, '2 s of sim time')
    wall = time.monotonic() - first[1]
    assert wall >= 2.0 / 4.0 - PERIOD  # never faster than 4x
    assert int(driver.sim_values().get('missed_deadlines', 0)) == 0


def deterministic_run(context, executor, scenario):
    def policy(scan):  # steer towards the more open side: the trajectory depends on every scan
        ranges = np.nan_to_num(np.array(scan.ranges), posinf=80.0)
        return 1.0, 0.4 * math.tanh(ranges[91:].mean() - ranges[:90].mean())

    driver = Driver(context, executor, policy=policy)
    sim = start_sim(context, executor, scenario=scenario, laser_noise_std=0.05, seed=5)
    spin_until(executor, lambda: len(driver.odoms) >= 60, 15.0, '60 cycles')
    poses = [
        (stamp_to_sec(o.header.stamp), o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.orientation.z)
        for o in driver.odoms[:60]
    ]
    for node in (sim, driver.node):
        executor.remove_node(node)
        node.destroy_node()
    return poses


def test_lockstep_runs_over_dds_are_deterministic(ros_context, executor, tmp_path):
    scenario = write_scenario(tmp_path, start={'x': 0.0, 'y': 0.5, 'yaw': 0.2})
    first = deterministic_run(ros_context, executor, scenario)
    second = deterministic_run(ros_context, executor, scenario)
    assert first == second
    assert abs(first[-1][2] - first[0][2]) > 0.05  # it did steer


def test_invalid_parameters_are_rejected_naming_them(ros_context, executor, tmp_path):
    with pytest.raises(ParameterError, match="'laser_rate'"):
        start_sim(ros_context, executor, laser_rate=7.0)  # 1/7 s is not whole 10 ms steps
    # rclpy checks the declared ranges and types of overrides itself; its messages name the parameter too
    with pytest.raises(INVALID_PARAMETER, match='seed'):
        start_sim(ros_context, executor, seed=-1)
    with pytest.raises(INVALID_PARAMETER, match='real_time_factor'):
        start_sim(ros_context, executor, real_time_factor='fast')
    sim = start_sim(ros_context, executor, scenario=write_scenario(tmp_path), startup_timeout=0.0)
    results = sim.set_parameters([Parameter('lockstep_timeout', value=-1.0)])
    assert not results[0].successful and 'lockstep_timeout' in results[0].reason
    assert not sim.set_parameters([Parameter('scenario', value='empty')])[0].successful  # read-only


def test_broken_scenario_file_exits_nonzero_naming_file_and_field(node_processes, tmp_path):
    path = write_scenario(tmp_path, time_limit='soon')
    proc = node_processes(
        'sim_node', python_module_command('vphmpc_sim.sim_node', '--ros-args', '-p', f'scenario:={path}')
    )
    deadline = time.monotonic() + 20.0
    while proc.returncode is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.returncode == 2, proc.log()
    assert path in proc.log() and "field 'time_limit'" in proc.log()
