"""Quaternion reading (vphmpc_ros/core/orientation.py): unit, slightly off, and wrong quaternions."""

import math

import pytest

from vphmpc_ros.core.orientation import NORM_TOLERANCE, OrientationError, planar_yaw


def yaw_quaternion(yaw, scale=1.0):
    return (0.0, 0.0, scale * math.sin(yaw / 2), scale * math.cos(yaw / 2))


@pytest.mark.parametrize('yaw_deg', [0.0, 30.0, 90.0, -135.0, 179.0])
def test_unit_quaternions_read_their_yaw(yaw_deg):
    assert math.degrees(planar_yaw(*yaw_quaternion(math.radians(yaw_deg)))) == pytest.approx(yaw_deg)


def test_a_quaternion_within_the_tolerance_reads_as_its_normalised_self():
    # 90 deg scaled by 1.005: the unit formula gives atan2(2 s^2 sin cos, 1 - 2 s^2 sin^2) with s = 1.005, not 90
    assert math.degrees(planar_yaw(*yaw_quaternion(math.pi / 2, 1.0 + 0.5 * NORM_TOLERANCE))) == pytest.approx(90.0)


@pytest.mark.parametrize(
    ('q', 'reason'),
    [
        (yaw_quaternion(math.pi / 2, 2.0), 'norm 2'),  # the case: read as 126.9 deg by the unit formula
        ((0.0, 0.0, 0.0, 0.0), 'norm 0'),
        ((0.0, 0.0, math.nan, 1.0), 'not finite'),
        ((0.0, 0.0, 0.0, math.inf), 'not finite'),
    ],
)
def test_wrong_quaternions_are_rejected(q, reason):
    with pytest.raises(OrientationError, match=reason):
        planar_yaw(*q)
