"""Inputs that lie, through the nodes (README "Fault injection"): scan headers that contradict themselves, scans of
any valid geometry (270 and 360 deg, reversed, 1081 beams), and quaternions that are not rotations, on vph_node's
/scan, /odom and /goal_pose and mpc_node's /odom, /vph/desired_heading, /scan and /goal_pose.

Expected values come from the scene's geometry (harnesses of test_vph_node.py and test_mpc_node.py).
"""

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Quaternion
from sensor_msgs.msg import LaserScan
from test_mpc_node import Harness as MpcHarness
from test_mpc_node import scan_stamp
from test_vph_node import BASE, RANGE_MAX, T0, Harness, goal_at, goal_msg, odom_msg

from vphmpc_ros.core.status import VphState
from vphmpc_ros.ros.conversions import msg_to_vph_status, sec_to_stamp, stamp_key
from vphmpc_ros.ros.processes import spin_until

DEG = math.pi / 180.0  # [rad]


def header_scan(t, ranges, angle_min=-90 * DEG, angle_max=90 * DEG, angle_increment=DEG, range_min=0.0, **kw):
    """A LaserScan stamped ``t`` [s] with the header given (the paper's 181-beam laser by default)."""
    msg = LaserScan(
        angle_min=angle_min,
        angle_max=angle_max,
        angle_increment=angle_increment,
        range_min=range_min,
        range_max=kw.get('range_max', RANGE_MAX),
        ranges=np.asarray(ranges, dtype=np.float32).tolist(),
    )
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = 'laser'
    return msg


def scaled_yaw(yaw, scale):
    """The quaternion of a rotation ``yaw`` [rad] about z, multiplied by ``scale``."""
    return Quaternion(x=0.0, y=0.0, z=scale * math.sin(yaw / 2), w=scale * math.cos(yaw / 2))


class RecordingLogger:
    """Stands in for a node's logger: records (level, message, throttle [s]) of each warning, info and error instead
    of writing them (rclpy's throttling keys on the call site, which a forwarding wrapper would share).
    """

    def __init__(self, logger):
        self.logger, self.calls = logger, []

    def __getattr__(self, name):
        if name not in ('warning', 'warn', 'info', 'error'):
            return getattr(self.logger, name)

        def record(message, **kwargs):
            self.calls.append((name, message, kwargs.get('throttle_duration_sec')))
            return True

        return record

    def warnings(self, text):
        return [call for call in self.calls if call[0] in ('warning', 'warn') and text in call[1]]


@pytest.fixture
def vph(ros_context, executor):
    harness = Harness(ros_context, executor)
    harness.log = RecordingLogger(harness.vph.get_logger())
    harness.vph._logger = harness.log  # Node.get_logger() returns _logger
    harness.send_odom(t=T0)
    harness.send_goal(*goal_at(20 * DEG, 6.0))
    return harness


def send(harness, msg):
    """Publish the scan ``msg`` to vph_node and return the one status that answers it."""
    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    harness.scan_pub.publish(msg)
    harness.spin(lambda: harness.statuses_at(t), f'the status of the scan at {t} s')
    harness.spin_for(0.2)  # a heading, if one were sent, arrives by then
    (report,) = harness.statuses_at(t)
    return report


FREE = np.full(181, np.inf)

BAD_HEADERS = [
    # the case: 181 free beams with a zero increment were all read as -90 deg, status ok, heading -89.7 deg
    (dict(angle_increment=0.0), 'angle_increment: 0'),
    (dict(angle_increment=math.nan), 'angle_increment: not finite'),
    (dict(angle_min=-math.inf), 'angle_min: not finite'),
    (dict(angle_max=math.nan), 'angle_max: not finite'),
    # 181 ranges, but -90..90 deg in steps of 0.5 deg describes 361 beams
    (dict(angle_increment=0.5 * DEG), 'angle_increment: 181 ranges'),
    # an increment of the wrong sign: (90 - -90) / -1 + 1 = -179 beams
    (dict(angle_increment=-DEG), 'describe -179 beams'),
    (dict(range_min=5.0, range_max=1.0), 'range_max: must be greater than range_min'),
    (dict(range_min=-0.5), 'range_min: must be finite and >= 0'),
    (dict(range_max=math.nan), 'range_max: must be greater than range_min'),
]


