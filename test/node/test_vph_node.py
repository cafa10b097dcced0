"""vph_node with rclpy executors: scans, odometry and goals in; status, heading, histogram, markers and
diagnostics out. Expected values come from the geometry of the scene; time is simulated (/clock) so that stamps
and staleness are exact.
"""

import math
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import Marker, MarkerArray

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.status import VphState
from vphmpc_ros.core.time_sanity import EpisodeTrigger
from vphmpc_ros.nodes.vph_node import LASER_FRAME_SPEC, VEHICLE_SPEC, VphNode, param_specs
from vphmpc_ros.ros.conversions import msg_to_vph_status, quaternion_to_yaw, sec_to_stamp, stamp_key, yaw_to_quaternion
from vphmpc_ros.ros.processes import python_module_command, spin_until

ROOT = Path(__file__).resolve().parents[2]
LASER_X = 0.75  # [m] manta.yaml
RADIUS = 0.503  # [m] default R for the manta: √(0.9² + 0.45²)/2
RANGE_MAX = 30.0  # [m]
BASE = (1.0, 2.0, 0.5)  # [m, m, rad] base_link in odom
T0 = 100.0  # [s] sim time of the scene
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def laser_position():
    x, y, yaw = BASE
    return x + LASER_X * math.cos(yaw), y + LASER_X * math.sin(yaw)


def goal_at(bearing, distance):
    """The odom-frame goal seen from the laser at ``bearing`` [rad, vehicle frame] and ``distance`` [m]."""
    lx, ly = laser_position()
    heading = BASE[2] + bearing
    return lx + distance * math.cos(heading), ly + distance * math.sin(heading)


def scan_msg(t, ranges, range_min=0.0, range_max=RANGE_MAX):
    msg = LaserScan()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = 'laser'
    msg.angle_min, msg.angle_max, msg.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 180
    msg.range_min, msg.range_max = range_min, range_max
    msg.ranges = np.asarray(ranges, dtype=np.float32).tolist()
    return msg


def odom_msg(t, x=BASE[0], y=BASE[1], yaw=BASE[2], speed=0.0, frame='odom'):
    msg = Odometry()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id, msg.child_frame_id = frame, 'base_link'
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation = yaw_to_quaternion(yaw)
    msg.twist.twist.linear.x = speed
    return msg


def goal_msg(x, y, frame='odom'):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = 1.0
    return msg


FREE = np.full(181, np.inf)


