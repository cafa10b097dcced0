"""mpc_node with rclpy executors: the wiring of topics, timers and parameters. The pairing rules (which status is
answered when, the odometry wait, the watchdog) are unit-tested in test/unit/test_pairing.py, the controllers in
test/unit/test_mpc.py, test_guards.py and test_baselines.py."""

import math
import time

import pytest
import rclpy
import yaml
from ackermann_msgs.msg import AckermannDriveStamped
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.control import CommandSource, ControlResult
from vphmpc_ros.core.pairing import Brake
from vphmpc_ros.core.paths import config_dir
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.time_sanity import EpisodeTrigger
from vphmpc_ros.nodes.mpc_node import PERIOD_WINDOW, SPECS, CommandLog, MpcNode, build_config, health
from vphmpc_ros.ros.conversions import stamp_key, vph_status_to_msg, yaw_to_quaternion
from vphmpc_ros.ros.goals import LATCHED_GOAL_QOS
from vphmpc_ros.ros.processes import python_module_command, spin_until

RATE_STEP = math.radians(70.0) * 0.05  # [rad] manta: 70°/s over T = 0.05 s
TIMEOUT = 0.3  # [s] watchdog_timeout used here


class Harness:
    """mpc_node plus a test node that plays vph_node and the simulator's odometry, and records the outputs."""

    def __init__(self, context, executor, **overrides):
        overrides = {'watchdog_timeout': TIMEOUT, **overrides}
        self.mpc = MpcNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        self.io = rclpy.create_node('fake_vph', context=context)
        self.executor = executor
        executor.add_node(self.mpc)
        executor.add_node(self.io)
        self.odom_pub = self.io.create_publisher(Odometry, '/odom', 10)
        self.status_pub = self.io.create_publisher(DiagnosticArray, '/vph/status', 10)
        self.heading_pub = self.io.create_publisher(PoseStamped, '/vph/desired_heading', 10)
        self.scan_pub = self.io.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
        self.goal_pub = self.io.create_publisher(PoseStamped, '/goal_pose', LATCHED_GOAL_QOS)
        scan_mode = overrides.get('controller') in ('ftg', 'dwa')  # these pair statuses with scans, not headings
        # the heading modes pair a heading with the scan of its stamp too (the path check)
        inputs = (self.scan_pub, self.goal_pub) if scan_mode else (self.heading_pub, self.scan_pub)
        self.drives: list[AckermannDriveStamped] = []
        self.paths: list[Path] = []
        self.diagnostics: list[dict] = []
        self.io.create_subscription(AckermannDriveStamped, '/drive', self.drives.append, 100)
        self.io.create_subscription(Path, '/mpc/predicted_path', self.paths.append, 100)
        self.io.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)
        spin_until(
            executor,
            lambda: all(p.get_subscription_count() > 0 for p in (self.odom_pub, self.status_pub, *inputs))
            and self.mpc.count_subscribers('/drive') > 0,
            5.0,
            'discovery',
        )

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == 'mpc_node: MPC' and status.hardware_id == 'mpc_node':
                self.diagnostics.append({kv.key: kv.value for kv in status.values} | {'message': status.message})

    def odom(self, x=0.0, y=0.0, yaw=0.0, speed=0.0, stamp=None):
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.header.stamp = self.io.get_clock().now().to_msg() if stamp is None else stamp
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation = yaw_to_quaternion(yaw)
        msg.twist.twist.linear.x = speed
        self.odom_pub.publish(msg)

    def status(self, stamp, state=VphState.OK, free_distance=10.0, goal_distance=20.0):
        self.status_pub.publish(vph_status_to_msg(VphStatusReport(state, 0.0, free_distance, goal_distance), stamp))

    def heading(self, stamp, yaw, scan_ranges=(math.inf,) * 181):
        """The desired heading stamped ``stamp`` and, as the simulator sends it, the scan of that stamp (free
        unless ``scan_ranges`` says otherwise; None: no scan)."""
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = stamp, 'odom'
        msg.pose.orientation = yaw_to_quaternion(yaw)
        self.heading_pub.publish(msg)
        if scan_ranges is not None:
            self.scan(stamp, scan_ranges)

    def scan(self, stamp, ranges):
        """A 181-beam scan, -90..90 degrees, 1 degree apart (the simulator's), stamped ``stamp``."""
        msg = LaserScan(
            angle_min=-math.pi / 2,
            angle_max=math.pi / 2,
            angle_increment=math.radians(1.0),
            range_min=0.0,
            range_max=30.0,
            ranges=[float(r) for r in ranges],
        )
        msg.header.stamp, msg.header.frame_id = stamp, 'laser'
        self.scan_pub.publish(msg)

    def goal(self, x, y):
        msg = PoseStamped()
        msg.header.frame_id = 'odom'
        msg.pose.position.x, msg.pose.position.y = x, y
        self.goal_pub.publish(msg)

    def answers(self, stamp):
        return [d for d in self.drives if stamp_key(d.header.stamp) == stamp_key(stamp)]

    def wait_answer(self, stamp, what='the command answering the status'):
        spin_until(self.executor, lambda: self.answers(stamp), 5.0, what)
        return self.answers(stamp)[0]

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)


