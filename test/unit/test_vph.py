"""VPH+ core, stage by stage (paper §III.A–E); every expected value comes from the geometry of the scan.

Unless a test says otherwise: the paper's laser (181 beams, -90..90 degrees, 1 degree apart), ranges [m],
angles [rad] in the laser frame (0 ahead, counter-clockwise positive).
"""

import math

import numpy as np
import pytest

from vphmpc_ros.core import vph
from vphmpc_ros.core.status import VphState
from vphmpc_ros.core.vph import (
    VphParams,
    cluster_blocks,
    compute_direction,
    cost_function,
    goal_in_laser_frame,
    interpret_ranges,
    merge_blocks,
    reachable_distances,
    recentre,
    recentre_goal,
    safe_distance,
    select_direction,
    symbol_function,
    threshold_function,
    wrap_angle,
)

ANGLES = np.radians(np.arange(-90.0, 91.0, 1.0))
WIDE = np.radians(np.linspace(-135.0, 135.0, 1081))  # a 270 degree, 1081 beam scanner, 0.25 degree apart
RANGE_MAX = 30.0  # [m]


def beam(deg):
    """Index of the beam at ``deg`` degrees in ANGLES."""
    return int(round(deg)) + 90


def params(**overrides):
    return VphParams(**overrides)


def run(
    ranges,
    goal_bearing=0.0,
    goal_distance=10.0,
    speed=0.0,
    angles=ANGLES,
    range_min=0.0,
    range_max=RANGE_MAX,
    **overrides,
):
    return compute_direction(
        ranges,
        angles,
        goal_bearing,
        goal_distance,
        speed,
        params(**overrides),
        range_min=range_min,
        range_max=range_max,
    )


def law_of_cosines(r1, r2, dtheta_deg):
    return math.sqrt(r1 * r1 + r2 * r2 - 2.0 * r1 * r2 * math.cos(math.radians(dtheta_deg)))


def ray_hits_segments(angles, segments):
    """Range of each ray from the origin to the nearest of ``segments`` ((x1, y1, x2, y2) [m]); +inf on a miss."""
    out = np.full(angles.size, np.inf)
    for x1, y1, x2, y2 in segments:
        ex, ey = x2 - x1, y2 - y1
        for i, a in enumerate(angles):
            dx, dy = math.cos(a), math.sin(a)
            den = dx * ey - dy * ex
            if abs(den) < 1e-12:
                continue
            t = (x1 * ey - y1 * ex) / den  # along the ray
            u = (x1 * dy - y1 * dx) / den  # along the segment
            if t > 0.0 and 0.0 <= u <= 1.0:
                out[i] = min(out[i], t)
    return out


# --- parameters ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    'field, value',
    [
        ('robot_radius', 0.0),
        ('robot_radius', math.nan),
        ('robot_radius', True),
        ('puffed_distance', -0.1),
        ('window_radius', math.inf),
        ('brake_deceleration', 0.0),
        ('reaction_time', -1.0),
        ('safety_margin', -0.01),
        ('k2', 0.0),
        ('k3', 0.0),
        ('max_direction_angle', 0.0),
        ('max_direction_angle', 3.2),
        ('goal_tolerance', -1.0),
    ],
)
def test_invalid_parameter_is_named(field, value):
    with pytest.raises(ValueError, match=f"'{field}'"):
        VphParams(**{field: value})


def test_k1_must_exceed_k2():
    with pytest.raises(ValueError, match="'k1' must be greater than 'k2'"):
        VphParams(k1=0.5, k2=0.5)


def test_window_must_exceed_robot_radius():
    with pytest.raises(ValueError, match="'window_radius'"):
        VphParams(robot_radius=1.0, window_radius=0.9)


def test_cluster_threshold_is_r_plus_twice_the_puffed_distance():
    assert VphParams(robot_radius=0.5, puffed_distance=0.3).cluster_threshold == pytest.approx(1.1)


def test_default_radius_is_the_circle_around_the_manta_body():
    assert VphParams().robot_radius == pytest.approx(0.5 * math.hypot(0.9, 0.45), abs=1e-3)


# --- geometry helpers ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    'angle, wrapped',
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (7.0, 7.0 - 2 * math.pi),
        (-7.0, -7.0 + 2 * math.pi),
    ],
)
def test_wrap_angle(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped)
    assert wrap_angle(np.array([angle]))[0] == pytest.approx(wrapped)


def test_goal_is_measured_from_the_laser_ahead_of_base_link():
    # base_link at (1, 2) facing +y: the laser 0.75 m ahead is at (1, 2.75)
    bearing, distance = goal_in_laser_frame(1.0, 2.0, math.pi / 2, 0.75, 1.0, 5.75)
    assert (bearing, distance) == (pytest.approx(0.0, abs=1e-12), pytest.approx(3.0))
    bearing, distance = goal_in_laser_frame(1.0, 2.0, math.pi / 2, 0.75, 0.0, 2.75)  # to the vehicle's left
    assert (bearing, distance) == (pytest.approx(math.pi / 2), pytest.approx(1.0))


# --- input: REP 117 -----------------------------------------------------------------------------------------------


def test_rep117_infinite_range_max():
    d, is_hit, is_known = interpret_ranges(np.array([np.inf, 5.0]), np.zeros(2), 0.0, math.inf)
    assert d.tolist() == [math.inf, 5.0] and is_hit.tolist() == [False, True] and is_known.tolist() == [True, True]


def test_rep117_special_values():
    ranges = np.array([1.0, np.inf, -np.inf, np.nan, 0.05, 50.0, 10.0, 2.0])
    angles = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, np.nan])
    d, is_hit, is_known = interpret_ranges(ranges, angles, 0.1, 10.0)
    np.testing.assert_array_equal(d, [1.0, 10.0, 0.1, np.nan, np.nan, 10.0, 10.0, np.nan])
    np.testing.assert_array_equal(is_hit, [True, False, True, False, False, False, True, False])
    np.testing.assert_array_equal(is_known, [True, True, True, False, False, True, True, False])


# --- §A: eqs. (8)-(10) --------------------------------------------------------------------------------------------


def test_a_single_point_casts_its_shadow_on_the_paper_laser():
    # a point 2 m ahead blocks every beam whose strip (half-width R) it lies in: 2 |sin θ| <= R, |θ| <= 14.48 deg
    ranges = np.full(181, np.inf)
    ranges[beam(0)] = 2.0
    d_reach = run(ranges, robot_radius=0.5).reachable
    for deg in range(-90, 91):
        theta = math.radians(deg)
        expected = 2.0 * math.cos(theta) - 0.5 if abs(deg) <= 14 else RANGE_MAX - 0.5
        assert d_reach[beam(deg)] == pytest.approx(expected, abs=1e-5), deg


