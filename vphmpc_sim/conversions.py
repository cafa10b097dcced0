"""Message conversion of the simulator node: ``drive`` and ``initialpose`` in; ``scan``, ``odom``, ``/tf``,
``/clock``, ``goal_pose``, ``sim/episode`` out. The generic conversions (stamps, quaternions, diagnostics) are
:mod:`vphmpc_ros.ros.conversions`.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.ros.conversions import float32_array, sec_to_stamp, yaw_to_quaternion
from vphmpc_sim.geometry import Pose2D

EPISODE_STATUS_NAME = 'episode'
_EPISODE_FLOATS = ('time', 'path_length', 'min_clearance')


def sim_scan_to_msg(ranges, laser, stamp: Time, frame_id: str):
    """Simulated ranges (N,) [m] (+inf = no return, -inf = too close, REP 117) and a
    :class:`~vphmpc_sim.laser.LaserConfig` -> ``sensor_msgs/LaserScan`` (beams counter-clockwise from
    -fov/2, ``scan_time`` = 1/rate, all beams taken at ``stamp``).
    """
    msg = LaserScan(
        angle_min=float(-0.5 * laser.fov),
        angle_max=float(0.5 * laser.fov),
        angle_increment=float(laser.angle_increment),
        time_increment=0.0,
        scan_time=float(1.0 / laser.rate),
        range_min=float(laser.range_min),
        range_max=float(laser.range_max),
        ranges=float32_array(ranges),
    )
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    return msg


def vehicle_state_to_odometry(state, stamp: Time, frame_id: str, child_frame_id: str):
    """:class:`~vphmpc_sim.simulator.VehicleState` -> ``nav_msgs/Odometry``: pose of ``child_frame_id``
    (base_link) in ``frame_id`` (odom) [m, rad]; twist in the child frame (REP 105) [m/s, rad/s]. Ground truth:
    covariances zero.
    """
    msg = Odometry(child_frame_id=child_frame_id)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.pose.position = Point(x=float(state.pose.x), y=float(state.pose.y), z=float(state.z))
    msg.pose.pose.orientation = yaw_to_quaternion(float(state.pose.yaw))
    msg.twist.twist.linear.x = float(state.v_x)
    msg.twist.twist.linear.y = float(state.v_y)
    msg.twist.twist.angular.z = float(state.yaw_rate)
    return msg


def planar_transform_to_msg(x: float, y: float, z: float, yaw: float, stamp: Time, frame_id: str, child_frame_id: str):
    """A transform of ``child_frame_id`` in ``frame_id``: translation [m] and a rotation ``yaw`` [rad] about z
    -> ``geometry_msgs/TransformStamped``.
    """
    msg = TransformStamped(child_frame_id=child_frame_id)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = (
        float(x),
        float(y),
        float(z),
    )
    msg.transform.rotation = yaw_to_quaternion(float(yaw))
    return msg


def transforms_to_tf_message(transforms):
    """``TransformStamped`` list -> ``tf2_msgs/TFMessage``."""
    return TFMessage(transforms=list(transforms))


def clock_to_msg(t: float):
    """Simulated time [s] -> ``rosgraph_msgs/Clock``."""
    return Clock(clock=sec_to_stamp(t))


def goal_to_msg(x: float, y: float, stamp: Time, frame_id: str):
    """A goal position [m] -> ``geometry_msgs/PoseStamped`` (orientation identity: only the position matters)."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position = Point(x=float(x), y=float(y), z=0.0)
    msg.pose.orientation.w = 1.0
    return msg


def episode_to_msg(episode, stamp: Time, episode_id: int):
    """:class:`~vphmpc_sim.episode.EpisodeState` of episode ``episode_id`` -> ``DiagnosticArray`` for
    ``/sim/episode``: one status named ``episode``; ``message`` running | reached | collision | timeout | stuck;
    ``values`` ``episode`` (the id: 0, 1, 2, ... per sim_node process), ``time`` [s], ``path_length`` [m],
    ``waypoint`` (index of the current goal), ``min_clearance`` [m] (``inf`` without obstacles).
    Level OK while running or reached, WARN on timeout or stuck (the controller gave up), ERROR on collision.
    """
    level = {
        'running': DiagnosticStatus.OK,
        'reached': DiagnosticStatus.OK,
        'timeout': DiagnosticStatus.WARN,
        'stuck': DiagnosticStatus.WARN,
        'collision': DiagnosticStatus.ERROR,
    }[episode.status.value]
    values = [KeyValue(key=k, value=repr(float(getattr(episode, k)))) for k in _EPISODE_FLOATS]
    values.insert(2, KeyValue(key='waypoint', value=str(int(episode.waypoint))))
    values.insert(0, KeyValue(key='episode', value=str(int(episode_id))))
    msg = DiagnosticArray(
        status=[
            DiagnosticStatus(
                level=level,
                name=EPISODE_STATUS_NAME,
                message=episode.status.value,
                hardware_id='sim_node',
                values=values,
            )
        ]
    )
    msg.header.stamp = stamp
    return msg


def msg_to_episode(msg) -> dict:
    """``DiagnosticArray`` from ``/sim/episode`` -> {'status': str, 'episode', 'waypoint': int, 'time',
    'path_length', 'min_clearance': float}. Raises ``ValueError`` without an ``episode`` status or with a missing
    or unparsable value.
    """
    for status in msg.status:
        if status.name == EPISODE_STATUS_NAME:
            values = {kv.key: kv.value for kv in status.values}
            try:
                return {
                    'status': status.message,
                    'episode': int(values['episode']),
                    'waypoint': int(values['waypoint']),
                    **{k: float(values[k]) for k in _EPISODE_FLOATS},
                }
            except KeyError as exc:
                raise ValueError(f'episode status without the value {exc}') from None
    raise ValueError('no status named "episode" in the DiagnosticArray')


def initialpose_to_pose2d(msg) -> tuple[str, Pose2D]:
    """``geometry_msgs/PoseWithCovarianceStamped`` (RViz's "2D Pose Estimate") -> (frame id, planar pose [m, m,
    rad]): the position's x and y and the yaw of the orientation, normalised first (roll, pitch, z and the
    covariance are ignored). Raises ``ValueError`` for a non-finite field or a zero quaternion.
    """
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    fields = (p.x, p.y, q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in fields):
        raise ValueError(f'non-finite pose {fields}')
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if norm == 0.0:
        raise ValueError('zero orientation quaternion')
    x, y, z, w = q.x / norm, q.y / norm, q.z / norm, q.w / norm
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return msg.header.frame_id, Pose2D(float(p.x), float(p.y), yaw)


def drive_msg_to_command(msg):
    """``ackermann_msgs/AckermannDriveStamped`` -> :class:`~vphmpc_ros.core.command.DriveCommand` (speed [m/s],
    steering angle [rad], steering angle velocity [rad/s] and acceleration [m/s^2] limits, 0 = as fast as
    possible; jerk is not modelled). Values pass through unchecked: the simulator ignores non-finite ones.
    """
    d = msg.drive
    return DriveCommand(
        speed=float(d.speed),
        steering_angle=float(d.steering_angle),
        steering_angle_velocity=float(d.steering_angle_velocity),
        acceleration=float(d.acceleration),
    )
