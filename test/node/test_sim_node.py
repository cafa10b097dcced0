"""sim_node with rclpy executors: stamps and frames of /scan, /odom, /tf, /clock; lock-step; the goal and episode
topics; counters; parameter and scenario-file errors; new episodes on one node (sim/reset, the scenario
parameter, /initialpose) equal to the first episode of a fresh node, and bad run-time input rejected."""

import json
import math
import time

import numpy as np
import pytest
import rclpy
import yaml
from ackermann_msgs.msg import AckermannDriveStamped
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.ros.conversions import (
    quaternion_to_yaw,
    stamp_key,
    stamp_to_sec,
    vph_status_to_msg,
    yaw_to_quaternion,
)
from vphmpc_ros.ros.executor import node_executor
from vphmpc_ros.ros.params import ParameterError
from vphmpc_ros.ros.processes import python_module_command, spin_until
from vphmpc_ros.ros.tf_static import TF_STATIC_QOS
from vphmpc_sim.conversions import msg_to_episode
from vphmpc_sim.sim_node import SimNode

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# every /sim/episode message: a deeper reader queue than the latched writer's (compatible), so that none is dropped
EPISODES = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
MANTA = load_vehicle('manta')
INVALID_PARAMETER = (ParameterError, InvalidParameterValueException, InvalidParameterTypeException)
PERIOD = 0.05  # [s] the default laser period (20 Hz)


class Driver:
    """A stand-in controller: answers every scan with a /drive stamped like it, and records every topic (goals and
    scans also in ``events``, in the order they arrived).
    """

    def __init__(self, context, executor, policy=lambda scan: (0.8, 0.1), answer=True):
        self.node = rclpy.create_node('test_driver', context=context)
        executor.add_node(self.node)
        self.executor = executor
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
        self.events = []  # ('goal' | 'scan', message)
        n = self.node
        n.create_subscription(LaserScan, '/scan', self.on_scan, qos_profile_sensor_data)
        n.create_subscription(Odometry, '/odom', self.odoms.append, 100)
        n.create_subscription(Clock, '/clock', self.clocks.append, 100)
        n.create_subscription(TFMessage, '/tf', self.tfs.append, 100)
        self.tf_statics = []
        n.create_subscription(TFMessage, '/tf_static', self.tf_statics.append, TF_STATIC_QOS)
        n.create_subscription(PoseStamped, '/goal_pose', self.on_goal, LATCHED)
        n.create_subscription(DiagnosticArray, '/sim/episode', self.episodes.append, EPISODES)
        n.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        self.drive_pub = n.create_publisher(AckermannDriveStamped, '/drive', 10)
        self.initialpose_pub = n.create_publisher(PoseWithCovarianceStamped, '/initialpose', 10)
        self.reset_client = n.create_client(Trigger, '/sim/reset')

    def on_scan(self, scan):
        self.scans.append(scan)
        self.events.append(('scan', scan))
        if self.answer:
            speed, steering = self.policy(scan)
            msg = AckermannDriveStamped()
            msg.header.stamp = scan.header.stamp
            msg.drive.speed, msg.drive.steering_angle = float(speed), float(steering)
            self.drive_pub.publish(msg)

    def on_goal(self, goal):
        self.goals.append(goal)
        self.events.append(('goal', goal))

    def sim_values(self):
        """The latest /diagnostics values of sim_node."""
        status = self.sim_status()
        return {} if status is None else {kv.key: kv.value for kv in status.values}

    def sim_status(self):
        """The latest /diagnostics status of sim_node, or None."""
        for msg in reversed(self.diagnostics):
            for status in msg.status:
                if status.hardware_id == 'sim_node':
                    return status
        return None

    def episode_ids(self):
        return [msg_to_episode(m)['episode'] for m in self.episodes]

    def reset(self):
        """Call /sim/reset and return the response."""
        spin_until(self.executor, self.reset_client.service_is_ready, 5.0, 'the reset service')
        future = self.reset_client.call_async(Trigger.Request())
        spin_until(self.executor, future.done, 5.0, 'the reset response')
        return future.result()

    def publish_initialpose(self, x, y, yaw, frame='odom'):
        spin_until(
            self.executor, lambda: self.initialpose_pub.get_subscription_count() > 0, 5.0, 'an /initialpose reader'
        )
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = frame
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation = yaw_to_quaternion(yaw)
        self.initialpose_pub.publish(msg)


