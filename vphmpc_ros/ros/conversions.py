"""Message conversion, in one place: ROS messages <-> the arrays and dataclasses of the pure cores.

Nodes import from here; cores never see a message type. Keep each function small and symmetric where a
round trip makes sense (tests check the round trips).

Inputs are checked here, once, for every node: a scan's header (:mod:`vphmpc_ros.core.scan_header`) and every
quaternion read (:mod:`vphmpc_ros.core.orientation`). What cannot be used raises :class:`InputError` (a
``ValueError``) whose message names the field; the node counts it, warns (throttled) and does what is safe.
"""

from __future__ import annotations

import array
import functools
import math

import numpy as np
from ackermann_msgs.msg import AckermannDrive, AckermannDriveStamped
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, Quaternion
from nav_msgs.msg import Path
from sensor_msgs.msg import LaserScan
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from vphmpc_ros.core.orientation import OrientationError, planar_yaw
from vphmpc_ros.core.scan_arrays import limited_ranges
from vphmpc_ros.core.scan_header import beams_in_increasing_order, scan_header_problem
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.vph import PolarScan


class InputError(ValueError):
    """A message field that cannot be used; the message names the field (``angle_increment: 0 with 181 beams``)."""


def stamp_to_sec(stamp: Time) -> float:
    """``builtin_interfaces/Time`` -> seconds [s]."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float) -> Time:
    """Seconds [s] (>= 0) -> ``builtin_interfaces/Time``, rounded to the nanosecond."""
    total_ns = int(round(t * 1e9))
    return Time(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


def stamp_key(stamp: Time) -> tuple[int, int]:
    """A hashable, exact key of a stamp, for pairing messages stamped by the same scan."""
    return (stamp.sec, stamp.nanosec)


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds: exact and ordered like time, the stamps of the pairing
    (:mod:`vphmpc_ros.core.pairing`; a float of seconds since 1970 has a 0.2 us resolution).
    """
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0) -> ``builtin_interfaces/Time``; the inverse of :func:`stamp_to_ns`."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about z by ``yaw`` [rad] -> unit quaternion."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def float32_array(values):
    """(N,) numbers -> ``array.array('f')``, the type rclpy stores float32 sequences in: assigning one is a copy of
    bytes, where a list is checked and converted element by element (a 181-beam scan every step).
    """
    return array.array('f', np.asarray(values, dtype=np.float32).tobytes())


def quaternion_to_yaw(q: Quaternion, field: str = 'orientation') -> float:
    """Quaternion -> yaw [rad] in (-pi, pi] (the rotation about z; roll and pitch ignored), read as its normalised
    self (:func:`vphmpc_ros.core.orientation.planar_yaw`). Raises :class:`InputError` naming ``field`` for a zero,
    non-finite or far-from-unit quaternion.
    """
    try:
        return planar_yaw(q.x, q.y, q.z, q.w)
    except OrientationError as exc:
        raise InputError(f'{field}: {exc}') from None


# --- /vph/status (diagnostic_msgs/DiagnosticArray) ------------------------------------------------------------

VPH_STATUS_NAME = 'vph'
_VPH_STATUS_FLOATS = (
    'free_distance',
    'goal_distance',
    'desired_heading',
    'goal_bearing',
    'heading_free_distance',
    'subgoal_bearing',
)


def vph_status_to_msg(report, stamp: Time):
    """:class:`~vphmpc_ros.core.status.VphStatusReport` -> ``DiagnosticArray`` with one status named ``vph``; the
    report's ``reason``, when it has one, as the value ``reason``.
    """
    level = DiagnosticStatus.OK if report.state in (VphState.OK, VphState.GOAL_REACHED) else DiagnosticStatus.WARN
    status = DiagnosticStatus(
        level=level,
        name=VPH_STATUS_NAME,
        message=report.state.value,
        hardware_id='vph',
        values=[KeyValue(key=k, value=repr(float(getattr(report, k)))) for k in _VPH_STATUS_FLOATS]
        + ([KeyValue(key='reason', value=report.reason)] if report.reason else [])
        + ([KeyValue(key='way_behind', value='true')] if report.way_behind else [])
        + (
            [KeyValue(key='reference_path', value=format_reference_path(report.reference_path))]
            if report.reference_path
            else []
        ),
    )
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