@pytest.fixture
def harness(ros_context, executor):
    return Harness(ros_context, executor)


def scan_stamp(k):
    """Scan stamps far from the wall clock, so no watchdog brake (stamped 'now') can be taken for an answer."""
    return Time(sec=1000 + k, nanosec=250_000_000)


def test_wiring_one_stamped_drive_per_status_its_path_and_diagnostics_and_the_timers(harness):
    """The whole way through the node: odometry, heading, scan and status in; /drive, the predicted path and
    /diagnostics out; the odometry-wait timer and the watchdog timer. The rules themselves: test_pairing.py."""
    # the set of scan 1 arrives with only the odometry of scan 0: it waits odom_wait (0.05 s wall), then goes with it
    harness.odom(x=1.0, y=2.0, yaw=0.0, stamp=scan_stamp(0))
    harness.spin_for(0.1)
    stamp = scan_stamp(1)
    harness.heading(stamp, 0.5)
    harness.status(stamp)
    drive = harness.wait_answer(stamp)
    assert drive.header.frame_id == 'base_link'
    # 0.5 rad to the left from δ = 0: the first move is one rate step (70°/s · 0.05 s), to the solver's tolerance
    assert drive.drive.steering_angle == pytest.approx(RATE_STEP, abs=1e-4)
    # free 10 m, goal 20 m, a free scan: only the turning law reduces v_r = 1 m/s, to cos(0.5 rad) = 0.87758
    assert drive.drive.speed == pytest.approx(math.cos(0.5), abs=1e-6)
    spin_until(
        harness.executor,
        lambda: any(stamp_key(p.header.stamp) == stamp_key(stamp) for p in harness.paths),
        5.0,
        'the predicted path',
    )
    path = next(p for p in harness.paths if stamp_key(p.header.stamp) == stamp_key(stamp))
    assert path.header.frame_id == 'odom' and len(path.poses) == 31
    assert (path.poses[0].pose.position.x, path.poses[0].pose.position.y) == pytest.approx((1.0, 2.0))
    spin_until(
        harness.executor,
        lambda: any(d['command_source'] == 'mpc' for d in harness.diagnostics),
        5.0,
        'diagnostics of the solve',
    )
    report = next(d for d in harness.diagnostics if d['command_source'] == 'mpc')
    assert report['solver_status'] == 'solved' and float(report['compute_time_ms']) > 0.0
    # then nothing more arrives: the watchdog brakes (stamped now, steering held) on its timer
    count = len(harness.drives)
    harness.spin_for(3 * TIMEOUT)
    later = harness.drives[count:]
    assert len(later) >= 3 and all(d.drive.speed == 0.0 for d in later)
    assert all(d.drive.steering_angle == pytest.approx(drive.drive.steering_angle) for d in later)
    assert all(stamp_key(d.header.stamp) != stamp_key(stamp) for d in later)
    assert harness.mpc.log.counters['watchdog_brakes'] >= len(later)
    assert len(harness.answers(stamp)) == 1
    spin_until(
        harness.executor,
        lambda: any(d['message'].startswith('watchdog') for d in harness.diagnostics),
        2.0,
        'a watchdog diagnostic',
    )


def test_an_unreadable_status_is_answered_with_a_brake(harness):
    harness.odom()
    harness.spin_for(0.1)
    stamp = scan_stamp(1)
    msg = DiagnosticArray(status=[DiagnosticStatus(name='vph', message='no_such_state')])
    msg.header.stamp = stamp
    harness.status_pub.publish(msg)
    assert harness.wait_answer(stamp).drive.speed == 0.0
    assert harness.mpc.log.counters['bad_messages'] == 1


