"""The laser's pose on base_link (vphmpc_ros.core.laser_pose): the static transform tree and which pose a scan
frame gets. Expected values from the geometry of hand-made trees."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.laser_pose import (
    SOURCE_TF_STATIC,
    SOURCE_VEHICLE,
    LaserPoses,
    StaticTree,
    describe,
    planar_laser_pose,
)

LEVEL = (0.0, 0.0, 0.0, 1.0)


def yaw_quaternion(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def test_a_chain_of_static_transforms_composes():
    # base_link -> mount 0.5 m ahead, turned 90 deg left; mount -> laser 0.2 m along the mount's x (= base's y)
    tree = StaticTree()
    assert tree.add([('base_link', 'mount', (0.5, 0.0, 0.1), yaw_quaternion(math.pi / 2))]) == []
    assert tree.add([('mount', 'laser', (0.2, 0.0, 0.05), LEVEL)]) == []
    pose = tree.lookup('base_link', 'laser')
    np.testing.assert_allclose(pose.translation, [0.5, 0.2, 0.15], atol=1e-12)
    laser = planar_laser_pose('laser', pose)
    assert (laser.x, laser.y, laser.yaw, laser.tilt) == pytest.approx((0.5, 0.2, math.pi / 2, 0.0), abs=1e-12)
    # the other way round: base_link seen from the laser, 90 deg right of it
    back = tree.lookup('laser', 'base_link')
    np.testing.assert_allclose(back.translation, [-0.2, 0.5, -0.15], atol=1e-12)
    assert tree.lookup('laser', 'laser').translation.tolist() == [0.0, 0.0, 0.0]
    # siblings under one root: laser in camera = laser in base minus camera in base (both level)
    tree.add([('base_link', 'camera', (0.1, 0.0, 0.0), LEVEL)])
    np.testing.assert_allclose(tree.lookup('camera', 'laser').translation, [0.4, 0.2, 0.15], atol=1e-12)
    assert tree.lookup('base_link', 'elsewhere') is None


def test_bad_static_transforms_are_refused_and_the_rest_kept():
    tree = StaticTree()
    refused = tree.add(
        [
            ('base_link', 'laser', (math.nan, 0.0, 0.0), LEVEL),
            ('base_link', 'laser', (0.3, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)),
            ('laser', 'laser', (0.0, 0.0, 0.0), LEVEL),
            ('base_link', 'laser', (0.3, 0.0, 0.0), LEVEL),
            ('laser', 'base_link', (0.0, 0.0, 0.0), LEVEL),  # would close a loop
        ]
    )
    assert [('non-finite' in r, 'not a quaternion' in r, 'two different' in r, 'loop' in r) for r in refused] == [
        (True, False, False, False),
        (False, True, False, False),
        (False, False, True, False),
        (False, False, False, True),
    ]
    assert len(tree) == 1 and tree.lookup('base_link', 'laser').translation[0] == 0.3


def test_the_version_counts_changes_only():
    tree = StaticTree()
    tree.add([('base_link', 'laser', (0.3, 0.0, 0.0), LEVEL)])
    tree.add([('base_link', 'laser', (0.3, 0.0, 0.0), LEVEL)])  # a latched message again: nothing new
    assert tree.version == 1
    tree.add([('base_link', 'laser', (0.4, 0.0, 0.0), LEVEL)])
    assert tree.version == 2


def test_tf_static_wins_over_the_vehicle_file_and_says_so_once():
    tree = StaticTree()
    poses = LaserPoses(vehicle_laser_x=0.75, laser_frame='laser')
    # no /tf_static yet: the vehicle file, for its frame and for a scan without one
    pose, said = poses.pose_for('laser', tree)
    assert (pose.source, pose.x, said) == (SOURCE_VEHICLE, 0.75, [])
    assert poses.pose_for('', tree)[0].source == SOURCE_VEHICLE
    tree.add([('base_link', 'laser', (0.75, 0.0, 0.16), LEVEL)])  # the simulator's: agrees
    pose, said = poses.pose_for('laser', tree)
    assert (pose.source, pose.x, said) == (SOURCE_TF_STATIC, 0.75, [])
    tree.add([('base_link', 'laser', (0.30, 0.0, 0.16), LEVEL)])  # a robot whose laser was moved
    pose, said = poses.pose_for('laser', tree)
    assert pose.x == 0.30 and len(said) == 1
    assert '0.300 m ahead of base_link, the vehicle file 0.750 m (laser_x): /tf_static wins' in said[0]
    assert poses.pose_for('laser', tree) == (pose, [])  # once


def test_a_laser_off_the_centre_line_or_turned_is_reported_and_its_x_used():
    tree = StaticTree()
    tree.add([('base_link', 'laser', (0.75, 0.1, 0.2), yaw_quaternion(math.radians(10.0)))])
    pose, said = LaserPoses(0.75, 'laser').pose_for('laser', tree)
    assert pose.x == 0.75 and len(said) == 1
    assert '0.100 m left of the centre line, yaw 10.0 deg, tilt 0.0 deg' in said[0]
    assert 'use only its 0.750 m ahead' in said[0]


def test_a_scan_in_an_unknown_frame_has_no_pose():
    tree = StaticTree()
    tree.add([('base_link', 'laser', (0.75, 0.0, 0.16), LEVEL)])
    poses = LaserPoses(0.75, 'laser')
    assert poses.pose_for('front_laser', tree) == (None, [])
    assert describe(None, 'front_laser').startswith("unknown frame 'front_laser'")
    # published later: known from then on
    tree.add([('base_link', 'front_laser', (0.75, 0.0, 0.16), LEVEL)])
    assert poses.pose_for('front_laser', tree)[0].source == SOURCE_TF_STATIC
    # a scan in base_link itself: its points are relative to base_link, no word about the vehicle file
    pose, said = poses.pose_for('base_link', tree)
    assert (pose.x, said) == (0.0, [])
