"""The directions a car can turn to (vphmpc_ros.core.turning_mask, VFH+'s masked histogram) against hand geometry.

Points are in base_link (x forward, y left); the turning circles are centred at (0, ±r_min).
"""

import math

import numpy as np
import pytest

from vphmpc_ros.core.footprint import arc_poses, body_footprint, first_contact
from vphmpc_ros.core.turning_mask import (
    TurningLimits,
    admissible_turns,
    blocks_turning_circles,
    sweep_safety_radius,
    turning_limits,
    turning_mask,
)

R_MIN = 1.04  # [m]
R_S = 0.5  # [m]
BEAMS = np.radians(np.arange(-90, 91))  # beam k at (k - 90)°


def test_an_obstacle_ahead_left_blocks_the_left_turns_beyond_it_only():
    obstacle = np.array([[0.5, 1.0]])
    # |(0.5, 1.0) − (0, 1.04)| = √(0.25 + 0.0016) = 0.502 < 1.04 + 0.5: blocks the left circle;
    # |(0.5, 1.0) − (0, −1.04)| = √(0.25 + 4.1616) = 2.100 > 1.54: the right circle is free
    left, right = blocks_turning_circles(obstacle, R_MIN, R_S)
    assert left.tolist() == [True] and right.tolist() == [False]
    # seen from base_link (origin_x = 0) it is at atan2(1.0, 0.5) = 63.43°: beams up to 63° stay, 64° on go
    limits = turning_limits(obstacle, R_MIN, R_S)
    assert limits.left == pytest.approx(math.atan2(1.0, 0.5))
    assert limits.right == -math.pi
    mask = turning_mask(obstacle, BEAMS, R_MIN, R_S)
    assert mask[: 90 + 64].all() and not mask[90 + 64 :].any()
    # seen from P_r 0.3 m ahead of base_link it is at atan2(1.0, 0.2) = 78.69°: beams up to 78°
    mask = turning_mask(obstacle, BEAMS, R_MIN, R_S, origin_x=0.3)
    assert mask[: 90 + 79].all() and not mask[90 + 79 :].any()


def test_the_mirror_image_blocks_the_right_side():
    limits = turning_limits(np.array([[0.5, -1.0]]), R_MIN, R_S)
    assert limits.right == pytest.approx(-math.atan2(1.0, 0.5))
    assert limits.left == math.pi
    mask = turning_mask(np.array([[0.5, -1.0]]), BEAMS, R_MIN, R_S)
    assert not mask[: 90 - 63].any() and mask[90 - 63 :].all()  # -64° and beyond blocked, -63° reachable
    # (0.6, 0.3) beside the front left blocks the right circle (√(0.6² + 1.34²) = 1.468 < 1.54) but lies on the left
    # and beside the body: only the left side is limited, at atan2(0.3, 0.6)
    beside = turning_limits(np.array([[0.6, 0.3]]), R_MIN, R_S, front=0.8)
    assert beside == TurningLimits(pytest.approx(math.atan2(0.3, 0.6)), -math.pi)


def test_the_blocking_obstacle_nearest_the_heading_sets_the_limit():
    # (1.2, 0.9): |(1.2, 0.9) − (0, 1.04)| = √(1.44 + 0.0196) = 1.208 < 1.54, at atan2(0.9, 1.2) = 36.87°; with
    # (0.5, 1.0) at 63.43° also blocking, every direction beyond 36.87° is cut off (VFH+: φ_l moves towards the
    # heading only)
    limits = turning_limits(np.array([[0.5, 1.0], [1.2, 0.9]]), R_MIN, R_S)
    assert limits.left == pytest.approx(math.atan2(0.9, 1.2))


def test_the_blocking_distance_is_r_min_plus_r_s_from_the_circle_centre():
    # on the line y = r_min through the left centre, x from the centre is the distance: 1.53 blocks, 1.55 not
    assert turning_limits(np.array([[1.53, R_MIN]]), R_MIN, R_S).left == pytest.approx(math.atan2(R_MIN, 1.53))
    assert turning_limits(np.array([[1.55, R_MIN]]), R_MIN, R_S).left == math.pi
    # far ahead: nothing blocked, every direction reachable, straight behind included
    far = turning_limits(np.array([[3.0, 1.0], [3.0, -1.0]]), R_MIN, R_S)
    assert far == TurningLimits(math.pi, -math.pi)
    assert admissible_turns(np.radians(np.arange(-180, 181)), far).all()