def test_invalid_parameter_changes_are_rejected_and_valid_ones_rebuild_the_controller(harness):
    result = harness.mpc.set_parameters([Parameter('control_horizon', value=50)])[0]
    assert not result.successful and 'control_horizon' in result.reason
    result = harness.mpc.set_parameters([Parameter('vehicle', value='f1tenth')])[0]
    assert not result.successful  # read-only
    result = harness.mpc.set_parameters([Parameter('q_heading', value=2.0)])[0]
    assert result.successful and harness.mpc.config.mpc.q_heading == 2.0


@pytest.mark.parametrize(
    'name, value',
    [('control_horizon', 40), ('controller', 'pid'), ('reference_speed', 3.0), ('vehicle', 'no_such_vehicle')],
)
def test_invalid_parameters_at_start_raise_naming_them(ros_context, name, value):
    with pytest.raises(ValueError, match=name):
        MpcNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])


def test_config_file_declares_every_parameter_with_a_valid_value():
    values = yaml.safe_load((config_dir() / 'mpc.yaml').read_text())['mpc_node']['ros__parameters']
    assert set(values) == {spec.name for spec in SPECS}
    for spec in SPECS:
        spec.check(values[spec.name])
    config = build_config(values)
    assert config.mpc.sample_time == 0.05  # the 20 Hz scan period
    assert (config.mpc.prediction_horizon, config.mpc.control_horizon) == (30, 10)


def test_bad_parameters_make_the_node_exit_with_a_clear_message(node_processes):
    proc = node_processes(
        'mpc_bad', python_module_command('vphmpc_ros.nodes.mpc_node', '--ros-args', '-p', 'control_horizon:=45')
    )
    proc.popen.wait(timeout=20)
    assert proc.returncode == 2
    log = proc.log()
    assert "parameter 'control_horizon'" in log and 'Traceback' not in log


# --- the scan baselines: ftg and dwa ----------------------------------------------------------------------------

SCAN_ANGLES = [math.radians(a) for a in range(-90, 91)]
MANTA_RATE_STEP = math.radians(70.0) * 0.05  # [rad] the manta's steering-rate limit over one scan period


def wall_on_the_left(distance=1.0):
    """A wall along the vehicle's axis, ``distance`` [m] left of the laser, seen by the beams from 10 to 90 deg."""
    return [min(distance / math.sin(a), 30.0) if a > math.radians(10.0) else math.inf for a in SCAN_ANGLES]


def scan_harness(ros_context, executor, controller):
    harness = Harness(ros_context, executor, controller=controller)
    harness.odom()
    harness.goal(20.0, 0.0)  # straight ahead
    harness.spin_for(0.1)
    return harness


def test_dwa_turns_towards_a_goal_on_the_right_by_one_rate_step_and_publishes_its_trajectory(ros_context, executor):
    # the wiring of the scan family: /goal_pose (latched) and the scan of the status's stamp in, no heading
    harness = scan_harness(ros_context, executor, 'dwa')
    harness.goal(0.0, -5.0)  # 90 deg to the right of the vehicle at the origin facing +x
    harness.spin_for(0.1)
    stamp = scan_stamp(1)
    harness.scan(stamp, [math.inf] * len(SCAN_ANGLES))
    harness.status(stamp)
    drive = harness.wait_answer(stamp)
    # nothing in sight: the sample nearest the goal's heading is the rightmost of the window, one rate step
    assert drive.drive.steering_angle == pytest.approx(-MANTA_RATE_STEP, abs=1e-6)
    spin_until(
        executor,
        lambda: any(stamp_key(p.header.stamp) == stamp_key(stamp) for p in harness.paths),
        5.0,
        'the chosen trajectory',
    )
    path = next(p for p in harness.paths if stamp_key(p.header.stamp) == stamp_key(stamp))
    assert len(path.poses) == 41  # 2 s horizon at the 0.05 s scan period, and the start
    assert path.poses[-1].pose.position.y < 0.0  # bending right


