"""The place-based obstacle memory (vphmpc_ros.core.obstacle_memory) against hand geometry."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.footprint import vehicle_footprint
from vphmpc_ros.core.obstacle_memory import ObstacleMemory, default_memory_radius, virtual_scan
from vphmpc_ros.core.vehicle import load_vehicle


def rows(points):
    """The points as a sorted list of (x, y): the memory keeps no order."""
    return sorted(map(tuple, np.round(points, 9).tolist()))


def test_default_radius_of_the_manta():
    # d + 2 r_min + ρ: 0.5 m reversed, r_min = 0.6 / tan 30° = 1.0392 m, ρ = √(0.80² + 0.275²) = 0.8459 m for the
    # footprint x ∈ [−0.20, 0.80], |y| ≤ 0.275 (0.05 m clearance): 3.424 m
    manta = load_vehicle('manta')
    radius = default_memory_radius(vehicle_footprint(manta, 0.05), manta.min_turning_radius, 0.5)
    assert radius == pytest.approx(0.5 + 2 * 0.6 / math.tan(math.radians(30.0)) + math.hypot(0.80, 0.275))
    assert radius == pytest.approx(3.424, abs=1e-3)
    with pytest.raises(ValueError):
        default_memory_radius(vehicle_footprint(manta, 0.05), 0.0, 0.5)


def test_a_point_is_forgotten_once_the_ugv_is_farther_than_the_radius_whatever_the_time():
    memory = ObstacleMemory(radius=2.0)
    memory.add([[0.0, 0.0]], (0.0, 0.0))
    memory.forget((1.9, 0.0))  # 1.9 m away: kept
    assert len(memory) == 1
    memory.add(np.empty((0, 2)), (2.1, 0.0))  # 2.1 m away, one scan later: gone
    assert len(memory) == 0
    memory.forget((0.0, 0.0))  # coming back does not bring it back: the laser must see it again
    assert len(memory) == 0


def test_a_ugv_shuttling_in_place_keeps_what_is_beside_it():
    memory = ObstacleMemory(radius=2.5)
    memory.add([[0.3, 0.6]], (0.0, 0.0))  # beside the body, seen once
    for k in range(200):  # 200 strokes of 0.5 m: 100 m on the odometer, never more than 0.5 m from the start
        memory.add([[1.5, 0.0]], (-0.5 * (k % 2), 0.0))
    assert rows(memory.points) == [(0.3, 0.6), (1.5, 0.0)]
    seen = dict(zip(map(tuple, memory.points.tolist()), memory.seen.tolist()))
    assert seen == {(0.3, 0.6): 1, (1.5, 0.0): 201}  # the point ahead was seen by every scan


def test_a_re_seen_cell_is_refreshed_not_duplicated():
    memory = ObstacleMemory(radius=5.0, resolution=0.05)
    memory.add([[1.01, 1.01]], (0.0, 0.0))
    # (1.04, 1.03) is in the same 5 cm cell: floor(1.04 / 0.05) = 20 = floor(1.01 / 0.05), floor(1.03 / 0.05) = 20
    memory.add([[1.04, 1.03]], (0.0, 0.0))
    np.testing.assert_allclose(memory.points, [[1.04, 1.03]])
    np.testing.assert_array_equal(memory.seen, [2])
    memory.add([[1.06, 1.01]], (0.0, 0.0))  # the next cell along x (floor(1.06 / 0.05) = 21): a second point
    assert len(memory) == 2
    # within one scan, one point per cell: (2.01, 0) and (2.02, 0) share a cell, the first is kept
    memory.add([[2.01, 0.0], [2.02, 0.0]], (0.0, 0.0))
    assert len(memory) == 3
    assert (2.01, 0.0) in rows(memory.points)


def test_capacity_drops_the_farthest_first():
    memory = ObstacleMemory(radius=10.0, capacity=3)
    memory.add([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0], [5.0, 0.0]], (0.0, 0.0))
    assert rows(memory.points) == rows([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    # from (5, 0): (6, 0) is 1 m away, (3, 0) 2 m, (2, 0) 3 m, (1, 0) 4 m: the last goes
    memory.add([[6.0, 0.0]], (5.0, 0.0))
    assert rows(memory.points) == rows([[2.0, 0.0], [3.0, 0.0], [6.0, 0.0]])


def test_points_beyond_the_radius_or_not_finite_are_not_stored():
    memory = ObstacleMemory(radius=2.0)
    memory.add([[1.0, 0.0], [3.0, 0.0], [math.inf, 0.0], [math.nan, 1.0]], (0.0, 0.0))
    np.testing.assert_allclose(memory.points, [[1.0, 0.0]])
    with pytest.raises(ValueError):
        memory.add([[1.0, 0.0]], (math.nan, 0.0))
    with pytest.raises(ValueError):
        memory.add(np.zeros((2, 3)), (0.0, 0.0))
    with pytest.raises(ValueError):
        ObstacleMemory(radius=0.0)
    with pytest.raises(ValueError):
        ObstacleMemory(radius=1.0, capacity=0)


def test_queries_by_radius_and_by_box_and_clear():
    memory = ObstacleMemory(radius=10.0)
    memory.add([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [3.0, 3.0]], (0.0, 0.0))
    assert rows(memory.within((0.0, 0.0), 1.0)) == rows([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    # facing +y, the pose's x axis is world +y and its y axis world -x: (0, 1) is at (1, 0) in its frame (in the
    # box), (1, 0) at (0, -1) (outside |y| <= 0.5), (-1, 0) at (0, 1) (outside)
    np.testing.assert_allclose(memory.in_box((0.0, 0.0, math.pi / 2), 0.0, 2.0, -0.5, 0.5), [[0.0, 1.0]])
    # a box behind and to the left of a UGV at (2, 2) facing +x: (1, 0) is at (-1, -2), (3, 3) at (1, 1)
    np.testing.assert_allclose(memory.in_box((2.0, 2.0, 0.0), -1.5, -0.5, -2.5, -1.5), [[1.0, 0.0]])
    memory.clear()
    assert len(memory) == 0 and memory.scans == 0
    assert memory.within((0.0, 0.0), 5.0).shape == (0, 2)


def test_queries_where_the_last_change_was_and_elsewhere_after_adds_and_forgets():
    # the distances the last add or forget measured answer a query at the same place; any other place, and every
    # change, measures anew
    memory = ObstacleMemory(radius=3.0)
    memory.add([[1.0, 0.0], [2.0, 0.0], [0.0, 2.5]], (0.0, 0.0))
    assert rows(memory.within((0.0, 0.0), 2.0)) == rows([[1.0, 0.0], [2.0, 0.0]])  # 2.0 m away: inside
    # from (1, 0): (1, 0) 0 m, (2, 0) 1 m, (2.5, 0) 1.5 m, (0, 2.5) √(1 + 6.25) = 2.69 m (kept, beyond the query)
    memory.add([[2.5, 0.0]], (1.0, 0.0))
    assert len(memory) == 4
    assert rows(memory.within((1.0, 0.0), 1.5)) == rows([[1.0, 0.0], [2.0, 0.0], [2.5, 0.0]])
    assert rows(memory.within((0.0, 0.0), 1.0)) == rows([[1.0, 0.0]])
    assert rows(memory.within((1.0, 0.0), 1.5)) == rows([[1.0, 0.0], [2.0, 0.0], [2.5, 0.0]])
    # from (0, -2.5): (1, 0) 2.69 m kept; (2, 0) 3.20 m, (2.5, 0) 3.54 m, (0, 2.5) 5 m forgotten
    memory.forget((0.0, -2.5))
    assert rows(memory.within((0.0, -2.5), 3.0)) == rows([[1.0, 0.0]])
    assert rows(memory.within((1.0, 0.0), 1.5)) == rows([[1.0, 0.0]])
    # a re-seen cell seen from where the last add was: its new point, once
    memory.add([[1.01, 0.01]], (0.0, -2.5))
    assert rows(memory.within((0.0, -2.5), 3.0)) == rows([[1.01, 0.01]])


DEGREES = np.radians(np.arange(-180, 180))  # a 360° virtual scanner, 1° beams, beam k at (k - 180)°


def test_virtual_scan_puts_remembered_points_on_the_beams_around_the_ugv():
    # a scanner at (0, 0) facing +y: world -x is its +90° (left), world -y its ±180° (behind)
    points = np.array([[-1.0, 0.0], [-3.0, 0.01], [0.0, -2.0], [9.0, 0.0]])
    ranges = virtual_scan(points, (0.0, 0.0, math.pi / 2), DEGREES, max_range=5.0)
    assert ranges[180 + 90] == pytest.approx(1.0)  # the nearer of the two points on the +90° beam
    assert ranges[0] == pytest.approx(2.0)  # -180° beam
    assert np.isinf(np.delete(ranges, [0, 270])).all()  # (9, 0) beyond max_range: no return anywhere
    # from an origin 0.3 m further along +y (P_r ahead of base_link), the left point is at atan2(-0.3, -1) seen
    # from the heading: bearing 90° + atan(0.3) = 106.7° -> beam 107°, range √(1 + 0.09)
    shifted = virtual_scan(points[:1], (0.0, 0.3, math.pi / 2), DEGREES, max_range=5.0)
    assert shifted[180 + 107] == pytest.approx(math.hypot(1.0, 0.3))


def test_virtual_scan_of_a_partial_fan_and_bad_angles():
    fan = np.radians(np.arange(-10, 11))  # -10° ... 10°, spacing 1°: beams cover bearings within ±10.5°
    bearings = np.radians([10.4, 10.6, 30.0])
    distances = np.array([[1.0], [0.5], [0.7]])  # [m] from the scanner at the origin facing +x
    points = distances * np.column_stack((np.cos(bearings), np.sin(bearings)))
    ranges = virtual_scan(points, (0.0, 0.0, 0.0), fan, max_range=5.0)
    assert ranges[-1] == pytest.approx(1.0)  # 10.4°: on the 10° beam; 10.6° (0.5 m) and 30° (0.7 m) on none
    assert np.isinf(ranges[:-1]).all()
    angles = np.array([0.0, math.nan, 0.1])
    assert math.isnan(virtual_scan(points, (0.0, 0.0, 0.0), angles, 5.0)[1])
    with pytest.raises(ValueError):
        virtual_scan(points, (0.0, 0.0, 0.0), np.array([0.0]), 5.0)
    with pytest.raises(ValueError):  # an unknown pose: no scan rather than a free one
        virtual_scan(points, (math.nan, 0.0, 0.0), fan, 5.0)
    with pytest.raises(ValueError):
        virtual_scan(points, (0.0, 0.0, 0.0), fan, math.nan)
    memory = ObstacleMemory(radius=5.0)
    memory.add(points, (0.0, 0.0))
    np.testing.assert_array_equal(memory.virtual_scan((0.0, 0.0, 0.0), fan, 5.0), ranges)
