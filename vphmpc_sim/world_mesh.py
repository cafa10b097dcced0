"""Static obstacles as one triangle mesh: the cheap way to ray-cast and collide in PyBullet.

For 181 rays of 80 m among 200 cylinders, 200 separate bodies cost 5-10 times one static triangle mesh with a
bounding-volume tree per ``rayTestBatch`` (``make bench-sim`` compares the two): the batch visits every collision
object, even ones its filter mask excludes. A compound shape (``createCollisionShapeArray``) misses most rays; the
mesh hits what the primitives hit. So every static obstacle becomes part of
one concave mesh of vertical walls, used for both the laser and contacts. Cylinders become prisms whose radial
error is at most ``tolerance``. (Bullet walks the whole ray through the mesh's tree, so the cost grows with the
number of triangles near each beam, not with where the beam stops.)
"""

from __future__ import annotations

import math

import numpy as np

OBSTACLE_HEIGHT = 1.0  # [m] every obstacle is this tall (well above any laser in config/vehicles)
CYLINDER_TOLERANCE = 0.001  # [m] largest radial deviation of a cylinder's prism from the true circle
_MIN_SEGMENTS, _MAX_SEGMENTS = 12, 256


def cylinder_segments(radius: float, tolerance: float = CYLINDER_TOLERANCE) -> int:
    """Number of prism sides so that the prism stays within ``tolerance`` [m] of the circle of ``radius`` [m].

    The vertices sit at r_v = 2 r / (1 + cos(pi/n)) so the polygon's edges' mid-points are at r_v cos(pi/n):
    the radial error is +/- r (1 - cos(pi/n)) / (1 + cos(pi/n)) <= tolerance.
    """
    ratio = tolerance / radius
    # (1 - c) / (1 + c) <= ratio  <=>  c >= (1 - ratio) / (1 + ratio)
    c = (1.0 - ratio) / (1.0 + ratio)
    n = math.ceil(math.pi / math.acos(max(min(c, 1.0), -1.0))) if c > -1.0 else _MIN_SEGMENTS
    return int(min(max(n, _MIN_SEGMENTS), _MAX_SEGMENTS))


def _prism_sides(outline: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """The vertical side walls over a convex counter-clockwise ``outline`` (K, 2) -> vertices (2K, 3) [m],
    triangles (2K, 3), facing outwards. No caps: a horizontal ray never meets one, the vehicle never comes from
    above, and leaving them out makes a scan ~30 % cheaper.
    """
    k = len(outline)
    verts = np.concatenate([np.column_stack([outline, np.zeros(k)]), np.column_stack([outline, np.full(k, height)])])
    i = np.arange(k)
    j = (i + 1) % k
    return verts, np.concatenate([np.stack([i, j, k + j], 1), np.stack([i, k + j, k + i], 1)])


def obstacle_mesh(
    box_corners: np.ndarray,
    cylinders: np.ndarray,
    height: float = OBSTACLE_HEIGHT,
    tolerance: float = CYLINDER_TOLERANCE,
) -> tuple[np.ndarray, np.ndarray]:
    """All obstacles as one mesh: ``box_corners`` (N, 4, 2) counter-clockwise, ``cylinders`` (M, 3) of
    (x, y, r) [m] -> vertices (V, 3) [m] and triangle indices (T, 3).
    """
    verts, tris, offset = [], [], 0
    outlines = list(box_corners)
    for x, y, r in cylinders:
        n = cylinder_segments(r, tolerance)
        a = np.arange(n) * (2.0 * math.pi / n)
        rv = 2.0 * r / (1.0 + math.cos(math.pi / n))
        outlines.append(np.column_stack([x + rv * np.cos(a), y + rv * np.sin(a)]))
    for outline in outlines:
        v, t = _prism_sides(np.asarray(outline, dtype=float), height)
        verts.append(v)
        tris.append(t + offset)
        offset += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=int)
    return np.concatenate(verts), np.concatenate(tris)
