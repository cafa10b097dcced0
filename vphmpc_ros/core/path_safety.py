"""Beyond the paper: the pieces of the path check of ``vphmpc`` (:mod:`vphmpc_ros.core.guards`).

VPH+ (§III.A–E) checks straight strips from P_r, but a car-like UGV drives arcs: while it turns towards m at
its minimum turning radius (1.04 m on the manta) its body sweeps space no strip covered, and the paper's speed law
(stop within the free distance along m) does not see it. Two measured failures of the stack without the guards:
the office scenario (the body's side hit a wall while turning at full lock through a door) and the forest (the
UGV stopped 6 cm in front of a trunk, every direction ``blocked``, for the rest of the episode).

- :func:`scan_points_world`: a scan's obstacle points in the world frame (what the check and the memory take).
- :func:`path_speed`: the free length along the predicted path (:func:`vphmpc_ros.core.footprint.free_length`)
  turned into a speed limit that stops the UGV before the first contact at a planned deceleration.

Pure numpy; frames: world (the odometry's) for poses and points, base_link x forward for the body.
"""

from __future__ import annotations

import math

import numpy as np


def scan_points_world(ranges: np.ndarray, angles: np.ndarray, pose, laser_x: float, max_distance: float) -> np.ndarray:
    """The scan's obstacle points in the world frame, (K, 2) [m]: finite ranges up to ``max_distance`` [m] only
    (``inf`` is no return, NaN unknown), from a laser ``laser_x`` [m] ahead of base_link at ``pose`` (x, y, θ).
    """
    ranges = np.asarray(ranges, dtype=float)
    angles = np.asarray(angles, dtype=float)
    hit = np.isfinite(ranges) & np.isfinite(angles) & (ranges <= max_distance)
    r, a = ranges[hit], angles[hit]
    x, y, theta = pose
    bx, by = laser_x + r * np.cos(a), r * np.sin(a)  # base_link frame
    c, s = math.cos(theta), math.sin(theta)
    return np.column_stack((x + c * bx - s * by, y + s * bx + c * by))


def path_speed(free_length: float, deceleration: float) -> float:
    """Speed [m/s] from which the UGV stops within ``free_length`` [m] braking at ``deceleration`` [m/s²]:
    √(2·a·s) (0 for s ≤ 0, inf for s = inf).
    """
    if not free_length > 0.0:
        return 0.0
    return math.sqrt(2.0 * deceleration * free_length)
