"""recorder_node over DDS: every published message in the bag with its exact value, latched topics included, the
bag readable after SIGINT/SIGTERM mid-stream, counts on /diagnostics, sim-time stamps, discovered topics."""

import math
import signal
import time

import numpy as np
import pytest
import rclpy
import yaml
from ackermann_msgs.msg import AckermannDriveStamped
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from vphmpc_ros.core.paths import config_dir
from vphmpc_ros.nodes.recorder_node import RecorderNode
from vphmpc_ros.recording.bag_io import DEFAULT_TOPICS, BagError, read_messages
from vphmpc_ros.ros.params import ParameterError
from vphmpc_ros.ros.processes import python_module_command, spin_until

LATCHED = QoSProfile(depth=1, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
PROBE = 1_000_000  # header.stamp.sec of the messages that establish the connection before the counted ones


def scan(k: int) -> LaserScan:
    msg = LaserScan()
    msg.header.stamp.sec, msg.header.frame_id = k, 'laser'
    msg.angle_min, msg.angle_max, msg.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 180
    ranges = np.full(181, k + 0.5, dtype=np.float32)
    ranges[7] = np.inf  # REP 117 miss
    msg.ranges = ranges.tolist()
    return msg


def drive(k: int) -> AckermannDriveStamped:
    msg = AckermannDriveStamped()
    msg.header.stamp.sec, msg.header.frame_id = k, 'base_link'
    msg.drive.steering_angle = 0.01 * k - 0.2
    msg.drive.speed = 1.5
    return msg


def odom(k: int) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec = k
    msg.pose.pose.position.x, msg.pose.pose.position.y = 0.25 * k, -0.5 * k
    return msg


def episode_state(state: str) -> DiagnosticArray:
    return DiagnosticArray(
        status=[DiagnosticStatus(name='episode', message=state, values=[KeyValue(key='time', value='0.0')])]
    )


class Stack:
    """The publishers the recorder listens to, on one test node, and the recorder's /diagnostics."""

    def __init__(self, context, executor):
        self.node = rclpy.create_node('fake_stack', context=context)
        executor.add_node(self.node)
        self.executor = executor
        self.scan = self.node.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
        self.drive = self.node.create_publisher(AckermannDriveStamped, '/drive', 10)
        self.odom = self.node.create_publisher(Odometry, '/odom', 10)
        self.goal = self.node.create_publisher(PoseStamped, '/goal_pose', LATCHED)
        self.episode = self.node.create_publisher(DiagnosticArray, '/sim/episode', LATCHED)
        self.reports: list[dict[str, str]] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == 'recorder_node':
                self.reports.append({kv.key: kv.value for kv in status.values} | {'level': status.level})

    def received(self, topic: str) -> int:
        """What the recorder last reported as received on ``topic``."""
        return int(self.reports[-1][f'received {topic}']) if self.reports else -1

    def wait_for_report(self, predicate, what, timeout=20.0):
        try:
            spin_until(self.executor, predicate, timeout, what)
        except AssertionError as exc:
            raise AssertionError(f'{exc}; last report: {self.reports[-1:]}') from None

    def connect(self, recorder, topics, timeout=30.0):
        """Publish probes (stamp ``PROBE``) on ``topics`` until the recorder reports one received on each: only
        then is a reliable writer matched on both sides, and nothing published afterwards may be lost.
        """
        publishers = {'/scan': (self.scan, scan), '/drive': (self.drive, drive), '/odom': (self.odom, odom)}

        def probe():
            for topic in topics:
                publisher, make = publishers[topic]
                publisher.publish(make(PROBE))

        timer = self.node.create_timer(0.05, probe)

        def connected():
            assert recorder.returncode is None, recorder.log()
            return all(self.received(t) >= 1 for t in topics)

        self.wait_for_report(connected, 'the recorder to receive a probe on every topic', timeout)
        self.node.destroy_timer(timer)
        seen = len(self.reports)  # two reports later, every probe in flight has arrived and been counted
        self.wait_for_report(lambda: len(self.reports) >= seen + 2, 'two more reports', timeout)


def start_recorder(node_processes, bag, storage, *params):
    argv = ['--ros-args', '-p', f'output:={bag}', '-p', f'storage:={storage}', '-p', 'diagnostic_period:=0.2']
    for p in params:
        argv += ['-p', p]
    return node_processes('recorder', python_module_command('vphmpc_ros.nodes.recorder_node', *argv))


def final_log(recorder) -> str:
    """Everything a stopped recorder printed (NodeProcess.log() needs the file still open)."""
    return recorder.log_path.read_text(errors='replace')


def by_topic(bag, topic):
    return [m for m in read_messages(bag, [topic]) if m.topic == topic]


def counted(bag, topic):
    """The messages of ``topic`` after the connection probes."""
    messages = by_topic(bag, topic)
    assert messages and messages[0].msg.header.stamp.sec == PROBE
    return [m for m in messages if m.msg.header.stamp.sec != PROBE]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_every_published_message_is_in_the_bag_with_its_value(ros_context, executor, node_processes, tmp_path, storage):
    stack = Stack(ros_context, executor)
    goal = PoseStamped()
    goal.pose.position.x = 40.0
    stack.goal.publish(goal)  # latched before the recorder exists: transient local must still deliver it
    stack.episode.publish(episode_state('running'))
    bag = tmp_path / 'bag'
    recorder = start_recorder(node_processes, bag, storage)
    counts = {'/scan': 60, '/drive': 45, '/odom': 30}
    stack.connect(recorder, counts)
    probes = {t: stack.received(t) for t in counts}
    publish = {'/scan': (stack.scan, scan), '/drive': (stack.drive, drive), '/odom': (stack.odom, odom)}
    sent = dict.fromkeys(counts, 0)
    wall_before = time.time_ns()

    def tick():  # one message of each topic per 5 ms, as a sensor driver would
        for topic, (publisher, make) in publish.items():
            if sent[topic] < counts[topic]:
                publisher.publish(make(sent[topic]))
                sent[topic] += 1

    stack.node.create_timer(0.005, tick)
    stack.wait_for_report(
        lambda: sent == counts and all(stack.received(t) == probes[t] + n for t, n in counts.items()),
        'the recorder to report every message received',
    )
    wall_after = time.time_ns()
    assert recorder.stop() == 0, final_log(recorder)

    scans = counted(bag, '/scan')
    assert [m.msg.header.stamp.sec for m in scans] == list(range(60))
    for m in scans:
        expected = np.full(181, m.msg.header.stamp.sec + 0.5, dtype=np.float32)
        expected[7] = np.inf
        np.testing.assert_array_equal(m.msg.ranges, expected)
    drives = counted(bag, '/drive')
    assert [m.msg.header.stamp.sec for m in drives] == list(range(45))
    assert [m.msg.drive.steering_angle for m in drives] == [np.float32(0.01 * k - 0.2) for k in range(45)]
    assert all(m.msg.drive.speed == 1.5 for m in drives)
    odoms = counted(bag, '/odom')
    assert [(m.msg.pose.pose.position.x, m.msg.pose.pose.position.y) for m in odoms] == [
        (0.25 * k, -0.5 * k) for k in range(30)
    ]
    assert [m.msg.pose.position.x for m in by_topic(bag, '/goal_pose')] == [40.0]
    assert [m.msg.status[0].message for m in by_topic(bag, '/sim/episode')] == ['running']
    # receive time on the node clock (system time here: no use_sim_time)
    stamps = [m.timestamp for m in drives]
    assert stamps == sorted(stamps) and wall_before <= stamps[0] and stamps[-1] <= wall_after

    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['storage_identifier'] == storage and info['version'] == 9
    in_metadata = {t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']}
    assert {t: in_metadata[t] for t in counts} == {t: probes[t] + n for t, n in counts.items()}
    assert (in_metadata['/goal_pose'], in_metadata['/sim/episode']) == (1, 1)
    log = final_log(recorder)
    assert 'closed bag' in log and ' 0 dropped' in log
    for topic, n in counts.items():
        assert f'{topic} {probes[topic] + n}/{probes[topic] + n}' in log
    assert stack.reports[-1]['level'] == DiagnosticStatus.OK


@pytest.mark.parametrize(
    ('sig', 'storage'), [(signal.SIGINT, 'mcap'), (signal.SIGTERM, 'sqlite3')], ids=['SIGINT-mcap', 'SIGTERM-sqlite3']
)
def test_a_bag_stopped_mid_stream_is_complete_up_to_the_stop(
    ros_context, executor, node_processes, tmp_path, sig, storage
):
    stack = Stack(ros_context, executor)
    bag = tmp_path / 'bag'
    recorder = start_recorder(node_processes, bag, storage)
    stack.connect(recorder, ['/scan', '/drive'])
    probes = stack.received('/drive')
    sent = [0]

    def tick():
        stack.scan.publish(scan(sent[0]))
        stack.drive.publish(drive(sent[0]))
        sent[0] += 1

    stack.node.create_timer(0.005, tick)
    stack.wait_for_report(lambda: stack.received('/drive') >= probes + 50, 'the recorder to receive 50 commands')
    recorder.popen.send_signal(sig)
    spin_until(executor, lambda: recorder.returncode is not None, 10.0, 'the recorder to exit')  # still publishing
    assert recorder.returncode == 0, final_log(recorder)

    drives = counted(bag, '/drive')
    n = len(drives)
    assert 50 <= n < sent[0]  # it really was stopped mid-stream
    # reliable and in order: exactly the first n commands, each with its value
    assert [m.msg.header.stamp.sec for m in drives] == list(range(n))
    assert [m.msg.drive.steering_angle for m in drives] == [np.float32(0.01 * k - 0.2) for k in range(n)]
    scan_ids = [m.msg.header.stamp.sec for m in counted(bag, '/scan')]
    assert scan_ids == sorted(set(scan_ids)) and len(scan_ids) >= 25  # best effort: in order, maybe not all
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    in_metadata = {t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']}
    all_drives, all_scans = len(by_topic(bag, '/drive')), len(by_topic(bag, '/scan'))
    assert (in_metadata['/drive'], in_metadata['/scan']) == (all_drives, all_scans)
    assert f'/drive {all_drives}/{all_drives}' in final_log(recorder)


def test_bag_timestamps_are_sim_time_with_use_sim_time(ros_context, executor, tmp_path):
    bag = tmp_path / 'bag'
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter('use_sim_time', value=True),
            Parameter('output', value=str(bag)),
            Parameter('topics', value=['/drive']),
        ],
    )
    executor.add_node(recorder)
    stack = Stack(ros_context, executor)
    clock = stack.node.create_publisher(Clock, '/clock', 10)
    now = Clock()
    now.clock.sec, now.clock.nanosec = 5, 250_000_000
    timer = stack.node.create_timer(0.02, lambda: clock.publish(now))  # until the recorder's clock follows
    spin_until(
        executor,
        lambda: recorder.get_clock().now().nanoseconds == 5_250_000_000,
        10.0,
        "the recorder's clock to follow /clock",
    )
    stack.node.destroy_timer(timer)
    timer = stack.node.create_timer(0.02, lambda: stack.drive.publish(drive(3)))  # until one is written
    spin_until(executor, lambda: recorder.report().written['/drive'] >= 1, 10.0, 'a command written')
    stack.node.destroy_timer(timer)
    recorder.close_bag()
    written = by_topic(bag, '/drive')
    assert written and all(m.timestamp == 5_250_000_000 and m.msg.header.stamp.sec == 3 for m in written)


def test_topics_outside_the_contract_are_discovered(ros_context, executor, tmp_path):
    bag = tmp_path / 'bag'
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter('output', value=str(bag)),
            Parameter('storage', value='sqlite3'),
            Parameter('topics', value=['/drive', '/extra/text']),
        ],
    )
    executor.add_node(recorder)
    stack = Stack(ros_context, executor)
    # after the recorder started; transient local with room for all three, whenever the recorder matches
    text = stack.node.create_publisher(
        String, '/extra/text', QoSProfile(depth=10, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    )
    spin_until(executor, lambda: text.get_subscription_count() >= 1, 10.0, 'the recorder to discover /extra/text')
    for word in ('alpha', 'beta', 'gamma'):
        text.publish(String(data=word))
    spin_until(executor, lambda: recorder.report().written.get('/extra/text') == 3, 10.0, 'three strings written')
    recorder.close_bag()
    assert [m.msg.data for m in by_topic(bag, '/extra/text')] == ['alpha', 'beta', 'gamma']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    meta = {t['topic_metadata']['name']: t['topic_metadata'] for t in info['topics_with_message_count']}
    assert meta['/extra/text']['type'] == 'std_msgs/msg/String'
    assert meta['/extra/text']['offered_qos_profiles'][0]['durability'] == 'transient_local'  # as discovered


def test_a_publisher_with_incompatible_qos_is_reported_not_silently_lost(ros_context, executor, tmp_path):
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'bag')),
            Parameter('topics', value=['/goal_pose', '/drive']),
        ],
    )
    executor.add_node(recorder)
    node = rclpy.create_node('volatile_goal', context=ros_context)
    executor.add_node(node)
    node.create_publisher(PoseStamped, '/goal_pose', 10)  # volatile: the contract says transient local
    spin_until(
        executor, lambda: recorder.report().incompatible == {'/goal_pose': 1}, 10.0, 'the incompatible-QoS event'
    )
    report = recorder.close_bag()
    assert report.level == 'warn' and '/goal_pose' in report.summary()
    assert ('incompatible /goal_pose', '1') in report.values()


