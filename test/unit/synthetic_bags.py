"""Write small rosbag2 bags with known /odom, /drive and /goal_pose contents, for the plot and bag tests."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vphmpc_ros.recording.bag_io import CONTRACT_BY_NAME, add_topic, open_writer, typestore

ODOM = 'nav_msgs/msg/Odometry'
DRIVE = 'ackermann_msgs/msg/AckermannDriveStamped'
GOAL = 'geometry_msgs/msg/PoseStamped'


def _t(name: str):
    return typestore().types[name]


def _stamp(t: float):
    ns = int(round(t * 1e9))
    return _t('builtin_interfaces/msg/Time')(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(t: float, frame: str):
    return _t('std_msgs/msg/Header')(stamp=_stamp(t), frame_id=frame)


def _vector(x=0.0, y=0.0, z=0.0):
    return _t('geometry_msgs/msg/Vector3')(x=x, y=y, z=z)


def _pose(x: float, y: float):
    return _t('geometry_msgs/msg/Pose')(
        position=_t('geometry_msgs/msg/Point')(x=x, y=y, z=0.0),
        orientation=_t('geometry_msgs/msg/Quaternion')(x=0.0, y=0.0, z=0.0, w=1.0),
    )


def odom_msg(stamp: float, x: float, y: float):
    """A nav_msgs/Odometry at (x, y) [m] stamped ``stamp`` [s]."""
    return _t(ODOM)(
        header=_header(stamp, 'odom'),
        child_frame_id='base_link',
        pose=_t('geometry_msgs/msg/PoseWithCovariance')(pose=_pose(x, y), covariance=np.zeros(36)),
        twist=_t('geometry_msgs/msg/TwistWithCovariance')(
            twist=_t('geometry_msgs/msg/Twist')(linear=_vector(), angular=_vector()), covariance=np.zeros(36)
        ),
    )


def drive_msg(stamp: float, steering: float, speed: float = 1.0):
    """An AckermannDriveStamped commanding ``steering`` [rad] at ``speed`` [m/s], stamped ``stamp`` [s]."""
    return _t(DRIVE)(
        header=_header(stamp, 'base_link'),
        drive=_t('ackermann_msgs/msg/AckermannDrive')(
            steering_angle=steering, steering_angle_velocity=0.0, speed=speed, acceleration=0.0, jerk=0.0
        ),
    )


def goal_msg(stamp: float, x: float, y: float):
    """A PoseStamped goal at (x, y) [m]."""
    return _t(GOAL)(header=_header(stamp, 'odom'), pose=_pose(x, y))


def write_bag(
    path: Path,
    storage: str,
    odom: Sequence[tuple[int, float, float, float]] = (),
    drive: Sequence[tuple[int, float, float]] = (),
    goals: Sequence[tuple[int, float, float]] = (),
    episode: dict | None = None,
) -> Path:
    """A bag at ``path`` with ``odom`` (receive ns, stamp s, x, y), ``drive`` (receive ns, stamp s, steering rad
    [, speed m/s]) and ``goals`` (receive ns, x, y), written in the order given; ``episode`` becomes ``episode.json``.
    """
    store = typestore()
    writer = open_writer(path, storage)
    connections = {
        topic: add_topic(writer, topic, CONTRACT_BY_NAME[topic].msgtype, CONTRACT_BY_NAME[topic].qos)
        for topic in ('/odom', '/drive', '/goal_pose')
    }
    for receive_ns, stamp, x, y in odom:
        writer.write(connections['/odom'], receive_ns, store.serialize_cdr(odom_msg(stamp, x, y), ODOM))
    for receive_ns, stamp, steering, *speed in drive:  # an optional fourth value: the speed [m/s] (default 1)
        writer.write(connections['/drive'], receive_ns, store.serialize_cdr(drive_msg(stamp, steering, *speed), DRIVE))
    for receive_ns, x, y in goals:
        writer.write(connections['/goal_pose'], receive_ns, store.serialize_cdr(goal_msg(0.0, x, y), GOAL))
    writer.close()
    if episode is not None:
        (path / 'episode.json').write_text(json.dumps(episode))
    return path