def since_clock_jump(messages, stamp_of):
    """The messages from the last one whose stamp is below its predecessor's (the start of the latest episode
    after the first); none before such a jump back.
    """
    stamps = [stamp_to_sec(stamp_of(m)) for m in messages]
    jumps = [i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1]]
    return messages[jumps[-1] :] if jumps else []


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
        (base,) = tf_by_stamp[key].transforms
        assert (base.header.frame_id, base.child_frame_id) == ('odom', 'base_link')
        assert base.transform.translation.x == odom.pose.pose.position.x
        # the beam along the heading from the laser (laser_x ahead of base_link) to the wall's face at x = 7.9
        yaw = quaternion_to_yaw(odom.pose.pose.orientation)
        laser_world_x = odom.pose.pose.position.x + MANTA.laser_x * math.cos(yaw)
        assert scan.ranges[90] == pytest.approx((7.9 - laser_world_x) / math.cos(yaw), abs=1e-3)
    # the laser is fixed on the body: one latched static transform (what vph_node and mpc_node read its pose from)
    spin_until(executor, lambda: driver.tf_statics, 5.0, '/tf_static')
    (laser,) = driver.tf_statics[-1].transforms
    assert (laser.header.frame_id, laser.child_frame_id) == ('base_link', 'laser')
    assert (laser.transform.translation.x, laser.transform.translation.z) == pytest.approx(
        (MANTA.laser_x, MANTA.laser_z - MANTA.wheel_radius)
    )
    last = odom_by_stamp[stamp_key(driver.scans[19].header.stamp)]
    assert last.pose.pose.position.x > 0.1 and last.twist.twist.linear.x > 0.5  # the answers drive it


def test_tf_is_built_and_sent_only_while_someone_subscribes_it(ros_context, executor, tmp_path):
    driver = Driver(ros_context, executor)
    (tf_subscription,) = [s for s in driver.node.subscriptions if s.topic_name == '/tf']
    driver.node.destroy_subscription(tf_subscription)
    sim = start_sim(ros_context, executor, scenario=write_scenario(tmp_path))
    sent = []
    publish = sim._tf_pub.publish
    sim._tf_pub.publish = lambda msg: (sent.append(msg), publish(msg))
    spin_until(executor, lambda: len(driver.scans) >= 10, 10.0, '10 scans')
    assert sent == []  # no reader: not even built
    tfs = []
    driver.node.create_subscription(TFMessage, '/tf', tfs.append, 100)
    spin_until(executor, lambda: len(tfs) >= 3, 10.0, '/tf once it has a reader')
    stamps = {stamp_key(t.transforms[0].header.stamp) for t in tfs[:3]}

    def scans():
        return {stamp_key(s.header.stamp) for s in driver.scans}

    # each stamped like a scan (the executor takes messages as they come: a cycle's scan may follow its /tf)
    spin_until(executor, lambda: stamps <= scans(), 5.0, f'scans stamped {sorted(stamps - scans())}')
    assert len(sent) >= len(tfs)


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
    assert set(driver.episode_ids()) == {0}  # a process's first episode is number 0
    result = json.loads(result_path.read_text())
    assert result['episode'] == 0 and result['start'] == {'x': 0.0, 'y': 0.0, 'yaw': 0.0}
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


def test_a_stuck_status_ends_the_episode_and_sim_episode_says_so(ros_context, executor, tmp_path):
    # the controller gives up between two cycles: the end must still reach sim/episode's readers (a long-lived
    # stack's runner waits for it; the result file alone came only when a fresh sim_node exited)
    result_path = tmp_path / 'result.json'
    driver = Driver(ros_context, executor, policy=lambda scan: (0.5, 0.0))
    status_pub = driver.node.create_publisher(DiagnosticArray, '/vph/status', 10)
    sim = start_sim(ros_context, executor, scenario=write_scenario(tmp_path), result_path=str(result_path))
    spin_until(executor, lambda: len(driver.scans) >= 3, 15.0, 'three scans')
    stamp = stamp_to_sec(driver.scans[1].header.stamp)
    report = VphStatusReport(state=VphState.STUCK, stamp=stamp, free_distance=0.0, goal_distance=50.0)
    status_pub.publish(vph_status_to_msg(report, driver.scans[1].header.stamp))
    spin_until(executor, lambda: msg_to_episode(driver.episodes[-1])['status'] == 'stuck', 5.0, 'stuck on sim/episode')
    assert sim._done and json.loads(result_path.read_text())['outcome'] == 'stuck'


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


