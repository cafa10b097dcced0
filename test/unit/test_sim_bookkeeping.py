"""Episode bookkeeping (vphmpc_sim/episode.py) on hand-made poses, without physics: waypoints at exactly their
tolerance, in order, the time limit, collisions, path chords and the minimum clearance.

The vehicle is a 1 m x 0.5 m body with 0.25 m behind base_link: at pose (x, y, 0) it covers x in
[x - 0.25, x + 0.75] and y in [y - 0.25, y + 0.25], all binary-exact.
"""

import dataclasses
import math

import pytest

from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.episode import Collision, Episode, EpisodeStatus, body_reach, pose_change_bound
from vphmpc_sim.geometry import Cylinder, Pose2D, boxes_array, cylinders_array
from vphmpc_sim.scenario import Waypoint

BOX_CAR = dataclasses.replace(load_vehicle('manta'), body_length=1.0, body_width=0.5, body_rear_overhang=0.25)
ORIGIN = Pose2D(0.0, 0.0, 0.0)
FAR = Waypoint(100.0, 0.0, 1.0)
NO_BOXES = boxes_array([])


def episode(waypoints=(FAR,), time_limit=60.0, cylinders=(), start=ORIGIN):
    return Episode(tuple(waypoints), time_limit, BOX_CAR, NO_BOXES, cylinders_array(cylinders), start)


def at(x, y=0.0):
    return Pose2D(x, y, 0.0)


def test_a_waypoint_at_exactly_the_tolerance_is_reached():
    # the body's front is at x + 0.75: 2.75 - (x + 0.75) = 1.0 for x = 1.0
    ep = episode([Waypoint(2.75, 0.0, 1.0)])
    ep.update(0.5, at(1.0 - 2.0**-10), None, False)  # 1 + 2^-10 m away
    assert ep.running and ep.state(0.5).waypoint == 0
    ep.update(0.6, at(1.0), None, False)
    state = ep.state(0.7)
    assert state.status is EpisodeStatus.REACHED and state.time == 0.6 and state.done


def test_a_goal_within_tolerance_at_the_start_is_reached_at_time_zero():
    ep = episode([Waypoint(1.75, 0.0, 1.0)])  # 1.0 m ahead of the front
    assert ep.state(3.0).status is EpisodeStatus.REACHED and ep.state(3.0).time == 0.0


def test_waypoints_pass_in_order_several_in_one_step():
    ep = episode([Waypoint(1.0, 0.0, 0.1), Waypoint(1.2, 0.0, 0.3), FAR])  # 0.25 and 0.45 m ahead of the front
    assert ep.state(0.0).waypoint == 0
    ep.update(0.1, at(0.5), None, False)  # the body now covers both
    assert ep.state(0.1).waypoint == 2 and ep.current_goal == FAR and ep.running
    # a later waypoint under the body does not count while an earlier one is the goal
    ep = episode([Waypoint(5.0, 5.0, 0.5), Waypoint(1.0, 0.0, 0.5)])
    ep.update(0.1, at(0.5), None, False)
    assert ep.state(0.1).waypoint == 0 and ep.running


def test_timeout_at_the_limit_and_frozen_after():
    ep = episode(time_limit=2.0)
    ep.update(1.99, at(0.1), None, False)
    assert ep.running
    ep.update(2.0 - 0.5e-9, at(0.2), None, False)  # step_count * dt a hair below the limit counts as the limit
    state = ep.state(2.0)
    assert state.status is EpisodeStatus.TIMEOUT and state.time == 2.0 - 0.5e-9
    ep.update(2.5, at(5.0), (5.0, 0.0), True)  # nothing changes once done, not even a contact
    assert ep.state(2.5) == state


def test_just_before_the_limit_still_runs():
    ep = episode(time_limit=2.0)
    ep.update(2.0 - 2e-9, at(0.1), None, False)
    assert ep.running
    ep.update(2.0, at(0.1), None, False)
    assert ep.state(2.0).status is EpisodeStatus.TIMEOUT and ep.state(9.0).time == 2.0