def test_the_shipped_parameter_file_records_the_contract_in_mcap(ros_context, tmp_path):
    recorder = RecorderNode(
        context=ros_context,
        cli_args=['--ros-args', '--params-file', str(config_dir() / 'recorder.yaml')],
        parameter_overrides=[Parameter('output', value=str(tmp_path / 'bag'))],
    )
    try:
        assert recorder.config.topics == DEFAULT_TOPICS  # the README's table (test_bag_io checks that)
        assert (recorder.config.storage, recorder.config.diagnostic_period) == ('mcap', 1.0)
        assert recorder.config.output == tmp_path / 'bag'
    finally:
        recorder.destroy_node()


@pytest.mark.parametrize(
    ('overrides', 'error', 'match'),
    [
        ({'storage': 'zip'}, ParameterError, "'storage'"),
        ({'topics': ['scan']}, ParameterError, 'not an absolute topic name'),
        ({'topics': ['/scan', '/scan']}, ParameterError, 'listed twice'),
        ({'diagnostic_period': 0.0}, ParameterException, 'diagnostic_period'),  # rclpy checks the declared range
    ],
)
def test_invalid_parameters_are_refused_by_name(ros_context, tmp_path, overrides, error, match):
    params = [Parameter('output', value=str(tmp_path / 'bag'))] + [Parameter(k, value=v) for k, v in overrides.items()]
    with pytest.raises(error, match=match):
        RecorderNode(context=ros_context, parameter_overrides=params)
    assert not (tmp_path / 'bag').exists()


def test_an_existing_output_folder_stops_the_process_with_a_message(node_processes, tmp_path):
    (tmp_path / 'bag').mkdir()
    recorder = start_recorder(node_processes, tmp_path / 'bag', 'mcap')
    deadline = time.monotonic() + 30.0
    while recorder.returncode is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert recorder.returncode == 2, recorder.log()
    assert 'exists already' in recorder.log()
    with pytest.raises(BagError):
        list(read_messages(tmp_path / 'bag', ['/drive']))