def format_reference_path(poses) -> str:
    """The status's ``reference_path`` poses ((x [m], y [m], yaw [rad]), ...) as text: ``x,y,yaw`` per pose,
    ``;`` between poses, 4 decimals (0.1 mm, 1e-4 rad).
    """
    return ';'.join(f'{x:.4f},{y:.4f},{yaw:.4f}' for x, y, yaw in poses)


def parse_reference_path(text: str) -> tuple[tuple[float, float, float], ...]:
    """Inverse of :func:`format_reference_path` (``''`` -> ``()``); ``ValueError`` for anything else, also for a
    pose that is not finite.
    """
    if not text:
        return ()
    poses = []
    for item in text.split(';'):
        values = tuple(float(v) for v in item.split(','))
        if len(values) != 3 or not all(math.isfinite(v) for v in values):
            raise ValueError(f'reference_path: expected finite x,y,yaw per pose, got {item!r}')
        poses.append(values)
    return tuple(poses)


def msg_to_vph_status(msg):
    """``DiagnosticArray`` from ``/vph/status`` -> :class:`~vphmpc_ros.core.status.VphStatusReport`.

    Raises ``ValueError`` for a message without a ``vph`` status, an unknown state or an unparsable value.
    """
    for status in msg.status:
        if status.name == VPH_STATUS_NAME:
            values = {kv.key: kv.value for kv in status.values}
            floats = {k: float(values[k]) for k in _VPH_STATUS_FLOATS if k in values}
            return VphStatusReport(
                state=VphState(status.message),
                stamp=stamp_to_sec(msg.header.stamp),
                reason=values.get('reason', ''),
                way_behind=values.get('way_behind', 'false') == 'true',
                reference_path=parse_reference_path(values.get('reference_path', '')),
                **floats,
            )
    raise ValueError('no status named "vph" in the DiagnosticArray')


# --- /sim/episode (diagnostic_msgs/DiagnosticArray), as vphmpc_sim.conversions.episode_to_msg builds it -----------


def msg_to_episode_id(msg) -> int:
    """The episode id of a ``/sim/episode`` message: the value ``episode`` of its status named ``episode``.

    Raises ``ValueError`` without that status or value, or for a value that is no integer.
    """
    for status in msg.status:
        if status.name == 'episode':
            values = {kv.key: kv.value for kv in status.values}
            if 'episode' not in values:
                raise ValueError('episode status without the value "episode"')
            return int(values['episode'])
    raise ValueError('no status named "episode" in the DiagnosticArray')


def msg_to_episode_state(msg) -> str:
    """How the episode of a ``/sim/episode`` message stands: the ``message`` of its status named ``episode``
    (``running``, or how it ended: ``reached``, ``collision``, ``timeout``, ``stuck``); '' without that status.
    """
    for status in msg.status:
        if status.name == 'episode':
            return str(status.message)
    return ''


# --- vph_node: /scan, /odom, /goal_pose in; /vph/desired_heading, /vph/histogram, /vph/markers out ------------


def laser_scan_to_polar(msg):
    """``sensor_msgs/LaserScan`` -> :class:`~vphmpc_ros.core.vph.PolarScan`: float64 ranges [m] as sent (REP 117) and
    beam angles [rad] ``angle_min + i * angle_increment``, in increasing order (a scan with a negative increment is
    reversed, each range kept with its angle), with ``range_min``/``range_max`` [m].

    Raises :class:`InputError` naming the field when the header is inconsistent
    (:func:`vphmpc_ros.core.scan_header.scan_header_problem`: the angles, the range count, the range limits).
    """
    # rclpy keeps a float32 sequence as an array('f'): read through its buffer, one copy to float64
    ranges = np.asarray(msg.ranges, dtype=np.float32).astype(np.float64)
    problem = scan_header_problem(
        msg.angle_min, msg.angle_max, msg.angle_increment, ranges.size, msg.range_min, msg.range_max
    )
    if problem is not None:
        raise InputError(problem)
    if msg.angle_increment < 0.0:
        ranges = ranges[::-1].copy()
    angles = _increasing_beam_angles(float(msg.angle_min), float(msg.angle_increment), ranges.size)
    return PolarScan(ranges=ranges, angles=angles, range_min=float(msg.range_min), range_max=float(msg.range_max))