def test_in_real_time_the_episode_clock_starts_when_the_controller_is_connected(ros_context, executor, tmp_path):
    # a reader of /scan and /clock, but no /drive publisher yet: no scan, the clock does not run
    listener = rclpy.create_node('test_listener', context=ros_context)
    executor.add_node(listener)
    scans = []
    listener.create_subscription(LaserScan, '/scan', scans.append, qos_profile_sensor_data)
    start_sim(ros_context, executor, scenario=write_scenario(tmp_path), real_time_factor=4.0, startup_timeout=30.0)
    end = time.monotonic() + 1.0  # 4 s of sim time at the factor 4, had the clock started
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
    assert scans == []
    driver = Driver(ros_context, executor, answer=False)  # the controller connects
    spin_until(executor, lambda: len(driver.scans) >= 3, 5.0, 'scans once the controller is there')
    assert stamp_to_sec(driver.scans[0].header.stamp) == 0.0  # the episode began with it, at sim time 0


def destroy_with_executor(executor, nodes):
    """Shut ``executor`` down, then destroy ``nodes``: the EventsExecutor would still run queued callbacks of a
    destroyed node (``InvalidHandle``), so a run whose nodes go away gets an executor of its own.
    """
    for node in nodes:
        executor.remove_node(node)
    executor.shutdown()
    for node in nodes:
        node.destroy_node()


def deterministic_run(context, _executor, scenario):
    executor = node_executor(context=context)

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
    destroy_with_executor(executor, (sim, driver.node))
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
    assert not sim.set_parameters([Parameter('physics_dt', value=0.02)])[0].successful  # read-only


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


# --- new episodes on one node -------------------------------------------------------------------------------------


def steer_to_the_open_side(scan):
    """Steer towards the more open side: the trajectory depends on every (noisy) scan."""
    ranges = np.nan_to_num(np.array(scan.ranges), posinf=80.0)
    return 1.0, 0.4 * math.tanh(ranges[91:].mean() - ranges[:90].mean())


def odometry_values(odoms):
    """Stamp key -> (x, y, z, orientation z, w, v_x, v_y, yaw rate) of every odometry message."""
    values = {}
    for o in odoms:
        p, q, t = o.pose.pose.position, o.pose.pose.orientation, o.twist.twist
        values[stamp_key(o.header.stamp)] = (p.x, p.y, p.z, q.z, q.w, t.linear.x, t.linear.y, t.angular.z)
    return values


def episode_values(episodes, episode_id, until):
    """The /sim/episode values of episode ``episode_id`` up to sim time ``until`` [s], without the id."""
    values = [msg_to_episode(m) for m in episodes]
    return [
        {k: v for k, v in e.items() if k != 'episode'}
        for e in values
        if e['episode'] == episode_id and e['time'] <= until
    ]


NOISY_RUN = dict(laser_noise_std=0.05, seed=5)
CYCLES = 60  # compared laser periods: 3 s of sim time, /sim/episode at 0, 1 and 2 s


def record_first_episode(context, _executor, scenario):
    """A fresh sim_node's first CYCLES scans, their odometry and its /sim/episode values; the nodes destroyed."""
    executor = node_executor(context=context)
    driver = Driver(context, executor, policy=steer_to_the_open_side)
    sim = start_sim(context, executor, scenario=scenario, **NOISY_RUN)
    spin_until(executor, lambda: len(driver.scans) >= CYCLES, 15.0, f'{CYCLES} scans')
    scans = [np.array(s.ranges) for s in driver.scans[:CYCLES]]
    keys = [stamp_key(s.header.stamp) for s in driver.scans[:CYCLES]]
    spin_until(executor, lambda: set(keys) <= set(odometry_values(driver.odoms)), 5.0, 'their odometry')
    odometry = odometry_values(driver.odoms)
    episodes = episode_values(driver.episodes, 0, (CYCLES - 1) * PERIOD)
    destroy_with_executor(executor, (sim, driver.node))
    return scans, [odometry[k] for k in keys], episodes