def test_an_obstacle_dead_ahead_blocks_both_turns():
    # (1.0, 0): √(1.0 + 1.04²) = 1.443 < 1.54 from both centres, at bearing 0: only straight ahead is left (and
    # VPH+'s strip blocks that one)
    mask = turning_mask(np.array([[1.0, 0.0]]), BEAMS, R_MIN, R_S)
    assert mask.tolist() == [k == 90 for k in range(181)]


def test_the_sweep_safety_radius_is_the_outer_corner_circle_of_a_full_lock_turn():
    # the manta's footprint with a 0.05 m clearance: x ∈ [−0.20, 0.80], |y| ≤ 0.275; r = 0.6 / tan 30° = 1.0392 m.
    # The front-right corner in a left turn is at √(0.80² + (1.0392 + 0.275)²) = 1.5386 m from (0, r): R_s = 0.4993
    footprint = body_footprint(0.9, 0.45, 0.15, 0.05)
    r = 0.6 / math.tan(math.radians(30.0))
    safety = sweep_safety_radius(footprint, r)
    assert safety == pytest.approx(math.hypot(0.80, r + 0.275) - r)
    assert safety == pytest.approx(0.4993, abs=1e-4)
    # cross-check with the footprint: a point 2 cm inside that circle, 30° below the centre's horizontal, is hit by
    # the body turning left at full lock (the corner passes it after 28.7° of turn; the point is inside the body
    # for ~1.7° of it, so 0.25° steps find it) and blocks the left turns; one 1 cm outside is never hit, by any
    # pose, and blocks nothing
    turn = arc_poses((0.0, 0.0, 0.0), 1.0 / r, r * math.pi / 2, 361)  # a quarter turn at 0.25° steps
    for offset, hit in ((-0.02, True), (0.01, False)):
        distance = r + safety + offset
        point = np.array([[distance * math.cos(math.radians(-30.0)), r + distance * math.sin(math.radians(-30.0))]])
        assert (first_contact(footprint, turn, point) is not None) == hit
        assert blocks_turning_circles(point, r, safety)[0].tolist() == [hit]


def test_a_point_just_across_the_centre_line_ahead_of_the_front_blocks_both_turns():
    # (1.0, -0.05): √(1.0² + 1.09²) = 1.479 from the left centre, √(1.0² + 0.99²) = 1.407 from the right one, both
    # < 1.54. VFH+'s own-side rule limits only the right side, at -atan(0.05) = -2.86°; ahead of the front edge
    # (0.8) the left turn sweeps into it too: left limit 0
    ahead = np.array([[1.0, -0.05]])
    assert turning_limits(ahead, R_MIN, R_S) == TurningLimits(math.pi, pytest.approx(-math.atan(0.05)))
    assert turning_limits(ahead, R_MIN, R_S, front=0.8) == TurningLimits(0.0, pytest.approx(-math.atan(0.05)))
    # (0.6, -0.3), beside the front right: √(0.6² + 1.34²) = 1.468 < 1.54 from the left centre, but x < front: a
    # left turn moves the right side away from it, the left stays free; it limits the right at -atan2(0.3, 0.6)
    beside = np.array([[0.6, -0.3]])
    assert turning_limits(beside, R_MIN, R_S, front=0.8) == TurningLimits(math.pi, pytest.approx(-math.atan2(0.3, 0.6)))
    # the same two points against the manta's footprint turning left at full lock (a half turn at 0.5° steps)
    footprint = body_footprint(0.9, 0.45, 0.15, 0.05)
    r = 0.6 / math.tan(math.radians(30.0))
    turn = arc_poses((0.0, 0.0, 0.0), 1.0 / r, r * math.pi, 361)
    assert first_contact(footprint, turn, ahead) not in (None, 0)
    assert first_contact(footprint, turn, beside) is None
    assert turning_limits(ahead, r, sweep_safety_radius(footprint, r), front=footprint.front).left == 0.0
    assert turning_limits(beside, r, sweep_safety_radius(footprint, r), front=footprint.front).left == math.pi