class Harness:
    """vph_node under test plus one node that plays the simulator and listens to everything vph_node says."""

    def __init__(self, context, executor, **overrides):
        params = [Parameter('use_sim_time', value=True)]
        # the scene geometry of these tests is measured from the laser: P_r = the laser unless a test says otherwise
        overrides = {'origin_offset': 0.0, **overrides}
        params += [Parameter(k, value=v) for k, v in overrides.items()]
        self.vph = VphNode(context=context, parameter_overrides=params)
        self.node = rclpy.create_node('fake_sim', context=context)
        self.executor = executor
        executor.add_node(self.vph)
        executor.add_node(self.node)
        self.clock_pub = self.node.create_publisher(Clock, '/clock', 10)
        self.scan_pub = self.node.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
        self.odom_pub = self.node.create_publisher(Odometry, '/odom', 10)
        self.goal_pub = self.node.create_publisher(PoseStamped, '/goal_pose', LATCHED)
        self.statuses, self.headings, self.histograms, self.markers, self.diagnostics = [], [], [], [], []
        self.node.create_subscription(DiagnosticArray, '/vph/status', self.statuses.append, 10)
        self.node.create_subscription(PoseStamped, '/vph/desired_heading', self.headings.append, 10)
        self.node.create_subscription(LaserScan, '/vph/histogram', self.histograms.append, qos_profile_sensor_data)
        self.node.create_subscription(MarkerArray, '/vph/markers', self.markers.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        # the order in which vph_node publishes, recorded at the source: (kind, stamp key)
        self.published = []
        for kind, pub in (('status', self.vph._status_pub), ('heading', self.vph._heading_pub)):
            original = pub.publish
            pub.publish = lambda msg, kind=kind, original=original: (
                self.published.append((kind, stamp_key(msg.header.stamp))),
                original(msg),
            )
        self.set_time(T0)
        spin_until(
            executor,
            lambda: self.scan_pub.get_subscription_count() > 0
            and self.odom_pub.get_subscription_count() > 0
            and self.node.count_publishers('/vph/status') > 0,
            5.0,
            'discovery',
        )

    def spin(self, predicate, what, timeout=5.0):
        spin_until(self.executor, predicate, timeout, what)

    def spin_for(self, seconds):
        deadline = self.node.get_clock().now().nanoseconds + int(seconds * 1e9)  # fake_sim runs on wall time
        spin_until(self.executor, lambda: self.node.get_clock().now().nanoseconds > deadline, seconds + 5.0)

    def set_time(self, t):
        """Publish /clock = t until vph_node's clock reads it."""
        target = int(round(t * 1e9))

        def arrived():
            self.clock_pub.publish(Clock(clock=sec_to_stamp(t)))
            return self.vph.get_clock().now().nanoseconds == target

        self.spin(arrived, f'vph_node clock at {t} s')

    def send_odom(self, **kwargs):
        before, bad = self.vph._odom_wait.odometry.newest, self.vph._counters.bad_odometry
        self.odom_pub.publish(odom_msg(**kwargs))
        self.spin(
            lambda: self.vph._odom_wait.odometry.newest is not before or self.vph._counters.bad_odometry > bad,
            'odometry received',
        )

    def send_goal(self, x, y, frame='odom'):
        before = self.vph._goal
        self.goal_pub.publish(goal_msg(x, y, frame))
        self.spin(lambda: self.vph._goal is not before, 'goal received')

    def statuses_at(self, t):
        key = stamp_key(sec_to_stamp(t))
        return [msg_to_vph_status(m) for m in self.statuses if stamp_key(m.header.stamp) == key]

    def scan(self, t, ranges=FREE, **kwargs):
        """Send one scan stamped ``t`` and return the one status that answers it."""
        self.scan_pub.publish(scan_msg(t, ranges, **kwargs))
        self.spin(lambda: self.statuses_at(t), f'the status of the scan at {t} s')
        self.spin_for(0.2)  # anything else it would have sent (a heading) arrives by then
        reports = self.statuses_at(t)
        assert len(reports) == 1
        return reports[0]

    def headings_at(self, t):
        key = stamp_key(sec_to_stamp(t))
        return [m for m in self.headings if stamp_key(m.header.stamp) == key]


@pytest.fixture
def harness(ros_context, executor):
    return Harness(ros_context, executor)


def test_free_scan_gives_the_goal_heading_with_the_scan_stamp(harness):
    # the wiring test: scan, odometry and goal in; status, heading, histogram and markers out. The scan's own
    # odometry (T0 + 0.05 s) never comes: it goes with odom(T0) once the odometry-wait timer fires (the rule:
    # test/unit/test_stamp_sync.py). Nothing in view, goal 20 deg left of the laser: VPH+ picks the 20 deg beam
    # (module tests), which is yaw + 20 deg in odom, published at base_link's position
    bearing = math.radians(20.0)
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(bearing, 6.0))
    t = T0 + 0.05
    report = harness.scan(t)
    assert report.state is VphState.OK
    assert report.goal_bearing == pytest.approx(bearing, abs=1e-9)
    assert report.goal_distance == pytest.approx(6.0)
    assert report.desired_heading == pytest.approx(BASE[2] + bearing, abs=1e-6)
    assert report.free_distance == pytest.approx(RANGE_MAX - RADIUS, abs=1e-4)
    headings = harness.headings_at(t)
    assert len(headings) == 1
    pose = headings[0]
    assert pose.header.frame_id == 'odom'
    assert (pose.pose.position.x, pose.pose.position.y) == (pytest.approx(BASE[0]), pytest.approx(BASE[1]))
    assert quaternion_to_yaw(pose.pose.orientation) == pytest.approx(BASE[2] + bearing, abs=1e-6)
    assert [kind for kind, key in harness.published if key == stamp_key(sec_to_stamp(t))] == ['status', 'heading']

    harness.spin(lambda: harness.histograms and harness.markers, 'histogram and markers')
    histogram = harness.histograms[-1]
    assert stamp_key(histogram.header.stamp) == stamp_key(sec_to_stamp(t))
    assert histogram.header.frame_id == 'laser' and len(histogram.ranges) == 181
    np.testing.assert_allclose(histogram.ranges, RANGE_MAX - RADIUS, atol=1e-4)
    # C at the chosen beam: L / (k1·0 + k2·20° + k3) with the defaults L = 5, k2 = k3 = 0.5
    assert int(np.argmax(histogram.intensities)) == 110
    assert histogram.intensities[110] == pytest.approx(5.0 / (0.5 * bearing + 0.5), rel=1e-6)
    markers = harness.markers[-1].markers
    assert markers[0].action == Marker.DELETEALL
    arrow = markers[-1]
    assert arrow.type == Marker.ARROW and arrow.header.frame_id == 'laser'
    tip = arrow.points[1]
    assert math.atan2(tip.y, tip.x) == pytest.approx(bearing, abs=1e-6)
    assert math.hypot(tip.x, tip.y) == pytest.approx(5.0)  # min(D, L)


