"""Planar geometry of the simulator: footprints, clearances and extents against hand-computed distances."""

import math

import pytest

from vphmpc_sim.geometry import (
    Box,
    Cylinder,
    Pose2D,
    box_clearance,
    boxes_array,
    cylinders_array,
    point_to_box_distance,
    shapes_extent,
    vehicle_footprint,
)

UNIT = Box(0.0, 0.0, 0.0, 2.0, 1.0)  # spans x in [-1, 1], y in [-0.5, 0.5]


def clearance(box, boxes=(), cylinders=(), below=math.inf):
    return box_clearance(box, boxes_array(boxes), cylinders_array(cylinders), below)


def test_footprint_spans_rear_overhang_to_front():
    fp = vehicle_footprint(Pose2D(1.0, 2.0, math.pi / 2), body_length=0.9, body_width=0.45, rear_overhang=0.15)
    xs, ys = fp.corners()[:, 0], fp.corners()[:, 1]
    # heading +y: the body spans y from 2 - 0.15 to 2 + 0.75, x from 1 - 0.225 to 1 + 0.225
    assert ys.min() == pytest.approx(1.85) and ys.max() == pytest.approx(2.75)
    assert xs.min() == pytest.approx(0.775) and xs.max() == pytest.approx(1.225)


def test_clearance_to_cylinder_side_and_corner():
    assert clearance(UNIT, cylinders=[Cylinder(3.0, 0.0, 0.5)]) == pytest.approx(1.5)  # 3 - 1 - 0.5
    # cylinder beyond the corner (1, 0.5): distance from the centre (4, 4.5) to the corner is 5
    assert clearance(UNIT, cylinders=[Cylinder(4.0, 4.5, 1.0)]) == pytest.approx(4.0)


def test_clearance_to_rotated_box_corner_to_face():
    # a square of side sqrt(2) rotated 45 deg has corners 1 from its centre; centre at x = 3: nearest corner x = 2
    diamond = Box(3.0, 0.0, math.pi / 4, math.sqrt(2.0), math.sqrt(2.0))
    assert clearance(UNIT, boxes=[diamond]) == pytest.approx(1.0)
    # and the other way round: our box rotated, the obstacle axis-aligned
    assert clearance(Box(0.0, 0.0, math.pi / 2, 2.0, 1.0), boxes=[Box(0.0, 3.0, 0.0, 1.0, 1.0)]) == pytest.approx(1.5)


def test_crossing_boxes_without_corners_inside_overlap():
    cross = Box(0.0, 0.0, 0.0, 0.2, 5.0)  # a thin bar through the middle: no corner of either lies in the other
    assert clearance(UNIT, boxes=[cross]) == 0.0


def test_touching_is_zero_and_no_obstacles_is_inf():
    assert clearance(UNIT, boxes=[Box(1.5, 0.0, 0.0, 1.0, 1.0)]) == pytest.approx(0.0, abs=1e-12)
    assert clearance(UNIT) == math.inf


def test_pruning_keeps_the_exact_answer_below_the_bound():
    obstacles = [Cylinder(3.0 + 2.0 * k, 0.0, 0.5) for k in range(20)]
    assert clearance(UNIT, cylinders=obstacles, below=2.0) == pytest.approx(1.5)
    assert clearance(UNIT, cylinders=obstacles, below=1.0) == math.inf  # nothing nearer than 1 m


def test_point_to_box_distance():
    box = Box(0.0, 0.0, math.pi / 2, 2.0, 1.0)  # rotated: spans y in [-1, 1], x in [-0.5, 0.5]
    assert point_to_box_distance(0.0, 3.0, box) == pytest.approx(2.0)
    assert point_to_box_distance(0.2, 0.3, box) == 0.0
    assert point_to_box_distance(3.5, 5.0, box) == pytest.approx(5.0)  # from the corner (0.5, 1): (3, 4)


def test_extent_covers_boxes_and_cylinders():
    extent = shapes_extent(boxes_array([UNIT]), cylinders_array([Cylinder(5.0, -3.0, 1.0)]))
    assert extent == pytest.approx((-1.0, -4.0, 6.0, 0.5))
    assert shapes_extent(boxes_array([]), cylinders_array([])) is None
