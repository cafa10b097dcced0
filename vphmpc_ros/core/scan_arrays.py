"""Laser-scan arrays as the pure controller cores take them: validation and the REP 117 reading of special values.

A scan is two 1-D arrays of the same length ``N``: ``ranges`` [m] and ``angles`` [rad], measured in the laser frame,
which points like the vehicle (``x`` forward, ``y`` left, angles counter-clockwise positive) and sits ``laser_x`` [m]
ahead of ``base_link`` (the centre of the rear axle). REP 117 gives the special values their meaning:
``+inf`` = no return within the maximum range (free), ``-inf`` = an object closer than the minimum range,
``NaN`` = an erroneous measurement (no information).
"""

from __future__ import annotations

import numpy as np


def validated_scan(ranges, angles) -> tuple[np.ndarray, np.ndarray]:
    """Check and convert a scan: ``ranges`` (N,) [m], ``angles`` (N,) [rad] -> two float arrays (N,).

    Raises ``ValueError`` for an empty scan, mismatched lengths, arrays that are not 1-D, non-finite angles or
    angles that do not strictly increase. Ranges may hold ``+inf``, ``-inf`` and ``NaN`` (REP 117).
    """
    ranges = np.asarray(ranges, dtype=float)
    angles = np.asarray(angles, dtype=float)
    if ranges.ndim != 1 or angles.ndim != 1:
        raise ValueError(f'scan: ranges and angles must be 1-D, got shapes {ranges.shape} and {angles.shape}')
    if ranges.size == 0:
        raise ValueError('scan: no beams')
    if ranges.shape != angles.shape:
        raise ValueError(f'scan: {ranges.size} ranges but {angles.size} angles')
    if not np.all(np.isfinite(angles)):
        raise ValueError('scan: angles must be finite')
    if angles.size > 1 and not np.all(np.diff(angles) > 0.0):
        raise ValueError('scan: angles must strictly increase')
    if np.any(ranges[np.isfinite(ranges)] < 0.0):
        raise ValueError('scan: finite ranges must be >= 0')
    return ranges, angles


def scan_points(ranges: np.ndarray, angles: np.ndarray, laser_x: float) -> np.ndarray:
    """Obstacle points of a validated scan in the ``base_link`` frame, (P, 2) [m].

    Finite ranges give a point at ``(laser_x + r cos a, r sin a)``; ``-inf`` (closer than the minimum range,
    REP 117) gives a point at the laser itself, the conservative reading; ``+inf`` (no return) and ``NaN`` (no
    information) give no point.
    """
    r = np.where(np.isneginf(ranges), 0.0, ranges)
    keep = np.isfinite(r)
    r, a = r[keep], angles[keep]
    return np.column_stack((laser_x + r * np.cos(a), r * np.sin(a)))


def limited_ranges(ranges, range_min: float, range_max: float) -> np.ndarray:
    """Finite readings outside the scanner's limits given their meaning, as VPH+ reads them
    (``vphmpc_ros.core.vph.interpret_ranges``): above ``range_max`` [m] no return (``+inf``, REP 117), below
    ``range_min`` [m] invalid (``NaN``, no information). (N,) [m] -> a new float array (N,). A limit that cannot be
    used (not finite, or ``range_max <= range_min``) is not applied.
    """
    r = np.array(ranges, dtype=float)
    usable = np.isfinite(range_min) and range_min >= 0.0 and range_max > range_min
    if usable:
        finite = np.isfinite(r)
        r[finite & (r > range_max)] = np.inf
        r[finite & (r < range_min)] = np.nan
    return r


def finite_points(points) -> np.ndarray:
    """(M, 2) float array of the finite rows of ``points`` (M, 2) [m]; ``ValueError`` for another shape."""
    points = np.asarray(points, dtype=float)
    if points.size == 0:
        return np.empty((0, 2))
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f'points must have shape (M, 2), got {points.shape}')
    finite = np.isfinite(points[:, 0]) & np.isfinite(points[:, 1])
    return points if finite.all() else points[finite]