def test_a_shadow_of_a_point_in_front_of_an_arc_on_1081_beams():
    # the 270 degree scanner; a point 2 m ahead and an arc of radius 8 m everywhere else
    step = math.radians(0.25)
    ranges = np.full(WIDE.size, 8.0)
    ranges[540] = 2.0
    d_reach = reachable_distances(*interpret_ranges(ranges, WIDE, 0.0, RANGE_MAX)[:2], WIDE, 0.5)
    # within the point's strip: its projection 2 cos θ; elsewhere the arc shadows itself: its farthest neighbour
    # still in the strip is k* beams away, 8 sin(k* step) <= R
    k_star = math.floor(math.asin(0.5 / 8.0) / step)
    arc = 8.0 * math.cos(k_star * step) - 0.5
    for i in range(k_star, WIDE.size - k_star):
        theta = WIDE[i]
        if abs(2.0 * math.sin(theta)) <= 0.5 and math.cos(theta) > 0:
            expected = 2.0 * math.cos(theta) - 0.5
        else:
            expected = arc
        assert d_reach[i] == pytest.approx(expected, abs=1e-5), math.degrees(theta)


def test_a_shadow_on_unevenly_spaced_beams():
    rng = np.random.default_rng(7)
    angles = np.sort(rng.uniform(-math.pi / 2, math.pi / 2, 150))
    angles[75] = 0.0
    ranges = np.full(angles.size, np.inf)
    ranges[75] = 2.0
    d_reach = run(ranges, angles=angles, robot_radius=0.5).reachable
    blocked = np.abs(2.0 * np.sin(angles)) <= 0.5
    expected = np.where(blocked, 2.0 * np.cos(angles) - 0.5, RANGE_MAX - 0.5)
    np.testing.assert_allclose(d_reach, expected, atol=1e-5)


def test_a_a_point_beyond_the_obstacle_does_not_shorten_the_beam():
    # eq. (8), second case: beam 0 deg hits at 1 m; the point at 5 deg, 3 m, lies in its strip
    # (3 sin 5° = 0.26 <= R) but projects beyond O_i (3 cos 5° = 2.99 > 1): d'_ij = d_i.
    # Conversely, beam 5 deg is blocked by the 0 deg point at its projection cos 5° (sin 5° <= R).
    ranges = np.full(181, np.inf)
    ranges[beam(0)], ranges[beam(5)] = 1.0, 3.0
    d_reach = run(ranges, robot_radius=0.5).reachable
    assert d_reach[beam(0)] == pytest.approx(1.0 - 0.5, abs=1e-6)
    assert d_reach[beam(5)] == pytest.approx(math.cos(math.radians(5.0)) - 0.5, abs=1e-6)


def test_a_points_behind_a_direction_do_not_block_it():
    # the 270 degree scanner; a point 0.3 m away at +135 deg (closer than R) blocks every direction less than
    # 90 deg from it, and none of the others
    ranges = np.full(WIDE.size, np.inf)
    ranges[-1] = 0.3
    d_reach = reachable_distances(*interpret_ranges(ranges, WIDE, 0.0, 10.0)[:2], WIDE, 0.5)
    degrees = np.degrees(WIDE)
    assert np.all(d_reach[degrees >= 45.25] == 0.0)
    np.testing.assert_allclose(d_reach[degrees <= 44.75], 10.0 - 0.5, atol=1e-6)


def test_a_reachable_distance_is_never_negative():
    ranges = np.full(181, 0.2)  # everything closer than R
    assert np.all(run(ranges, robot_radius=0.5).reachable == 0.0)


def test_a_too_close_return_blocks_the_half_plane_ahead_of_it():
    # -inf: an object closer than range_min, read at range_min = 0.1 m < R, straight ahead
    ranges = np.full(181, np.inf)
    ranges[beam(0)] = -np.inf
    result = run(ranges, range_min=0.1)
    inside = np.abs(ANGLES) < math.radians(89.5)
    assert np.all(result.reachable[inside] == 0.0)


# --- §B: eq. (11) and Fig. 3 --------------------------------------------------------------------------------------


def test_b_eq11_is_the_law_of_cosines():
    # two points at 2 m, 30 degrees apart: 2·2·sin 15° = 1.035 m apart
    angles = np.radians([0.0, 30.0])
    d_reach = np.array([2.0, 2.0])
    assert law_of_cosines(2.0, 2.0, 30.0) == pytest.approx(4.0 * math.sin(math.radians(15.0)))
    assert cluster_blocks(d_reach, angles, 5.0, 1.0).tolist() == [[0, 0], [1, 1]]
    assert cluster_blocks(d_reach, angles, 5.0, 1.1).tolist() == [[0, 1]]


def test_b_only_beams_inside_the_window_are_obstacle_points():
    d_reach = np.full(181, 10.0)  # L = 5: nothing
    assert cluster_blocks(d_reach, ANGLES, 5.0, 1.0).shape == (0, 2)
    d_reach[10:20] = 3.0
    d_reach[15] = 5.0  # D = L is not inside the window: splits the block
    d_reach[40:50] = 1.0
    d_reach[50:60] = 3.0  # a 2 m step between neighbours > R_Thr: a new block
    assert cluster_blocks(d_reach, ANGLES, 5.0, 1.0).tolist() == [[10, 14], [16, 19], [40, 49], [50, 59]]


# Fig. 3: obs1 = beams 60-69, obs2 = 75-104, obs3 = 110-119, free (D = 10 m) between them; R_Thr = 1 m.
# Δd1 = |end obs1, start obs3| (41 deg apart), Δd2 = |end obs1, start obs2|, Δd3 = |end obs2, start obs3| (6 deg).
FIG3_BLOCKS = np.array([[60, 69], [75, 104], [110, 119]])


def fig3_scan(r1, r2, r3):
    d_reach = np.full(181, 10.0)
    d_reach[60:70], d_reach[75:105], d_reach[110:120] = r1, r2, r3
    return d_reach


@pytest.mark.parametrize(
    'r1, r2, r3, merged',
    [
        (1.2, 4.0, 1.2, [[60, 119]]),  # Δd1 < R_Thr: obs1 and obs3 merge, with obs2 between
        (3.0, 3.0, 3.0, [[60, 119]]),  # Δd1 > R_Thr, Δd2 and Δd3 < R_Thr: all merge
        (3.0, 3.0, 4.5, [[60, 104], [110, 119]]),  # Δd2 < R_Thr < Δd3: through between obs2 and obs3
        (4.5, 3.0, 3.0, [[60, 69], [75, 119]]),  # Δd3 < R_Thr < Δd2: through between obs1 and obs2
        (1.5, 3.0, 1.5, [[60, 69], [75, 104], [110, 119]]),  # all > R_Thr: three independent blocks
    ],
)
def test_b_fig3_merge_cases(r1, r2, r3, merged):
    dd1, dd2, dd3 = law_of_cosines(r1, r3, 41), law_of_cosines(r1, r2, 6), law_of_cosines(r2, r3, 6)
    expected_merges = {(0, 2): dd1 < 1.0, (0, 1): dd2 < 1.0, (1, 2): dd3 < 1.0}
    assert (
        expected_merges
        == {  # the case is the one its comment names
            (1.2, 4.0, 1.2): {(0, 2): True, (0, 1): False, (1, 2): False},
            (3.0, 3.0, 3.0): {(0, 2): False, (0, 1): True, (1, 2): True},
            (3.0, 3.0, 4.5): {(0, 2): False, (0, 1): True, (1, 2): False},
            (4.5, 3.0, 3.0): {(0, 2): False, (0, 1): False, (1, 2): True},
            (1.5, 3.0, 1.5): {(0, 2): False, (0, 1): False, (1, 2): False},
        }[(r1, r2, r3)]
    )
    d_reach = fig3_scan(r1, r2, r3)
    assert cluster_blocks(d_reach, ANGLES, 5.0, 1.0).tolist() == FIG3_BLOCKS.tolist()
    assert merge_blocks(FIG3_BLOCKS, d_reach, ANGLES, 1.0).tolist() == merged


