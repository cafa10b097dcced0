"""Planar obstacle geometry: oriented boxes and circles (cylinders seen from above), the vehicle's footprint,
and distances between them. Pure numpy; used for clearance, start checks and plots.

All lengths in [m], angles in [rad], world (``odom``) frame. Obstacles stand on the ground and are taller than
the laser, so the 2D shapes describe them completely for a planar vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position [m] and heading [rad]."""

    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class Box:
    """An oriented rectangle: centre (x, y) [m], rotation ``yaw`` [rad], full side lengths [m]."""

    x: float
    y: float
    yaw: float
    size_x: float
    size_y: float

    def corners(self) -> np.ndarray:
        """The four corners, counter-clockwise, shape (4, 2) [m]."""
        return boxes_corners(boxes_array([self]))[0]


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder: centre (x, y) [m] and radius [m]."""

    x: float
    y: float
    radius: float


def boxes_array(boxes) -> np.ndarray:
    """Boxes -> array (N, 5) of (x, y, yaw, size_x, size_y)."""
    return np.array([(b.x, b.y, b.yaw, b.size_x, b.size_y) for b in boxes], dtype=float).reshape(-1, 5)


def cylinders_array(cylinders) -> np.ndarray:
    """Cylinders -> array (N, 3) of (x, y, radius)."""
    return np.array([(c.x, c.y, c.radius) for c in cylinders], dtype=float).reshape(-1, 3)


def boxes_corners(boxes: np.ndarray) -> np.ndarray:
    """Corners of boxes (N, 5) -> (N, 4, 2), counter-clockwise starting at (-x, -y) [m]."""
    half = 0.5 * boxes[:, 3:5]  # (N, 2)
    signs = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])  # (4, 2)
    local = signs[None, :, :] * half[:, None, :]  # (N, 4, 2)
    c, s = np.cos(boxes[:, 2])[:, None], np.sin(boxes[:, 2])[:, None]
    x = boxes[:, 0:1] + c * local[..., 0] - s * local[..., 1]
    y = boxes[:, 1:2] + s * local[..., 0] + c * local[..., 1]
    return np.stack([x, y], axis=-1)


def vehicle_footprint(pose: Pose2D, body_length: float, body_width: float, rear_overhang: float) -> Box:
    """The chassis rectangle of a vehicle whose ``base_link`` (rear-axle centre) is at ``pose``.

    The chassis spans ``[-rear_overhang, body_length - rear_overhang]`` along the heading and
    ``±body_width/2`` across it [m].
    """
    ahead = 0.5 * body_length - rear_overhang  # [m] chassis centre ahead of base_link
    return Box(
        pose.x + ahead * math.cos(pose.yaw), pose.y + ahead * math.sin(pose.yaw), pose.yaw, body_length, body_width
    )


def _points_to_boxes_distance(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance from each point set to the filled box it is paired with.

    ``points`` (N, K, 2), ``boxes`` (N, 5) -> (N, K) [m]; 0 for points inside.
    """
    d = points - boxes[:, None, 0:2]
    c, s = np.cos(boxes[:, 2])[:, None], np.sin(boxes[:, 2])[:, None]
    u = np.abs(c * d[..., 0] + s * d[..., 1]) - 0.5 * boxes[:, None, 3]
    v = np.abs(-s * d[..., 0] + c * d[..., 1]) - 0.5 * boxes[:, None, 4]
    return np.hypot(np.maximum(u, 0.0), np.maximum(v, 0.0))


