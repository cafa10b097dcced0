"""The simulator's message conversions (vphmpc_sim/conversions.py): fields, frames and round trips."""

import math

import numpy as np
import pytest
from ackermann_msgs.msg import AckermannDriveStamped
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped

from vphmpc_ros.ros.conversions import (
    laser_scan_to_polar,
    msg_to_episode_id,
    msg_to_episode_state,
    odometry_to_pose2d,
    quaternion_to_yaw,
    sec_to_stamp,
    stamp_to_sec,
)
from vphmpc_sim.conversions import (
    clock_to_msg,
    drive_msg_to_command,
    episode_to_msg,
    goal_to_msg,
    initialpose_to_pose2d,
    msg_to_episode,
    planar_transform_to_msg,
    sim_scan_to_msg,
    transforms_to_tf_message,
    vehicle_state_to_odometry,
)
from vphmpc_sim.episode import Collision, EpisodeState, EpisodeStatus
from vphmpc_sim.geometry import Pose2D
from vphmpc_sim.laser import LaserConfig
from vphmpc_sim.simulator import VehicleState


def test_scan_keeps_rep117_values_and_the_beam_geometry():
    laser = LaserConfig()
    ranges = np.linspace(1.0, 9.0, 181)
    ranges[3], ranges[4] = math.inf, -math.inf
    msg = sim_scan_to_msg(ranges, laser, sec_to_stamp(1.25), 'laser')
    assert msg.header.frame_id == 'laser' and stamp_to_sec(msg.header.stamp) == 1.25
    assert msg.scan_time == pytest.approx(0.05) and msg.range_max == 80.0
    polar = laser_scan_to_polar(msg)  # vph_node's reading of the same message
    assert np.allclose(polar.angles, laser.angles(), atol=1e-6)
    assert np.isposinf(polar.ranges[3]) and np.isneginf(polar.ranges[4])
    assert np.allclose(np.delete(polar.ranges, [3, 4]), np.delete(ranges, [3, 4]), rtol=1e-6)


def test_odometry_pose_and_body_twist():
    state = VehicleState(
        time=2.0, pose=Pose2D(1.0, -2.0, 2.5), z=0.09, v_x=1.2, v_y=-0.01, yaw_rate=0.3, steering_angle=0.1
    )
    msg = vehicle_state_to_odometry(state, sec_to_stamp(2.0), 'odom', 'base_link')
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
    x, y, yaw, speed = odometry_to_pose2d(msg)  # the reading of vph_node and mpc_node
    assert (x, y, speed) == (1.0, -2.0, 1.2) and yaw == pytest.approx(2.5)
    assert msg.twist.twist.linear.y == -0.01 and msg.twist.twist.angular.z == 0.3 and msg.pose.pose.position.z == 0.09


def test_transforms_clock_and_goal():
    tf = planar_transform_to_msg(0.75, 0.0, 0.16, math.pi / 2, sec_to_stamp(0.5), 'base_link', 'laser')
    assert (tf.header.frame_id, tf.child_frame_id) == ('base_link', 'laser')
    assert quaternion_to_yaw(tf.transform.rotation) == pytest.approx(math.pi / 2)
    assert transforms_to_tf_message([tf]).transforms[0].transform.translation.z == 0.16
    assert stamp_to_sec(clock_to_msg(3.05).clock) == pytest.approx(3.05)
    goal = goal_to_msg(40.0, -1.0, sec_to_stamp(0.0), 'odom')
    assert (goal.pose.position.x, goal.pose.position.y, goal.pose.orientation.w) == (40.0, -1.0, 1.0)


