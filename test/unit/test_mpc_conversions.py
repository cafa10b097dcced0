"""The conversions mpc_node uses (vphmpc_ros/ros/conversions.py): command -> AckermannDriveStamped (and back, through
the simulator's reader), predicted states -> nav_msgs/Path. Message types only; no rclpy context."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.ros.conversions import (
    drive_command_to_msg,
    predicted_path_to_msg,
    quaternion_to_yaw,
    stamp_to_sec,
)
from vphmpc_sim.conversions import drive_msg_to_command


def test_drive_command_to_msg_copies_every_field():
    command = DriveCommand(steering_angle=-0.25, steering_angle_velocity=1.2, speed=0.75, acceleration=2.0)
    msg = drive_command_to_msg(command, Time(sec=12, nanosec=500), 'base_link')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (12, 500, 'base_link')
    drive = msg.drive
    assert (
        drive.steering_angle,
        drive.steering_angle_velocity,
        drive.speed,
        drive.acceleration,
        drive.jerk,
    ) == pytest.approx((-0.25, 1.2, 0.75, 2.0, 0.0))  # float32 fields


def test_drive_command_round_trips_through_the_simulators_reader():
    command = DriveCommand(steering_angle=0.125, steering_angle_velocity=0.0, speed=1.5, acceleration=1.0)
    back = drive_msg_to_command(drive_command_to_msg(command, Time(sec=1), 'base_link'))
    assert (back.steering_angle, back.steering_angle_velocity, back.speed, back.acceleration) == (0.125, 0.0, 1.5, 1.0)


def test_predicted_path_to_msg_places_each_pose_at_its_time():
    states = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.1], [0.1, 0.005, 0.2]])
    msg = predicted_path_to_msg(states, Time(sec=3, nanosec=0), 'odom', 0.05)
    assert msg.header.frame_id == 'odom' and len(msg.poses) == 3
    for k, pose in enumerate(msg.poses):
        assert (pose.pose.position.x, pose.pose.position.y) == (states[k, 0], states[k, 1])
        assert quaternion_to_yaw(pose.pose.orientation) == pytest.approx(states[k, 2])
        assert stamp_to_sec(pose.header.stamp) == pytest.approx(3.0 + 0.05 * k)
        assert pose.header.frame_id == 'odom'


def test_laser_scan_to_arrays_reads_out_of_limit_values_as_vph_does():
    from sensor_msgs.msg import LaserScan

    from vphmpc_ros.ros.conversions import laser_scan_to_arrays

    msg = LaserScan(
        angle_min=-0.5,
        angle_max=1.5,  # the fifth beam: a consistent header (test_bad_inputs.py for inconsistent ones)
        angle_increment=0.5,
        range_min=0.1,
        range_max=10.0,
        ranges=[0.05, 2.0, 12.0, float('inf'), float('-inf')],
    )
    ranges, angles = laser_scan_to_arrays(msg)
    assert angles == pytest.approx([-0.5, 0.0, 0.5, 1.0, 1.5])
    # below range_min: invalid (NaN); in range: as is; above range_max: no return (+inf); inf values stay
    assert np.isnan(ranges[0]) and ranges[1] == 2.0 and ranges[2] == np.inf
    assert ranges[3] == np.inf and ranges[4] == -np.inf


def test_unusable_scanner_limits_are_not_applied():
    from vphmpc_ros.core.scan_arrays import limited_ranges

    assert list(limited_ranges([0.05, 50.0], 0.0, 0.0)) == [0.05, 50.0]  # range_max <= range_min
    assert list(limited_ranges([0.05, 50.0], float('nan'), 10.0)) == [0.05, 50.0]
