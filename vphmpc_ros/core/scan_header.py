"""The geometry a laser scan's header claims, checked once, and the beams in the order the cores expect.

A ``sensor_msgs/LaserScan`` says where its beams point with three numbers: beam i points at
``angle_min + i * angle_increment`` [rad] for i = 0..N-1, and ``angle_max`` should be the last of them. A driver
with a wrong header (``angle_increment`` 0, a range count that disagrees with the angles) would otherwise give the
cores beams at angles that do not exist, and a confident, wrong heading. :func:`scan_header_problem` says what is
wrong (naming the field) or ``None``; :func:`beams_in_increasing_order` turns any valid header, negative
increments (a scanner mounted upside down, or counting clockwise) included, into the increasing angles the cores
take.
"""

from __future__ import annotations

import math

import numpy as np

#: at most one turn [rad]; a little slack for drivers whose 360° scans repeat the first beam
MAX_SPAN = 2.0 * math.pi
#: the range count may differ from (angle_max - angle_min) / angle_increment + 1 by up to one beam: drivers differ
#: on whether angle_max is the last beam or the end of the last increment
COUNT_TOLERANCE = 1.0  # [beams]


def scan_header_problem(
    angle_min: float, angle_max: float, angle_increment: float, count: int, range_min: float, range_max: float
) -> str | None:
    """Why a header cannot be used, naming the field, or ``None`` when it is consistent.

    Angles [rad], ranges [m], ``count`` the number of ranges. Rules: at least one beam; the three angles finite;
    ``angle_increment`` non-zero (a single-beam scan excepted); the count consistent with the angles within
    :data:`COUNT_TOLERANCE` beams, so that ``angle_max`` lies within one increment of the last beam; the beams span
    at most one turn; ``0 <= range_min < range_max`` (``range_max`` may be ``inf``).
    """
    if count < 1:
        return 'ranges: empty scan'
    for name, value in (('angle_min', angle_min), ('angle_max', angle_max), ('angle_increment', angle_increment)):
        if not math.isfinite(value):
            return f'{name}: not finite ({value})'
    if not (math.isfinite(range_min) and range_min >= 0.0):
        return f'range_min: must be finite and >= 0 (got {range_min})'
    if not range_max > range_min:  # also NaN
        return f'range_max: must be greater than range_min (got {range_max} <= {range_min})'
    if count == 1:
        return None
    if angle_increment == 0.0:
        return f'angle_increment: 0 with {count} beams'
    expected = (angle_max - angle_min) / angle_increment + 1.0  # [beams] the count the angles describe
    if abs(count - expected) > COUNT_TOLERANCE:
        return (
            f'angle_increment: {count} ranges, but angle_min {angle_min:.6g}, angle_max {angle_max:.6g} and '
            f'angle_increment {angle_increment:.6g} describe {expected:.6g} beams'
        )
    if abs((count - 1) * angle_increment) > MAX_SPAN + abs(angle_increment):
        return f'angle_increment: {count} beams of {angle_increment:.6g} rad span more than one turn'
    return None


def beams_in_increasing_order(ranges, angle_min: float, angle_increment: float) -> tuple[np.ndarray, np.ndarray]:
    """Ranges (N,) [m] of a valid header -> (ranges, angles) (N,) with the angles [rad] strictly increasing.

    Beam i points at ``angle_min + i * angle_increment``; with a negative increment both arrays are reversed, so
    the same beam keeps its range.
    """
    ranges = np.asarray(ranges, dtype=float)
    angles = angle_min + np.arange(ranges.size) * angle_increment
    if angle_increment < 0.0:
        return ranges[::-1].copy(), angles[::-1].copy()
    return ranges, angles