@pytest.mark.parametrize(('header', 'field'), BAD_HEADERS, ids=[f for _, f in BAD_HEADERS])
def test_each_inconsistent_header_field_gives_bad_scan_naming_it_and_one_throttled_warning(vph, header, field):
    for k in range(3):
        report = send(vph, header_scan(T0 + 0.01 * k, FREE, **header))
        assert report.state is VphState.BAD_SCAN and field in report.reason, report.reason
        assert vph.statuses[-1].status[0].level == DiagnosticStatus.WARN
    assert vph.headings == []  # the controller brakes on bad_scan (test_mpc_node: not ok -> brake)
    assert vph.vph._counters.bad_scans == 3
    warnings = vph.log.warnings(field)
    assert warnings and all(throttle and throttle > 0.0 for _, _, throttle in warnings)
    assert send(vph, header_scan(T0 + 0.05, FREE)).state is VphState.OK  # the next good scan is used


def test_a_scan_without_ranges_is_a_bad_scan(vph):
    report = send(vph, header_scan(T0, []))
    assert report.state is VphState.BAD_SCAN and 'ranges: empty' in report.reason


def test_the_diagnostics_name_the_bad_field(ros_context, executor):
    harness = Harness(ros_context, executor, diagnostic_period=0.1)
    send(harness, header_scan(T0, FREE, angle_increment=0.0))
    harness.diagnostics.clear()
    harness.set_time(T0 + 0.15)
    harness.spin(lambda: harness.diagnostics, '/diagnostics')
    status = harness.diagnostics[-1].status[0]
    assert status.level == DiagnosticStatus.ERROR and status.message.startswith('bad scan: angle_increment: 0')


def wall_left(angles_deg, low=10.0, high=30.0, distance=2.0):
    """Ranges [m] of beams at ``angles_deg``: an obstacle 2 m away from ``low`` to ``high`` deg (left), else free."""
    angles_deg = np.asarray(angles_deg)
    return np.where((angles_deg >= low) & (angles_deg <= high), distance, np.inf)


@pytest.mark.parametrize(
    ('angle_min_deg', 'increment_deg', 'count'),
    [
        (-135.0, 0.25, 1081),  # 270 deg, 1081 beams (a Hokuyo UST-10LX class scanner)
        (-180.0, 1.0, 360),  # 360 deg, -180..179 deg
        (0.0, 1.0, 360),  # 360 deg, 0..359 deg: the goal at +20 deg and the beams right of the vehicle above 180 deg
        (90.0, -1.0, 181),  # the paper's laser counting clockwise: +90..-90 deg
        (135.0, -0.25, 1081),  # the 270 deg scanner counting clockwise
    ],
)
def test_every_valid_geometry_steers_to_the_free_goal_beam(vph, angle_min_deg, increment_deg, count):
    # nothing in view, goal 20 deg left of the laser: 20 deg is a beam of each of these scanners, VPH+ picks it
    angle_max = (angle_min_deg + (count - 1) * increment_deg) * DEG
    report = send(vph, header_scan(T0, np.full(count, np.inf), angle_min_deg * DEG, angle_max, increment_deg * DEG))
    assert report.state is VphState.OK
    assert report.desired_heading == pytest.approx(BASE[2] + 20 * DEG, abs=1e-5)
    vph.spin(lambda: vph.histograms, 'the histogram')
    histogram = vph.histograms[-1]  # in increasing order, as VPH+ saw the beams
    assert histogram.angle_increment == pytest.approx(abs(increment_deg) * DEG)
    assert histogram.angle_min == pytest.approx(min(angle_min_deg * DEG, angle_max), abs=1e-6)
    assert len(histogram.ranges) == count


def test_a_reversed_scan_keeps_each_range_with_its_angle(vph):
    # an obstacle 10..30 deg left, the goal at 20 deg behind it: VPH+ must turn away from the left. Sent once
    # counter-clockwise and once clockwise (the same beams in the opposite order), the status is the same; read
    # with the ranges mirrored, the clockwise scan would show the obstacle on the right and the goal beam free
    forward_angles = np.arange(-90.0, 91.0)
    forward = send(vph, header_scan(T0, wall_left(forward_angles)))
    reversed_angles = forward_angles[::-1]
    backward = send(vph, header_scan(T0 + 0.01, wall_left(reversed_angles), 90 * DEG, -90 * DEG, -DEG))
    assert forward.state is backward.state is VphState.OK
    # the same up to the float32 rounding of the two headers' angles (~1e-7 rad)
    assert backward.desired_heading == pytest.approx(forward.desired_heading, abs=1e-6)
    assert backward.free_distance == pytest.approx(forward.free_distance, abs=1e-5)
    chosen = math.degrees(backward.desired_heading - BASE[2])
    assert not 10.0 - 5.0 <= chosen <= 30.0 + 5.0, chosen  # not through the obstacle (R = 0.5 m at 2 m: ~15 deg)