def test_episode_round_trip_and_levels():
    state = EpisodeState(EpisodeStatus.COLLISION, 12.5, 10.25, 2, 0.0, Collision(12.5, 3.0, 1.0))
    msg = episode_to_msg(state, sec_to_stamp(12.5), 3)
    assert msg.status[0].name == 'episode' and msg.status[0].level == DiagnosticStatus.ERROR
    assert msg_to_episode(msg) == {
        'status': 'collision',
        'episode': 3,
        'time': 12.5,
        'path_length': 10.25,
        'waypoint': 2,
        'min_clearance': 0.0,
    }
    running = EpisodeState(EpisodeStatus.RUNNING, 0.0, 0.0, 0, math.inf)
    running = msg_to_episode(episode_to_msg(running, sec_to_stamp(0.0), 0))
    assert running['min_clearance'] == math.inf and running['episode'] == 0
    with pytest.raises(ValueError, match='episode'):
        msg_to_episode(type(msg)())
    del msg.status[0].values[0]  # the id
    with pytest.raises(ValueError, match="'episode'"):
        msg_to_episode(msg)


@pytest.mark.parametrize('status', list(EpisodeStatus))
def test_every_episode_status_goes_on_sim_episode_as_its_name(status):
    # an end the referee declares (stuck) is published like the others; the controllers read it by name
    state = EpisodeState(status, 4.0, 2.0, 0, 1.0)
    msg = episode_to_msg(state, sec_to_stamp(4.0), 1)
    assert msg_to_episode(msg)['status'] == status.value == msg_to_episode_state(msg)
    expected = {'collision': DiagnosticStatus.ERROR, 'timeout': DiagnosticStatus.WARN, 'stuck': DiagnosticStatus.WARN}
    assert msg.status[0].level == expected.get(status.value, DiagnosticStatus.OK)


def test_the_controller_nodes_read_the_episode_id_of_the_simulator():
    # vphmpc_ros.ros.conversions.msg_to_episode_id: the nodes' reader (they may not import vphmpc_sim)
    msg = episode_to_msg(EpisodeState(EpisodeStatus.RUNNING, 1.5, 0.5, 0, math.inf), sec_to_stamp(1.5), 7)
    assert msg_to_episode_id(msg) == 7
    with pytest.raises(ValueError, match='no status named "episode"'):
        msg_to_episode_id(type(msg)())
    del msg.status[0].values[0]  # the id
    with pytest.raises(ValueError, match='without the value'):
        msg_to_episode_id(msg)


def initialpose(frame, x, y, q):
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = frame
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    return msg


def test_initialpose_to_planar_pose():
    half = math.sqrt(0.5)
    frame, pose = initialpose_to_pose2d(initialpose('odom', 2.0, -1.0, (0.0, 0.0, half, half)))  # a quarter left
    assert frame == 'odom' and (pose.x, pose.y) == (2.0, -1.0) and pose.yaw == pytest.approx(math.pi / 2)
    # not normalised (RViz normalises; a hand-written message may not): the same quarter turn
    assert initialpose_to_pose2d(initialpose('map', 0.0, 0.0, (0.0, 0.0, 3.0, 3.0)))[1].yaw == pytest.approx(
        math.pi / 2
    )
    assert initialpose_to_pose2d(initialpose('odom', 0.0, 0.0, (0.0, 0.0, 0.0, 1.0)))[1].yaw == 0.0
    with pytest.raises(ValueError, match='zero orientation'):
        initialpose_to_pose2d(initialpose('odom', 0.0, 0.0, (0.0, 0.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match='non-finite'):
        initialpose_to_pose2d(initialpose('odom', math.nan, 0.0, (0.0, 0.0, 0.0, 1.0)))


def test_drive_message_to_command():
    msg = AckermannDriveStamped()
    msg.drive.speed, msg.drive.steering_angle = 1.5, -0.25
    msg.drive.steering_angle_velocity, msg.drive.acceleration = 0.5, 2.0
    cmd = drive_msg_to_command(msg)
    assert (cmd.speed, cmd.steering_angle, cmd.steering_angle_velocity, cmd.acceleration) == (1.5, -0.25, 0.5, 2.0)
    msg.drive.speed = math.nan
    assert not drive_msg_to_command(msg).is_finite()