def test_directions_straight_behind_and_bad_input():
    behind = np.array([math.pi, -math.pi])
    # straight behind is reachable when either side is fully free
    assert admissible_turns(behind, TurningLimits(1.0, -math.pi)).all()
    assert admissible_turns(behind, TurningLimits(math.pi, -1.0)).all()
    assert not admissible_turns(behind, TurningLimits(1.0, -1.0)).any()
    assert not admissible_turns(np.array([math.nan]), TurningLimits(math.pi, -math.pi)).any()
    # no points, or only non-finite ones: nothing blocked
    assert turning_limits(np.empty((0, 2)), R_MIN, R_S) == TurningLimits(math.pi, -math.pi)
    assert turning_limits(np.array([[math.nan, 1.0], [0.5, math.inf]]), R_MIN, R_S) == TurningLimits(math.pi, -math.pi)
    with pytest.raises(ValueError):
        turning_limits(np.zeros((1, 2)), 0.0, R_S)
    with pytest.raises(ValueError):
        turning_limits(np.zeros((1, 2)), R_MIN, -0.1)
    with pytest.raises(ValueError):
        turning_limits(np.zeros((1, 3)), R_MIN, R_S)
    with pytest.raises(ValueError):
        turning_limits(np.zeros((1, 2)), R_MIN, R_S, origin_x=math.nan)


# --- the mask in VPH+ (TurningGuard, compute_direction's ``turning``) -----------------------------------------------

from vphmpc_ros.core.vehicle import load_vehicle  # noqa: E402
from vphmpc_ros.core.vph import VphParams, compute_direction  # noqa: E402

MANTA = load_vehicle('manta')  # laser 0.75 m ahead of base_link; r_min = 0.6 / tan 30° = 1.0392 m


def manta_guard(with_memory, beside=True):
    from vphmpc_ros.core.turning_mask import TurningGuard

    return TurningGuard.for_vehicle(MANTA, clearance=0.05, origin_offset=0.45, with_memory=with_memory, beside=beside)


def one_point_scan(x, y):
    """A 181-beam scan with one return at base_link (x, y) [m] (its beam's angle made exact)."""
    lx, ly = x - MANTA.laser_x, y
    angle = math.atan2(ly, lx)
    angles = BEAMS.copy()
    k = int(np.argmin(np.abs(angles - angle)))
    angles[k] = angle
    ranges = np.full(angles.size, np.inf)
    ranges[k] = math.hypot(lx, ly)
    return ranges, angles


def test_the_guard_limits_the_left_turn_at_the_bearing_from_p_r_of_a_point_in_the_left_circle():
    guard = manta_guard(with_memory=False)
    r_min = 0.6 / math.tan(math.radians(30.0))
    assert guard.min_turning_radius == pytest.approx(r_min)
    # body x in [-0.20, 0.80], |y| <= 0.275 with the clearance: R_s = hypot(0.8, r_min + 0.275) - r_min = 0.4991 m
    assert guard.safety_radius == pytest.approx(math.hypot(0.8, r_min + 0.275) - r_min)
    # a point at base_link (0.9, 0.5): |(0.9, 0.5) - (0, r_min)| = 1.049 < r_min + R_s = 1.538 blocks the left
    # circle, |(0.9, 0.5) - (0, -r_min)| = 1.783 does not block the right; P_r is 0.30 m ahead of base_link, so the
    # limit is atan2(0.5, 0.9 - 0.3) = 0.6947 rad
    limits = guard.limits(*one_point_scan(0.9, 0.5))
    assert limits.left == pytest.approx(math.atan2(0.5, 0.6), abs=1e-9)
    assert limits.right == -math.pi


def test_the_guard_remembers_a_point_the_laser_no_longer_sees():
    guard = manta_guard(with_memory=True, beside=False)
    guard.limits(*one_point_scan(0.9, 0.5), pose=(0.0, 0.0, 0.0))
    empty = np.full(BEAMS.size, np.inf)
    # 0.1 m on, the scan is empty; the point is at base_link (0.8, 0.5), at atan2(0.5, 0.5) = 45° from P_r
    limits = guard.limits(empty, BEAMS, pose=(0.1, 0.0, 0.0))
    assert limits.left == pytest.approx(math.pi / 4, abs=1e-9)
    assert manta_guard(with_memory=False).limits(empty, BEAMS, pose=(0.1, 0.0, 0.0)).left == math.pi
    # beside the front edge (x = 0.8 m) and hypot(0.8, 1.039 - 0.5) = 0.965 m from the left centre, in the
    # full-lock sweep [0.764, 1.538) m: with rule 5 the remembered point limits the left turn where the side meets
    # it, asin(0.764 / 0.965) - atan2(0.539, 0.8) = 52.4° - 34.0° = 18.4°, short of the 45° bearing
    ruled = manta_guard(with_memory=True)
    ruled.limits(*one_point_scan(0.9, 0.5), pose=(0.0, 0.0, 0.0))
    assert ruled.limits(empty, BEAMS, pose=(0.1, 0.0, 0.0)).left == pytest.approx(math.radians(18.4), abs=2e-3)