def test_a_goal_that_arrives_with_the_first_scan_is_used_for_it(harness):
    # a loaded machine at the start of a lock-step run: the latched goal and the first scan are both waiting when
    # vph_node wakes; it takes the goal first (subscription order), so the scan gets a direction, not no_goal
    t = T0 + 0.05
    harness.send_odom(t=t)
    harness.goal_pub.publish(goal_msg(*goal_at(0.0, 6.0)))
    harness.scan_pub.publish(scan_msg(t, FREE))
    time.sleep(0.3)  # both delivered before the executor looks
    harness.spin(lambda: harness.statuses_at(t), 'the status of the first scan')
    assert harness.statuses_at(t)[0].state is VphState.OK


def test_no_goal_no_odometry_blocked_and_goal_reached_publish_no_heading(harness):
    harness.send_odom(t=T0)
    assert harness.scan(T0 + 0.01).state is VphState.NO_GOAL
    harness.send_goal(*goal_at(0.0, 5.0))
    # surrounded at 0.4 m: D = max(0.4 − R, 0) = 0 on every beam, nothing exceeds D_safe
    report = harness.scan(T0 + 0.02, ranges=np.full(181, 0.4))
    assert report.state is VphState.BLOCKED and report.free_distance == 0.0
    assert report.goal_distance == pytest.approx(5.0)
    harness.send_goal(*goal_at(0.0, 0.1))  # within the 0.25 m goal tolerance
    reached = harness.scan(T0 + 0.03)
    assert reached.state is VphState.GOAL_REACHED
    assert harness.statuses[-1].status[0].level == DiagnosticStatus.OK
    # the newest odometry (T0) is 1 s older than this scan: more than odom_timeout (0.5 s)
    harness.set_time(T0 + 0.6)  # else the scan would be 1 s ahead of the clock: clock_ahead (0.4 s is within 0.5 s)
    assert harness.scan(T0 + 1.0).state is VphState.NO_ODOM
    assert harness.statuses[-1].status[0].level == DiagnosticStatus.WARN
    assert harness.headings == []
    assert 'heading' not in [kind for kind, _ in harness.published]


def test_no_odometry_yet(harness):
    harness.send_goal(*goal_at(0.0, 5.0))
    report = harness.scan(T0)
    assert report.state is VphState.NO_ODOM
    assert math.isnan(report.goal_distance) and math.isnan(report.desired_heading)
    assert harness.headings == []


def test_bad_odometry_and_goals_in_another_frame_are_not_used(harness):
    harness.send_odom(t=T0, x=math.nan)
    assert harness.vph._counters.bad_odometry == 1
    harness.send_goal(*goal_at(0.0, 5.0), frame='map')
    assert harness.scan(T0).state is VphState.NO_ODOM
    harness.send_odom(t=T0)
    assert harness.scan(T0 + 0.01).state is VphState.NO_GOAL  # the goal is in 'map', odometry in 'odom'
    assert harness.headings == []


VOLATILE = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


@pytest.mark.parametrize('qos', [VOLATILE, LATCHED], ids=['volatile', 'latched'])
def test_a_goal_sent_once_by_a_volatile_or_a_latched_publisher_is_followed(harness, qos):
    # RViz's 2D Goal Pose and `ros2 topic pub --once` publish volatile, the simulator latched: either, sent once,
    # gives a direction towards it (30 deg right of the laser, nothing in view: the -30 deg beam)
    publisher = harness.node.create_publisher(PoseStamped, '/goal_pose', qos)
    harness.spin(lambda: publisher.get_subscription_count() >= 1, 'the goal publisher matched')
    harness.send_odom(t=T0)
    publisher.publish(goal_msg(*goal_at(math.radians(-30.0), 6.0)))
    harness.spin(lambda: harness.vph._goal is not None, 'the goal taken')
    report = harness.scan(T0 + 0.01)
    assert report.state is VphState.OK
    assert report.desired_heading == pytest.approx(BASE[2] - math.radians(30.0), abs=1e-6)


def test_a_latched_goal_reaches_both_subscriptions_and_is_taken_once(harness):
    harness.send_goal(*goal_at(0.0, 6.0))
    samples = harness.vph._goal_copies
    harness.spin(lambda: samples.duplicates == 1, 'the second copy of the latched goal')
    harness.spin_for(0.2)
    assert samples.duplicates == 1


