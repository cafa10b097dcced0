"""Follow-the-gap on hand-built scans; every expected value comes from the geometry of the scan.

Scans: 181 beams, -90..90 degrees, 1 degree apart (the paper's laser). Ranges in [m].
"""

import math

import numpy as np
import pytest

from vphmpc_ros.core.ftg import FTG_BLOCKED, FTG_OK, FtgParams, ftg_command, preprocess_ranges
from vphmpc_ros.core.vehicle import load_vehicle

ANGLES = np.radians(np.arange(-90.0, 91.0, 1.0))
DELTA_MAX = 0.4189  # [rad]
LASER_X = 0.275  # [m]
MAX_RANGE = 3.0  # [m]


def params(**overrides):
    base = dict(
        max_steering_angle=DELTA_MAX,
        max_speed=2.0,
        min_speed=0.5,
        max_deceleration=4.0,
        laser_x=LASER_X,
        bubble_radius=0.2,
        max_range=MAX_RANGE,
        gap_threshold=1.2,
        smoothing_window=1,
        use_goal=True,
        gap_weight=1.0,
        goal_weight=1.0,
        stop_margin=0.3,
    )
    base.update(overrides)
    return FtgParams(**base)


def beam(deg):
    return int(round(deg)) + 90


def scan(default, *spans):
    """``default`` range everywhere, then (lo_deg, hi_deg, range) spans, inclusive."""
    r = np.full(ANGLES.size, default, dtype=float)
    for lo, hi, value in spans:
        r[beam(lo) : beam(hi) + 1] = value
    return r


def run(ranges, goal_bearing=0.0, goal_distance=math.inf, steering_angle=0.0, **overrides):
    return ftg_command(
        ranges,
        ANGLES,
        goal_bearing=goal_bearing,
        goal_distance=goal_distance,
        speed=1.0,
        steering_angle=steering_angle,
        params=params(**overrides),
    )


def bearing_from_base_link(aim_deg, r=MAX_RANGE):
    a = math.radians(aim_deg)
    return math.atan2(r * math.sin(a), LASER_X + r * math.cos(a))


def test_classic_steers_at_the_centre_of_the_only_gap():
    # obstacles at 1 m except a free sector 0..30 deg: gap centre 15 deg, aim point at max_range along it
    cmd = run(scan(1.0, (0, 30, math.inf)), use_goal=False)
    assert cmd.status == FTG_OK
    assert (cmd.gap_start, cmd.gap_end) == (beam(0), beam(30))
    assert cmd.aim_angle == pytest.approx(math.radians(15.0))
    expected = math.atan2(3.0 * math.sin(math.radians(15)), 0.275 + 3.0 * math.cos(math.radians(15)))  # 0.24001
    assert cmd.steering_angle == pytest.approx(expected, abs=1e-9)
    assert cmd.steering_angle == pytest.approx(0.24001, abs=1e-5)
    # speed: 2.0 - 1.5 * |delta| / delta_max
    assert cmd.speed == pytest.approx(2.0 - 1.5 * expected / DELTA_MAX)


def test_classic_takes_the_largest_gap_whatever_the_goal():
    ranges = scan(1.0, (10, 60, math.inf), (-50, -20, math.inf))  # 51 beams left, 31 right
    cmd = run(ranges, goal_bearing=math.radians(-35.0), use_goal=False)
    assert (cmd.gap_start, cmd.gap_end) == (beam(10), beam(60))
    assert cmd.gap_count == 2
    assert cmd.aim_angle == pytest.approx(math.radians(35.0))
    assert cmd.steering_angle == pytest.approx(DELTA_MAX)  # 35 deg aim saturates at 24 deg


def test_goal_mode_takes_the_wide_gap_holding_the_goal_and_blends_by_sezer_eq8():
    ranges = scan(1.0, (10, 60, math.inf), (-50, -20, math.inf))
    # right gap: bounded by obstacles at 1 m at -51 and -19 deg: chord 2 sin(16 deg) = 0.55 m >= 2 * 0.2 m
    cmd = run(ranges, goal_bearing=math.radians(-30.0))
    assert (cmd.gap_start, cmd.gap_end) == (beam(-50), beam(-20))
    # alpha/d_min = 1 m / 1 m = 1, beta = 1: (1 * -35 + 1 * -30) / 2 = -32.5 deg, inside the gap
    assert cmd.aim_angle == pytest.approx(math.radians(-32.5))
    assert cmd.steering_angle == pytest.approx(-DELTA_MAX)


def test_goal_mode_skips_a_gap_too_narrow_for_the_vehicle():
    ranges = scan(1.0, (10, 60, math.inf), (-40, -30, math.inf))
    # right gap holds the goal but its chord is 2 sin(6 deg) = 0.21 m < 0.4 m: the left gap (chord 0.88 m) is taken
    cmd = run(ranges, goal_bearing=math.radians(-35.0))
    assert (cmd.gap_start, cmd.gap_end) == (beam(10), beam(60))
    # blend (1 * 35 + 1 * -35) / 2 = 0 deg, clipped into the gap: its first beam, 10 deg
    assert cmd.aim_angle == pytest.approx(math.radians(10.0))
    assert cmd.steering_angle == pytest.approx(bearing_from_base_link(10.0), abs=1e-9)  # 0.15994 rad
    assert cmd.steering_angle == pytest.approx(0.15994, abs=1e-5)


