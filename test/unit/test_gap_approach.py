"""Unit tests of core/gap_approach.py against hand geometry (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vphmpc_ros.core.gap_approach import (
    GapApproach,
    GapParams,
    Passage,
    axis_offset,
    axis_subgoal,
    beyond_on_ray,
    is_open,
    misalignment,
    passage_along,
)


def slot_wall(x: float, gap_low: float, gap_high: float, span: float = 3.0, step: float = 0.05) -> np.ndarray:
    """Points of a wall along x = ``x`` from y = −span to +span [m], every ``step``, open on (gap_low, gap_high)."""
    ys = np.arange(-span, span + 1e-9, step)
    ys = ys[(ys <= gap_low + 1e-9) | (ys >= gap_high - 1e-9)]
    return np.column_stack((np.full(len(ys), x), ys))


def params(**overrides) -> GapParams:
    values = dict(tight_width=0.95, min_width=0.55, align_angle=0.2, lookahead=1.2, reach=5.0, through=0.9)
    values.update(overrides)
    return GapParams(**values)


def test_passage_between_two_points_ahead():
    passage = passage_along([(3.0, 0.4), (3.0, -0.4)], (0.0, 0.0), 0.0, 5.0, 1.0)
    assert passage is not None
    assert passage.centre == pytest.approx((3.0, 0.0))
    assert passage.width == pytest.approx(0.8)
    assert passage.axis == pytest.approx((1.0, 0.0))


def test_passage_axis_points_the_way_of_travel():
    # the same pair seen from beyond it, travelling towards −x: the axis turns round
    passage = passage_along([(3.0, 0.4), (3.0, -0.4)], (6.0, 0.0), math.pi, 5.0, 1.0)
    assert passage is not None
    assert passage.axis == pytest.approx((-1.0, 0.0))


def test_passage_rotated_pair():
    # a pair 0.6 m apart across a way at 30°, 2 m out: the axis is the way's direction
    a = math.radians(30.0)
    along, normal = np.array((math.cos(a), math.sin(a))), np.array((-math.sin(a), math.cos(a)))
    left, right = 2.0 * along + 0.3 * normal, 2.0 * along - 0.3 * normal
    passage = passage_along([left, right], (0.0, 0.0), a, 5.0, 1.0)
    assert passage is not None
    assert passage.centre == pytest.approx(tuple(2.0 * along))
    assert passage.width == pytest.approx(0.6)
    assert passage.axis == pytest.approx(tuple(along))


def test_no_passage_with_one_side_open_or_out_of_reach():
    assert passage_along([(3.0, 0.4), (4.0, 0.5)], (0.0, 0.0), 0.0, 5.0, 1.0) is None  # both left
    assert passage_along([(6.0, 0.4), (6.0, -0.4)], (0.0, 0.0), 0.0, 5.0, 1.0) is None  # beyond reach
    assert passage_along([(-3.0, 0.4), (-3.0, -0.4)], (0.0, 0.0), 0.0, 5.0, 1.0) is None  # behind
    assert passage_along([(3.0, 1.5), (3.0, -0.4)], (0.0, 0.0), 0.0, 5.0, 1.0) is None  # left point too far out
    assert passage_along(np.empty((0, 2)), (0.0, 0.0), 0.0, 5.0, 1.0) is None


def test_narrowest_pair_of_a_slot_is_its_edges():
    wall = slot_wall(5.0, -0.4, 0.4)
    passage = passage_along(wall, (0.0, 0.0), 0.0, 6.0, 1.0)
    assert passage is not None
    assert passage.centre == pytest.approx((5.0, 0.0), abs=1e-9)
    assert passage.width == pytest.approx(0.8, abs=1e-9)
    assert is_open(wall, passage)


def test_two_points_of_one_wall_are_no_open_passage():
    wall = slot_wall(5.0, 10.0, 10.0)  # no gap
    closed = Passage((5.0, 0.0), (1.0, 0.0), 0.6)
    assert not is_open(wall, closed)


def test_axis_offset_and_subgoal():
    passage = Passage((5.0, 0.0), (1.0, 0.0), 0.8)
    assert axis_offset(passage, (1.0, 2.0)) == pytest.approx((-4.0, 2.0))
    # pure pursuit of the axis line: 1.2 m beyond the projection (x = 1), on the line
    assert axis_subgoal(passage, (1.0, 2.0), 1.2, 0.9) == pytest.approx((2.2, 0.0))
    # never beyond the line's end
    assert axis_subgoal(passage, (5.5, 0.1), 1.2, 0.9) == pytest.approx((5.9, 0.0))


def test_beyond_on_ray():
    assert beyond_on_ray((0.0, 0.0), (3.0, 4.0), 5.0) == pytest.approx((6.0, 8.0))  # 5 m on, same bearing
    assert beyond_on_ray((1.0, 1.0), (1.0, 1.0), 5.0) == pytest.approx((1.0, 1.0))
    assert beyond_on_ray((0.0, 0.0), (3.0, 4.0), -1.0) == pytest.approx((3.0, 4.0))


def test_misalignment_wraps():
    passage = Passage((0.0, 0.0), (math.cos(3.0), math.sin(3.0)), 0.8)
    assert misalignment(passage, -3.0) == pytest.approx(2.0 * math.pi - 6.0)
    assert misalignment(Passage((0.0, 0.0), (1.0, 0.0), 0.8), 0.5) == pytest.approx(0.5)


def test_engages_for_a_tight_slot_met_at_an_angle_and_releases_beyond():
    wall = slot_wall(5.0, -0.4, 0.4)  # 0.8 m: tight (< 0.95), open to the strip (> 0.55)
    gap = GapApproach(params())
    origin = (1.0, -1.5)
    direction = math.atan2(1.5, 4.0)  # VPH+'s way through the slot's middle, 20.6° off its axis
    assert gap.consider(0.0, origin, direction, wall, direction)
    assert gap.passage is not None and gap.passage.centre == pytest.approx((5.0, 0.0), abs=1e-9)
    point = gap.subgoal(0.1, origin)
    assert point is not None
    # on the ray from P_r through the axis point (2.2, 0), as far as the line's end (5 + 0.9 + 1.2 = 7.1) is on
    # from it: 1.5 m … the distance from P_r to (2.2, 0) plus 4.9 m
    first = math.hypot(2.2 - 1.0, 1.5)
    bearing = math.atan2(point[1] - origin[1], point[0] - origin[0])
    assert bearing == pytest.approx(math.atan2(1.5, 1.2))
    assert math.hypot(point[0] - origin[0], point[1] - origin[1]) == pytest.approx(first + 4.9)
    assert gap.subgoal(0.2, (5.95, 0.0)) is None  # 0.95 m beyond the centre: through, released
    assert not gap.engaged


def test_no_engagement_when_aligned_wide_or_too_near():
    wall = slot_wall(5.0, -0.4, 0.4)
    aligned = GapApproach(params())
    assert not aligned.consider(0.0, (1.0, 0.0), 0.1, wall, 0.0)  # heading 0.1 rad off the axis: within 0.2
    wide = GapApproach(params())
    assert not wide.consider(0.0, (1.0, -1.5), 0.5, slot_wall(5.0, -0.6, 0.6), math.atan2(1.5, 4.0))  # 1.2 m
    narrow = GapApproach(params())
    assert not narrow.consider(0.0, (1.0, -1.5), 0.5, slot_wall(5.0, -0.25, 0.25), math.atan2(1.5, 4.0))  # 0.5 m
    near = GapApproach(params())
    assert not near.consider(0.0, (4.0, -0.3), 0.5, wall, math.atan2(0.3, 1.0))  # 1 m to go < lookahead 1.2 m


def test_release_on_timeout_and_when_gone_elsewhere():
    wall = slot_wall(5.0, -0.4, 0.4)
    direction = math.atan2(1.5, 4.0)
    gap = GapApproach(params(timeout=2.0))
    assert gap.consider(10.0, (1.0, -1.5), direction, wall, direction)
    assert gap.subgoal(11.9, (1.5, -1.0)) is not None
    assert gap.subgoal(12.1, (1.5, -1.0)) is None  # engaged longer than 2 s
    again = GapApproach(params())
    assert again.consider(0.0, (1.0, -1.5), direction, wall, direction)
    assert again.subgoal(1.0, (-2.0, -5.0)) is None  # 8.6 m from the centre > reach 5 + lookahead 1.2
    assert again.engagements == 1


@pytest.mark.parametrize(
    'overrides',
    [
        {'tight_width': 0.0},
        {'lookahead': -1.0},
        {'align_angle': math.pi / 2},
        {'min_width': 1.0},  # not below tight_width 0.95
        {'reach': math.inf},
    ],
)
def test_invalid_params_are_rejected(overrides):
    with pytest.raises(ValueError):
        params(**overrides)


def test_the_wall_that_ends_the_way_is_no_passage():
    # a 0.8 m slot at x = 3 and a solid wall at x = 5 behind it, both within reach (5 m): VPH+'s way from (0, -1)
    # through the slot's middle meets the wall at x = 5, so its free part ends short of it (D = 4.4 m, say)
    slot, behind = slot_wall(3.0, -0.4, 0.4), slot_wall(5.0, 10.0, 10.0)
    points = np.vstack((slot, behind))
    origin = (0.0, -1.0)
    direction = math.atan2(1.0, 3.0)  # 18.4° off the slot's axis
    # along the whole reach, the narrowest crossing is two neighbouring points of the far wall, 5 cm apart
    end = passage_along(points, origin, direction, 5.0 / math.cos(direction) + 0.5, 0.95)
    assert end is not None and end.width == pytest.approx(0.05, abs=1e-9)
    # along the free part of the way, the slot's edges
    gap = GapApproach(params(reach=6.0))
    assert gap.consider(0.0, origin, direction, points, direction, free_distance=4.4)
    assert gap.passage is not None
    assert gap.passage.centre == pytest.approx((3.0, 0.0), abs=1e-9)
    assert gap.passage.width == pytest.approx(0.8, abs=1e-9)
    # without the free distance the far wall's pair is taken, narrower than min_width: no engagement
    assert not GapApproach(params(reach=6.0)).consider(0.0, origin, direction, points, direction)


def test_no_engagement_while_the_target_lies_beyond_the_window():
    wall = slot_wall(5.0, -0.4, 0.4)
    origin, direction = (1.0, -1.5), math.atan2(1.5, 4.0)  # as in the engaging case above
    heading = direction
    # VPH+'s target 100° to the right of the heading: outside the 90° window, no lining up
    assert not GapApproach(params()).consider(0.0, origin, heading, wall, direction, target_bearing=math.radians(-100))
    assert not GapApproach(params()).consider(0.0, origin, heading, wall, direction, target_bearing=math.nan)
    # 80° off: inside it
    assert GapApproach(params()).consider(0.0, origin, heading, wall, direction, target_bearing=math.radians(80))
    # a narrower window of 60° excludes 80°
    narrow = GapApproach(params(target_window=math.radians(60)))
    assert not narrow.consider(0.0, origin, heading, wall, direction, target_bearing=math.radians(80))
