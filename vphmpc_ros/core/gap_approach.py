"""Beyond the paper: enter a tight passage along its axis, not at the angle VPH+ first sees it.

VPH+ (§III.A–E) tests straight strips from P_r and, among the admissible directions, eq. 14 prefers the one nearest
the goal: through a passage the strip grazing the passage's edge on the goal's side. A passage in a wall of some
thickness that the car meets at an angle θ to its axis lets a strip of half width h through only within
w/2 − h/cos θ − (t/2)·tan θ of its middle (w the passage's width, t the wall's thickness): for the manta (h = 0.275 m)
at θ = 25° through the built-in ``wall_gap`` worlds' 0.79 m passage in a 0.2 m wall, 3 cm, against 12 cm met along
the axis. Measured (built-in ``wall_gap_1_000``, 0.79 m): VPH+ turned towards the passage 5 m before the wall, drove
at it 25° off its axis on the strip grazing its upper edge, found it closed 0.5 m before the wall (``blocked``), and
the recovery and the stuck mark left there never let it through (five of the 70 built-in episodes of seeds 0 and 1).
A driver lines up first. This guard does:

- :func:`passage_along`: the narrowest crossing of the strip along VPH+'s direction, the pair of scan points, one on
  each side of the strip's centre line within ``search_width`` of it and within ``reach`` ahead, nearest each other:
  the passage's edges; its centre, its width and its axis (perpendicular to the edges' segment, along the
  direction).
- :class:`GapApproach`: when that passage is open, narrower than ``tight_width`` (and at least ``min_width``) and
  the UGV's heading more than ``align_angle`` off its axis, with at least ``lookahead`` to go to the passage's
  centre, VPH+ is given sub-goals on the axis line (pure pursuit of a line: the point ``lookahead`` beyond P_r's
  projection on it, at most ``through`` + ``lookahead`` beyond the centre), so the UGV is on the axis and along it
  when it enters; released once P_r is ``through`` beyond the centre, after ``timeout``, or when P_r is farther
  than ``reach`` + ``lookahead`` from the centre (it went elsewhere, a recovery).

The passage is kept in the world frame while the guard is engaged (the world is static). VPH+ still decides among
its admissible directions towards the sub-goal, and mpc_node's path check still guards the body. Pure numpy. Frames:
the world's (the odometry's), positions (x, y) [m], angles [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GapParams:
    """Settings of the passage approach (all beyond the paper), validated on construction."""

    tight_width: float  # [m] passages narrower than this are entered along their axis
    min_width: float  # [m] and at least this wide (VPH+'s strip: a narrower one is closed to it anyway)
    align_angle: float = 0.2  # [rad] heading more than this off the passage's axis: line up first
    lookahead: float = 1.2  # [m] the sub-goal this far along the axis beyond P_r's projection on it
    reach: float = 5.0  # [m] passages no farther than this along VPH+'s direction (its window L)
    through: float = 1.0  # [m] the axis line ends this far beyond the passage's centre; released there
    timeout: float = 15.0  # [s] engaged this long at most
    target_window: float = 0.5 * math.pi  # [rad] line up only with VPH+'s target (goal, sub-goal) within this

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f'gap approach: {name!r} must be a finite number > 0, got {value!r}')
        if self.min_width >= self.tight_width:
            raise ValueError('gap approach: min_width must be less than tight_width')
        if self.align_angle >= math.pi / 2:
            raise ValueError(f'gap approach: align_angle must be < pi/2 rad, got {self.align_angle!r}')


@dataclass(frozen=True)
class Passage:
    """A passage between two obstacle points: ``centre`` (x, y) [m], ``axis`` (x, y) unit vector (the way through),
    ``width`` [m] (the distance between its edge points), in the frame of the points it was found in.
    """

    centre: tuple[float, float]
    axis: tuple[float, float]
    width: float


def passage_along(points, origin, direction: float, reach: float, search_width: float) -> Passage | None:
    """The narrowest crossing of the straight way from ``origin`` (x, y) [m] along ``direction`` [rad] by a pair of
    ``points`` (N, 2) [m] (obstacle points, the same frame): of the points ahead (0 < along ≤ ``reach`` [m]) and
    within ``search_width`` [m] of the centre line, one left and one right of it, the pair nearest each other.
    Its centre is their midpoint, its width their distance, its axis the unit normal of their segment pointing
    along ``direction``. None when either side has no point (the way is open on that side).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if not len(pts):
        return None
    c, s = math.cos(direction), math.sin(direction)
    rel = pts - np.asarray(origin, dtype=float)
    along = rel[:, 0] * c + rel[:, 1] * s  # [m]
    across = -rel[:, 0] * s + rel[:, 1] * c  # [m] left of the centre line > 0
    near = (along > 0.0) & (along <= reach) & (np.abs(across) <= search_width)
    left, right = pts[near & (across > 0.0)], pts[near & (across < 0.0)]
    if not (len(left) and len(right)):
        return None
    gaps = np.hypot(left[:, None, 0] - right[None, :, 0], left[:, None, 1] - right[None, :, 1])  # (L, R) [m]
    i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    a, b = left[i], right[j]
    centre = 0.5 * (a + b)
    edge = a - b  # right edge -> left edge
    width = float(np.hypot(*edge))
    if width <= 0.0:
        return None
    axis = np.array((edge[1], -edge[0])) / width  # the normal pointing right of right->left: ahead
    if axis[0] * c + axis[1] * s < 0.0:
        axis = -axis
    return Passage((float(centre[0]), float(centre[1])), (float(axis[0]), float(axis[1])), width)