def test_b_a_close_pair_merges_every_block_between_them():
    # four blocks; only the first's end and the last's start are close (2·2·sin(0.5·20°) = 0.69 m < 1 m)
    d_reach = np.full(181, 10.0)
    d_reach[[50, 70]] = 2.0
    d_reach[[55, 60, 65]] = [4.0, 4.5, 4.0]
    blocks = cluster_blocks(d_reach, ANGLES, 5.0, 1.0)
    assert blocks.tolist() == [[50, 50], [55, 55], [60, 60], [65, 65], [70, 70]]
    assert merge_blocks(blocks, d_reach, ANGLES, 1.0).tolist() == [[50, 70]]


# --- §C: symbol function ------------------------------------------------------------------------------------------

# Fig. 4-like: six blocks A-F side by side, then free beams. B is nearer than both A's end and C's start;
# F is nearer than E's end and than the free beams after it (they count at L). A has the scan's edge (L) on its
# left but B's nearer start on its right; C, D and E each have a nearer neighbour on one side: not concave.
FIG4 = [(0, 29, 3.0), (30, 59, 1.5), (60, 89, 2.5), (90, 119, 3.5), (120, 149, 2.0), (150, 170, 1.0)]


def fig4_reachable():
    d_reach = np.full(181, 10.0)
    for first, last, r in FIG4:
        d_reach[first : last + 1] = r
    return d_reach


def test_c_fig4_b_and_f_are_concave():
    d_reach = fig4_reachable()
    blocks = merge_blocks(cluster_blocks(d_reach, ANGLES, 5.0, 0.41), d_reach, ANGLES, 0.41)
    assert blocks.tolist() == [[first, last] for first, last, _ in FIG4]
    symbol = symbol_function(d_reach, blocks, 5.0)
    expected = np.ones(181, dtype=np.uint8)
    expected[30:60] = 0
    expected[150:171] = 0
    np.testing.assert_array_equal(symbol, expected)


def test_c_fig4_through_the_whole_pipeline():
    # with a tiny R no beam shadows another (1.0·sin 1° > 0.01), so D = range − R and the blocks are FIG4's
    ranges = fig4_reachable() + 0.01
    result = run(ranges, robot_radius=0.01, puffed_distance=0.2, window_radius=5.0)
    assert result.blocks.tolist() == [[first, last] for first, last, _ in FIG4]
    assert np.flatnonzero(result.symbol == 0).tolist() == list(range(30, 60)) + list(range(150, 171))


def test_c_isolated_block_is_concave_a_recessed_one_is_not():
    d_reach = np.full(181, 10.0)
    d_reach[20:30] = 2.0  # free on both sides (L): concave
    d_reach[80:90], d_reach[90:100], d_reach[100:110] = 1.0, 3.0, 1.0  # the 3 m block is behind its neighbours
    blocks = cluster_blocks(d_reach, ANGLES, 5.0, 1.0)
    assert blocks.tolist() == [[20, 29], [80, 89], [90, 99], [100, 109]]
    symbol = symbol_function(d_reach, blocks, 5.0)
    assert symbol[20:30].sum() == 0 and symbol[80:90].sum() == 0 and symbol[100:110].sum() == 0
    assert symbol[90:100].tolist() == [1] * 10
    assert symbol[:20].tolist() == [1] * 20  # beams outside every block


def test_c_beams_reaching_a_goal_before_a_concave_block_stay_admissible():
    # a closed corridor end: every beam hits a wall (D = 3 m < L = 5 m, 2.5 m on the side beams): one concave block
    d_reach = np.full(181, 3.0)
    d_reach[:40] = d_reach[141:] = 1.0
    blocks = np.array([[0, 180]])
    assert symbol_function(d_reach, blocks, 5.0).sum() == 0  # the paper's rule: all of it a trap
    symbol = symbol_function(d_reach, blocks, 5.0, goal_distance=2.0)  # the goal 2 m ahead, before the wall
    assert np.flatnonzero(symbol).tolist() == list(range(40, 141))  # D = 3 m >= 2 m: the goal is reachable
    assert symbol_function(d_reach, blocks, 5.0, goal_distance=3.5).sum() == 0  # the goal behind the wall


# --- §D: threshold function ---------------------------------------------------------------------------------------


@pytest.mark.parametrize('speed, d_safe', [(0.0, 0.2), (1.0, 0.65), (2.0, 1.6), (-2.0, 1.6), (3.0, 3.05)])
def test_d_safe_distance(speed, d_safe):
    # v²/(2·2) + v·0.2 + 0.2
    assert safe_distance(speed, 2.0, 0.2, 0.2) == pytest.approx(d_safe)


def test_d_threshold_switches_beams_off_as_the_speed_rises():
    ranges = np.full(181, np.inf)
    ranges[beam(-30)], ranges[beam(0)], ranges[beam(30)] = 1.5, 2.5, 3.5  # D = range − 0.5
    on = {}
    for speed in (0.0, 1.0, 2.0, 3.0):  # D_safe 0.2, 0.65, 1.6, 3.05 m
        h = run(
            ranges, speed=speed, robot_radius=0.5, brake_deceleration=2.0, reaction_time=0.2, safety_margin=0.2
        ).threshold
        on[speed] = [int(h[beam(deg)]) for deg in (-30, 0, 30)]
    assert on == {0.0: [1, 1, 1], 1.0: [1, 1, 1], 2.0: [0, 1, 1], 3.0: [0, 0, 0]}


def test_d_threshold_is_strict_and_off_on_unknown_beams():
    np.testing.assert_array_equal(threshold_function(np.array([1.0, 1.0 + 1e-9, np.nan]), 1.0), [0, 1, 0])


# --- §E: cost and direction ---------------------------------------------------------------------------------------


def test_e_cost_by_hand():
    # k1 = 1, k2 = 0.5, k3 = 0.5, L = 5, goal at +0.5 rad
    angles = np.array([-0.5, 0.0, 0.5])
    d_reach = np.array([2.0, 80.0, 3.0])
    ones = np.ones(3, dtype=np.uint8)
    p = params(k1=1.0, k2=0.5, k3=0.5, window_radius=5.0)
    cost = cost_function(d_reach, angles, ones, ones, np.ones(3, bool), 0.5, p)
    # S = 1·1.0 + 0.5·0.5 + 0.5 = 1.75; S = 0.5 + 0 + 0.5 = 1 with D capped at L; S = 0 + 0.25 + 0.5 = 0.75
    np.testing.assert_allclose(cost, [2.0 / 1.75, 5.0 / 1.0, 3.0 / 0.75])
    off = np.array([1, 0, 1], dtype=np.uint8)
    np.testing.assert_allclose(
        cost_function(d_reach, angles, off, ones, np.ones(3, bool), 0.5, p), [2.0 / 1.75, 0.0, 3.0 / 0.75]
    )
    np.testing.assert_allclose(
        cost_function(d_reach, angles, ones, off, np.array([False, True, True]), 0.5, p), [0.0, 0.0, 3.0 / 0.75]
    )


