"""vph_node's message conversions (vphmpc_ros/ros/conversions.py): the scan in, the RViz markers out."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Header
from visualization_msgs.msg import Marker

from vphmpc_ros.ros.conversions import laser_scan_to_polar, vph_markers_to_msg


def scan(angle_min, angle_increment, ranges):
    msg = LaserScan()
    msg.header.frame_id = 'laser'
    msg.angle_min, msg.angle_increment = angle_min, angle_increment
    msg.angle_max = angle_min + (len(ranges) - 1) * angle_increment
    msg.range_min, msg.range_max = 0.1, 30.0
    msg.ranges = [float(r) for r in ranges]
    return msg


def test_scan_angles_come_from_the_header_and_a_negative_increment_reverses_the_beams():
    # beams at +10, 0, -10 deg with ranges 1, 2, 3 m: read in increasing order, -10 deg (3 m) first
    polar = laser_scan_to_polar(scan(math.radians(10.0), math.radians(-10.0), [1.0, 2.0, 3.0]))
    np.testing.assert_allclose(polar.angles, np.radians([-10.0, 0.0, 10.0]), atol=1e-7)
    np.testing.assert_array_equal(polar.ranges, [3.0, 2.0, 1.0])
    assert polar.ranges.dtype == np.float64


def test_scans_of_one_scanner_share_their_angles_and_no_scan_can_change_them():
    first = laser_scan_to_polar(scan(-math.pi / 2, math.pi / 180, np.full(181, 5.0)))
    second = laser_scan_to_polar(scan(-math.pi / 2, math.pi / 180, np.full(181, 7.0)))
    assert second.angles is first.angles  # computed once per header
    with pytest.raises(ValueError):
        first.angles[0] = 0.0
    other = laser_scan_to_polar(scan(-math.pi / 4, math.pi / 180, np.full(91, 5.0)))  # another header: its own
    assert other.angles[0] == pytest.approx(-math.pi / 4)


def test_markers_put_each_block_at_its_capped_reachable_distance_and_skip_unknown_beams():
    # beams at 0, 90, 180, -90 deg; D = 1 m, unknown, 2 m, 7 m (capped at L = 5 m). Block [0, 2] (a merged block
    # spanning the unknown beam 1) starts concave (B = 0): red, points (1, 0) and (-2, 0); block [3, 3] is not
    # (B = 1): amber, point (0, -5). No direction: no arrow.
    result = SimpleNamespace(
        reachable=np.array([1.0, np.nan, 2.0, 7.0]),
        blocks=np.array([[0, 2], [3, 3]]),
        symbol=np.array([0, 1, 0, 1], dtype=np.uint8),
        direction=None,
        free_distance=0.0,
    )
    angles = np.radians([0.0, 90.0, 180.0, -90.0])
    markers = vph_markers_to_msg(result, angles, Header(frame_id='laser'), 5.0).markers
    assert markers[0].action == Marker.DELETEALL
    assert [m.ns for m in markers[1:]] == ['vph_blocks', 'vph_blocks']
    concave, other = markers[1], markers[2]
    assert [(p.x, p.y) for p in concave.points] == [
        (pytest.approx(1.0), pytest.approx(0.0)),
        (pytest.approx(-2.0), pytest.approx(0.0, abs=1e-12)),
    ]
    assert (concave.color.r, concave.color.g) == (pytest.approx(0.9), pytest.approx(0.1))
    assert [(p.x, p.y) for p in other.points] == [(pytest.approx(0.0, abs=1e-12), pytest.approx(-5.0))]
    assert (other.color.r, other.color.g) == (pytest.approx(1.0), pytest.approx(0.65))
    assert all(m.header.frame_id == 'laser' for m in markers)