def test_an_episode_after_a_reset_is_a_fresh_nodes_first_episode_bit_for_bit(ros_context, executor, tmp_path):
    scenario = write_scenario(tmp_path, start={'x': 0.0, 'y': 0.5, 'yaw': 0.2})
    fresh_scans, fresh_odometry, fresh_episodes = record_first_episode(ros_context, executor, scenario)
    assert len(fresh_episodes) >= 3 and abs(fresh_odometry[-1][1] - fresh_odometry[0][1]) > 0.05  # it did steer

    driver = Driver(ros_context, executor, policy=steer_to_the_open_side)
    sim = start_sim(ros_context, executor, scenario=scenario, **NOISY_RUN)
    spin_until(executor, lambda: len(driver.scans) >= 37, 15.0, 'the first episode under way')
    response = driver.reset()
    assert response.success and response.message.startswith('episode 1:')

    def second_episode_scans():
        return since_clock_jump(driver.scans, lambda s: s.header.stamp)

    spin_until(executor, lambda: len(second_episode_scans()) >= CYCLES, 15.0, f'{CYCLES} scans after the reset')
    scans = second_episode_scans()[:CYCLES]
    # the clock went back: the new episode's scans are stamped from 0, one laser period apart
    assert [stamp_to_sec(s.header.stamp) for s in scans] == pytest.approx(PERIOD * np.arange(CYCLES), abs=1e-9)
    assert all(np.array_equal(np.array(a.ranges), b) for a, b in zip(scans, fresh_scans, strict=True))
    keys = [stamp_key(s.header.stamp) for s in scans]
    spin_until(
        executor,
        lambda: set(keys) <= set(odometry_values(since_clock_jump(driver.odoms, lambda o: o.header.stamp))),
        5.0,
        'the odometry of those scans',
    )
    odometry = odometry_values(since_clock_jump(driver.odoms, lambda o: o.header.stamp))
    assert [odometry[k] for k in keys] == fresh_odometry
    spin_until(executor, lambda: max(driver.episode_ids()) == 1, 2.0, 'episode 1 on /sim/episode')
    assert episode_values(driver.episodes, 1, (CYCLES - 1) * PERIOD) == fresh_episodes
    assert driver.episode_ids()[0] == 0 and sorted(driver.episode_ids()) == driver.episode_ids()
    # the goal was republished, and it arrived before the new episode's first scan
    assert len(driver.goals) == 2 and driver.goals[0].pose == driver.goals[1].pose
    kinds = [kind for kind, msg in driver.events]
    first_new_scan = next(i for i, (kind, msg) in enumerate(driver.events) if msg is scans[0])
    assert kinds.index('goal', 1) < first_new_scan
    assert sim.result()['episode'] == 1


def test_setting_the_scenario_loads_it_and_keeps_an_identical_world(ros_context, executor, tmp_path):
    first = write_scenario(tmp_path)  # a wall across x = 8 (face at 7.9)
    (tmp_path / 'b').mkdir()
    (tmp_path / 'c').mkdir()
    wall_at_5 = {'obstacles': [{'type': 'wall', 'x1': 5.0, 'y1': -3.0, 'x2': 5.0, 'y2': 3.0, 'thickness': 0.2}]}
    second = write_scenario(tmp_path / 'b', world=wall_at_5, goal={'x': 20.0, 'y': 1.0, 'tolerance': 1.0})
    third = write_scenario(tmp_path / 'c', world=wall_at_5, start={'x': 1.0, 'y': 0.0, 'yaw': 0.0})
    driver = Driver(ros_context, executor, policy=lambda scan: (0.0, 0.0))  # at rest: the range ahead is fixed
    sim = start_sim(ros_context, executor, scenario=first)
    spin_until(executor, lambda: len(driver.scans) >= 5, 10.0, 'scans')
    assert driver.scans[-1].ranges[90] == pytest.approx(7.9 - MANTA.laser_x, abs=1e-3)

    assert sim.set_parameters([Parameter('scenario', value=second)])[0].successful
    assert sim.get_parameter('scenario').value == second
    spin_until(executor, lambda: 1 in driver.episode_ids(), 5.0, 'episode 1')
    spin_until(executor, lambda: len(since_clock_jump(driver.scans, lambda s: s.header.stamp)) >= 3, 10.0, 'scans')
    new = since_clock_jump(driver.scans, lambda s: s.header.stamp)
    assert stamp_to_sec(new[0].header.stamp) == 0.0
    assert all(s.ranges[90] == pytest.approx(4.9 - MANTA.laser_x, abs=1e-3) for s in new)  # the new wall
    assert (driver.goals[-1].pose.position.x, driver.goals[-1].pose.position.y) == (20.0, 1.0)
    world = sim.sim.world

    assert sim.set_parameters([Parameter('scenario', value=third)])[0].successful
    spin_until(executor, lambda: 2 in driver.episode_ids(), 5.0, 'episode 2')
    assert sim.sim.world is world  # the same obstacles: not rebuilt
    result = sim.result()
    assert (result['episode'], result['scenario_file'], result['start']['x']) == (2, third, 1.0)