def test_a_goal_latched_before_the_node_started_is_taken(ros_context, executor):
    # the simulator's goal, published before vph_node exists: only the transient-local subscription gets it
    early = rclpy.create_node('early_sim', context=ros_context)
    executor.add_node(early)
    early.create_publisher(PoseStamped, '/goal_pose', LATCHED).publish(goal_msg(*goal_at(0.0, 6.0)))
    harness = Harness(ros_context, executor)
    harness.spin(lambda: harness.vph._goal is not None, 'the latched goal')
    harness.send_odom(t=T0)
    assert harness.scan(T0 + 0.01).state is VphState.OK


def test_a_goal_in_another_frame_stops_the_vehicle_until_one_in_odom_arrives(harness):
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 5.0))
    assert harness.scan(T0 + 0.01).state is VphState.OK
    harness.send_goal(*goal_at(0.0, 8.0), frame='map')
    assert harness.vph._counters.bad_goals == 1
    # not the previous goal: its sender meant to replace it
    assert harness.scan(T0 + 0.02).state is VphState.NO_GOAL
    harness.send_goal(*goal_at(0.0, 8.0))
    report = harness.scan(T0 + 0.03)
    assert report.state is VphState.OK and report.goal_distance == pytest.approx(8.0)


def test_stale_scan_gets_scan_stale_with_its_own_stamp(harness):
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 5.0))
    report = harness.scan(T0 - 0.6)  # 0.6 s old on arrival, scan_timeout 0.5 s
    assert report.state is VphState.SCAN_STALE
    assert harness.headings == []


def test_no_scan_for_scan_timeout_of_sim_time_publishes_scan_stale(harness):
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 5.0))
    assert harness.scan(T0).state is VphState.OK
    count = len(harness.statuses)
    harness.spin_for(0.6)  # wall time passes, sim time stands still: not stale
    harness.set_time(T0 + 0.3)
    harness.spin_for(0.3)
    assert len(harness.statuses) == count
    harness.set_time(T0 + 0.6)  # 0.6 s of sim time without a scan > scan_timeout
    harness.spin(lambda: len(harness.statuses) > count, 'a scan_stale status')
    stale = msg_to_vph_status(harness.statuses[-1])
    assert stale.state is VphState.SCAN_STALE
    assert stale.stamp == pytest.approx(T0 + 0.6)


def test_malformed_scan_brakes_and_is_counted(harness):
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 5.0))
    report = harness.scan(T0, range_min=5.0, range_max=1.0)  # range_max below range_min
    assert report.state is VphState.BAD_SCAN and report.reason.startswith('range_max')
    assert harness.vph._counters.bad_scans == 1
    assert harness.scan(T0 + 0.01).state is VphState.OK  # and the next good scan is used


def test_diagnostics_report_state_and_compute_time(ros_context, executor):
    h = Harness(ros_context, executor, diagnostic_period=0.1)
    h.send_odom(t=T0)
    h.send_goal(*goal_at(0.0, 5.0))
    h.scan(T0)
    h.diagnostics.clear()
    h.set_time(T0 + 0.15)
    h.spin(lambda: h.diagnostics, '/diagnostics')
    status = h.diagnostics[-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.name == 'vph_node: VPH+' and status.level == DiagnosticStatus.OK and status.message == 'ok'
    assert values['state'] == 'ok' and int(values['scans']) == 1 and int(values['reports_ok']) == 1
    assert int(values['beams']) == 181
    assert 0.0 < float(values['compute_time_mean_ms']) < 1000.0
    # the episode's percentiles, under mpc_node's keys: one scan, so its time is the last, the p50 and the p99
    assert int(values['compute_samples']) == 1 and values['episode_state'] == 'running'
    last = float(values['compute_time_ms'])
    assert float(values['compute_time_p50_ms']) == float(values['compute_time_p99_ms']) == last
    assert last == pytest.approx(float(values['compute_time_mean_ms']), rel=1e-6)


def test_run_time_parameters_are_validated_and_applied(harness):
    result = harness.vph.set_parameters([Parameter('k2', value=2.0)])[0]
    assert not result.successful and "'k1'" in result.reason
    result = harness.vph.set_parameters([Parameter('window_radius', value=-1.0)])[0]
    assert not result.successful and 'window_radius' in result.reason
    result = harness.vph.set_parameters([Parameter('variant', value='literal')])[0]
    assert not result.successful and "'variant'" in result.reason
    assert harness.vph.set_parameters([Parameter('variant', value='paper')])[0].successful
    assert harness.vph.set_parameters([Parameter('robot_radius', value=0.8)])[0].successful
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 5.0))
    assert harness.scan(T0).free_distance == pytest.approx(RANGE_MAX - 0.8, abs=1e-4)  # D = range_max − R