# --- quaternions --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ('orientation', 'reason'),
    [
        (scaled_yaw(90 * DEG, 2.0), 'norm 2'),  # the case: read as 126.9 deg by the unit-norm formula
        (Quaternion(x=0.0, y=0.0, z=0.0, w=0.0), 'norm 0'),  # read as yaw 0 before
        (Quaternion(x=0.0, y=0.0, z=math.nan, w=1.0), 'not finite'),
    ],
)
def test_odometry_and_goals_with_a_quaternion_that_is_no_rotation_are_rejected_and_counted(vph, orientation, reason):
    before = vph.vph._odom_wait.odometry.newest
    msg = odom_msg(T0 + 0.01)
    msg.pose.pose.orientation = orientation
    vph.odom_pub.publish(msg)
    vph.spin(lambda: vph.vph._counters.bad_odometry == 1, 'the bad odometry counted')
    assert vph.vph._odom_wait.odometry.newest is before
    assert vph.log.warnings('pose.orientation') and reason in vph.log.warnings('pose.orientation')[0][1]

    goal = goal_msg(*goal_at(-20 * DEG, 6.0))
    goal.pose.orientation = orientation
    kept = vph.vph._goal
    vph.goal_pub.publish(goal)
    vph.spin(lambda: vph.vph._counters.bad_goals == 1, 'the bad goal counted')
    assert vph.vph._goal == kept  # the previous goal (at +20 deg) stays
    assert send(vph, header_scan(T0 + 0.01, FREE)).desired_heading == pytest.approx(BASE[2] + 20 * DEG, abs=1e-5)


def test_a_quaternion_off_unit_by_rounding_reads_as_its_rotation(vph):
    # yaw 90 deg scaled by 1.005 (within the 1 % tolerance): the base heading is 90 deg, the goal beam 90 + 20 deg
    msg = odom_msg(T0 + 0.01, yaw=90 * DEG)
    msg.pose.pose.orientation = scaled_yaw(90 * DEG, 1.005)
    vph.odom_pub.publish(msg)
    vph.spin(lambda: vph.vph._odom_wait.odometry.newest.yaw > 1.0, 'the odometry')
    assert vph.vph._odom_wait.odometry.newest.yaw == pytest.approx(90 * DEG, abs=1e-12)
    assert vph.vph._counters.bad_odometry == 0


# --- mpc_node -----------------------------------------------------------------------------------------------------


@pytest.fixture
def mpc(ros_context, executor):
    harness = MpcHarness(ros_context, executor)
    harness.log = RecordingLogger(harness.mpc.get_logger())
    harness.mpc._logger = harness.log
    return harness


def heading_msg(stamp, orientation):
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = stamp, 'odom'
    msg.pose.orientation = orientation
    return msg


def test_mpc_node_rejects_a_desired_heading_that_is_no_rotation_and_brakes(mpc):
    mpc.odom()
    mpc.spin_for(0.1)
    good = scan_stamp(1)
    mpc.heading(good, 0.5)
    mpc.status(good)
    assert mpc.wait_answer(good).drive.speed > 0.0  # a good set: driven
    bad = scan_stamp(2)
    mpc.heading_pub.publish(heading_msg(bad, scaled_yaw(90 * DEG, 2.0)))  # the issue's: read as 126.9 deg before
    mpc.scan(bad, (math.inf,) * 181)
    mpc.status(bad)
    assert mpc.wait_answer(bad).drive.speed == 0.0  # its heading never came: the status brakes (heading_missing)
    assert mpc.mpc.log.counters['bad_messages'] == 1
    assert mpc.mpc.log.counters['missing_headings'] == 1
    assert mpc.mpc.log.last_bad_message.startswith('vph/desired_heading: pose.orientation: quaternion norm 2')
    assert mpc.log.warnings('vph/desired_heading')


def test_mpc_node_brakes_on_a_bad_scan_status_with_it_as_the_reason(mpc):
    mpc.odom()
    mpc.spin_for(0.1)
    stamp = scan_stamp(1)
    mpc.status(stamp, state=VphState.BAD_SCAN)
    assert mpc.wait_answer(stamp).drive.speed == 0.0
    spin_until(mpc.executor, lambda: mpc.mpc.log.last is not None, 2.0, 'the brake logged')
    assert mpc.mpc.log.last.solver_status == 'bad_scan'


def test_mpc_node_rejects_odometry_that_is_no_rotation(mpc):
    msg = odom_msg(T0)
    msg.pose.pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    mpc.odom_pub.publish(msg)
    mpc.spin_for(0.3)
    assert mpc.mpc.log.counters['bad_messages'] == 1
    assert mpc.mpc.log.last_bad_message == 'odom: pose.orientation: quaternion norm 0 is not 1: (0.0, 0.0, 0.0, 0.0)'


@pytest.fixture
def ftg(ros_context, executor):
    return MpcHarness(ros_context, executor, controller='ftg')