def broken_scenarios(tmp_path):
    """(scenario parameter value, what the rejection must name besides the file)."""
    across_the_start = {'obstacles': [{'type': 'box', 'x': 0.3, 'y': 0.0, 'size_x': 0.2, 'size_y': 2.0}]}
    return [
        (write_scenario(tmp_path / 'value', time_limit='soon'), "field 'time_limit'"),
        (write_scenario(tmp_path / 'missing', start=None), "field 'start'"),
        (str(tmp_path / 'no_such.yaml'), 'cannot read scenario file'),
        (write_scenario(tmp_path / 'blocked', world=across_the_start), "field 'start'"),
    ]


@pytest.mark.parametrize('case', [0, 1, 2, 3], ids=['bad_value', 'missing_field', 'no_file', 'start_in_obstacle'])
def test_a_scenario_that_fails_to_load_leaves_the_previous_world_running(ros_context, executor, tmp_path, case):
    for folder in ('value', 'missing', 'blocked', 'good', 'other'):
        (tmp_path / folder).mkdir()
    good = write_scenario(tmp_path / 'good')
    bad, field = broken_scenarios(tmp_path)[case]
    driver = Driver(ros_context, executor, policy=lambda scan: (0.0, 0.0))
    sim = start_sim(ros_context, executor, scenario=good)
    spin_until(executor, lambda: len(driver.scans) >= 5, 10.0, 'scans')

    result = sim.set_parameters([Parameter('scenario', value=bad)])[0]
    assert not result.successful
    assert bad in result.reason and field in result.reason and "parameter 'scenario'" in result.reason
    assert sim.get_parameter('scenario').value == good
    spin_until(executor, lambda: driver.sim_values().get('scenario_load_failures') == '1', 5.0, 'the failure reported')
    status = driver.sim_status()
    assert status.level == DiagnosticStatus.WARN and bad in status.message and field in status.message
    assert bad in driver.sim_values()['last_rejection']
    # the episode goes on in the previous world, without a reset
    count = len(driver.scans)
    spin_until(executor, lambda: len(driver.scans) >= count + 5, 5.0, 'more scans')
    stamps = [stamp_to_sec(s.header.stamp) for s in driver.scans]
    assert stamps == sorted(stamps) and set(driver.episode_ids()) == {0}
    assert driver.scans[-1].ranges[90] == pytest.approx(7.9 - MANTA.laser_x, abs=1e-3)
    # and it still loads a good one
    assert sim.set_parameters([Parameter('scenario', value=write_scenario(tmp_path / 'other'))])[0].successful
    spin_until(executor, lambda: 1 in driver.episode_ids(), 5.0, 'episode 1')