def test_config_file_is_read_and_complete(ros_context, executor):
    path = ROOT / 'config' / 'vph.yaml'
    node = VphNode(context=ros_context, cli_args=['--ros-args', '--params-file', str(path)])
    executor.add_node(node)
    values = yaml.safe_load(path.read_text())['vph_node']['ros__parameters']
    declared = {spec.name for spec in [VEHICLE_SPEC, LASER_FRAME_SPEC, *param_specs(node._vehicle)]}
    # every parameter of the file is declared, and every declared one is in the file
    assert set(values) <= declared
    assert declared - set(values) == {'robot_radius', 'brake_deceleration', 'origin_offset', 'strip_half_width'}
    for name, value in values.items():
        assert node.get_parameter(name).value == value, name
    # defaults from the vehicle: the circle around the manta's 0.9 m x 0.45 m body, its max_deceleration
    assert node.get_parameter('robot_radius').value == pytest.approx(RADIUS)
    assert node.get_parameter('brake_deceleration').value == pytest.approx(2.0)
    # P_r at the body centre: laser 0.75 m ahead of the rear axle, body from -0.15 m to 0.75 m, centre at 0.3 m
    assert node.get_parameter('origin_offset').value == pytest.approx(0.45)
    # beyond the paper: the body's strip, half the 0.45 m width + 0.05 m, used (guards and body_strip on)
    assert node.get_parameter('strip_half_width').value == pytest.approx(0.275)
    assert node._settings.vph.strip_half_width == pytest.approx(0.275)
    assert node._settings.vph.robot_radius == pytest.approx(RADIUS)  # R itself stays the paper's


def test_the_body_strip_is_a_guard_of_vphmpc_only(ros_context, executor):
    # vphmpc-run sets guards false but for vphmpc: then VPH+ is the paper's, with no narrower strip
    node = VphNode(context=ros_context, parameter_overrides=[Parameter('guards', value=False)])
    executor.add_node(node)
    assert node._settings.vph.strip_half_width is None
    assert node.set_parameters([Parameter('guards', value=True)])[0].successful
    assert node._settings.vph.strip_half_width == pytest.approx(0.275)
    assert node.set_parameters([Parameter('body_strip', value=False)])[0].successful
    assert node._settings.vph.strip_half_width is None


def test_vehicle_gives_laser_position_and_defaults(ros_context, executor):
    node = VphNode(context=ros_context, parameter_overrides=[Parameter('vehicle', value='f1tenth')])
    executor.add_node(node)
    # F1TENTH: 0.58 m x 0.31 m body, max_deceleration 4 m/s², laser 0.275 m ahead of base_link
    assert node.get_parameter('robot_radius').value == pytest.approx(0.5 * math.hypot(0.58, 0.31), abs=5e-4)
    assert node.get_parameter('brake_deceleration').value == pytest.approx(4.0)
    assert node._vehicle.laser_x == pytest.approx(0.275)
    # body from -0.125 m to 0.455 m: centre 0.165 m, 0.11 m behind the laser
    assert node.get_parameter('origin_offset').value == pytest.approx(0.11)
    assert node.get_parameter('strip_half_width').value == pytest.approx(0.31 / 2 + 0.05)


def test_invalid_parameter_at_start_up_exits_with_a_message(node_processes):
    proc = node_processes('vph_bad', python_module_command('vphmpc_ros.nodes.vph_node', '--ros-args', '-p', 'k2:=2.0'))
    assert proc.popen.wait(timeout=30) == 2
    log = proc.log()
    assert "'k1' must be greater than 'k2'" in log
    assert 'Traceback' not in log


def test_an_override_of_an_undeclared_parameter_exits_with_a_message(node_processes, tmp_path):
    # ROS would ignore it without a word: a misspelt parameter (k_prevoius) must not pass unseen
    params = tmp_path / 'vph.yaml'
    params.write_text('vph_node:\n  ros__parameters:\n    k_prevoius: 0.5\n')
    cmd = python_module_command('vphmpc_ros.nodes.vph_node', '--ros-args', '--params-file', str(params))
    proc = node_processes('vph_typo', cmd)
    assert proc.popen.wait(timeout=30) == 2
    log = proc.log()
    assert "invalid configuration: parameter 'k_prevoius': not a parameter of vph_node" in log
    assert 'Traceback' not in log


def test_node_process_stops_cleanly_on_sigint(node_processes):
    proc = node_processes('vph', python_module_command('vphmpc_ros.nodes.vph_node'))
    end = time.monotonic() + 30.0
    while 'vehicle manta' not in proc.log():
        assert proc.returncode is None, proc.log()
        assert time.monotonic() < end, 'vph_node did not start'
        time.sleep(0.05)
    assert proc.stop() == 0
    assert 'Traceback' not in proc.log_path.read_text()


