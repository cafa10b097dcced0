"""The predicted-path check and the reversing recovery (vphmpc_ros.core.path_safety), against hand geometry."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.path_safety import (
    PointMemory,
    RecoveryParams,
    ReverseRecovery,
    body_discs,
    path_free_length,
    path_speed,
    scan_points_world,
)


def test_three_discs_cover_the_body_rectangle():
    discs = body_discs(0.9, 0.45, 0.15, clearance=0.0)
    np.testing.assert_allclose(discs.offsets, [0.0, 0.3, 0.6])
    assert discs.radius == pytest.approx(math.hypot(0.15, 0.225))
    # every corner of the rectangle x in [-0.15, 0.75], |y| <= 0.225 lies in some disc
    for x in np.linspace(-0.15, 0.75, 19):
        for y in (-0.225, 0.225):
            assert np.min(np.hypot(x - discs.offsets, y)) <= discs.radius + 1e-12
    assert body_discs(0.9, 0.45, 0.15, clearance=0.1).radius == pytest.approx(discs.radius + 0.1)
    with pytest.raises(ValueError):
        body_discs(0.0, 0.45, 0.15, clearance=0.0)


def test_scan_points_are_placed_in_the_world_from_the_laser():
    # UGV at (1, 2) facing +y; laser 0.5 m ahead -> at (1, 2.5). A beam at 0 rad, 2 m: (1, 4.5); at +90°, 1 m: (0, 2.5)
    ranges = np.array([2.0, 1.0, math.inf, math.nan, 9.0])
    angles = np.array([0.0, math.pi / 2, 0.1, 0.2, 0.3])
    points = scan_points_world(ranges, angles, (1.0, 2.0, math.pi / 2), laser_x=0.5, max_distance=5.0)
    np.testing.assert_allclose(points, [[1.0, 4.5], [0.0, 2.5]], atol=1e-12)  # inf, NaN and 9 m > 5 m dropped


def test_path_free_length_on_a_straight_path_and_a_circle():
    discs = body_discs(0.9, 0.45, 0.15, clearance=0.0)  # front disc centre 0.6 m ahead, radius 0.2704 m
    path = np.column_stack((np.arange(0.0, 2.01, 0.1), np.zeros(21), np.zeros(21)))
    point = np.array([[2.0, 0.0]])
    # contact when x + 0.6 + 0.2704 >= 2.0, i.e. x >= 1.1296: first touching pose x = 1.2, last free 1.1
    assert path_free_length(path, point, discs) == pytest.approx(1.1)
    assert path_free_length(path, np.array([[2.0, 1.0]]), discs) == math.inf  # 1 m to the side: free
    assert path_free_length(path, np.empty((0, 2)), discs) == math.inf
    assert path_free_length(path, np.array([[0.3, 0.1]]), discs) == 0.0  # inside the body now
    # a quarter circle of radius 1 m to the left (heading tangent); a point at its centre (0, 1) is 1 m from the
    # rear-axle track but the discs' centres lie ahead on the tangent: distance from the centre of the circle to a
    # disc centre at offset a is sqrt(1 + a^2) >= 1 > radius, so no contact
    phi = np.linspace(0.0, math.pi / 2, 31)
    arc = np.column_stack((np.sin(phi), 1.0 - np.cos(phi), phi))
    assert path_free_length(arc, np.array([[0.0, 1.0]]), discs) == math.inf
    # a point on the arc's track, a quarter turn ahead, (1, 1): the poses run into it; the free length is an arc
    free = path_free_length(arc, np.array([[1.0, 1.0]]), discs)
    assert 0.0 < free < math.pi / 2


def test_path_speed_is_the_stopping_speed():
    assert path_speed(1.0, 0.5) == pytest.approx(1.0)  # sqrt(2 * 0.5 * 1)
    assert path_speed(0.0, 0.5) == 0.0
    assert path_speed(math.inf, 0.5) == math.inf


def test_recovery_waits_reverses_its_distance_and_can_be_disabled():
    recovery = ReverseRecovery(RecoveryParams(delay=1.0, speed=0.3, distance=0.5))
    assert not recovery.update(0.0, (0.0, 0.0), True, 1.0)
    assert not recovery.update(0.5, (0.0, 0.0), False, 0.0)  # a way forward resets the clock
    assert not recovery.update(1.0, (0.0, 0.0), True, 0.0)
    assert not recovery.update(1.9, (0.0, 0.0), True, 0.0)
    assert recovery.update(2.0, (0.0, 0.0), True, 0.0)  # 1 s stuck
    assert recovery.count == 1
    assert recovery.reverse_steering_target(0.5) == -0.5  # wanted turn left (+1): steer right
    assert recovery.update(2.1, (-0.3, -0.4), False, 0.0) is False  # 0.5 m travelled: done
    disabled = ReverseRecovery(RecoveryParams(delay=0.0, speed=0.3, distance=0.0))
    assert not any(disabled.update(t, (0.0, 0.0), True, 1.0) for t in (0.0, 1.0, 10.0))
    with pytest.raises(ValueError):
        RecoveryParams(delay=-1.0, speed=0.3, distance=0.5)


def test_point_memory_keeps_the_last_metres_one_point_per_cell():
    memory = PointMemory(distance=1.0, resolution=0.1, slot_length=0.1)
    everywhere = ((0.0, 0.0), 100.0)  # centre [m], radius [m] of a recall that selects every point
    memory.add(0.0, np.array([[1.01, 2.02], [1.03, 2.04], [5.0, 5.0]]))  # the first two share a cell
    assert len(memory.recall(0.0, *everywhere)) == 2
    memory.add(0.5, np.array([[1.06, 2.07], [3.0, 3.0]]))
    # the cell of (1.0x, 2.0x) holds the newest point; (5, 5) is still remembered
    assert sorted(map(tuple, memory.recall(0.5, *everywhere))) == [(1.06, 2.07), (3.0, 3.0), (5.0, 5.0)]
    assert sorted(map(tuple, memory.recall(0.5, (3.0, 2.0), 1.5))) == [(3.0, 3.0)]  # only within 1.5 m of (3, 2)
    # at rest nothing is forgotten, however many scans come (they merge into one slot)
    for _ in range(100):
        memory.add(0.5, np.array([[3.0, 3.0]]))
    assert len(memory.recall(0.5, *everywhere)) == 3
    memory.add(1.2, np.empty((0, 2)))  # 1.2 m travelled: the scan at 0 m is more than 1 m + a slot back
    assert sorted(map(tuple, memory.recall(1.2, *everywhere))) == [(1.06, 2.07), (3.0, 3.0)]
    memory.add(0.1, np.empty((0, 2)))
    assert len(memory.recall(0.1, *everywhere)) == 0  # the odometer went back (a restart): forget all
    with pytest.raises(ValueError):
        PointMemory(distance=1.0, resolution=0.0)


def test_a_receding_path_may_back_away_from_what_it_touches():
    discs = body_discs(0.9, 0.45, 0.15, clearance=0.0)  # front disc: centre 0.6 m ahead, radius 0.2704 m
    wall = np.array([[0.8, 0.0]])  # 0.2 m from the front disc's centre: touching now
    back = np.column_stack((-np.arange(0.0, 0.51, 0.05), np.zeros(11), np.zeros(11)))
    assert path_free_length(back, wall, discs) == 0.0
    assert path_free_length(back, wall, discs, receding=True) == math.inf
    ahead = np.column_stack((np.arange(0.0, 0.51, 0.05), np.zeros(11), np.zeros(11)))
    assert path_free_length(ahead, wall, discs, receding=True) == 0.0  # comes closer at once: last free pose is 0
    # a point behind, met while reversing: rear disc centre at 0, radius 0.2704 -> contact once x <= -0.7296
    behind = np.array([[-1.0, 0.0]])
    assert path_free_length(np.vstack((back, [[-0.8, 0.0, 0.0]])), behind, discs, receding=True) == pytest.approx(0.5)
