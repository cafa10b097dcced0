"""The recovery that retraces the swept path (vphmpc_ros.core.recovery), against hand geometry."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.recovery import (
    TRAIL_SPACING,
    Recovery,
    RecoveryParams,
    RecoveryPhase,
    StuckPlaces,
    SweptTrail,
    reverse_pursuit_steering,
    way_behind,
)


def test_the_trail_keeps_one_pose_every_spacing_and_drops_the_oldest():
    trail = SweptTrail(max_length=1.0)  # 1 m / 0.05 m = 20 poses
    for x in np.arange(0.0, 2.0001, 0.01):  # 1 cm steps: a pose kept at least every 5 cm, at most every 6 cm
        trail.add((x, 0.0, 0.0))
    poses = trail.poses
    assert len(poses) == 20  # more were kept on the way; the oldest went first
    gaps = np.diff(poses[:, 0])
    assert np.all(gaps >= TRAIL_SPACING - 1e-12) and np.all(gaps <= TRAIL_SPACING + 0.01 + 1e-12)
    assert poses[-1, 0] >= 2.0 - 0.01 - 1e-12 and trail.length == pytest.approx(gaps.sum())
    trail.clear()
    assert len(trail) == 0 and trail.length == 0.0


def test_pursuit_target_drops_what_the_reversing_ugv_passed():
    trail = SweptTrail(max_length=5.0)
    for x in np.arange(0.0, 1.0001, 0.05):  # drove from x = 0 to x = 1 along +x
        trail.add((x, 0.0, 0.0))
    # UGV back at x = 0.6 facing +x: the poses at x > 0.58 are passed; the first pose >= 0.28 m behind is x = 0.3
    target = trail.pursuit_target((0.6, 0.0, 0.0), lookahead=0.28)
    assert target == pytest.approx([0.3, 0.0])
    assert trail.poses[-1, 0] == pytest.approx(0.55)
    # near the trail's start the oldest pose is the target; past it the trail is used up
    assert trail.pursuit_target((0.1, 0.0, 0.0), lookahead=0.3) == pytest.approx([0.0, 0.0])
    assert trail.pursuit_target((-0.1, 0.0, 0.0), lookahead=0.3) is None


def test_reverse_pursuit_steers_onto_the_circle_through_the_target():
    wheelbase, max_steer = 0.5, math.radians(30)
    # target 1 m straight behind: straight back
    assert reverse_pursuit_steering((0.0, 0.0, 0.0), (-1.0, 0.0), wheelbase, max_steer) == pytest.approx(0.0)
    # target at (-1, 0.2) in base_link: kappa = 2 * 0.2 / 1.04 = 0.3846 /m, delta = atan(0.1923) = 0.1900 rad (left)
    delta = reverse_pursuit_steering((0.0, 0.0, 0.0), (-1.0, 0.2), wheelbase, max_steer)
    assert delta == pytest.approx(math.atan(0.5 * 0.4 / 1.04), rel=1e-9)
    # the same target in a rotated world frame (UGV at (2, 3) facing +y): base_link (-1, 0.2) is world (1.8, 2)
    rotated = reverse_pursuit_steering((2.0, 3.0, math.pi / 2), (1.8, 2.0), wheelbase, max_steer)
    assert rotated == pytest.approx(delta, rel=1e-9)
    # a target beside the rear axle asks for more than full lock: clipped
    assert reverse_pursuit_steering((0.0, 0.0, 0.0), (-0.1, -0.5), wheelbase, max_steer) == pytest.approx(-max_steer)


def test_reversing_with_the_pursuit_steering_reaches_a_target_on_the_circle():
    # integrate eq. (1) backwards with the pursuit's constant steering: base_link passes through the target
    wheelbase, target = 0.5, (-1.0, 0.4)
    delta = reverse_pursuit_steering((0.0, 0.0, 0.0), target, wheelbase, math.radians(40))
    x = y = theta = 0.0
    closest = math.inf
    for _ in range(4000):
        step = -0.001  # [m] of travel
        x, y = x + step * math.cos(theta), y + step * math.sin(theta)
        theta += step * math.tan(delta) / wheelbase
        closest = min(closest, math.dist((x, y), target))
    assert closest < 2e-3


def test_stuck_places_count_the_recoveries_near_a_place():
    places = StuckPlaces(radius=0.5)
    assert places.add((0.0, 0.0)) == 1
    assert places.add((0.4, 0.0)) == 2  # 0.4 m from the first
    assert places.add((2.0, 0.0)) == 1  # elsewhere
    assert places.count_near((0.2, 0.0)) == 2 and places.count_near((5.0, 5.0)) == 0


def test_recovery_waits_and_escalates_near_one_place_up_to_its_maximum():
    recovery = Recovery(RecoveryParams(delay=1.0, speed=0.3, distance=0.5, max_distance=1.2, stuck_radius=0.5))
    assert recovery.update(0.0, (0.0, 0.0), True) is RecoveryPhase.FORWARD
    assert recovery.update(0.5, (0.0, 0.0), False) is RecoveryPhase.FORWARD  # a way forward resets the clock
    assert recovery.update(1.0, (0.0, 0.0), True) is RecoveryPhase.FORWARD
    assert recovery.update(2.0, (0.0, 0.0), True) is RecoveryPhase.REVERSING  # 1 s without a way forward
    assert recovery.count == 1 and recovery.target_distance == pytest.approx(0.5)
    assert recovery.update(2.5, (-0.49, 0.0), True) is RecoveryPhase.REVERSING
    assert recovery.update(2.6, (-0.5, 0.0), True) is RecoveryPhase.FORWARD  # 0.5 m back: done
    # stuck again 0.3 m from the first place: the second recovery there retraces twice as far
    assert recovery.update(3.0, (0.3, 0.0), True) is RecoveryPhase.FORWARD
    assert recovery.update(4.0, (0.3, 0.0), True) is RecoveryPhase.REVERSING
    assert recovery.level == 2 and recovery.target_distance == pytest.approx(1.0)
    recovery.end_reversing()  # the retrace could not go on
    assert recovery.update(5.0, (0.1, 0.0), True) is RecoveryPhase.FORWARD
    assert recovery.update(6.0, (0.1, 0.0), True) is RecoveryPhase.REVERSING
    assert recovery.level == 3 and recovery.target_distance == pytest.approx(1.2)  # 1.5 m capped at 1.2 m


def test_recovery_elsewhere_starts_again_at_the_first_distance_and_can_be_disabled():
    recovery = Recovery(RecoveryParams(delay=0.0, speed=0.3, distance=0.5, stuck_radius=0.5))
    assert recovery.update(0.0, (0.0, 0.0), True) is RecoveryPhase.REVERSING
    recovery.end_reversing()
    assert recovery.update(1.0, (3.0, 0.0), True) is RecoveryPhase.REVERSING  # 3 m away: a new place
    assert recovery.level == 1
    never = Recovery(RecoveryParams(delay=0.0, speed=0.3, distance=0.0))
    assert all(never.update(t, (0.0, 0.0), True) is RecoveryPhase.FORWARD for t in (0.0, 1.0, 10.0))
    with pytest.raises(ValueError):
        RecoveryParams(delay=-1.0, speed=0.3, distance=0.5)
    with pytest.raises(ValueError, match='max_distance'):
        RecoveryParams(delay=1.0, speed=0.3, distance=0.5, max_distance=math.inf)


def test_the_way_is_behind_outside_the_window_or_beyond_a_turning_limit():
    window = math.pi / 2  # VPH+'s ±90°
    assert not way_behind(math.nan, window)  # no sub-goal
    assert not way_behind(0.0, window) and not way_behind(math.radians(89.0), window)
    assert way_behind(math.radians(91.0), window) and way_behind(math.radians(-135.0), window)
    # the turning mask limits the left turn at 40°: a sub-goal 50° left is beyond it, 50° right is not
    assert way_behind(math.radians(50.0), window, left=math.radians(40.0))
    assert not way_behind(math.radians(-50.0), window, left=math.radians(40.0))
    assert not way_behind(math.radians(30.0), window, left=math.radians(40.0))
    assert way_behind(math.radians(-50.0), window, right=math.radians(-30.0))


def test_a_retrace_goes_on_while_the_way_lies_behind_up_to_its_limit():
    params = RecoveryParams(delay=0.0, speed=0.3, distance=0.5, max_distance=2.0, behind_distance=3.0)
    recovery = Recovery(params)
    assert recovery.update(0.0, (0.0, 0.0), True) is RecoveryPhase.REVERSING
    assert recovery.update(1.0, (-0.6, 0.0), True, True) is RecoveryPhase.REVERSING  # past 0.5 m, the way behind
    assert recovery.update(2.0, (-2.9, 0.0), True, True) is RecoveryPhase.REVERSING
    assert recovery.update(2.1, (-3.0, 0.0), True, True) is RecoveryPhase.FORWARD  # 3 m: behind_distance
    # the way ahead again: the retrace ends as soon as its own distance is done
    recovery = Recovery(params)
    assert recovery.update(0.0, (0.0, 0.0), True) is RecoveryPhase.REVERSING
    assert recovery.update(1.0, (-0.3, 0.0), True, False) is RecoveryPhase.REVERSING  # 0.3 of 0.5 m
    assert recovery.update(1.5, (-1.0, 0.0), True, True) is RecoveryPhase.REVERSING
    assert recovery.update(2.0, (-1.1, 0.0), True, False) is RecoveryPhase.FORWARD
    # behind_distance 0 (off): the way behind changes nothing
    recovery = Recovery(RecoveryParams(delay=0.0, speed=0.3, distance=0.5))
    assert recovery.update(0.0, (0.0, 0.0), True) is RecoveryPhase.REVERSING
    assert recovery.update(1.0, (-0.6, 0.0), True, True) is RecoveryPhase.FORWARD


def test_stuck_obstacles_mark_the_front_when_reversing_begins():
    from vphmpc_ros.core.recovery import StuckObstacles

    stuck = StuckObstacles(front=0.5, radius=0.2)
    stuck.observe((1.0, 2.0, math.pi / 2), 0.3)  # forward: nothing
    stuck.observe((1.0, 2.0, math.pi / 2), -0.3)  # reversing begins: the front, 0.5 m along +y
    stuck.observe((1.0, 1.9, math.pi / 2), -0.3)  # still reversing: no second mark
    assert stuck.points == pytest.approx(np.array([[1.0, 2.5]]))
    stuck.observe((1.0, 1.8, math.pi / 2), 0.0)
    stuck.observe((1.0, 1.8, math.pi / 2), -0.3)  # a second recovery: a second mark
    assert len(stuck) == 2
    stuck.clear()
    assert len(stuck) == 0


def test_after_its_attempts_at_one_place_the_ugv_is_stuck():
    from vphmpc_ros.core.recovery import StuckObstacles

    stuck = StuckObstacles(front=0.5, radius=0.2, attempts=2, place_radius=0.5)

    def recovery_at(x):
        stuck.observe((x, 0.0, 0.0), 0.0)
        stuck.observe((x, 0.0, 0.0), -0.3)

    recovery_at(0.0)
    recovery_at(3.0)  # elsewhere
    recovery_at(0.4)  # the second at the first place
    assert not stuck.stuck
    recovery_at(0.2)  # the third: two attempts there did not get the UGV out
    assert stuck.stuck
    stuck.clear()
    assert not stuck.stuck
    counting_only = StuckObstacles(front=0.5, radius=0.2, attempts=1, marks=False)
    counting_only.observe((0.0, 0.0, 0.0), -0.3)
    counting_only.observe((0.0, 0.0, 0.0), 0.0)
    counting_only.observe((0.0, 0.0, 0.0), -0.3)
    assert counting_only.stuck and len(counting_only) == 0  # no virtual obstacles without marks


def test_stuck_obstacles_shorten_the_beams_that_meet_their_discs():
    from vphmpc_ros.core.recovery import StuckObstacles

    stuck = StuckObstacles(front=0.0, radius=0.2)
    stuck.observe((2.0, 0.0, 0.0), -0.3)  # a mark at (2, 0)
    angles = np.array([0.0, math.atan2(0.1, 2.0), math.atan2(0.3, 2.0), math.pi / 2])
    ranges = np.array([5.0, np.inf, 5.0, 1.0])
    got = stuck.ranges(ranges, angles, (0.0, 0.0, 0.0))
    # straight ahead: meets the disc at 2 - 0.2 = 1.8 m; at atan(0.1 / 2) the beam passes the centre at
    # d = 2 sin(a) = 0.0999 m, along = 2 cos(a): t = 2 cos a - sqrt(0.04 - d^2); 0.3 m off at 2 m misses; 90 deg misses
    a = math.atan2(0.1, 2.0)
    assert got[0] == pytest.approx(1.8)
    assert got[1] == pytest.approx(2 * math.cos(a) - math.sqrt(0.04 - (2 * math.sin(a)) ** 2))
    assert got[2] == 5.0 and got[3] == 1.0
    assert ranges[0] == 5.0  # the input is not changed
    # a laser inside the disc ignores it; a nearer real return is kept
    assert stuck.ranges(ranges, angles, (1.9, 0.0, 0.0))[0] == 5.0
    assert stuck.ranges(np.array([1.0, 1.0, 1.0, 1.0]), angles, (0.0, 0.0, 0.0))[0] == 1.0


def test_a_ugv_that_stays_at_one_place_while_meant_to_move_is_stuck_after_the_timeout():
    from vphmpc_ros.core.recovery import StuckObstacles

    stuck = StuckObstacles(front=0.5, radius=0.2, place_radius=0.5, timeout=10.0)
    for _ in range(30):  # waiting for a goal (stamp None): no time counts
        stuck.observe((0.0, 0.0, 0.0), 0.0, None)
    assert not stuck.stuck
    stuck.observe((0.0, 0.0, 0.0), 0.0, 100.0)
    stuck.observe((0.4, 0.0, 0.0), 0.1, 105.0)  # 0.4 m on: still at the place
    stuck.observe((0.6, 0.0, 0.0), 0.1, 109.0)  # 0.6 m from where the time began: a new place from 109 s
    stuck.observe((0.6, 0.3, 0.0), 0.0, 118.9)
    assert not stuck.stuck
    stuck.observe((0.6, 0.3, 0.0), 0.0, 119.0)  # 10 s within 0.5 m of (0.6, 0)
    assert stuck.stuck
    never = StuckObstacles(front=0.5, radius=0.2, timeout=0.0)
    never.observe((0.0, 0.0, 0.0), 0.0, 0.0)
    never.observe((0.0, 0.0, 0.0), 0.0, 1e6)
    assert not never.stuck


def test_recoveries_that_get_no_nearer_the_goal_end_as_stuck():
    from vphmpc_ros.core.recovery import StuckObstacles

    def recover(stuck, x, goal_distance):
        """Drive forward at x (the goal distance given), then begin to reverse there: one recovery."""
        stuck.observe((x, 0.0, 0.0), 0.5, 1.0, goal_distance)
        stuck.observe((x, 0.0, 0.0), -0.3, 1.0, goal_distance)

    # recoveries 2 m apart (never 4 at one place), the goal distance 10 m throughout: the third one is stuck
    stuck = StuckObstacles(front=0.5, radius=0.2, attempts=4, futile=3, progress=1.0)
    recover(stuck, 0.0, 10.0)
    recover(stuck, 2.0, 10.0)
    assert not stuck.stuck and stuck.futile_count == 2
    recover(stuck, 4.0, 10.0)
    assert stuck.stuck
    # 1 m nearer the goal after two recoveries: they were not futile, the count starts again
    stuck = StuckObstacles(front=0.5, radius=0.2, attempts=4, futile=3, progress=1.0)
    recover(stuck, 0.0, 10.0)
    recover(stuck, 2.0, 9.5)  # 0.5 m nearer: not enough
    assert stuck.futile_count == 2
    recover(stuck, 4.0, 9.0)  # 1 m nearer than when the first began: the count is this recovery alone
    assert not stuck.stuck and stuck.futile_count == 1
    # a new goal forgets the count; futile 0 never says stuck
    stuck.new_goal()
    assert stuck.futile_count == 0
    never = StuckObstacles(front=0.5, radius=0.2, futile=0)
    for k in range(10):
        recover(never, 2.0 * k, 10.0)
    assert not never.stuck