def test_scan_conversion_and_histogram_keep_unknown_beams():
    from vphmpc_ros.core.vph import VphParams, compute_direction
    from vphmpc_ros.ros.conversions import laser_scan_to_polar, vph_histogram_to_msg, vph_markers_to_msg

    ranges = np.full(181, np.inf)
    ranges[90] = np.nan
    ranges[20:30] = 2.0  # an isolated block, free on both sides: concave
    msg = scan_msg(T0, ranges, range_min=0.1)
    scan = laser_scan_to_polar(msg)
    np.testing.assert_allclose(scan.angles, np.radians(np.arange(-90.0, 91.0)), atol=1e-6)
    assert (scan.range_min, scan.range_max) == (pytest.approx(0.1), RANGE_MAX)
    result = compute_direction(
        scan.ranges, scan.angles, 0.0, 10.0, 0.0, VphParams(), range_min=scan.range_min, range_max=scan.range_max
    )
    histogram = vph_histogram_to_msg(result, msg)
    assert math.isnan(histogram.ranges[90]) and histogram.intensities[90] == 0.0
    assert histogram.angle_increment == msg.angle_increment and histogram.header.frame_id == 'laser'
    markers = vph_markers_to_msg(result, scan.angles, msg.header, 5.0).markers
    blocks = [m for m in markers if m.ns == 'vph_blocks']
    assert len(blocks) == len(result.blocks) >= 1
    block = next(m for m, (first, _) in zip(blocks, result.blocks) if first <= 25)
    assert (block.color.r, block.color.g) == (pytest.approx(0.9), pytest.approx(0.1))  # concave: red


def test_directions_are_planned_from_the_body_centre_by_default(ros_context, executor):
    # P_r 0.45 m behind the laser (manta). Goal 5 m straight left of the laser: from P_r it lies at
    # atan2(5, 0.45) = 84.86 deg, 5.020 m away; with nothing in view that is the chosen direction (the beam nearest
    # to it), so the heading in odom is the base yaw plus that bearing.
    harness = Harness(ros_context, executor, origin_offset=0.45)
    harness.send_goal(*goal_at(math.pi / 2, 5.0))
    harness.send_odom(t=T0)
    report = harness.scan(T0)
    assert report.state is VphState.OK
    assert report.goal_bearing == pytest.approx(math.atan2(5.0, 0.45), abs=1e-6)
    assert report.goal_distance == pytest.approx(math.hypot(5.0, 0.45), abs=1e-6)
    assert report.desired_heading == pytest.approx(wrap_angle(BASE[2] + math.atan2(5.0, 0.45)), abs=math.radians(1.0))


# --- time sanity and episodes (core/time_sanity.py) ---------------------------------------------------------------


def episode_msg(episode_id, status='RUNNING'):
    """/sim/episode as sim_node builds it (``status``: an EpisodeStatus name)."""
    from vphmpc_sim.conversions import episode_to_msg
    from vphmpc_sim.episode import EpisodeState, EpisodeStatus

    state = EpisodeState(EpisodeStatus[status], 0.0, 0.0, 0, math.inf)
    return episode_to_msg(state, sec_to_stamp(0.0), episode_id)


def test_the_end_of_an_episode_is_reported_at_once_with_its_compute_times(ros_context, executor):
    # the runner waits for this report (and mpc_node's): an episode can end before the periodic one (here 60 s)
    h = Harness(ros_context, executor, diagnostic_period=60.0)
    episode_pub = h.node.create_publisher(DiagnosticArray, '/sim/episode', LATCHED)
    episode_pub.publish(episode_msg(3))
    h.spin(lambda: h.vph._episodes.episode_id == 3, 'episode 3 seen')
    h.send_odom(t=T0)
    h.send_goal(*goal_at(0.0, 5.0))
    assert h.scan(T0).state is VphState.OK and h.scan(T0 + 0.05).state is VphState.OK
    h.diagnostics.clear()
    episode_pub.publish(episode_msg(3, 'REACHED'))
    h.spin(lambda: h.diagnostics, 'a report at the end')
    values = {kv.key: kv.value for kv in h.diagnostics[-1].status[0].values}
    assert (values['episode'], values['episode_state'], values['compute_samples']) == ('3', 'reached', '2')
    assert float(values['compute_time_p50_ms']) <= float(values['compute_time_p99_ms'])