def test_initialpose_in_another_frame_or_in_an_obstacle_is_rejected_and_counted(ros_context, executor, tmp_path):
    driver = Driver(ros_context, executor, policy=lambda scan: (0.0, 0.0))
    sim = start_sim(ros_context, executor, scenario=write_scenario(tmp_path))  # wall x in [7.9, 8.1], |y| <= 3
    spin_until(executor, lambda: len(driver.scans) >= 3, 10.0, 'scans')
    driver.publish_initialpose(2.0, 1.0, 0.0, frame='map')
    spin_until(executor, lambda: driver.sim_values().get('initialpose_rejected') == '1', 5.0, 'a rejection')
    assert "'map'" in driver.sim_values()['last_rejection'] and driver.sim_status().level == DiagnosticStatus.WARN
    driver.publish_initialpose(7.5, 0.0, 0.0)  # the body reaches 0.75 m ahead of base_link: into the wall
    spin_until(executor, lambda: driver.sim_values().get('initialpose_rejected') == '2', 5.0, 'a second rejection')
    assert 'touches an obstacle' in driver.sim_values()['last_rejection']
    assert set(driver.episode_ids()) == {0} and sim.sim.start == sim.sim.scenario.start

    # a valid pose: a new episode from it, the clock from 0; facing +y, the first beam (to the right, +x) meets
    # the wall's face at x = 7.9
    driver.publish_initialpose(2.0, 1.0, math.pi / 2)
    spin_until(executor, lambda: 1 in driver.episode_ids(), 5.0, 'episode 1')
    spin_until(executor, lambda: len(since_clock_jump(driver.scans, lambda s: s.header.stamp)) >= 3, 10.0, 'scans')
    first = since_clock_jump(driver.scans, lambda s: s.header.stamp)[0]
    odom = since_clock_jump(driver.odoms, lambda o: o.header.stamp)[0]
    assert stamp_to_sec(first.header.stamp) == 0.0 and stamp_to_sec(odom.header.stamp) == 0.0
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == pytest.approx((2.0, 1.0), abs=1e-6)
    assert quaternion_to_yaw(odom.pose.pose.orientation) == pytest.approx(math.pi / 2, abs=1e-6)
    assert first.ranges[0] == pytest.approx(7.9 - 2.0, abs=1e-3)
    # a reset restarts the current episode: from the initial pose, not the scenario's start
    assert driver.reset().success
    assert (sim.sim.start.x, sim.sim.start.y, sim.episode_id) == (2.0, 1.0, 2)


def test_the_first_scan_waits_for_the_episode_subscribers(ros_context, executor, tmp_path):
    # the runner's monitor must have matched /sim/episode before the episode runs, or it learns of a short
    # episode's end late: with 2 subscribers required, the driver's alone holds the start
    driver = Driver(ros_context, executor)
    start_sim(ros_context, executor, scenario=write_scenario(tmp_path), min_episode_subscribers=2)
    spin_until(executor, lambda: driver.drive_pub.get_subscription_count() > 0, 5.0, 'the /drive reader')
    deadline = time.monotonic() + 1.0
    spin_until(executor, lambda: time.monotonic() > deadline, 2.0)
    assert driver.scans == []
    monitor = rclpy.create_node('episode_monitor', context=ros_context)
    executor.add_node(monitor)
    monitor.create_subscription(DiagnosticArray, '/sim/episode', lambda msg: None, EPISODES)
    spin_until(executor, lambda: len(driver.scans) >= 3, 5.0, 'scans once the second subscriber matched')


def test_drive_commands_before_an_episodes_first_scan_are_dropped(ros_context, executor, tmp_path):
    driver = Driver(ros_context, executor, answer=False)
    # waits for 5 scan readers that never come, then starts after startup_timeout
    sim = start_sim(
        ros_context,
        executor,
        scenario=write_scenario(tmp_path),
        min_scan_subscribers=5,
        startup_timeout=1.0,
        lockstep_timeout=0.02,
    )
    spin_until(executor, lambda: driver.drive_pub.get_subscription_count() > 0, 5.0, 'the /drive reader')
    command = AckermannDriveStamped()
    command.drive.speed = 1.0
    for _ in range(3):
        driver.drive_pub.publish(command)
    spin_until(executor, lambda: len(driver.scans) >= 40, 10.0, 'scans after the start')
    assert sim.commands_before_first_scan == 3
    assert all(abs(o.pose.pose.position.x) < 1e-3 for o in driver.odoms)  # 1 m/s would have moved it 1 m by now


def test_a_reset_after_the_episode_ended_runs_it_again(ros_context, executor, tmp_path):
    scenario = write_scenario(tmp_path, world={}, goal={'x': 3.0, 'y': 0.0, 'tolerance': 0.5})
    driver = Driver(ros_context, executor, policy=lambda scan: (1.0, 0.0))
    start_sim(ros_context, executor, scenario=scenario)

    def ended(episode_id):
        return [
            e for e in map(msg_to_episode, driver.episodes) if e['episode'] == episode_id and e['status'] != 'running'
        ]

    spin_until(executor, lambda: ended(0), 15.0, 'the first episode to end')
    assert driver.reset().success
    spin_until(executor, lambda: ended(1), 15.0, 'the second episode to end')
    first, second = ended(0)[-1], ended(1)[-1]
    # the body's front (0.75 m ahead) within 0.5 m of (3, 0): base_link at 1.75 m, 1 s of ramp (0.5 m) then 1.25 s
    assert first['status'] == 'reached' and first['time'] == pytest.approx(2.25, abs=0.03)
    assert {**first, 'episode': 1} == second
