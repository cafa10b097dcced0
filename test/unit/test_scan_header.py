"""Scan header validation (vphmpc_ros/core/scan_header.py): every field's rule, and the beam order."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vphmpc_ros.core.scan_header import beams_in_increasing_order, scan_header_problem

PAPER = dict(angle_min=-math.pi / 2, angle_max=math.pi / 2, angle_increment=math.pi / 180, count=181)
RANGES = dict(range_min=0.0, range_max=80.0)


def problem(**changes):
    fields = {**PAPER, **RANGES, **changes}
    return scan_header_problem(**fields)


@pytest.mark.parametrize(
    'header',
    [
        PAPER,  # the paper's 181-beam laser: -90..+90 deg, 1 deg
        # a 270 deg, 1081-beam scanner (Hokuyo UST-10LX class): 0.25 deg steps
        dict(angle_min=-0.75 * math.pi, angle_max=0.75 * math.pi, angle_increment=1.5 * math.pi / 1080, count=1081),
        # a 360 deg scanner whose angle_max is the end of the last increment (360 beams of 1 deg, 0..359 deg)
        dict(angle_min=0.0, angle_max=2 * math.pi, angle_increment=2 * math.pi / 360, count=360),
        # the same scanner counting clockwise (negative increment)
        dict(angle_min=math.pi / 2, angle_max=-math.pi / 2, angle_increment=-math.pi / 180, count=181),
        dict(angle_min=0.3, angle_max=0.3, angle_increment=0.0, count=1),  # a single beam
    ],
)
def test_valid_geometries_pass(header):
    assert problem(**header) is None


@pytest.mark.parametrize(
    ('changes', 'field'),
    [
        (dict(angle_increment=0.0), 'angle_increment: 0'),
        # 1e-9 rad steps from -90 to +90 deg describe pi / 1e-9 + 1 ~ 3.1e9 beams, not 181
        (dict(angle_increment=1e-9), 'describe'),
        (dict(angle_increment=math.nan), 'angle_increment: not finite'),
        (dict(angle_min=-math.inf), 'angle_min: not finite'),
        (dict(angle_max=math.nan), 'angle_max: not finite'),
        # 200 ranges for a header of 181 beams: 19 beams too many
        (dict(count=200), '200 ranges'),
        # increment of the wrong sign: (pi) / (-pi/180) + 1 = -179 beams
        (dict(angle_increment=-math.pi / 180), 'describe'),
        (dict(count=0), 'ranges: empty'),
        (dict(range_min=1.0, range_max=1.0), 'range_max'),
        (dict(range_max=math.nan), 'range_max'),
        (dict(range_min=-0.1), 'range_min'),
        # 721 beams of 1 deg: 720 deg, two turns (and a header that says so consistently)
        (dict(angle_min=0.0, angle_max=4 * math.pi, count=721), 'more than one turn'),
    ],
)
def test_each_inconsistent_field_is_named(changes, field):
    reason = problem(**changes)
    assert reason is not None and field in reason, reason


def test_one_beam_more_or_less_than_the_angles_describe_is_accepted():
    # angle_max within one increment of the last beam: drivers differ on the last beam (count 180..182 for 181)
    for count in (180, 182):
        assert problem(count=count) is None
    assert problem(count=183) is not None


def test_a_negative_increment_reverses_beams_and_keeps_each_range_with_its_angle():
    ranges = np.array([1.0, 2.0, 3.0])  # beams at +10, 0, -10 deg
    r, a = beams_in_increasing_order(ranges, math.radians(10.0), math.radians(-10.0))
    np.testing.assert_allclose(np.degrees(a), [-10.0, 0.0, 10.0])
    np.testing.assert_array_equal(r, [3.0, 2.0, 1.0])


@given(
    angle_min=st.floats(-4.0, 4.0),
    increment=st.floats(-0.1, 0.1).filter(lambda x: abs(x) > 1e-4),
    count=st.integers(2, 2000),
    slack=st.floats(-0.99, 0.99),
)
def test_every_accepted_header_gives_increasing_angles_within_its_sector(angle_min, increment, count, slack):
    angle_max = angle_min + (count - 1 + slack) * increment
    if scan_header_problem(angle_min, angle_max, increment, count, 0.0, 10.0) is not None:
        assert abs((count - 1) * increment) > 2 * math.pi  # only the span rule can refuse these
        return
    _, angles = beams_in_increasing_order(np.ones(count), angle_min, increment)
    assert np.all(np.diff(angles) > 0.0)
    low, high = sorted((angle_min, angle_max))
    assert low - abs(increment) <= angles[0] and angles[-1] <= high + abs(increment)