@pytest.mark.parametrize('ahead', [5.0, 3600.0])  # [s]
def test_scans_and_odometry_stamped_ahead_of_the_clock_are_rejected_and_block_nothing(harness, ahead):
    harness.send_goal(*goal_at(0.0, 5.0))
    counters = harness.vph._counters
    harness.odom_pub.publish(odom_msg(T0 + ahead))
    harness.spin(lambda: counters.clock_ahead_odometry == 1, 'the odometry ahead counted')
    # kept, it would have been the odometry of this scan (the oldest there is): rejected, there is none
    assert harness.scan(T0).state is VphState.NO_ODOM
    harness.send_odom(t=T0)
    harness.set_time(T0 + 0.1)
    harness.scan_pub.publish(scan_msg(T0 + ahead, FREE))
    harness.spin(lambda: harness.statuses_at(T0 + 0.1), 'the answer to the scan ahead, stamped now')
    assert [r.state for r in harness.statuses_at(T0 + 0.1)] == [VphState.CLOCK_AHEAD]
    assert harness.statuses_at(T0 + ahead) == [] and harness.headings == []
    assert counters.clock_ahead_scans == 1
    # and the next scan, stamped right, is used as if nothing had happened
    assert harness.scan(T0 + 0.11).state is VphState.OK


def test_a_backward_clock_jump_begins_a_new_episode_keeping_the_goal(harness):
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 5.0))
    assert harness.scan(T0).state is VphState.OK
    t1 = 50.0  # [s] the clock jumps back 50 s (a simulator reset, a bag in a loop)
    harness.set_time(t1)
    # the odometry of T0 is gone: kept, it would have served this scan (the oldest there is)
    assert harness.scan(t1).state is VphState.NO_ODOM
    assert harness.vph._episodes.triggers == {EpisodeTrigger.CLOCK_BACK: 1, EpisodeTrigger.NEW_EPISODE: 0}
    counters = harness.vph._counters
    assert counters.scans == 1 and counters.states[VphState.OK] == 0  # the counters began again
    harness.send_odom(t=t1)
    assert harness.scan(t1 + 0.01).state is VphState.OK  # the goal stayed


def test_a_new_episode_id_drops_the_state_but_not_the_first_id_seen(harness):
    episode_pub = harness.node.create_publisher(DiagnosticArray, '/sim/episode', LATCHED)
    episode_pub.publish(episode_msg(0))
    harness.spin(lambda: harness.vph._episodes.episode_id == 0, 'episode 0 seen')
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 5.0))
    assert harness.scan(T0).state is VphState.OK
    assert harness.vph._previous_heading is not None
    episode_pub.publish(episode_msg(1))
    harness.spin(lambda: harness.vph._episodes.episode_id == 1, 'episode 1 seen')
    assert len(harness.vph._odom_wait.odometry) == 0 and harness.vph._previous_heading is None
    assert harness.vph._counters.scans == 0
    assert harness.scan(T0 + 0.01).state is VphState.NO_ODOM
    assert harness.vph._episodes.triggers == {EpisodeTrigger.CLOCK_BACK: 0, EpisodeTrigger.NEW_EPISODE: 1}


# --- the laser's pose: /tf_static, else the vehicle file -------------------------------------------------------


def tf_static_msg(child, x, parent='base_link'):
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    t = TransformStamped(child_frame_id=child)
    t.header.frame_id = parent
    t.transform.translation.x, t.transform.translation.z = x, 0.16
    t.transform.rotation.w = 1.0
    return TFMessage(transforms=[t])


def send_tf_static(harness, child, x):
    from tf2_msgs.msg import TFMessage

    from vphmpc_ros.ros.tf_static import TF_STATIC_QOS

    publisher = harness.node.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)
    version = harness.vph._tf_static.tree.version
    publisher.publish(tf_static_msg(child, x))
    harness.spin(lambda: harness.vph._tf_static.tree.version > version, '/tf_static taken')


def last_diagnostics(harness):
    before = len(harness.diagnostics)
    harness.vph._publish_diagnostics()  # its timer runs on sim time, which stands still here
    harness.spin(lambda: len(harness.diagnostics) > before, 'a /diagnostics report', timeout=5.0)
    (status,) = harness.diagnostics[-1].status
    return status, {kv.key: kv.value for kv in status.values}


def test_the_laser_pose_of_tf_static_wins_over_the_vehicle_file(harness):
    # the vehicle file puts the laser 0.75 m ahead of base_link; /tf_static says 0.30 m. A goal 6 m straight ahead
    # of the 0.75 m position is then 6.45 m from the laser, dead ahead
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 6.0))
    assert harness.scan(T0 + 0.01).goal_distance == pytest.approx(6.0)
    _, values = last_diagnostics(harness)
    assert values['laser_pose'] == 'vehicle file (laser: 0.750 m ahead of base_link)'
    send_tf_static(harness, 'laser', 0.30)
    report = harness.scan(T0 + 0.02)
    assert report.state is VphState.OK
    assert (report.goal_distance, report.goal_bearing) == (pytest.approx(6.45), pytest.approx(0.0, abs=1e-9))
    _, values = last_diagnostics(harness)
    assert values['laser_pose'] == 'tf_static (laser: 0.300 m ahead of base_link)'


