"""Two processes exchange LaserScan and AckermannDriveStamped over DDS; received fields equal the sent ones."""

import math
import sys
from pathlib import Path

import numpy as np
import rclpy
from ackermann_msgs.msg import AckermannDriveStamped
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from vphmpc_ros.ros.processes import spin_until

RELAY = Path(__file__).with_name('echo_relay.py')


def make_scan() -> LaserScan:
    scan = LaserScan()
    scan.header.stamp.sec, scan.header.stamp.nanosec = 12, 345_000_000
    scan.header.frame_id = 'laser'
    scan.angle_min, scan.angle_max = -math.pi / 2, math.pi / 2
    scan.angle_increment = math.pi / 180
    scan.range_min, scan.range_max = 0.1, 80.0
    scan.scan_time = 0.05
    ranges = np.linspace(0.5, 79.5, 181, dtype=np.float32)
    ranges[7] = np.inf  # REP 117: no return
    ranges[8] = -np.inf  # REP 117: too close
    ranges[9] = np.nan
    scan.ranges = ranges.tolist()
    scan.intensities = np.arange(181, dtype=np.float32).tolist()
    return scan


def make_drive() -> AckermannDriveStamped:
    drive = AckermannDriveStamped()
    drive.header.stamp.sec, drive.header.stamp.nanosec = 12, 345_000_000
    drive.header.frame_id = 'base_link'
    drive.drive.steering_angle = 0.25
    drive.drive.steering_angle_velocity = 1.25
    drive.drive.speed = 1.5
    drive.drive.acceleration = -0.5
    drive.drive.jerk = 0.0
    return drive


def test_scan_and_drive_round_trip_through_another_process(ros_context, executor, node_processes):
    relay = node_processes('echo_relay', [sys.executable, str(RELAY)])
    node = rclpy.create_node('dds_probe', context=ros_context)
    executor.add_node(node)
    received: dict[str, object] = {}
    node.create_subscription(
        LaserScan, '/probe/scan_echo', lambda m: received.setdefault('scan', m), qos_profile_sensor_data
    )
    node.create_subscription(AckermannDriveStamped, '/probe/drive_echo', lambda m: received.setdefault('drive', m), 10)
    scan_pub = node.create_publisher(LaserScan, '/probe/scan', qos_profile_sensor_data)
    drive_pub = node.create_publisher(AckermannDriveStamped, '/probe/drive', 10)
    sent_scan, sent_drive = make_scan(), make_drive()

    def resend() -> None:
        assert relay.returncode is None, relay.log()
        if 'scan' not in received:
            scan_pub.publish(sent_scan)
        if 'drive' not in received:
            drive_pub.publish(sent_drive)

    timer = node.create_timer(0.1, resend)
    spin_until(executor, lambda: len(received) == 2, timeout=30.0, what='both echoes from the relay process')
    node.destroy_timer(timer)

    scan = received['scan']
    assert scan.header == sent_scan.header
    for field in ('angle_min', 'angle_max', 'angle_increment', 'range_min', 'range_max', 'scan_time'):
        assert getattr(scan, field) == np.float32(getattr(sent_scan, field)), field
    np.testing.assert_array_equal(np.asarray(scan.ranges), np.asarray(sent_scan.ranges, dtype=np.float32))
    np.testing.assert_array_equal(np.asarray(scan.intensities), np.asarray(sent_scan.intensities))
    drive = received['drive']
    assert drive.header == sent_drive.header
    for field in ('steering_angle', 'steering_angle_velocity', 'speed', 'acceleration', 'jerk'):
        assert getattr(drive.drive, field) == np.float32(getattr(sent_drive.drive, field)), field