def test_bubble_blanks_every_beam_passing_within_its_radius():
    # a pole 0.5 m ahead on beams -1..3 deg; bubble 0.3 m: half angle asin(0.3 / 0.5) = 36.87 deg about -1 deg
    ranges = scan(math.inf, (-1, 3, 0.5))
    cmd = run(ranges, bubble_radius=0.3)
    assert cmd.nearest_index == beam(-1) and cmd.nearest_range == pytest.approx(0.5)
    blank = cmd.free_ranges == 0.0
    assert blank[beam(-37) : beam(35) + 1].all()
    assert not blank[beam(-38)] and not blank[beam(36)]
    assert cmd.gap_count == 2
    # goal straight ahead: the left gap (36..90) is 36 deg away, the right one (-90..-38) 38 deg
    assert (cmd.gap_start, cmd.gap_end) == (beam(36), beam(90))
    # blend: alpha/d_min = 1 / 0.5 = 2: (2 * 63 + 1 * 0) / 3 = 42 deg
    assert cmd.aim_angle == pytest.approx(math.radians(42.0))
    assert cmd.steering_angle == pytest.approx(DELTA_MAX)


def test_free_space_aims_at_the_goal_and_drives_full_speed():
    cmd = run(scan(math.inf), goal_bearing=0.3)
    assert cmd.status == FTG_OK
    assert cmd.nearest_index == -1 and cmd.nearest_range == math.inf  # nothing to put a bubble around
    assert (cmd.gap_start, cmd.gap_end) == (0, 180)
    assert cmd.aim_angle == pytest.approx(0.3)  # no obstacle: eq. 8 gives the goal
    expected = math.atan2(3.0 * math.sin(0.3), 0.275 + 3.0 * math.cos(0.3))  # 0.27532 rad
    assert cmd.steering_angle == pytest.approx(expected)
    assert cmd.speed == pytest.approx(2.0 - 1.5 * expected / DELTA_MAX)


def test_speed_is_capped_to_stop_at_the_goal():
    cmd = run(scan(math.inf), goal_bearing=0.0, goal_distance=0.2)
    assert cmd.steering_angle == pytest.approx(0.0)
    assert cmd.speed == pytest.approx(math.sqrt(2.0 * 4.0 * 0.2))  # 1.265 m/s < max_speed


def test_speed_is_capped_by_the_free_range_along_the_aim():
    # everything at 0.6 m (above a 0.5 m gap threshold), aim about straight ahead (steering schedule ~2 m/s):
    # free 0.6 - 0.3 m margin -> sqrt(2 * 4 * 0.3) = 1.55 m/s
    cmd = run(scan(0.6), goal_bearing=0.0, bubble_radius=0.01, gap_threshold=0.5)
    assert cmd.status == FTG_OK
    assert abs(cmd.steering_angle) < 0.01
    assert cmd.speed == pytest.approx(math.sqrt(2.0 * 4.0 * 0.3))


def test_an_object_below_minimum_range_blocks_and_brakes_holding_the_steering():
    ranges = scan(math.inf)
    ranges[beam(40)] = -math.inf  # REP 117: closer than the minimum range
    cmd = run(ranges, steering_angle=0.1)
    assert cmd.status == FTG_BLOCKED
    assert cmd.speed == 0.0 and cmd.steering_angle == pytest.approx(0.1)
    assert cmd.nearest_range == 0.0


def test_nan_beams_are_never_free_nor_the_bubble_centre():
    ranges = scan(math.inf, (-10, 10, math.nan))
    cmd = run(ranges, goal_bearing=0.0)
    assert cmd.status == FTG_OK and cmd.nearest_index == -1
    assert cmd.gap_count == 2
    assert abs(cmd.aim_angle) >= math.radians(11.0) - 1e-12
    assert math.isfinite(cmd.steering_angle) and math.isfinite(cmd.speed)


def test_an_all_nan_scan_brakes():
    cmd = run(np.full(ANGLES.size, math.nan))
    assert cmd.status == FTG_BLOCKED and cmd.speed == 0.0


def test_moving_mean_of_the_lab_with_repeated_edges():
    processed, valid = preprocess_ranges(np.array([1.0, 2.0, 3.0, math.inf, 1.0]), max_range=3.0, window=3)
    # padded [1, 1, 2, 3, 3, 1, 1] (inf clipped to 3): means of three
    assert processed == pytest.approx([4 / 3, 2.0, 8 / 3, 7 / 3, 5 / 3])
    assert valid.all()


def test_malformed_scans_raise():
    with pytest.raises(ValueError, match='ranges but'):
        ftg_command(
            np.ones(3),
            np.radians([0.0, 1.0]),
            goal_bearing=0.0,
            goal_distance=1.0,
            speed=0.0,
            steering_angle=0.0,
            params=params(),
        )
    with pytest.raises(ValueError, match='no beams'):
        ftg_command([], [], goal_bearing=0.0, goal_distance=1.0, speed=0.0, steering_angle=0.0, params=params())
    with pytest.raises(ValueError, match='increase'):
        ftg_command(
            np.ones(2), [0.1, 0.0], goal_bearing=0.0, goal_distance=1.0, speed=0.0, steering_angle=0.0, params=params()
        )


@pytest.mark.parametrize(
    'name, value',
    [
        ('bubble_radius', 0.0),
        ('smoothing_window', 2),
        ('min_speed', 3.0),
        ('gap_threshold', 3.5),
        ('max_steering_angle', math.nan),
        ('use_goal', 1),
    ],
)
def test_invalid_parameters_name_themselves(name, value):
    with pytest.raises(ValueError, match=name):
        params(**{name: value})


def test_params_from_the_vehicle_file():
    vehicle = load_vehicle('f1tenth')
    p = FtgParams.from_vehicle(vehicle, margin=0.1)
    assert p.bubble_radius == pytest.approx(vehicle.body_width / 2 + 0.1)
    assert p.max_steering_angle == vehicle.max_steering_angle and p.laser_x == vehicle.laser_x
    with pytest.raises(ValueError, match='no_such'):
        FtgParams.from_vehicle(vehicle, no_such=1.0)