def is_open(points, passage: Passage, share: float = 0.8) -> bool:
    """No point of ``points`` (N, 2) [m] within ``share`` × half the width of ``passage``'s centre: the passage is
    open between its edges (two points of one wall with others between them are no passage).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if not len(pts):
        return True
    gaps = np.hypot(pts[:, 0] - passage.centre[0], pts[:, 1] - passage.centre[1])
    return bool(gaps.min() >= share * 0.5 * passage.width)


def axis_offset(passage: Passage, position) -> tuple[float, float]:
    """(along [m], across [m]) of ``position`` (x, y) relative to ``passage``: along its axis from its centre
    (negative before it), across to the left of the axis line.
    """
    dx, dy = float(position[0]) - passage.centre[0], float(position[1]) - passage.centre[1]
    ax, ay = passage.axis
    return dx * ax + dy * ay, -dx * ay + dy * ax


def axis_subgoal(passage: Passage, position, lookahead: float, through: float) -> tuple[float, float]:
    """The point on ``passage``'s axis line ``lookahead`` [m] beyond ``position``'s projection on it, at most
    ``through`` [m] beyond the centre (pure pursuit of the axis line: the UGV converges on it).
    """
    along = min(axis_offset(passage, position)[0] + lookahead, through)
    return passage.centre[0] + along * passage.axis[0], passage.centre[1] + along * passage.axis[1]


def misalignment(passage: Passage, heading: float) -> float:
    """|angle| [rad] between ``heading`` [rad] and ``passage``'s axis, in [0, π]."""
    angle = math.atan2(passage.axis[1], passage.axis[0]) - heading
    return abs(math.atan2(math.sin(angle), math.cos(angle)))