@pytest.mark.parametrize('durability', [DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL])
def test_a_goal_sent_once_by_a_volatile_or_a_latched_publisher_is_followed(ros_context, executor, durability):
    # RViz's 2D Goal Pose and `ros2 topic pub --once` publish volatile, the simulator latched: a goal sent once by
    # either, 5 m to the right, makes DWA turn right (one rate step from straight ahead, nothing in sight)
    harness = Harness(ros_context, executor, controller='dwa')
    harness.odom()
    pub = harness.io.create_publisher(
        PoseStamped, '/goal_pose', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=durability)
    )
    spin_until(executor, lambda: pub.get_subscription_count() >= 1, 5.0, 'the goal publisher matched')
    msg = PoseStamped()
    msg.header.frame_id = 'odom'
    msg.pose.position.x, msg.pose.position.y = 0.0, -5.0
    pub.publish(msg)
    spin_until(executor, lambda: harness.mpc._goal == (0.0, -5.0), 5.0, 'the goal taken')
    stamp = scan_stamp(1)
    harness.scan(stamp, [math.inf] * len(SCAN_ANGLES))
    harness.status(stamp)
    assert harness.wait_answer(stamp).drive.steering_angle == pytest.approx(-MANTA_RATE_STEP, abs=1e-6)


def test_a_goal_in_another_frame_is_not_used_and_the_scan_baseline_brakes(ros_context, executor):
    harness = scan_harness(ros_context, executor, 'ftg')
    assert harness.mpc._goal == (20.0, 0.0)
    msg = PoseStamped()
    msg.header.frame_id = 'map'
    msg.pose.position.x = 3.0
    harness.goal_pub.publish(msg)
    spin_until(executor, lambda: harness.mpc.log.counters['bad_goals'] == 1, 5.0, 'the goal in map refused')
    assert harness.mpc._goal is None  # not the previous goal either: the sender meant to replace it
    stamp = scan_stamp(1)
    harness.scan(stamp, [math.inf] * len(SCAN_ANGLES))
    harness.status(stamp)
    drive = harness.wait_answer(stamp)
    assert drive.drive.speed == 0.0
    assert harness.mpc.log.last.solver_status == 'no_goal'


def test_a_switch_between_heading_and_scan_modes_needs_a_restart(ros_context, executor):
    harness = Harness(ros_context, executor)
    result = harness.mpc.set_parameters([Parameter('controller', value='dwa')])[0]
    assert not result.successful and 'restart' in result.reason
    assert harness.mpc.set_parameters([Parameter('controller', value='vph_only')])[0].successful
    scan = MpcNode(context=ros_context, parameter_overrides=[Parameter('controller', value='ftg')])
    try:
        assert scan.set_parameters([Parameter('controller', value='dwa')])[0].successful
        assert scan.config.controller == 'dwa'
        assert not scan.set_parameters([Parameter('controller', value='vphmpc')])[0].successful
    finally:
        scan.destroy_node()


# --- the node's pure helpers: what /diagnostics says -------------------------------------------------------------


def brake_result(reason):
    return ControlResult(DriveCommand(0.0, 0.1), CommandSource.BRAKE, reason)


def test_the_command_log_counts_answers_and_brakes_by_reason():
    log = CommandLog()
    solved = ControlResult(DriveCommand(1.0, 0.1), CommandSource.MPC, 'solved')
    log.command(solved, 1.0)
    log.command(brake_result('heading_missing'), 2.0, Brake(5, 'heading_missing'))
    log.command(brake_result('scan_missing'), 3.0, Brake(6, 'scan_missing'))
    log.command(brake_result('watchdog'), 4.0, Brake(None, 'watchdog'))  # stamped now: answers no status
    log.command(brake_result('goal_reached'), 5.0, Brake(7, 'goal_reached'))
    assert log.counters == dict(
        commands=5,
        status_answers=4,
        watchdog_brakes=1,
        bad_messages=0,
        bad_goals=0,
        unknown_frame_scans=0,
        missing_headings=1,
        missing_scans=1,
        clock_ahead=0,
    )
    assert list(log.compute_times) == [1.0, 2.0, 3.0, 4.0, 5.0] and log.last.solver_status == 'goal_reached'


@pytest.mark.parametrize('period, warns', [(0.05, False), (0.1, True), (0.06, False), (0.07, True)])
def test_the_command_log_warns_when_the_median_scan_period_is_off_by_a_quarter(period, warns):
    # T = 0.05 s: 0.06 s is 20 % off, 0.07 s 40 %; the warning needs a full window of 20 periods (21 statuses)
    log = CommandLog()
    said = [log.status(1000.0 + k * period, 0.05) for k in range(PERIOD_WINDOW + 1)]
    assert not any(said[:-1])
    assert bool(said[-1]) is warns
    assert log.scan_period() == pytest.approx(period)