def test_e_goal_deviation_wraps_around():
    # goal at 3.0 rad, beam at -3.0 rad: 2π − 6 = 0.283 rad apart, not 6
    p = params(k1=1.0, k2=0.5, k3=0.5)
    one = np.ones(1, dtype=np.uint8)
    cost = cost_function(np.array([1.0]), np.array([-3.0]), one, one, np.ones(1, bool), 3.0, p)
    assert cost[0] == pytest.approx(1.0 / ((2 * math.pi - 6.0) + 0.5 * 3.0 + 0.5))


@pytest.mark.parametrize('goal_deg, chosen_deg', [(30.0, 30), (30.4, 30), (-62.0, -62), (0.0, 0)])
def test_e_goal_direction_is_chosen_when_free(goal_deg, chosen_deg):
    # all free: D̂ = L everywhere, and S = k1 |θ − goal| + k2 |θ| + k3 is smallest at the beam nearest the goal
    # because k1 > k2
    result = run(np.full(181, np.inf), goal_bearing=math.radians(goal_deg))
    assert result.status is VphState.OK
    assert math.degrees(result.direction) == pytest.approx(chosen_deg)
    assert result.direction_index == beam(chosen_deg)
    assert result.free_distance == pytest.approx(RANGE_MAX - VphParams().robot_radius)


def test_e_the_gap_in_a_wall_is_chosen_over_the_wall():
    # a wall along x = 2 m with a gap for 0.5 m < y < 3 m; the goal straight ahead behind the wall.
    # The lowest ray through the gap must clear the gap's lower edge (2, 0.5) by R: its angle 14.04° plus
    # asin(R / 2.06 m) = 14.12°, so 28.16°: the first beam through is 29°.
    ranges = ray_hits_segments(ANGLES, [(2.0, -100.0, 2.0, 0.5), (2.0, 3.0, 2.0, 100.0)])
    r = VphParams().robot_radius
    edge_angle, edge_distance = math.degrees(math.atan2(0.5, 2.0)), math.hypot(2.0, 0.5)
    lowest = edge_angle + math.degrees(math.asin(r / edge_distance))
    assert 28.0 < lowest < 29.0
    result = run(ranges, goal_bearing=0.0)
    assert result.status is VphState.OK
    assert math.degrees(result.direction) == pytest.approx(29.0)
    assert result.free_distance == pytest.approx(RANGE_MAX - r, abs=1e-5)  # through the gap: nothing in the way


def test_e_dead_end_is_blocked():
    # a U: walls at y = ±0.7 m from x = 0 to 3 m, closed at x = 3 m. Straight ahead is 2.5 m free (the strip,
    # half-width R = 0.503 m, fits between the walls), so H = 1 there; but the U is one block from one edge of the
    # scan to the other, nearer than L at both ends: concave, B = 0 everywhere, no direction.
    ranges = ray_hits_segments(ANGLES, [(0.0, 0.7, 3.0, 0.7), (0.0, -0.7, 3.0, -0.7), (3.0, -0.7, 3.0, 0.7)])
    result = run(ranges, goal_bearing=0.0, speed=0.5)
    assert result.reachable[beam(0)] == pytest.approx(3.0 - 0.503, abs=1e-5)
    assert result.threshold[beam(0)] == 1
    assert result.blocks.tolist() == [[0, 180]]
    assert result.symbol.sum() == 0
    assert result.status is VphState.BLOCKED
    assert (result.direction, result.direction_index, result.free_distance) == (None, None, 0.0)


def test_e_surrounded_is_blocked():
    result = run(np.full(181, 0.4))  # D = 0 everywhere
    assert result.status is VphState.BLOCKED and result.direction is None


def test_e_ties_go_toward_the_goal():
    cost = np.array([1.0, 2.0, 2.0, 0.5])
    angles = np.array([0.0, 0.1, 0.3, 0.5])
    assert select_direction(cost, angles, 0.35) == 2  # 0.05 rad from the goal, beam 1 is 0.25 away
    assert select_direction(cost, angles, 0.0) == 1
    assert select_direction(np.zeros(4), angles, 0.0) is None
    assert select_direction(np.zeros(0), np.zeros(0), 0.0) is None


def test_e_directions_beyond_max_direction_angle_are_never_chosen():
    # 270 degree scanner, all free, goal behind at 150 deg: the admissible beam nearest the goal is +90 deg
    # (S decreases toward +90 deg since k1 > k2; at -90 deg the goal is 120 deg away)
    result = run(np.full(WIDE.size, np.inf), goal_bearing=math.radians(150.0), angles=WIDE)
    assert result.direction == pytest.approx(math.pi / 2, abs=1e-9)
    result = run(
        np.full(WIDE.size, np.inf),
        goal_bearing=math.radians(150.0),
        angles=WIDE,
        max_direction_angle=math.radians(60.0),
    )
    assert math.degrees(result.direction) == pytest.approx(60.0)
    assert np.all(result.cost[np.abs(WIDE) > math.radians(60.0) + 1e-6] == 0.0)


# --- input semantics in the whole step ----------------------------------------------------------------------------


def test_unknown_beam_is_never_chosen_and_not_an_obstacle():
    ranges = np.full(181, np.inf)
    ranges[beam(0)] = np.nan  # the goal's own beam is unknown
    result = run(ranges, goal_bearing=0.0)
    assert abs(math.degrees(result.direction)) == pytest.approx(1.0)  # a neighbour, equally near the goal
    assert np.isnan(result.reachable[beam(0)])
    assert result.reachable[beam(1)] == pytest.approx(RANGE_MAX - VphParams().robot_radius, abs=1e-5)


def test_out_of_range_values():
    ranges = np.full(181, np.inf)
    ranges[beam(0)] = 0.01  # below range_min: unknown, not an obstacle
    ranges[beam(10)] = 100.0  # above range_max: free up to range_max
    result = run(ranges, goal_bearing=0.0, range_min=0.05)
    assert np.isnan(result.reachable[beam(0)])
    assert result.reachable[beam(10)] == pytest.approx(RANGE_MAX - VphParams().robot_radius, abs=1e-5)
    assert result.reachable[beam(1)] == pytest.approx(RANGE_MAX - VphParams().robot_radius, abs=1e-5)


def test_no_goal_and_goal_reached():
    free = np.full(181, np.inf)
    for bearing, distance in ((None, None), (math.nan, 3.0), (0.2, math.nan)):
        result = run(free, goal_bearing=bearing, goal_distance=distance)
        assert result.status is VphState.NO_GOAL and result.direction is None
        assert np.all(result.cost == 0.0) and math.isnan(result.goal_bearing)
        assert result.reachable[beam(0)] == pytest.approx(RANGE_MAX - VphParams().robot_radius, abs=1e-5)
    result = run(free, goal_bearing=0.3, goal_distance=0.2, goal_tolerance=0.25)
    assert result.status is VphState.GOAL_REACHED and result.direction is None and result.free_distance == 0.0
    assert run(free, goal_bearing=0.3, goal_distance=0.3, goal_tolerance=0.25).status is VphState.OK


def test_empty_and_all_unknown_scans_are_blocked():
    assert run(np.zeros(0), angles=np.zeros(0)).status is VphState.BLOCKED
    assert run(np.full(181, np.nan)).status is VphState.BLOCKED


