"""Properties of the VPH+ core over arbitrary scans (hypothesis): it never raises on any ranges, and whatever it
chooses is admissible: D > D_safe, a known beam, within max_direction_angle, with C > 0.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vphmpc_ros.core import vph
from vphmpc_ros.core.status import VphState
from vphmpc_ros.core.vph import VphParams, compute_direction, interpret_ranges, reachable_distances, recentre

PROPERTY_SETTINGS = settings(max_examples=60, deadline=None)

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
range_value = st.one_of(st.floats(-1.0, 100.0), st.sampled_from([math.inf, -math.inf, math.nan, 0.0]), any_float)


@st.composite
def scans(draw, max_beams=120):
    """(ranges, angles): any range values, evenly or unevenly spaced angles over any field of view."""
    ranges = np.array(draw(st.lists(range_value, min_size=0, max_size=max_beams)), dtype=float)
    n = ranges.size
    fov = draw(st.floats(0.05, 2.0 * math.pi))
    if draw(st.booleans()):
        angles = np.linspace(-fov / 2, fov / 2, n)
    else:
        angles = np.sort(np.array(draw(st.lists(st.floats(-fov / 2, fov / 2), min_size=n, max_size=n)), dtype=float))
    return ranges, angles


vph_params = st.builds(
    lambda r, dd, window, a, t, m, k2, dk, k3, max_angle, offset: VphParams(
        robot_radius=r,
        puffed_distance=dd,
        window_radius=r + window,
        brake_deceleration=a,
        reaction_time=t,
        safety_margin=m,
        k1=k2 + dk,
        k2=k2,
        k3=k3,
        max_direction_angle=max_angle,
        origin_offset=offset,
    ),
    st.floats(0.05, 2.0),
    st.floats(0.0, 1.0),
    st.floats(0.1, 20.0),
    st.floats(0.1, 10.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.01, 5.0),
    st.floats(0.01, 5.0),
    st.floats(0.01, 5.0),
    st.floats(0.05, math.pi),
    st.sampled_from([0.0, 0.45]) | st.floats(0.0, 2.0),  # P_r at the laser, at the manta's centre, anywhere
)

goals = st.one_of(
    st.none(),
    st.tuples(st.floats(-10.0, 10.0), st.floats(0.0, 100.0)),
    st.tuples(any_float, any_float.filter(lambda x: not x < 0)),
)


def check_result(result, ranges, angles, speed, p, range_min):
    d, _, is_known = interpret_ranges(ranges, angles, range_min, math.inf)
    d, _ = recentre(d, angles, p.origin_offset)  # the distances from P_r
    reachable = result.reachable
    assert reachable.shape == ranges.shape
    assert np.all(np.isnan(reachable) == ~is_known)
    with np.errstate(invalid='ignore', over='ignore'):
        assert np.all(reachable[is_known] >= 0.0)
        assert np.all(reachable[is_known] <= np.maximum(d[is_known] - p.robot_radius, 0.0) + 1e-9 * d[is_known])
    assert np.all(result.cost >= 0.0) and np.all(np.isfinite(result.cost))
    assert set(np.unique(result.symbol)) <= {0, 1} and set(np.unique(result.threshold)) <= {0, 1}
    assert result.safe_distance >= p.safety_margin
    if result.status is VphState.OK:
        i = result.direction_index
        assert not math.isnan(ranges[i]) and is_known[i]
        assert reachable[i] > result.safe_distance
        assert result.free_distance == reachable[i]
        assert result.cost[i] > 0.0 and result.cost[i] == result.cost.max()
        assert abs(result.direction) <= p.max_direction_angle + 1e-6
        assert result.symbol[i] == 1 and result.threshold[i] == 1
    else:
        assert result.direction is None and result.direction_index is None and result.free_distance == 0.0


@PROPERTY_SETTINGS
@given(scans(), goals, st.floats(-5.0, 5.0), vph_params, st.floats(0.0, 0.5))
def test_never_raises_and_chooses_only_admissible_directions(scan, goal, speed, p, range_min):
    ranges, angles = scan
    bearing, distance = goal if goal is not None else (None, None)
    result = compute_direction(ranges, angles, bearing, distance, speed, p, range_min=range_min)
    check_result(result, ranges, angles, speed, p, range_min)


@PROPERTY_SETTINGS
@given(
    st.integers(0, 2**32 - 1), st.sampled_from([181, 541, 1081]), st.floats(-3.0, 3.0), st.floats(0.0, 3.0), vph_params
)
def test_large_scans_choose_only_admissible_directions(seed, n, goal_bearing, speed, p):
    # the paper's and a 1081 beam scanner: dense enough for the banded evaluation of §A
    rng = np.random.default_rng(seed)
    fov = math.radians(180.0 if n == 181 else 270.0)
    angles = np.linspace(-fov / 2, fov / 2, n)
    ranges = rng.uniform(0.05, rng.uniform(0.5, 20.0), n)
    for value, share in ((math.inf, 0.3), (math.nan, 0.05), (-math.inf, 0.01)):
        ranges[rng.random(n) < share] = value
    result = compute_direction(ranges, angles, goal_bearing, 10.0, speed, p)
    check_result(result, ranges, angles, speed, p, 0.0)


def reachable_from(ranges, angles, radius, offset):
    """D [m] of every beam, seen from P_r ``offset`` [m] behind the laser."""
    d, is_hit, _ = interpret_ranges(ranges, angles, 0.0, 30.0)
    d, directions = recentre(d, angles, offset)
    return reachable_distances(d, is_hit, directions, radius)


@PROPERTY_SETTINGS
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from([61, 181, 1081]),
    st.floats(0.05, 1.5),
    st.floats(0.1, 30.0),
    st.sampled_from([0.0, 0.45]),
)
def test_another_obstacle_never_lengthens_a_reachable_distance(seed, n, radius, new_range, offset):
    # D_i is a minimum over obstacle points (eq. 10): turning a miss into a return can only shorten it. Seen from
    # P_r behind the laser, the new return also turns its own beam's direction; every other beam keeps its own.
    rng = np.random.default_rng(seed)
    angles = np.linspace(-2.0, 2.0, n)
    ranges = rng.uniform(0.1, 20.0, n)
    ranges[rng.random(n) < 0.5] = math.inf
    before = reachable_from(ranges, angles, radius, offset)
    misses = np.flatnonzero(np.isinf(ranges))
    others = np.ones(n, dtype=bool)
    if misses.size:
        changed = misses[rng.integers(misses.size)]
        ranges[changed] = new_range
        others[changed] = offset == 0.0
    after = reachable_from(ranges, angles, radius, offset)
    assert np.all(after[others] <= before[others] + 1e-5)


@PROPERTY_SETTINGS
@given(st.integers(0, 2**32 - 1), st.sampled_from([31, 181, 1081]), vph_params)
def test_a_mirrored_scan_gives_the_mirrored_histogram(seed, n, p):
    rng = np.random.default_rng(seed)
    angles = np.linspace(-math.pi / 2, math.pi / 2, n)
    ranges = rng.uniform(0.1, 15.0, n)
    ranges[rng.random(n) < 0.3] = math.inf
    result = compute_direction(ranges, angles, 0.0, 10.0, 0.0, p)
    mirrored = compute_direction(ranges[::-1], angles, 0.0, 10.0, 0.0, p)
    np.testing.assert_allclose(mirrored.reachable, result.reachable[::-1], atol=1e-5)
    np.testing.assert_array_equal(mirrored.symbol, result.symbol[::-1])


@PROPERTY_SETTINGS
@given(
    scans(max_beams=300),
    st.floats(0.05, 1.0),
    st.floats(0.05, 1.0),
    st.sampled_from([0.0, 1e-9, math.inf]) | st.floats(0.0, 20.0),
    st.sampled_from([0.45, 0.0, 1.0]),
)
def test_the_narrow_strip_where_needed_only_gives_the_same_d(scan, radius, share, reach, offset):
    # strip_distances evaluates the narrow strip only where it can decide something (vph._NarrowNeed): restricted
    # or evaluated everywhere, on any scan, D must be the same float
    ranges, angles = scan
    half_width = radius * share
    d, is_hit, _ = interpret_ranges(ranges, angles, 0.0, 30.0)
    d, directions = recentre(d, angles, offset)
    found = []
    for two_pass, gather in ((1.0, 1.0), (-1.0, -1.0)):
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(vph, '_TWO_PASS_SHARE', two_pass)
            patch.setattr(vph, '_GATHER_SHARE', gather)
            patch.setattr(vph, '_ALL_PAIRS_MAX', 20000 if d.size % 2 else 0)  # both evaluations of §A
            found.append(vph.strip_distances(d, is_hit, directions, radius, half_width, reach))
    np.testing.assert_array_equal(found[0], found[1])


@st.composite
def blocked_scans(draw):
    """(D (n,) [m], angles (n,) [rad], blocks (k, 2)): D near and beyond L = 5 m, NaN and +inf among them, and the
    blocks of eq. (11) with R_Thr drawn too (often many, so that both sides of _FEW_BLOCKS are exercised)."""
    n = draw(st.integers(1, 200))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    reachable = rng.uniform(0.0, 6.0, n)
    reachable[rng.random(n) < 0.05] = 5.0
    reachable[rng.random(n) < 0.05] = math.nan
    reachable[rng.random(n) < 0.05] = math.inf
    angles = np.sort(rng.uniform(-math.pi, math.pi, n))
    threshold = draw(st.floats(0.05, 3.0))
    return reachable, angles, vph.cluster_blocks(reachable, angles, 5.0, threshold), threshold


@PROPERTY_SETTINGS
@given(blocked_scans(), st.sampled_from([math.inf, 1.0, 4.0]))
def test_few_blocks_merge_and_symbol_as_many_do(scan, goal_distance):
    # up to _FEW_BLOCKS blocks, §B's merge and §C's concave test loop over the blocks in Python: the same blocks
    # and the same B as the vectorised evaluation, on any scan
    reachable, angles, blocks, threshold = scan
    found = []
    for few in (10**9, 0):
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(vph, '_FEW_BLOCKS', few)
            merged = vph.merge_blocks(blocks, reachable, angles, threshold)
            found.append((merged, vph.symbol_function(reachable, merged, 5.0, goal_distance)))
    np.testing.assert_array_equal(found[0][0], found[1][0])
    np.testing.assert_array_equal(found[0][1], found[1][1])