@functools.lru_cache(maxsize=8)
def _increasing_beam_angles(angle_min: float, angle_increment: float, count: int) -> np.ndarray:
    """The beam angles (count,) [rad] of a scan header in increasing order
    (:func:`~vphmpc_ros.core.scan_header.beams_in_increasing_order`), read-only: computed once per scanner, since a
    scanner's header repeats scan after scan (and VPH+'s per-scanner constants are keyed by these angles).
    """
    _, angles = beams_in_increasing_order(np.zeros(count), angle_min, angle_increment)
    angles.flags.writeable = False  # shared by every scan of the scanner
    return angles


def increasing_scan_geometry(msg) -> tuple[float, float, float]:
    """(angle_min, angle_max, angle_increment) [rad] of ``msg``'s beams in the increasing order of
    :func:`laser_scan_to_polar`: the header itself for a positive increment, the last beam first otherwise.
    """
    if msg.angle_increment >= 0.0:
        return msg.angle_min, msg.angle_max, msg.angle_increment
    last = msg.angle_min + (len(msg.ranges) - 1) * msg.angle_increment  # [rad] the smallest angle
    return last, msg.angle_min, -msg.angle_increment


def laser_scan_to_arrays(msg):
    """``sensor_msgs/LaserScan`` -> (ranges (N,) [m], angles (N,) [rad]) for the scan baselines (ftg, dwa): as
    :func:`laser_scan_to_polar` (increasing angles; :class:`InputError` for a bad header), with finite readings
    beyond the scanner's limits read as VPH+ reads them (:func:`vphmpc_ros.core.scan_arrays.limited_ranges`:
    above ``range_max`` +inf, below ``range_min`` NaN).
    """
    scan = laser_scan_to_polar(msg)
    return limited_ranges(scan.ranges, scan.range_min, scan.range_max), scan.angles


def odometry_to_pose2d(msg) -> tuple[float, float, float, float]:
    """``nav_msgs/Odometry`` -> (x [m], y [m], yaw [rad], forward speed [m/s]): the child frame's planar pose in
    the header frame and ``twist.linear.x`` (body frame). Raises :class:`InputError` naming the field for a
    non-finite position or speed, or an orientation that is no rotation (:func:`quaternion_to_yaw`).
    """
    pose = msg.pose.pose
    yaw = quaternion_to_yaw(pose.orientation, 'pose.orientation')
    x, y, speed = pose.position.x, pose.position.y, msg.twist.twist.linear.x
    for name, value in (('pose.position.x', x), ('pose.position.y', y), ('twist.linear.x', speed)):
        if not math.isfinite(value):
            raise InputError(f'{name}: not finite ({value})')
    return x, y, yaw, speed


def pose_stamped_to_xy(msg) -> tuple[float, float]:
    """``geometry_msgs/PoseStamped`` (a goal) -> its position (x [m], y [m]) in ``msg.header.frame_id``. Raises
    :class:`InputError` naming the field for a non-finite position or an orientation that is no rotation (the goal's
    orientation is not used, but a message with a broken one is a broken message).
    """
    quaternion_to_yaw(msg.pose.orientation, 'pose.orientation')
    x, y = msg.pose.position.x, msg.pose.position.y
    for name, value in (('pose.position.x', x), ('pose.position.y', y)):
        if not math.isfinite(value):
            raise InputError(f'{name}: not finite ({value})')
    return x, y


def pose_stamped_to_yaw(msg) -> float:
    """``geometry_msgs/PoseStamped`` (a desired heading) -> the yaw [rad] of its orientation; :class:`InputError`
    naming the field for a quaternion that is no rotation.
    """
    return quaternion_to_yaw(msg.pose.orientation, 'pose.orientation')