def _boxes_overlap(box: np.ndarray, corners_a: np.ndarray, boxes: np.ndarray, corners_b: np.ndarray) -> np.ndarray:
    """Separating-axis test of one box (5,) with corners (4, 2) against boxes (N, 5) with corners (N, 4, 2)
    -> bool (N,) (touching counts as overlap).
    """
    axes_a = np.array([[math.cos(box[2]), math.sin(box[2])], [-math.sin(box[2]), math.cos(box[2])]])
    c, s = np.cos(boxes[:, 2]), np.sin(boxes[:, 2])
    axes_b = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], axis=1)  # (N, 2, 2)
    axes = np.concatenate([np.broadcast_to(axes_a, (len(boxes), 2, 2)), axes_b], axis=1)  # (N, 4, 2)
    proj_a = np.einsum('kd,nad->nak', corners_a, axes)  # (N, 4 axes, 4 corners)
    proj_b = np.einsum('nkd,nad->nak', corners_b, axes)
    separated = (proj_a.max(-1) < proj_b.min(-1)) | (proj_b.max(-1) < proj_a.min(-1))
    return ~separated.any(axis=1)


def box_clearance(box: Box, boxes: np.ndarray, cylinders: np.ndarray, below: float = math.inf) -> float:
    """Smallest distance from ``box`` to any obstacle [m]; 0 when touching or overlapping; +inf without obstacles.

    ``boxes`` (N, 5) as :func:`boxes_array`, ``cylinders`` (M, 3) as :func:`cylinders_array`. Between two disjoint
    convex polygons the closest pair always includes a corner of one of them, so corner-to-box distances both
    ways give the box-box distance; the separating-axis test catches overlaps without a corner inside.
    Only obstacles that may be nearer than ``below`` [m] are measured exactly: an obstacle is at least its
    distance from ``box``'s centre minus ``box``'s half diagonal away. The result is exact whenever it is
    < ``below``, else it may be +inf.
    """
    a = np.array([box.x, box.y, box.yaw, box.size_x, box.size_y])
    if math.isfinite(below):
        reach = below + 0.5 * math.hypot(box.size_x, box.size_y)  # [m] centre distance that could matter
        if len(cylinders):
            cylinders = cylinders[np.hypot(cylinders[:, 0] - box.x, cylinders[:, 1] - box.y) - cylinders[:, 2] < reach]
        if len(boxes):
            centre = np.broadcast_to(a[0:2], (len(boxes), 1, 2))
            boxes = boxes[_points_to_boxes_distance(centre, boxes)[:, 0] < reach]
    best = math.inf
    if len(cylinders):
        to_centres = _points_to_boxes_distance(cylinders[None, :, 0:2], a[None, :])[0]
        best = min(best, float(np.maximum(to_centres - cylinders[:, 2], 0.0).min()))
    if len(boxes):
        corners_a = boxes_corners(a[None, :])[0]
        corners_b = boxes_corners(boxes)
        d_ab = _points_to_boxes_distance(np.broadcast_to(corners_a, (len(boxes), 4, 2)), boxes).min(axis=1)
        d_ba = _points_to_boxes_distance(corners_b, np.broadcast_to(a, (len(boxes), 5))).min(axis=1)
        dist = np.minimum(d_ab, d_ba)
        dist[_boxes_overlap(a, corners_a, boxes, corners_b)] = 0.0
        best = min(best, float(dist.min()))
    return best


def point_to_box_distance(x: float, y: float, box: Box) -> float:
    """Distance from the point (x, y) to the filled rectangle ``box`` [m]; 0 inside."""
    dx, dy = x - box.x, y - box.y
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    u = abs(c * dx + s * dy) - 0.5 * box.size_x
    v = abs(-s * dx + c * dy) - 0.5 * box.size_y
    return math.hypot(max(u, 0.0), max(v, 0.0))


def shapes_extent(boxes: np.ndarray, cylinders: np.ndarray) -> tuple[float, float, float, float] | None:
    """Axis-aligned bounds (x_min, y_min, x_max, y_max) [m] of all obstacles, or None without obstacles."""
    pts = [boxes_corners(boxes).reshape(-1, 2)] if len(boxes) else []
    if len(cylinders):
        r = cylinders[:, 2:3]
        pts += [cylinders[:, 0:2] - r, cylinders[:, 0:2] + r]
    if not pts:
        return None
    allp = np.concatenate(pts)
    return float(allp[:, 0].min()), float(allp[:, 1].min()), float(allp[:, 0].max()), float(allp[:, 1].max())