def ftg_scan(harness, stamp, msg):
    msg.header.stamp = stamp
    harness.scan_pub.publish(msg)


def test_the_scan_baselines_reject_a_bad_header_and_brake(ftg):
    ftg.odom()
    ftg.goal(10.0, 0.0)
    ftg.spin_for(0.1)
    stamp = scan_stamp(1)
    ftg_scan(ftg, stamp, header_scan(0.0, FREE, angle_increment=0.0))
    ftg.status(stamp)  # even if a status said ok, there is no scan of its stamp to decide on
    answer = ftg.wait_answer(stamp)
    assert answer.drive.speed == 0.0
    assert ftg.mpc.log.last_bad_message.startswith('scan: angle_increment: 0 with 181 beams')


def test_the_scan_baselines_take_a_reversed_scan_as_the_same_scan(ftg):
    # a wall 10..30 deg left: FTG steers the same for the scan counter-clockwise and clockwise
    ftg.odom()
    ftg.goal(10.0, 0.0)
    ftg.spin_for(0.1)
    angles = np.arange(-90.0, 91.0)
    answers = []
    for k, msg in enumerate(
        (
            header_scan(0.0, wall_left(angles)),
            header_scan(0.0, wall_left(angles[::-1]), 90 * DEG, -90 * DEG, -DEG),
        )
    ):
        stamp = scan_stamp(1 + k)
        ftg_scan(ftg, stamp, msg)
        ftg.status(stamp)
        answers.append(ftg.wait_answer(stamp).drive)
    assert answers[0].speed > 0.0 and all(math.isfinite(a.steering_angle) for a in answers)
    # the same up to the float32 rounding of the two headers' angles (~1e-7 rad)
    assert answers[1].steering_angle == pytest.approx(answers[0].steering_angle, abs=1e-6)
    assert answers[1].speed == pytest.approx(answers[0].speed, abs=1e-6)


def test_a_status_round_trip_keeps_the_reason():
    from vphmpc_ros.core.status import VphStatusReport
    from vphmpc_ros.ros.conversions import vph_status_to_msg

    report = VphStatusReport(VphState.BAD_SCAN, T0, reason='angle_increment: 0 with 181 beams')
    back = msg_to_vph_status(vph_status_to_msg(report, sec_to_stamp(T0)))
    assert back.state is VphState.BAD_SCAN and back.reason == report.reason
    assert stamp_key(sec_to_stamp(back.stamp)) == stamp_key(sec_to_stamp(T0))


def test_a_status_round_trip_keeps_the_subgoal_and_the_way_behind():
    from vphmpc_ros.core.status import VphStatusReport
    from vphmpc_ros.ros.conversions import vph_status_to_msg

    report = VphStatusReport(VphState.BLOCKED, T0, subgoal_bearing=-2.5, way_behind=True)
    back = msg_to_vph_status(vph_status_to_msg(report, sec_to_stamp(T0)))
    assert back.subgoal_bearing == -2.5 and back.way_behind is True
    plain = msg_to_vph_status(vph_status_to_msg(VphStatusReport(VphState.OK, T0), sec_to_stamp(T0)))
    assert math.isnan(plain.subgoal_bearing) and plain.way_behind is False


def test_a_status_round_trip_keeps_the_reference_path_to_a_tenth_of_a_millimetre():
    from vphmpc_ros.core.status import VphStatusReport
    from vphmpc_ros.ros.conversions import vph_status_to_msg

    poses = ((1.23456, -2.0, 0.5), (1.33456, -1.99, math.pi))
    report = VphStatusReport(VphState.OK, T0, reference_path=poses)
    back = msg_to_vph_status(vph_status_to_msg(report, sec_to_stamp(T0)))
    assert len(back.reference_path) == 2
    for got, sent in zip(back.reference_path, poses):
        assert got == pytest.approx(sent, abs=5e-5)  # 4 decimals
    plain = msg_to_vph_status(vph_status_to_msg(VphStatusReport(VphState.OK, T0), sec_to_stamp(T0)))
    assert plain.reference_path == ()


@pytest.mark.parametrize('text', ['1,2', '1,2,3;4,5', '1,2,nan', 'a,b,c', '1,2,3;'])
def test_a_status_with_a_malformed_reference_path_is_refused(text):
    from diagnostic_msgs.msg import KeyValue

    from vphmpc_ros.core.status import VphStatusReport
    from vphmpc_ros.ros.conversions import vph_status_to_msg

    msg = vph_status_to_msg(VphStatusReport(VphState.OK, T0), sec_to_stamp(T0))
    msg.status[0].values.append(KeyValue(key='reference_path', value=text))
    with pytest.raises(ValueError):
        msg_to_vph_status(msg)
