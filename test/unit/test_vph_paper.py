"""The paper-literal VPH+ (``VphParams.variant = 'paper'``): §B-§C on the raw points, no exemptions, D uncapped.

Every expected value comes from hand geometry. The paper's laser (181 beams, -90..90 degrees, 1 degree apart) at
P_r (``origin_offset`` 0), R = 0.5 m, ranges [m], angles [rad], 0 ahead, counter-clockwise positive.

The gap scene: a wall across the heading at x = 3 m from y = -3 tan 40° to 3 tan 40°, with a gap in the middle;
the beams at |θ| <= 40° outside the gap hit it at 3/cos θ, every other beam is free. With the gap's edges at the
beams ±e°, the last point on each side of it is (3, ±3 tan e°): the gap between them is g = 6 tan e° wide. The
points along each half of the wall are at most 3 (tan 40° − tan 39°) = 0.09 m apart, so each half is one block
for any R_Thr above that.
"""

import math

import numpy as np
import pytest

from vphmpc_ros.core.status import VphState
from vphmpc_ros.core.vph import (
    VphParams,
    cluster_points,
    compute_direction,
    cost_function,
    merge_blocks,
    paper_symbol_function,
)

ANGLES = np.radians(np.arange(-90.0, 91.0, 1.0))
RANGE_MAX = 80.0  # [m] the paper's LRF (§IV)
R = 0.5  # [m]
WALL_X = 3.0  # [m]


def beam(deg):
    """Index of the beam at ``deg`` degrees."""
    return int(round(deg)) + 90


def gap_scene(edge_deg):
    """Ranges of the wall with a gap whose edges are the beams at ±``edge_deg``: (ranges (181,), gap width [m])."""
    deg = np.arange(-90.0, 91.0, 1.0)
    ranges = np.full(181, np.inf)
    wall = (np.abs(deg) >= edge_deg) & (np.abs(deg) <= 40.0)
    ranges[wall] = WALL_X / np.cos(np.radians(deg[wall]))
    return ranges, 2.0 * WALL_X * math.tan(math.radians(edge_deg))


def run(ranges, puffed_distance, variant='paper', goal_distance=10.0):
    params = VphParams(robot_radius=R, puffed_distance=puffed_distance, variant=variant)
    return compute_direction(ranges, ANGLES, 0.0, goal_distance, 0.0, params, range_max=RANGE_MAX)


def gap_beams(edge_deg):
    return slice(beam(-edge_deg) + 1, beam(edge_deg))


def assert_passes(result, edge_deg):
    """The gap is passable: its beams keep B = 1, and VPH+ heads straight through it (to the goal ahead)."""
    assert result.symbol[gap_beams(edge_deg)].tolist() == [1] * (2 * edge_deg - 1)
    assert result.status is VphState.OK and result.direction == pytest.approx(0.0)


def assert_blocked(result, edge_deg):
    """The gap is not passable: one merged concave block over the whole wall, B = 0 on the gap too."""
    assert result.blocks.tolist() == [[beam(-40), beam(40)]]
    assert result.symbol[beam(-40) : beam(40) + 1].sum() == 0
    # the next best directions: the free beams beside the wall
    assert result.status is VphState.OK and abs(math.degrees(result.direction)) > 40.0


def test_a_gap_wider_than_r_thr_is_passable_a_narrower_one_is_not():
    # Δd = 0.3 m: R_Thr = 0.5 + 0.6 = 1.1 m. Edges at ±14°: g = 6 tan 14° = 1.496 m > 1.1 m, two blocks;
    # edges at ±10°: g = 6 tan 10° = 1.058 m < 1.1 m, merged. (§A alone would let the UGV through both: the gap's
    # edges are 0.748 m and 0.529 m beside the centre beam, more than R, so D = 80 − 0.5 m there.)
    wide, g_wide = gap_scene(14)
    narrow, g_narrow = gap_scene(10)
    assert g_wide == pytest.approx(1.496, abs=1e-3) and g_narrow == pytest.approx(1.058, abs=1e-3)
    passable = run(wide, 0.3)
    assert passable.blocks.tolist() == [[beam(-40), beam(-14)], [beam(14), beam(40)]]
    assert passable.reachable[beam(0)] == pytest.approx(RANGE_MAX - R)
    assert_passes(passable, 14)
    assert_blocked(run(narrow, 0.3), 10)


