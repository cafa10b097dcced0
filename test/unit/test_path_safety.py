"""The pieces of the path check (vphmpc_ros.core.path_safety), against hand geometry."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.path_safety import path_speed, scan_points_world


def test_scan_points_are_placed_in_the_world_from_the_laser():
    # UGV at (1, 2) facing +y; laser 0.5 m ahead -> at (1, 2.5). A beam at 0 rad, 2 m: (1, 4.5); at +90°, 1 m: (0, 2.5)
    ranges = np.array([2.0, 1.0, math.inf, math.nan, 9.0])
    angles = np.array([0.0, math.pi / 2, 0.1, 0.2, 0.3])
    points = scan_points_world(ranges, angles, (1.0, 2.0, math.pi / 2), laser_x=0.5, max_distance=5.0)
    np.testing.assert_allclose(points, [[1.0, 4.5], [0.0, 2.5]], atol=1e-12)  # inf, NaN and 9 m > 5 m dropped


def test_path_speed_is_the_stopping_speed():
    assert path_speed(1.0, 0.5) == pytest.approx(1.0)  # sqrt(2 * 0.5 * 1)
    assert path_speed(0.0, 0.5) == 0.0
    assert path_speed(math.inf, 0.5) == math.inf