def desired_heading_to_msg(x: float, y: float, heading: float, stamp: Time, frame_id: str):
    """Position (x, y) [m] and heading [rad] in ``frame_id`` -> ``geometry_msgs/PoseStamped`` (/vph/desired_heading)."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x = float(x)
    msg.pose.position.y = float(y)
    msg.pose.orientation = yaw_to_quaternion(heading)
    return msg


def vph_histogram_to_msg(result, scan_msg):
    """:class:`~vphmpc_ros.core.vph.VphResult` of ``scan_msg`` -> ``sensor_msgs/LaserScan`` (/vph/histogram): the scan's
    header and angles in increasing order (as VPH+ saw them: :func:`increasing_scan_geometry`), ``ranges`` = D_i [m]
    (NaN on unknown beams), ``intensities`` = C(i) [m].
    """
    angle_min, angle_max, angle_increment = increasing_scan_geometry(scan_msg)
    return LaserScan(
        header=scan_msg.header,
        angle_min=angle_min,
        angle_max=angle_max,
        angle_increment=angle_increment,
        time_increment=scan_msg.time_increment,
        scan_time=scan_msg.scan_time,
        range_min=0.0,
        range_max=scan_msg.range_max,
        ranges=float32_array(result.reachable),
        intensities=float32_array(result.cost),
    )


VPH_MARKER_BLOCKS = 'vph_blocks'  # one LINE_STRIP per block, at D_i along each beam
VPH_MARKER_DIRECTION = 'vph_direction'  # one ARROW along the chosen direction, as long as min(D, L)


def vph_markers_to_msg(result, angles, header, window_radius: float):
    """:class:`~vphmpc_ros.core.vph.VphResult` -> ``visualization_msgs/MarkerArray`` (/vph/markers) in the scan's frame.

    A DELETEALL first (so blocks of the previous scan vanish), then each block as a line through its points at the
    reachable distance D_i (capped at ``window_radius`` L [m]; unknown beams inside a merged block have none), red when
    concave (B = 0), amber otherwise, and the chosen direction as a green arrow of length min(D, L) [m]. ``angles``
    (n,) [rad].
    """

    def line_marker(ns: str, marker_id: int, kind: int, color: ColorRGBA, points: list) -> Marker:
        marker = Marker(header=header, ns=ns, id=marker_id, type=kind, action=Marker.ADD, color=color, points=points)
        marker.pose.orientation.w = 1.0
        marker.scale.x, marker.scale.y, marker.scale.z = 0.05, 0.12, 0.12  # [m] line width; arrow head
        return marker

    distance = np.minimum(result.reachable, window_radius)  # NaN stays NaN (fmin would draw it at L)
    with np.errstate(invalid='ignore'):  # NaN (unknown) beams: no point
        xs, ys = distance * np.cos(angles), distance * np.sin(angles)
    # the points of every block at once, as Python floats: the per-point work left is the Point itself
    finite = np.isfinite(distance)
    beams = finite.nonzero()[0]
    xs_list, ys_list = xs[beams].tolist(), ys[beams].tolist()
    blocks = np.asarray(result.blocks, dtype=np.intp).reshape(-1, 2)
    begin = np.searchsorted(beams, blocks[:, 0], side='left').tolist()  # first finite beam of each block
    end = np.searchsorted(beams, blocks[:, 1], side='right').tolist()  # after its last
    concave_blocks = (result.symbol[blocks[:, 0]] == 0).tolist()
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    for k in range(len(blocks)):
        color = ColorRGBA(r=0.9, g=0.1, b=0.1, a=1.0) if concave_blocks[k] else ColorRGBA(r=1.0, g=0.65, b=0.0, a=1.0)
        points = [Point(x=x, y=y) for x, y in zip(xs_list[begin[k] : end[k]], ys_list[begin[k] : end[k]])]
        markers.append(line_marker(VPH_MARKER_BLOCKS, k, Marker.LINE_STRIP, color, points))
    if result.direction is not None:
        length = float(min(result.free_distance, window_radius))
        tip = Point(x=length * math.cos(result.direction), y=length * math.sin(result.direction))
        markers.append(
            line_marker(VPH_MARKER_DIRECTION, 0, Marker.ARROW, ColorRGBA(r=0.1, g=0.8, b=0.1, a=1.0), [Point(), tip])
        )
    return MarkerArray(markers=markers)


#: compute times kept for a node's /diagnostics percentiles (16 min at 20 Hz; bounded: nodes run for hours)
COMPUTE_WINDOW = 20000


def compute_time_values(compute_ms) -> list[tuple[str, object]]:
    """The /diagnostics values of a node's compute times ``compute_ms`` [ms] (its last :data:`COMPUTE_WINDOW`): the
    last, p50, p99 and how many, the keys the episode runner reads; none before the first.
    """
    if not compute_ms:
        return []
    times = np.asarray(compute_ms)
    return [
        ('compute_time_ms', float(times[-1])),
        ('compute_time_p50_ms', float(np.percentile(times, 50))),
        ('compute_time_p99_ms', float(np.percentile(times, 99))),
        ('compute_samples', len(times)),
    ]


def diagnostics_to_msg(name: str, level: str, message: str, values, stamp: Time, hardware_id: str):
    """One ``DiagnosticStatus`` -> ``DiagnosticArray`` (/diagnostics). ``level``: ``ok``, ``warn`` or ``error``;
    ``values``: (key, value) pairs, floats written with 6 significant digits, anything else with ``str``.
    """
    levels = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN, 'error': DiagnosticStatus.ERROR}
    pairs = [KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v)) for k, v in values]
    msg = DiagnosticArray(
        status=[
            DiagnosticStatus(level=levels[level], name=name, message=message, hardware_id=hardware_id, values=pairs)
        ]
    )
    msg.header.stamp = stamp
    return msg


# --- mpc_node: /drive and /mpc/predicted_path out (odometry in: odometry_to_pose2d; diagnostics_to_msg) ------


def drive_command_to_msg(command, stamp: Time, frame_id: str):
    """:class:`~vphmpc_ros.core.command.DriveCommand` -> ``ackermann_msgs/AckermannDriveStamped`` (steering angle [rad],
    steering angle velocity [rad/s], speed [m/s], acceleration [m/s^2]; jerk 0 = as fast as possible).
    """
    msg = AckermannDriveStamped(
        drive=AckermannDrive(
            steering_angle=float(command.steering_angle),
            steering_angle_velocity=float(command.steering_angle_velocity),
            speed=float(command.speed),
            acceleration=float(command.acceleration),
        )
    )
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    return msg


def predicted_path_to_msg(states, stamp: Time, frame_id: str, sample_time: float):
    """Predicted states (N+1, 3) (x [m], y [m], yaw [rad]) -> ``nav_msgs/Path``; pose k is stamped
    ``stamp`` + k·``sample_time`` [s], the time the prediction places it at.
    """
    states = np.asarray(states, dtype=float)
    # vectorised: the stamps in integer nanoseconds (as sec_to_stamp rounds them), the quaternions' z and w; then
    # plain numbers into the fields (nested message constructors for the 31 poses were the slow part)
    total_ns = np.rint((stamp_to_sec(stamp) + np.arange(len(states)) * sample_time) * 1e9).astype(np.int64)
    half_yaw = 0.5 * states[:, 2]
    columns = zip(
        states[:, 0].tolist(),
        states[:, 1].tolist(),
        np.sin(half_yaw).tolist(),
        np.cos(half_yaw).tolist(),
        (total_ns // 1_000_000_000).tolist(),
        (total_ns % 1_000_000_000).tolist(),
    )
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    poses = []
    for x, y, qz, qw, sec, nanosec in columns:
        pose = PoseStamped()
        pose.header.stamp.sec, pose.header.stamp.nanosec = sec, nanosec
        pose.header.frame_id = frame_id
        position, orientation = pose.pose.position, pose.pose.orientation
        position.x, position.y = x, y
        orientation.z, orientation.w = qz, qw
        poses.append(pose)
    msg.poses = poses
    return msg