def test_vph_chooses_only_a_direction_the_car_can_turn_to():
    params = VphParams(robot_radius=0.503, origin_offset=0.0)
    free = np.full(BEAMS.size, np.inf)
    # free scan, goal 60° left: the paper's VPH+ turns to the goal; with the left turn limited at 20°, VPH+ takes
    # the admissible beam nearest the goal, 20°
    unmasked = compute_direction(free, BEAMS, math.radians(60), 10.0, 0.0, params)
    assert unmasked.direction == pytest.approx(math.radians(60), abs=1e-9)
    masked = compute_direction(
        free, BEAMS, math.radians(60), 10.0, 0.0, params, turning=TurningLimits(math.radians(20), -math.pi)
    )
    assert masked.direction == pytest.approx(math.radians(20), abs=1e-9)
    assert masked.cost[np.greater(BEAMS, math.radians(20) + 1e-9)].max() == 0.0


# Rule 5 with the manta's checked body (x in [-0.20, 0.80], |y| <= 0.275 m) and r_min = 0.6 / tan 30° = 1.039 m:
# the right full-lock sweep covers radii from 1.039 - 0.275 = 0.764 m to r_min + R_s about (0, -1.039).
MANTA_BODY = body_footprint(0.9, 0.45, 0.15, 0.05)
MANTA_R_MIN = 0.6 / math.tan(math.radians(30.0))
MANTA_R_S = sweep_safety_radius(MANTA_BODY, MANTA_R_MIN)


def beside_limits(point, half_width=MANTA_BODY.half_width):
    return turning_limits(
        np.array([point]), MANTA_R_MIN, MANTA_R_S, origin_x=0.3, front=MANTA_BODY.front, half_width=half_width
    )


def full_lock_right_contact(point, heading_change):
    """Whether the checked body, turning right at full lock by ``heading_change`` [rad], meets ``point``."""
    arc = arc_poses((0.0, 0.0, 0.0), -1.0 / MANTA_R_MIN, MANTA_R_MIN * heading_change, 400)
    return first_contact(MANTA_BODY, arc, np.array([point])) is not None


def test_a_point_beside_the_body_limits_the_turn_towards_it_where_the_side_meets_it():
    # (0.43, -0.33): |(0.43, -0.33) - (0, -1.039)| = hypot(0.43, 0.709) = 0.829 m, in [0.764, r_min + R_s): the
    # full-lock sweep covers it. Its bearing from P_r, atan2(-0.33, 0.43 - 0.3) = -68.5°, was VFH+'s only limit.
    # About the centre it sits at atan2(0.709, 0.43) = 58.8° from the axle's line and enters the body's side
    # (0.764 m from the centre on that line) at asin(0.764 / 0.829) = 67.1°: after a turn of 8.3°.
    point = (0.43, -0.33)
    assert beside_limits(point, half_width=None).right == pytest.approx(math.atan2(-0.33, 0.13))
    limit = -beside_limits(point).right
    inner = MANTA_R_MIN - MANTA_BODY.half_width
    rho = math.hypot(0.43, MANTA_R_MIN - 0.33)
    assert limit == pytest.approx(math.asin(inner / rho) - math.atan2(MANTA_R_MIN - 0.33, 0.43), abs=1e-12)
    assert limit == pytest.approx(math.radians(8.3), abs=math.radians(0.1))
    # the swept arc agrees: a full-lock turn of 1° less misses the point, 1° more meets it
    assert not full_lock_right_contact(point, limit - math.radians(1.0))
    assert full_lock_right_contact(point, limit + math.radians(1.0))
    assert beside_limits(point).left == math.pi


def test_a_point_beside_the_body_outside_the_sweep_or_behind_the_axle_keeps_vfh_plus_rule():
    # 0.5 m right of the centre line: hypot(0.43, 0.539) = 0.690 m < 0.764 m, inside the sweep's inner edge, which
    # a full-lock turn passes outside of; its bearing from P_r is beyond -90°: no limit
    assert beside_limits((0.43, -0.5)).right == pytest.approx(math.atan2(-0.5, 0.13))
    # behind the rear axle (x = -0.1): a right turn swings the side away from it
    assert beside_limits((-0.1, -0.33)).right == pytest.approx(-math.pi + math.atan2(0.33, 0.4), abs=1e-9)
    # ahead of the front edge it is rule 4's or VFH+'s business, not rule 5's
    assert beside_limits((0.9, -0.33)).right == pytest.approx(math.atan2(-0.33, 0.6))