@pytest.mark.parametrize(
    'kwargs, fragment',
    [
        (dict(ranges=np.ones(3), angles=np.zeros(4)), 'one length'),
        (dict(ranges=np.ones((2, 2)), angles=np.ones((2, 2))), '1-D'),
        (dict(speed=math.nan), 'speed'),
        (dict(goal_distance=-1.0), 'goal_distance'),
        (dict(range_min=-0.1), 'range_min'),
        (dict(range_min=5.0, range_max=5.0), 'range_max'),
    ],
)
def test_bad_input_raises_a_clear_error(kwargs, fragment):
    call = dict(
        ranges=np.ones(181),
        angles=ANGLES,
        goal_bearing=0.0,
        goal_distance=5.0,
        speed=0.0,
        range_min=0.0,
        range_max=10.0,
    )
    call.update(kwargs)
    with pytest.raises(ValueError, match=fragment):
        compute_direction(
            call.pop('ranges'),
            call.pop('angles'),
            call.pop('goal_bearing'),
            call.pop('goal_distance'),
            call.pop('speed'),
            VphParams(),
            **call,
        )


def test_reachable_matches_eq8_pair_by_pair_on_random_scans():
    # eqs. (8)-(10) written out pair by pair in float64, against the vectorised (banded on even spacing) version
    rng = np.random.default_rng(11)
    scans = [(np.sort(rng.uniform(-2.0, 2.0, 200)), 12.0), (np.radians(np.linspace(-135.0, 135.0, 541)), 12.0)]
    scans += [(WIDE, far) for far in (3.0, 6.0, 12.0)]  # the nearer the points, the wider each one's strip
    for angles, far in scans:
        ranges = rng.uniform(0.2, far, angles.size)
        ranges[rng.random(angles.size) < 0.25] = np.inf
        d, is_hit, _ = interpret_ranges(ranges, angles, 0.0, 15.0)
        expected = np.empty(angles.size)
        for i in range(angles.size):
            alpha = angles - angles[i]
            along = d * np.cos(alpha)
            s = d * np.abs(np.sin(alpha))
            d_prime = np.where(is_hit & (np.cos(alpha) > 0) & (s <= 0.5) & (along <= d[i]), along, d[i])
            expected[i] = max(d_prime.min() - 0.5, 0.0)
        np.testing.assert_allclose(reachable_distances(d, is_hit, angles, 0.5), expected, atol=2e-5)


def literal_reachable(d, is_hit, angles, robot_radius):
    """Eqs. (8)-(10) written out pair by pair in float64: the reference for the vectorised evaluation."""
    expected = np.empty(angles.size)
    for i in range(angles.size):
        alpha = angles - angles[i]
        along = d * np.cos(alpha)
        s = d * np.abs(np.sin(alpha))
        with np.errstate(invalid='ignore'):
            d_prime = np.where(is_hit & (np.cos(alpha) > 0) & (s <= robot_radius) & (along <= d[i]), along, d[i])
        expected[i] = max(d_prime.min() - robot_radius, 0.0)
    return expected


def test_a_a_360_degree_scanner_has_no_seam():
    # 1440 beams 0.25 deg apart from -180 deg: a ring of returns at 10 m but for an opening of the last 40 beams
    # (the 10 deg below +180 deg), R = 0.5 m. The beam at +179.75 deg is 0.25 deg from the one at -180 deg, across
    # the ends of the scan: a point 10 m away blocks the directions within asin(0.5/10) = 2.866 deg, i.e. 11 beams,
    # so the last beam of the opening is cut by beams 0..10, the farthest at 11 * 0.25 = 2.75 deg:
    # D = 10 cos(2.75 deg) - R = 9.4885 m. At the other end of the opening (40 beams, 10 deg from the ring beam
    # n-41) only the ring's own beams across the seam can reach: none within 11 beams, D = range_max - R = 14.5 m
    # at beam n-20; the first beam of the opening (n-40) is cut by beams n-51..n-41, D = 9.4885 m likewise.
    n = 1440
    angles = -math.pi + np.arange(n) * (2.0 * math.pi / n)
    ranges = np.full(n, 10.0)
    ranges[n - 40 :] = np.inf
    d, is_hit, _ = interpret_ranges(ranges, angles, 0.0, 15.0)
    d_reach = reachable_distances(d, is_hit, angles, 0.5)
    cut = 10.0 * math.cos(math.radians(2.75)) - 0.5
    assert d_reach[n - 1] == pytest.approx(cut, abs=1e-5)
    assert d_reach[n - 40] == pytest.approx(cut, abs=1e-5)
    assert d_reach[n - 20] == pytest.approx(14.5, abs=1e-5)


def recentred_scan(rng, angles, offset, near_share):
    """(d, is_hit, angles) seen from P_r ``offset`` [m] behind the laser: returns 1-12 m, a share of near ones
    (0.3-1.2 m, wide strips), 25 % misses at range_max 15 m."""
    ranges = rng.uniform(1.0, 12.0, angles.size)
    near = rng.random(angles.size) < near_share
    ranges[near] = rng.uniform(0.3, 1.2, near.sum())
    ranges[rng.random(angles.size) < 0.25] = np.inf
    d, is_hit, _ = interpret_ranges(ranges, angles, 0.0, 15.0)
    d, angles = recentre(d, angles, offset)
    return d, is_hit, angles


SCANNERS = {
    'paper 181 / 180 deg': np.radians(np.arange(-90.0, 91.0, 1.0)),
    '541 / 270 deg': np.radians(np.linspace(-135.0, 135.0, 541)),
    '1081 / 270 deg': WIDE,
    '720 / 360 deg from -180': -math.pi + np.arange(720) * (2.0 * math.pi / 720),
    '720 / 360 deg from 0': np.arange(720) * (2.0 * math.pi / 720),
}