def test_health_puts_the_watchdog_first_then_fallbacks_and_brakes():
    fallback = ControlResult(DriveCommand(0.5, 0.1), CommandSource.FALLBACK, 'maximum iterations reached')
    assert health(fallback, 'no odometry yet') == ('warn', 'watchdog: no odometry yet')
    assert health(fallback, '') == ('warn', 'fallback: solver maximum iterations reached')
    assert health(brake_result('blocked'), '') == ('ok', 'braking: blocked')
    assert health(ControlResult(DriveCommand(1.0, 0.0), CommandSource.MPC, 'solved'), '') == ('ok', 'ok')


# --- time sanity and episodes (core/time_sanity.py) ---------------------------------------------------------------


def episode_msg(episode_id, status_name='RUNNING'):
    """/sim/episode as sim_node builds it, for an episode in state ``status_name`` (an EpisodeStatus member)."""
    from vphmpc_sim.conversions import episode_to_msg
    from vphmpc_sim.episode import EpisodeState, EpisodeStatus

    state = EpisodeState(EpisodeStatus[status_name], 0.0, 0.0, 0, math.inf)
    return episode_to_msg(state, Time(), episode_id)


def ns_time(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def assert_first_mpc_step(drive):
    """A heading 0.5 rad left, steering from 0: one rate step, and the turning law's cos(0.5) m/s."""
    assert drive.drive.steering_angle == pytest.approx(RATE_STEP, abs=1e-4)
    assert drive.drive.speed == pytest.approx(math.cos(0.5), abs=1e-6)


@pytest.mark.parametrize('ahead', [5.0, 3600.0])  # [s]
def test_messages_stamped_ahead_of_the_clock_are_dropped_and_the_next_good_status_drives(harness, ahead):
    harness.odom(stamp=scan_stamp(0))
    harness.spin_for(0.1)
    bad = ns_time(harness.mpc.get_clock().now().nanoseconds + int(ahead * 1e9))  # the node runs on wall time
    harness.odom(stamp=bad)
    harness.heading(bad, 0.5)  # and its scan
    harness.status(bad)
    spin_until(harness.executor, lambda: harness.mpc.log.counters['clock_ahead'] == 4, 5.0, 'four messages ahead')
    harness.spin_for(0.1)
    assert harness.answers(bad) == []
    # answered, the status ahead outranked every later one: they waited for inputs that were dropped, and braked
    harness.odom(stamp=scan_stamp(0))  # odometry within the watchdog timeout (0.3 s)
    stamp = scan_stamp(1)
    harness.heading(stamp, 0.5)
    harness.status(stamp)
    assert_first_mpc_step(harness.wait_answer(stamp))


def test_a_backward_clock_jump_begins_a_new_episode(ros_context, executor):
    harness = Harness(ros_context, executor, use_sim_time=True)
    clock_pub = harness.io.create_publisher(Clock, '/clock', 10)

    def set_time(sec):
        def arrived():
            clock_pub.publish(Clock(clock=Time(sec=sec)))
            return harness.mpc.get_clock().now().nanoseconds == sec * 1_000_000_000

        spin_until(harness.executor, arrived, 5.0, f'mpc_node clock at {sec} s')

    for sec in (100, 10):  # the same start twice: the second after the clock jumped back 90 s
        set_time(sec)
        stamp = Time(sec=sec)
        harness.odom(stamp=stamp)
        harness.heading(stamp, 0.5)
        harness.status(stamp)
        # kept, the state of the first would have dropped this heading (older than the status answered) and held the
        # steering of the first answer
        assert_first_mpc_step(harness.wait_answer(stamp))
    assert harness.mpc.log.counters['commands'] == 1  # the counters began again
    assert harness.mpc._episodes.triggers == {EpisodeTrigger.CLOCK_BACK: 1, EpisodeTrigger.NEW_EPISODE: 0}


@pytest.mark.parametrize('controller', ['vphmpc', 'dwa'])
def test_a_new_episode_id_drops_the_state_but_keeps_the_goal(ros_context, executor, controller):
    harness = Harness(ros_context, executor, controller=controller)
    episode_pub = harness.io.create_publisher(DiagnosticArray, '/sim/episode', LATCHED_GOAL_QOS)
    episode_pub.publish(episode_msg(0))
    spin_until(executor, lambda: harness.mpc._episodes.episode_id == 0, 5.0, 'episode 0 seen')
    harness.goal(20.0, 0.0)
    first = []
    for k, episode_id in ((2, 1), (1, None)):  # episode 0 to stamp 2, then episode 1 from stamp 1 (earlier)
        harness.odom(stamp=scan_stamp(0))
        harness.spin_for(0.1)
        stamp = scan_stamp(k)
        if controller == 'vphmpc':
            harness.heading(stamp, 0.5)
        else:
            harness.scan(stamp, [math.inf] * 181)
        harness.status(stamp)
        first.append(harness.wait_answer(stamp).drive)
        if episode_id is not None:
            episode_pub.publish(episode_msg(episode_id))
            spin_until(executor, lambda: harness.mpc._episodes.episode_id == 1, 5.0, 'episode 1 seen')
            assert harness.mpc.log.counters['commands'] == 0
    # the same answer: from the same fresh state (kept, the earlier stamp's inputs were dropped: a brake)
    assert first[1].speed > 0.0
    assert (first[1].steering_angle, first[1].speed) == (first[0].steering_angle, first[0].speed)
    assert harness.mpc._episodes.triggers == {EpisodeTrigger.CLOCK_BACK: 0, EpisodeTrigger.NEW_EPISODE: 1}


def test_the_laser_pose_comes_from_tf_static_and_scans_in_unknown_frames_are_dropped(ros_context, executor):
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    from vphmpc_ros.ros.tf_static import TF_STATIC_QOS

    harness = scan_harness(ros_context, executor, 'ftg')
    mpc = harness.mpc
    assert mpc._laser_x == 0.75  # the manta's vehicle file
    before = mpc._controller
    stamp = scan_stamp(1)
    harness.scan(stamp, [math.inf] * len(SCAN_ANGLES))
    harness.status(stamp)
    harness.wait_answer(stamp)
    assert mpc._controller is before  # the vehicle file's pose: nothing rebuilt
    # a robot whose laser sits 0.30 m ahead: the controller is rebuilt with it before the next scan
    t = TransformStamped(child_frame_id='laser')
    t.header.frame_id = 'base_link'
    t.transform.translation.x, t.transform.rotation.w = 0.30, 1.0
    harness.io.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS).publish(TFMessage(transforms=[t]))
    spin_until(executor, lambda: len(mpc._tf_static.tree) == 1, 5.0, '/tf_static taken')
    stamp = scan_stamp(2)
    harness.scan(stamp, [math.inf] * len(SCAN_ANGLES))
    harness.status(stamp)
    harness.wait_answer(stamp)
    assert mpc._laser_x == 0.30 and mpc._controller is not before
    assert mpc._controller.params.laser_x == 0.30
    assert mpc._laser_pose == 'tf_static (laser: 0.300 m ahead of base_link)'
    # a scan in a frame neither /tf_static nor the vehicle file knows is not used: the status waits for its scan
    stamp = scan_stamp(3)
    msg_count = mpc.log.counters['unknown_frame_scans']
    scan = LaserScan(angle_min=-math.pi / 2, angle_max=math.pi / 2, angle_increment=math.pi / 180, range_max=30.0)
    scan.ranges = [math.inf] * len(SCAN_ANGLES)
    scan.header.stamp, scan.header.frame_id = stamp, 'front_laser'
    harness.scan_pub.publish(scan)
    spin_until(executor, lambda: mpc.log.counters['unknown_frame_scans'] == msg_count + 1, 5.0, 'the scan dropped')
    assert mpc._laser_pose.startswith("unknown frame 'front_laser'")