def test_a_contact_is_a_collision_with_its_time_and_place_and_ends_the_path():
    ep = episode()
    ep.update(1.5, at(3.0, 4.0), (3.5, 4.1), False)  # not a path sample, but the episode's last step
    state = ep.state(2.0)
    assert state.status is EpisodeStatus.COLLISION and state.collision == Collision(1.5, 3.5, 4.1)
    assert state.time == 1.5 and state.min_clearance == 0.0
    assert state.path_length == 5.0  # the chord from (0, 0) to (3, 4)


def test_a_contact_wins_over_reaching_the_goal_in_the_same_step():
    ep = episode([Waypoint(2.0, 0.0, 0.5)])
    ep.update(1.0, at(2.0), (2.7, 0.0), False)  # the goal is under the body, and so is an obstacle
    assert ep.state(1.0).status is EpisodeStatus.COLLISION


def test_path_length_adds_chords_between_samples_only():
    ep = episode()
    ep.update(0.01, at(3.0, 0.0), None, False)
    ep.update(0.02, at(3.0, 4.0), None, True)  # one chord from the last sample (0, 0): 5 m, not 3 + 4
    assert ep.state(0.02).path_length == 5.0
    ep.update(0.03, at(6.0, 8.0), None, True)
    assert ep.state(0.03).path_length == 10.0


def test_min_clearance_is_the_minimum_over_the_steps():
    ep = episode(cylinders=[Cylinder(5.0, 0.0, 0.5)])  # its nearest point at x = 4.5, on the body's axis
    assert ep.state(0.0).min_clearance == pytest.approx(4.5 - 0.75, abs=1e-12)
    for t, x, expected in [(0.1, 2.0, 1.75), (0.2, 1.0, 1.75), (0.3, 1.5, 1.75), (0.4, 2.5, 1.25), (0.5, 0.0, 1.25)]:
        ep.update(t, at(x), None, False)
        assert ep.state(t).min_clearance == pytest.approx(expected, abs=1e-12), x


def test_min_clearance_along_a_row_of_cylinders_far_beyond_the_near_set():
    # cylinders of radius 0.1 every 2 m at y = 1.0, and one at (30, -0.6): driving along y = 0, the body's side at
    # y = 0.25 passes each row cylinder 1.0 - 0.1 - 0.25 = 0.65 m off; the last one, 0.6 - 0.1 - 0.25 = 0.25 m off,
    # lies 30 m from the start, far beyond the cylinders measured there (the near set is chosen anew on the way)
    row = [Cylinder(2.0 * k, 1.0, 0.1) for k in range(1, 15)]
    ep = episode(cylinders=[*row, Cylinder(30.0, -0.6, 0.1)])
    for step in range(1, 281):  # 0.1 m per step to x = 28
        ep.update(0.01 * step, at(0.1 * step), None, False)
    assert ep.state(2.8).min_clearance == pytest.approx(0.65, abs=1e-12)
    for step in range(281, 321):  # on to x = 32: the body's front passes the last cylinder
        ep.update(0.01 * step, at(0.1 * step), None, False)
    assert ep.state(3.2).min_clearance == pytest.approx(0.25, abs=1e-12)


def test_no_obstacles_no_clearance():
    ep = episode()
    ep.update(0.1, at(1.0), None, True)
    assert ep.state(0.1).min_clearance == math.inf


def test_an_episode_needs_a_waypoint():
    with pytest.raises(ValueError, match='waypoint'):
        episode(waypoints=())


def test_body_reach_and_pose_change_bound():
    assert body_reach(BOX_CAR) == pytest.approx(math.hypot(0.75, 0.25))  # the front corners
    assert pose_change_bound(ORIGIN, Pose2D(3.0, 4.0, math.pi / 2), 2.0) == pytest.approx(5.0 + math.pi)
    # from yaw 3 to -3 the body turns by 2 pi - 6 (~0.28 rad), not 6 rad
    assert pose_change_bound(Pose2D(0.0, 0.0, 3.0), Pose2D(0.0, 0.0, -3.0), 1.0) == pytest.approx(2 * math.pi - 6.0)