PLANS = {  # (band half-width, tiles) for the points of a scan, as _sorted_plan chooses them
    'all in the band': lambda span, size: (min((size - 1) // 2, int(span.max())), False),
    'all against every direction': lambda span, size: (0, False),
    'all in tiles': lambda span, size: (0, True),
    'a narrow band, the rest in tiles': lambda span, size: (min(3, (size - 1) // 2), True),
}


@pytest.mark.parametrize('plan', ['chosen', *PLANS])
@pytest.mark.parametrize('scanner', list(SCANNERS))
def test_reachable_matches_eq8_pair_by_pair_on_recentred_scans(scanner, plan, monkeypatch):
    # P_r 0.45 m behind the laser (vph_node's default): the beams are no longer evenly spaced, nor in angle order.
    # Each evaluation of the strips (the band of neighbours, every direction, the tiles) is forced in turn.
    if plan in PLANS:
        monkeypatch.setattr(vph, '_sorted_plan', PLANS[plan])
    rng = np.random.default_rng(sum(map(ord, scanner)))
    angles = SCANNERS[scanner]
    shortened = 0
    for near_share in (0.0, 0.05, 0.3):
        d, is_hit, recentred_angles = recentred_scan(rng, angles, 0.45, near_share)
        assert not np.all(np.diff(recentred_angles) > 0)  # the case at hand: the order by angle is lost
        expected = literal_reachable(d, is_hit, recentred_angles, 0.5)
        np.testing.assert_allclose(reachable_distances(d, is_hit, recentred_angles, 0.5), expected, atol=2e-5)
        shortened += np.sum((expected > 0.0) & (expected < d - 0.5 - 1e-3))  # cut by another point, not 0
    assert shortened > angles.size // 4


def test_reachable_matches_eq8_when_a_tile_spans_chunks(monkeypatch):
    # every point in tiles, and chunks of 3 pairs (rows) of a tile each: most tiles' pairs are split over several
    # chunks, whose minima must combine into the same D as the literal double loop
    monkeypatch.setattr(vph, '_sorted_plan', PLANS['all in tiles'])
    monkeypatch.setattr(vph, '_CHUNK_PAIRS', 3 * vph._TILE)
    rng = np.random.default_rng(7)
    d, is_hit, recentred_angles = recentred_scan(rng, SCANNERS['541 / 270 deg'], 0.45, 0.05)
    expected = literal_reachable(d, is_hit, recentred_angles, 0.5)
    np.testing.assert_allclose(reachable_distances(d, is_hit, recentred_angles, 0.5), expected, atol=2e-5)
    assert np.sum((expected > 0.0) & (expected < d - 0.5 - 1e-3)) > 20  # beams cut by other points


# --- P_r behind the laser (recentre) --------------------------------------------------------------------------


def test_recentre_moves_points_to_the_body_centre_by_hand():
    # offset 0.5 m: a hit 2 m straight ahead is 2.5 m ahead; one 2 m to the left is at hypot(2, 0.5) = 2.0616 m,
    # atan2(2, 0.5) = 75.96 deg; a miss at infinity keeps its angle; NaN stays NaN
    d = np.array([2.0, 2.0, np.inf, np.nan])
    angles = np.array([0.0, math.pi / 2, -math.pi / 4, 0.1])
    d_new, a_new = recentre(d, angles, 0.5)
    assert d_new[:2] == pytest.approx([2.5, math.hypot(2.0, 0.5)])
    assert a_new[:2] == pytest.approx([0.0, math.atan2(2.0, 0.5)])
    assert d_new[2] == np.inf and a_new[2] == pytest.approx(-math.pi / 4)
    assert np.isnan(d_new[3])
    bearing, distance = recentre_goal(math.pi / 2, 3.0, 0.4)
    assert (bearing, distance) == pytest.approx((math.atan2(3.0, 0.4), math.hypot(3.0, 0.4)))


def test_an_obstacle_beside_the_body_blocks_more_directions_seen_from_the_centre():
    # One point 0.35 m right of the laser (beam -90 deg), R = 0.5 m, speed 0 (D_safe = margin 0.2 m), goal 5 m to
    # the right of the laser.
    # From the laser: every direction within 90 deg of the point has s <= 0.35 < R and D = 0.35 cos(a) - R < 0,
    # so -90..-1 deg are blocked and the direction nearest the goal is 0 deg.
    # From P_r 0.45 m behind: the point is at (0.45, -0.35), 0.5701 m away at -37.87 deg; a direction a is cut when
    # s = 0.5701 sin|a + 37.87 deg| <= R, i.e. |a + 37.87| <= asin(0.5 / 0.5701) = 61.29 deg, and then
    # D = 0.5701 cos(.) - 0.5 <= 0.07 m < D_safe: -90..23 deg are blocked, and the first free beam is 24 deg.
    angles = np.radians(np.arange(-90.0, 91.0))
    ranges = np.full(181, np.inf)
    ranges[0] = 0.35
    from_laser = compute_direction(ranges, angles, -math.pi / 2, 5.0, 0.0, VphParams(robot_radius=0.5))
    from_centre = compute_direction(
        ranges, angles, -math.pi / 2, 5.0, 0.0, VphParams(robot_radius=0.5, origin_offset=0.45)
    )
    assert math.degrees(from_laser.direction) == pytest.approx(0.0, abs=1e-9)
    assert math.degrees(from_centre.direction) == pytest.approx(24.0, abs=1e-9)
    assert from_centre.goal_bearing == pytest.approx(math.atan2(-5.0, 0.45))


def test_hysteresis_term_keeps_the_previous_direction_when_two_gaps_cost_nearly_the_same():
    # Two free beams only, at -30 deg and +30 deg (every other beam hits at 4 m; with R = 0.01 m those points cut
    # no strip of a free beam: s = 4 sin(1 deg) = 0.07 m > R), goal straight ahead: by
    # symmetry both cost the same (hg = ho = 30 deg) and the tie goes to the lower index (-30 deg). With
    # k_previous = 0.5 and the previous direction at +30 deg, S(+30) = 1.0*0.5236 + 0.5*0.5236 + 0.5 = 1.285 while
    # S(-30) gains 0.5 * 60 deg = 0.5236 more: +30 deg wins.
    angles = np.radians(np.arange(-90.0, 91.0))
    ranges = np.full(181, 4.0)
    ranges[[60, 120]] = np.inf  # -30 deg and +30 deg
    plain = compute_direction(ranges, angles, 0.0, 20.0, 0.0, VphParams(robot_radius=0.01, window_radius=5.0))
    sticky = compute_direction(
        ranges,
        angles,
        0.0,
        20.0,
        0.0,
        VphParams(robot_radius=0.01, k_previous=0.5),
        previous_direction=math.radians(30.0),
    )
    assert math.degrees(plain.direction) == pytest.approx(-30.0)
    assert math.degrees(sticky.direction) == pytest.approx(30.0)
    assert sticky.cost[120] == pytest.approx(5.0 / (1.5 * math.radians(30.0) + 0.5))


# --- beyond the paper: the body's strip through gaps (vph.strip_distances) ---------------------------------------

STRIP_BEAMS = np.radians(np.arange(-90.0, 91.0))  # 1° apart, index 90 straight ahead


def wall_with_gap(distance, half_gap, right_wall=True):
    """A wall across the way ``distance`` [m] ahead of P_r (the laser), open for |y| < ``half_gap`` [m]; without
    ``right_wall`` only its left half (y >= half_gap) stands. Ranges r = distance / cos θ where the beam meets it."""
    with np.errstate(divide='ignore'):
        y = distance * np.tan(STRIP_BEAMS)
    on_wall = (np.abs(STRIP_BEAMS) < math.radians(80)) & ((y >= half_gap) | ((y <= -half_gap) & right_wall))
    return np.where(on_wall, distance / np.cos(STRIP_BEAMS), np.inf)


def strips(ranges, w, reach=5.0, robot_radius=0.503):
    d, is_hit, _ = vph.interpret_ranges(ranges, STRIP_BEAMS, 0.0, math.inf)
    wide = vph.reachable_distances(d, is_hit, STRIP_BEAMS, robot_radius)
    return wide, vph.strip_distances(d, is_hit, STRIP_BEAMS, robot_radius, w, reach)


def test_the_body_strip_opens_a_gap_the_paper_strip_closes():
    # A 0.675 m gap (1.5 x the manta's 0.45 m) 3 m ahead: its edges at atan(0.3375 / 3) = 6.42°, so the wall's
    # nearest points are the beams at ±7°, y = 3 tan 7° = 0.368 m. Straight ahead the paper's strip (R = 0.503 m)
    # meets them: D = 3 - 0.503 = 2.497 m. The body's strip (w = 0.275 m) misses every wall point along 0° and ±1°
    # (0.368 - 3 tan 1° = 0.316 m > w), meets the nearer edge along ±2° (0.368 - 3 tan 2° = 0.263 m < w).
    wide, narrow = strips(wall_with_gap(3.0, 0.3375), w=0.275)
    assert wide[90] == pytest.approx(3.0 - 0.503, abs=1e-6)
    assert np.isinf(narrow[89:92]).all()
    # everywhere else, the side beams bounding the gap included, the paper's D
    np.testing.assert_array_equal(np.delete(narrow, [89, 90, 91]), np.delete(wide, [89, 90, 91]))


def test_the_body_strip_keeps_its_end_margin_r():
    # With the goal 3.5 m away (reach 3.5 m) a far wall behind the gap bounds the strip: 4 m ahead, across
    # everything. Along 0° the body's strip meets it at 4 m: D = 4 - R = 3.497 m (the margin stays R, not w).
    ranges = np.minimum(
        wall_with_gap(3.0, 0.3375), np.where(np.abs(STRIP_BEAMS) < 1.3, 4.0 / np.cos(STRIP_BEAMS), np.inf)
    )
    _, narrow = strips(ranges, w=0.275, reach=3.4)
    assert narrow[90] == pytest.approx(4.0 - 0.503, abs=1e-6)


def test_the_side_of_a_single_obstacle_keeps_the_paper_strip():
    # Only the left half of the wall: straight ahead the paper's strip still meets its edge (D = 2.497 m < L) and the
    # body's strip does not, but the beams right of them are free with the paper's strip too (along -10° the edge
    # point (3, 0.368) lies 0.368 cos 10° + 3 sin 10° = 0.883 m > R off the line): the run the body's strip alone
    # clears is not bounded on both sides, a line grazing one obstacle, not a gap. D stays the paper's.
    ranges = wall_with_gap(3.0, 0.3375, right_wall=False)
    wide, narrow = strips(ranges, w=0.275)
    d, is_hit, _ = vph.interpret_ranges(ranges, STRIP_BEAMS, 0.0, math.inf)
    assert wide[90] == pytest.approx(3.0 - 0.503, abs=1e-6)
    assert np.isinf(vph.reachable_distances(d, is_hit, STRIP_BEAMS, 0.275)[90])
    np.testing.assert_array_equal(narrow, wide)


def test_without_a_narrower_strip_d_is_the_papers():
    ranges = wall_with_gap(3.0, 0.3375)
    wide, _ = strips(ranges, w=0.275)
    np.testing.assert_array_equal(strips(ranges, w=None)[1], wide)
    np.testing.assert_array_equal(strips(ranges, w=0.503)[1], wide)


def test_strip_half_width_is_checked():
    with pytest.raises(ValueError, match='strip_half_width'):
        VphParams(robot_radius=0.503, strip_half_width=0.6)
    with pytest.raises(ValueError, match='strip_half_width'):
        VphParams(robot_radius=0.503, strip_half_width=0.0)


# --- §A's evaluations of the pairs, each against the literal double loop ---------------------------------------


def test_the_strip_test_is_one_comparison_of_the_projection():
    # a point 2 m away, R = 0.5 m: s = 2 sin|α| <= 0.5 for |α| <= asin(0.25) = 14.4775°, where the projection
    # 2 cos α >= 2 cos(14.4775°) = √(4 − 0.25) = 1.93649 m: the bound q_j is √(d_j² − R²); a point within R of
    # P_r (0.3 m) blocks the whole half-plane ahead, q_j = 1e-12·d_j (projection > 0)
    bounds = vph._strip_bounds(np.array([2.0, 0.3]), (0.5, 0.25))
    assert bounds[0, 0] == pytest.approx(math.sqrt(3.75), rel=1e-15)
    assert bounds[1, 0] == pytest.approx(math.sqrt(4.0 - 0.0625), rel=1e-15)
    assert bounds[0, 1] == pytest.approx(3e-13)
    for alpha_deg, blocks in ((14.47, True), (14.49, False), (-14.47, True), (-14.49, False)):
        projection = 2.0 * math.cos(math.radians(alpha_deg))
        assert bool(projection >= bounds[0, 0]) is blocks


def random_recentred_scan(rng, angles, near_share):
    """``recentred_scan`` with far returns (30-90 m: strips a beam wide or less), NaN and -inf beams too (unknown;
    too close, at range_min 0.05 m), range_max 100 m."""
    ranges = rng.uniform(1.0, 12.0, angles.size)
    near = rng.random(angles.size) < near_share
    ranges[near] = rng.uniform(0.3, 1.2, near.sum())
    far = rng.random(angles.size) < 0.1
    ranges[far] = rng.uniform(30.0, 90.0, far.sum())
    ranges[rng.random(angles.size) < 0.25] = np.inf
    ranges[rng.random(angles.size) < 0.05] = np.nan
    ranges[rng.random(angles.size) < 0.02] = -np.inf
    d, is_hit, _ = interpret_ranges(ranges, angles, 0.05, 100.0)
    d, angles = recentre(d, angles, 0.45)
    return d, is_hit, angles


EVALUATIONS = {  # how _sorted_nearest evaluates the pairs, forced: (every pair at once up to, plan)
    'every pair at once': (10**9, None),
    **{name: (0, plan) for name, plan in PLANS.items()},
}


def force_evaluation(monkeypatch, evaluation: str) -> None:
    """Make _sorted_nearest evaluate the pairs as ``evaluation`` of :data:`EVALUATIONS` says."""
    all_pairs_max, plan = EVALUATIONS[evaluation]
    monkeypatch.setattr(vph, '_ALL_PAIRS_MAX', all_pairs_max)
    if plan is not None:
        monkeypatch.setattr(vph, '_sorted_plan', plan)


@pytest.mark.parametrize('evaluation', list(EVALUATIONS))
@pytest.mark.parametrize('scanner', list(SCANNERS))
def test_both_strips_from_one_evaluation_match_eq8_pair_by_pair(scanner, evaluation, monkeypatch):
    # strip_distances evaluates the wide strip (R) and the narrow one (w) from one evaluation of the pairs: each
    # must be the literal double loop's D with its own radius, on recentred scans with unknown, missed and
    # too-close beams, whichever evaluation (every pair at once, the band, every direction, the tiles) holds them
    force_evaluation(monkeypatch, evaluation)
    rng = np.random.default_rng(sum(map(ord, scanner + evaluation)))
    angles = SCANNERS[scanner]
    cut = 0
    for near_share in (0.0, 0.05, 0.3):
        d, is_hit, recentred_angles = random_recentred_scan(rng, angles, near_share)
        wide, narrow = vph._reachable(d, is_hit, recentred_angles, (0.503, 0.275))
        for found, radius in ((wide, 0.503), (narrow, 0.275)):
            expected = literal_reachable(d, is_hit, recentred_angles, radius)
            np.testing.assert_allclose(found, expected, rtol=0.0, atol=1e-9)
            cut += np.sum((expected > 0.0) & (expected < d - radius - 1e-3))  # cut by another point, not 0
    assert cut > angles.size // 4


def test_strip_distances_takes_the_narrow_strip_from_the_shared_evaluation(monkeypatch):
    # the gap of test_the_body_strip_opens_a_gap_the_paper_strip_closes, 0.7 m wide, seen from P_r 0.45 m behind
    # the laser on 181 beams (the shared evaluation of every pair): strip_distances must give what it gives from
    # the literal double loop's D of each strip, and the narrow strip must open the gap
    ranges = wall_with_gap(3.0, 0.35)
    d, is_hit, _ = interpret_ranges(ranges, STRIP_BEAMS, 0.0, 30.0)
    d, angles = recentre(d, STRIP_BEAMS, 0.45)
    got = vph.strip_distances(d, is_hit, angles, 0.503, 0.275, 5.0)
    wide = literal_reachable(d, is_hit, angles, 0.503)
    monkeypatch.setattr(
        vph, '_reachable', lambda d, h, a, radii, needed=None: [literal_reachable(d, h, a, r) for r in radii]
    )
    expected = vph.strip_distances(d, is_hit, angles, 0.503, 0.275, 5.0)
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-9)
    opened = expected > wide + 1e-3  # through the gap
    assert 1 <= opened.sum() <= 9 and np.all(expected[opened] >= 5.0)


@pytest.mark.parametrize('scanner', list(SCANNERS))
def test_d_does_not_depend_on_the_evaluation_to_the_last_bit(scanner, monkeypatch):
    # every evaluation of the sorted directions computes a pair's projection by the same arithmetic and counts
    # each point's own pair, so D is the same float whichever of them the plan picks (a retuned plan cannot
    # change a trajectory); every pair at once (a matrix product) agrees to its rounding
    rng = np.random.default_rng(sum(map(ord, scanner)) + 1)
    angles = SCANNERS[scanner]
    scans = [random_recentred_scan(rng, angles, near_share) for near_share in (0.0, 0.05, 0.3)]
    results = {}
    for name, (all_pairs_max, plan) in EVALUATIONS.items():
        monkeypatch.setattr(vph, '_ALL_PAIRS_MAX', all_pairs_max)
        if plan is not None:
            monkeypatch.setattr(vph, '_sorted_plan', plan)
        results[name] = [vph._reachable(d, is_hit, a, (0.503, 0.275)) for d, is_hit, a in scans]
    every_pair = results.pop('every pair at once')  # one matrix product: its rounding differs in the last bit
    reference = results.pop('all in the band')
    for name, found in results.items():
        for got, expected, product in zip(found, reference, every_pair, strict=True):
            for got_r, expected_r, product_r in zip(got, expected, product, strict=True):
                np.testing.assert_array_equal(got_r, expected_r, err_msg=name)
                np.testing.assert_allclose(product_r, expected_r, rtol=1e-14, atol=1e-12)


# --- strip_distances evaluates the narrow strip only where it can decide something (vph._NarrowNeed) -----------

NARROW_PASSES = {  # (_TWO_PASS_SHARE, _GATHER_SHARE): when the narrow strip is restricted to the needed beams
    'always restricted': (1.0, 1.0),
    'never restricted': (-1.0, -1.0),
}


def adversarial_strip_scan(rng, angles, reach):
    """(d, is_hit, angles) seen from P_r 0.45 m behind the laser, then distances set at and next to the bounds of
    _NarrowNeed: reach + R, reach + R ± 1 ulp, and the same for the narrow strip's expression, plus +inf and NaN."""
    d, is_hit, angles = random_recentred_scan(rng, angles, 0.05)
    edge = reach + 0.503
    special = np.array([edge, np.nextafter(edge, 0.0), np.nextafter(edge, np.inf), reach + 0.275 + 0.228, np.inf])
    pick = rng.random(d.size) < 0.3
    d = d.copy()
    d[pick] = rng.choice(special, pick.sum())
    is_hit = is_hit & np.isfinite(d)
    return d, is_hit, angles


@pytest.mark.parametrize('evaluation', list(EVALUATIONS))
@pytest.mark.parametrize('scanner', list(SCANNERS))
def test_the_narrow_strip_where_needed_only_gives_the_same_d_to_the_last_bit(scanner, evaluation, monkeypatch):
    # strip_distances asks for the narrow strip only on the beams where it may open and the wide one surely does not
    # decide: whether it is restricted so or evaluated everywhere, and whichever evaluation holds the pairs, D must
    # be the same float, on random scans and on distances at the bounds of _NarrowNeed; on the random ones the
    # literal double loop's D of each strip must give it too (to its rounding: at the bounds a last bit flips
    # whether the narrow strip reaches, so there only the fast evaluations can be compared)
    force_evaluation(monkeypatch, evaluation)
    rng = np.random.default_rng(sum(map(ord, scanner + evaluation)) + 2)
    angles = SCANNERS[scanner]
    for reach in (0.0, 0.4, 2.0, 5.0, math.inf):
        for adversarial in (False, True):
            scan = (
                adversarial_strip_scan(rng, angles, reach) if adversarial else random_recentred_scan(rng, angles, 0.05)
            )
            found = {}
            for name, (two_pass, gather) in NARROW_PASSES.items():
                monkeypatch.setattr(vph, '_TWO_PASS_SHARE', two_pass)
                monkeypatch.setattr(vph, '_GATHER_SHARE', gather)
                found[name] = vph.strip_distances(*scan, 0.503, 0.275, reach)
            np.testing.assert_array_equal(found['always restricted'], found['never restricted'])
            if adversarial:
                continue
            with monkeypatch.context() as literal:
                literal.setattr(
                    vph, '_reachable', lambda d, h, a, radii, need=None: [literal_reachable(d, h, a, r) for r in radii]
                )
                expected = vph.strip_distances(*scan, 0.503, 0.275, reach)
            np.testing.assert_allclose(found['always restricted'], expected, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize('scanner', ['paper 181 / 180 deg', '1081 / 270 deg'])
def test_the_narrow_strip_is_exact_where_needed_and_the_wide_one_elsewhere(scanner, monkeypatch):
    # _reachable with a _NarrowNeed: the narrow strip's D is the one evaluated everywhere on the needed beams, and
    # elsewhere the wide strip's min(d_i, min_j d'_ij) less w (which decides the same in strip_distances)
    monkeypatch.setattr(vph, '_TWO_PASS_SHARE', 1.0)
    monkeypatch.setattr(vph, '_GATHER_SHARE', 1.0)
    rng = np.random.default_rng(sum(map(ord, scanner)) + 3)
    restricted = 0
    for _ in range(4):
        d, is_hit, angles = random_recentred_scan(rng, SCANNERS[scanner], 0.05)
        need = vph._NarrowNeed(d, 0.503, 0.275, 5.0)
        wide, narrow = vph._reachable(d, is_hit, angles, (0.503, 0.275), need)
        full_wide, full_narrow = vph._reachable(d, is_hit, angles, (0.503, 0.275))
        np.testing.assert_array_equal(wide, full_wide)
        # the wide strip's min(d_i, min_j d'_ij), from the wide strip's nearest projections
        wide_nearest = vph._sorted_nearest(d, is_hit, angles, vph._geometry(angles), (0.503,))[0]
        mask = need.given(wide_nearest)
        expected = np.where(mask, full_narrow, np.maximum(np.minimum(d, wide_nearest) - 0.275, 0.0))
        np.testing.assert_array_equal(narrow, expected)
        restricted += np.sum(~mask & ~np.isnan(d))
    assert restricted > 0