def test_the_end_of_an_episode_is_reported_at_once_with_its_id_and_state(ros_context, executor):
    # a long-lived stack's runner waits for this report: an episode can end before the periodic one (1 s wall)
    harness = Harness(ros_context, executor)
    episode_pub = harness.io.create_publisher(DiagnosticArray, '/sim/episode', LATCHED_GOAL_QOS)
    episode_pub.publish(episode_msg(3))
    spin_until(executor, lambda: harness.mpc._episodes.episode_id == 3, 5.0, 'episode 3 seen')
    harness.odom(stamp=scan_stamp(0))
    harness.spin_for(0.1)
    harness.heading(scan_stamp(1), 0.5)
    harness.status(scan_stamp(1))
    harness.wait_answer(scan_stamp(1))
    spin_until(executor, lambda: harness.diagnostics, 5.0, 'the report of the first command')
    assert harness.diagnostics[-1]['episode_state'] == 'running'
    reports = len(harness.diagnostics)
    episode_pub.publish(episode_msg(3, 'REACHED'))
    spin_until(executor, lambda: len(harness.diagnostics) > reports, 0.5, 'a report within 0.5 s of the end')
    final = harness.diagnostics[-1]
    assert (final['episode'], final['episode_state'], final['commands']) == ('3', 'reached', '1')