class GapApproach:
    """Beyond the paper, for ``vphmpc``'s VPH+: the sub-goals that line the UGV up with a tight passage before it
    enters (see the module docstring).
    """

    def __init__(self, params: GapParams) -> None:
        self.params = params
        self.engagements = 0  # passages lined up for this episode
        self.reset()

    def reset(self) -> None:
        """Forget the passage (a new episode, a new goal)."""
        self.passage: Passage | None = None
        self._since = -math.inf  # [s] stamp of engaging

    @property
    def engaged(self) -> bool:
        """A passage is being lined up for."""
        return self.passage is not None

    def release(self) -> None:
        """Back to VPH+'s own way."""
        self.passage = None

    def consider(
        self,
        stamp: float,
        origin,
        heading: float,
        points,
        direction: float,
        free_distance: float = math.inf,
        target_bearing: float = 0.0,
    ) -> bool:
        """Not engaged: look along VPH+'s ``direction`` [rad, world] from P_r at ``origin`` (x, y) [m] among the scan's
        obstacle ``points`` (N, 2) [m, world] for a passage to line up for (open, at least ``min_width`` and less
        than ``tight_width`` wide, the ``heading`` [rad] off its axis, far enough ahead); engage when there is one.
        Only the way's free part counts, its first ``free_distance`` [m] (VPH+'s D of ``direction``): beyond it
        lies the obstacle that ends the way, whose neighbouring points are no passage (measured: MRPB
        ``office02_1``, a 0.9 m door with a wall 2 m behind it; the "narrowest crossing" was two points of that
        wall 5 cm apart, and the door was never lined up for). And only while VPH+'s target lies within
        ``target_window`` of the heading (``target_bearing`` [rad], from P_r, relative to the heading): with the
        target beyond it, VPH+'s direction is the admissible one nearest a target it cannot head for, and lining up
        would commit the UGV to a passage that leads away (measured: BARN ``barn_286``, lined up with a 0.5 m
        passage with the planner's sub-goal 110° off, then again and again, stuck at 20.2 s; reached in 18.7 s
        with this rule, and 249 of the 250 BARN worlds against 245). Returns whether engaged.
        """
        p = self.params
        if self.engaged:
            return True
        if not abs(target_bearing) <= p.target_window:  # NaN (no target): no passage either
            return False
        passage = passage_along(points, origin, direction, min(p.reach, free_distance), p.tight_width)
        if passage is None or not p.min_width <= passage.width < p.tight_width:
            return False
        if not is_open(points, passage):
            return False
        if misalignment(passage, heading) <= p.align_angle:
            return False
        if -axis_offset(passage, origin)[0] < p.lookahead:
            return False  # too near to line up: VPH+'s own way
        self.passage, self._since = passage, stamp
        self.engagements += 1
        return True

    def subgoal(self, stamp: float, origin) -> tuple[float, float] | None:
        """Engaged: the sub-goal (x, y) [m, world] for P_r at ``origin`` (x, y) [m] at ``stamp`` [s], or None once
        released (passed through, timed out, or gone elsewhere): the direction of :func:`axis_subgoal`'s point,
        as far away as the rest of the axis line (:func:`beyond_on_ray`).
        """
        p, passage = self.params, self.passage
        if passage is None:
            return None
        along, across = axis_offset(passage, origin)
        away = math.hypot(along, across) > p.reach + p.lookahead
        if along >= p.through or stamp - self._since > p.timeout or stamp < self._since or away:
            self.release()
            return None
        end = p.through + p.lookahead  # [m] the line goes on beyond the release: the point never at P_r's feet
        point = axis_subgoal(passage, origin, p.lookahead, end)
        return beyond_on_ray(origin, point, end - axis_offset(passage, point)[0])


def beyond_on_ray(origin, point, extra: float) -> tuple[float, float]:
    """The point ``extra`` [m] beyond ``point`` (x, y) [m] on the ray from ``origin`` (x, y) [m] through it (``point``
    itself when it is ``origin``). VPH+ weighs a direction by how far its strip reaches, up to the goal's distance
    (eq. 13, D̂ ≤ min(L, goal distance)): a sub-goal given at the axis point's own distance would weigh every
    direction reaching beyond it above its own; given as far as the way along the axis still goes, it weighs as
    the way it stands for.
    """
    dx, dy = float(point[0]) - float(origin[0]), float(point[1]) - float(origin[1])
    length = math.hypot(dx, dy)
    if length <= 0.0:
        return float(point[0]), float(point[1])
    scale = 1.0 + max(extra, 0.0) / length
    return float(origin[0]) + scale * dx, float(origin[1]) + scale * dy