def test_a_scan_in_an_unknown_frame_gets_unknown_frame_until_tf_static_names_it(harness):
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(0.0, 6.0))
    msg = scan_msg(T0 + 0.01, FREE)
    msg.header.frame_id = 'front_laser'
    harness.scan_pub.publish(msg)
    harness.spin(lambda: harness.statuses_at(T0 + 0.01), 'the status of the scan in front_laser')
    assert harness.statuses_at(T0 + 0.01)[0].state is VphState.UNKNOWN_FRAME
    assert harness.headings == [] and harness.vph._counters.unknown_frame_scans == 1
    status, values = last_diagnostics(harness)
    assert status.level == DiagnosticStatus.ERROR and values['laser_pose'].startswith("unknown frame 'front_laser'")
    send_tf_static(harness, 'front_laser', 0.75)
    msg.header.stamp = sec_to_stamp(T0 + 0.02)
    harness.scan_pub.publish(msg)
    harness.spin(lambda: harness.statuses_at(T0 + 0.02), 'the status of the next scan')
    assert harness.statuses_at(T0 + 0.02)[0].state is VphState.OK


def slot_scan(centre, axis_angle, width, half_length=10.0):
    """Ranges (181,) of the laser (at the origin of its frame, beams −90°…90° every 1°) at a straight wall through
    ``centre`` (x, y) [m, laser frame] whose normal is at ``axis_angle`` [rad], open ``width`` [m] about the centre
    and ``half_length`` [m] long each way: each beam's first crossing of the wall's line, inf through the opening.
    """
    normal = np.array((math.cos(axis_angle), math.sin(axis_angle)))
    along = np.array((-normal[1], normal[0]))
    c = np.asarray(centre, dtype=float)
    ranges = np.full(181, np.inf)
    for i, theta in enumerate(np.radians(np.arange(-90.0, 90.5, 1.0))):
        d = np.array((math.cos(theta), math.sin(theta)))
        facing = float(d @ normal)
        if facing <= 1e-9:
            continue
        r = float(c @ normal) / facing
        t = float((r * d - c) @ along)
        if 0.5 * width <= abs(t) <= half_length:
            ranges[i] = r
    return ranges


@pytest.mark.parametrize('enabled', [True, False])
def test_a_tight_passage_met_at_an_angle_is_entered_along_its_axis(ros_context, executor, enabled):
    # beyond the paper (core/gap_approach.py): a 0.8 m opening (tight for the manta: < 2·(0.275 + 0.2) m) 3.5 m
    # ahead of the laser (P_r here), its axis 25° off the heading (> gap_align_angle 0.2 rad), the goal 3 m beyond
    # it along the axis. VPH+'s way goes straight through the opening; lined up, VPH+ is given the point on the
    # axis line lookahead = 1.2·r_min beyond P_r's projection on it instead: with C = (3.5, 0) and the axis
    # n = (cos 25°, sin 25°), P_r's projection lies 3.5·cos 25° = 3.172 m before C, so the point is C − (3.172 −
    # 1.2·0.6/tan 30°)·n, at a bearing of −24.9° (the opening's edges are the scan's nearest hits, a beam's width
    # from the true ones: ±0.1 rad). Without the guard no sub-goal is given (the goal is in VPH+'s window).
    harness = Harness(ros_context, executor, gap_approach=enabled)
    axis_angle, centre = math.radians(25.0), np.array((3.5, 0.0))
    normal = np.array((math.cos(axis_angle), math.sin(axis_angle)))
    goal = centre + 3.0 * normal
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(math.atan2(goal[1], goal[0]), float(np.hypot(*goal))))
    report = harness.scan(T0 + 0.05, slot_scan(centre, axis_angle, 0.8))
    assert report.state is VphState.OK
    if not enabled:
        assert math.isnan(report.subgoal_bearing) and report.way_behind is False
        return
    r_min = 0.6 / math.tan(math.radians(30.0))  # [m] manta
    point = centre - (3.5 * math.cos(axis_angle) - 1.2 * r_min) * normal
    assert report.subgoal_bearing == pytest.approx(math.atan2(point[1], point[0]), abs=0.1)
    assert report.subgoal_bearing == pytest.approx(math.radians(-24.9), abs=0.1)
    assert report.way_behind is False