def test_the_verdict_flips_where_r_thr_equals_the_gap():
    # edges at ±14°: g = 1.496 m; R_Thr = R + 2Δd = g at Δd* = (g − R)/2 = 0.498 m
    ranges, g = gap_scene(14)
    flip = (g - R) / 2.0
    assert flip == pytest.approx(0.498, abs=1e-3)
    assert_passes(run(ranges, flip - 0.01), 14)  # R_Thr = 1.476 m < g
    assert_blocked(run(ranges, flip + 0.01), 14)  # R_Thr = 1.516 m > g


def test_the_default_variant_passes_the_gap_whatever_delta_d():
    # today's reading: merged or not, the gap's free beams keep B = 1 (its documented exemption)
    ranges, g = gap_scene(14)
    for puffed_distance in (0.0, 0.3, 1.0, 2.0):  # R_Thr from 0.5 m to 4.5 m, g = 1.496 m
        result = run(ranges, puffed_distance, variant='ours')
        assert result.status is VphState.OK and result.direction == pytest.approx(0.0)


def test_clustering_on_raw_points_does_not_count_r_twice():
    # two points 1.0 m apart at 3 m (θ = ±asin(0.5/3)): raw points 1.0 m apart, D points (D = d − R = 2.5 m)
    # only 2.5/3 as far, 0.833 m; with R_Thr = 0.9 m the raw points are two blocks, the D points one
    half = math.asin(0.5 / 3.0)
    angles = np.array([-half, half])
    d = np.array([3.0, 3.0])
    both = np.array([True, True])
    assert cluster_points(d, both, angles, 0.9).tolist() == [[0, 0], [1, 1]]
    assert cluster_points(d - R, both, angles, 0.9).tolist() == [[0, 1]]


def test_merge_on_raw_points():
    # blocks [0,1] and [3,4] at 2 m, 20° apart across the gap beam 2: 2·2·sin 10° = 0.695 m between their ends
    angles = np.radians([0.0, 5.0, 15.0, 25.0, 30.0])
    d = np.array([2.0, 2.0, 80.0, 2.0, 2.0])
    blocks = np.array([[0, 1], [3, 4]])
    assert merge_blocks(blocks, d, angles, 0.69).tolist() == [[0, 1], [3, 4]]
    assert merge_blocks(blocks, d, angles, 0.70).tolist() == [[0, 4]]


def test_symbol_compares_with_the_adjacent_blocks_ends():
    # three blocks with a gap beam between each: ends 3 | 2 | 4 m. The middle one is nearer than both its
    # neighbours' facing ends: concave, B = 0 on it. The first has no block before it (+inf) but its last point
    # (3 m) is farther than the middle block's first (2 m); the last one (4 m) is farther than the middle's last.
    d = np.array([3.0, 3.0, 80.0, 2.0, 2.0, 80.0, 4.0, 4.0])
    blocks = np.array([[0, 1], [3, 4], [6, 7]])
    assert paper_symbol_function(d, blocks).tolist() == [1, 1, 1, 0, 0, 1, 1, 1]
    # a lone block is concave (no adjacent ends), gap beams inside its merged range included
    assert paper_symbol_function(d, np.array([[0, 7]])).tolist() == [0] * 8
    assert paper_symbol_function(d, np.empty((0, 2), dtype=int)).tolist() == [1] * 8


def test_no_goal_exemption():
    # a closed corridor end 3.5 m ahead (every beam a return, one lone concave block), the goal 2 m ahead: the
    # default variant keeps the beams whose D reaches the goal; the paper-literal one finds no direction
    ranges = np.full(181, 3.5)
    ours = run(ranges, 0.3, variant='ours', goal_distance=2.0)
    paper = run(ranges, 0.3, goal_distance=2.0)
    assert ours.status is VphState.OK
    assert paper.blocks.tolist() == [[0, 180]] and paper.symbol.sum() == 0
    assert paper.status is VphState.BLOCKED


def test_cost_uses_d_uncapped():
    # D = 79.5 m on a free beam straight ahead, goal ahead: S = k3 = 0.5, so C = 159 m (paper) and
    # min(79.5, L = 5)/0.5 = 10 m (ours)
    reachable = np.array([79.5])
    angles = np.array([0.0])
    ones = np.ones(1, dtype=np.uint8)
    admissible = np.ones(1, dtype=bool)
    for variant, expected in (('paper', 159.0), ('ours', 10.0)):
        params = VphParams(variant=variant)
        cost = cost_function(reachable, angles, ones, ones, admissible, 0.0, params)
        assert cost.tolist() == pytest.approx([expected])


def test_unknown_variant_is_rejected():
    with pytest.raises(ValueError, match="'variant'"):
        VphParams(variant='literal')
