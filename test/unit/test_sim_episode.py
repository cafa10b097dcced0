"""Episode logic: collision, reaching the goal, waypoints in order, timeout, clearance, path length, and
lock-step determinism."""

import math

import numpy as np
import pytest
from sim_worlds import make_sim, wall

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.episode import EpisodeStatus
from vphmpc_sim.geometry import box_clearance, boxes_array, cylinders_array, vehicle_footprint
from vphmpc_sim.laser import LaserConfig
from vphmpc_sim.scenario import load_scenario
from vphmpc_sim.simulator import SimConfig, Simulator

MANTA = load_vehicle('manta')
FRONT = MANTA.body_length - MANTA.body_rear_overhang  # [m] body front ahead of base_link (0.75)
RAMP = 1.0 / MANTA.max_acceleration  # [s] to reach 1 m/s
RAMP_DISTANCE = 0.5 * MANTA.max_acceleration * RAMP**2  # [m] covered while ramping to 1 m/s


def time_to_travel(distance):
    """Time [s] to cover ``distance`` [m] from rest with the 1 m/s^2 ramp to 1 m/s, then 1 m/s."""
    return RAMP + (distance - RAMP_DISTANCE) / 1.0


def drive_until_done(sim, command, limit):
    sim.command(command)
    while not sim.episode.done and sim.time < limit:
        sim.advance_scan_period()
    return sim.episode


def test_driving_into_a_wall_is_a_collision_at_the_contact_time_and_place():
    with make_sim([wall(5.0, -2.0, 5.0, 2.0)]) as sim:  # face at x = 4.9
        episode = drive_until_done(sim, DriveCommand(1.0, 0.0), 20.0)
    assert episode.status is EpisodeStatus.COLLISION
    assert episode.collision.time == pytest.approx(time_to_travel(4.9 - FRONT), abs=0.05)
    assert episode.collision.x == pytest.approx(4.9, abs=0.02) and abs(episode.collision.y) < MANTA.half_width + 0.01
    assert episode.min_clearance == 0.0 and episode.time == episode.collision.time


def test_reaching_the_goal_ends_the_episode_when_the_body_is_within_tolerance():
    with make_sim(goal=(10.0, 0.0, 1.0)) as sim:
        episode = drive_until_done(sim, DriveCommand(1.0, 0.0), 20.0)
    assert episode.status is EpisodeStatus.REACHED
    # the body's front comes within 1 m of (10, 0) when base_link is at x = 9 - 0.75; checked each physics step
    assert episode.time == pytest.approx(time_to_travel(9.0 - FRONT), abs=0.02)
    assert episode.path_length == pytest.approx(9.0 - FRONT, abs=0.02)


def test_waypoints_are_reached_in_order():
    with make_sim(waypoints=[(4.0, 3.0, 0.5), (8.0, 0.0, 0.5)]) as sim:
        episode = drive_until_done(sim, DriveCommand(1.0, 0.0), 12.0)  # straight on: never near (4, 3)
        assert episode.status is EpisodeStatus.RUNNING and episode.waypoint == 0
    with make_sim(waypoints=[(4.0, 0.0, 0.5), (8.0, 0.0, 0.5)]) as sim:
        sim.command(DriveCommand(1.0, 0.0))
        sim.advance(time_to_travel(3.5 - FRONT) + 0.05)
        assert sim.episode.waypoint == 1 and sim.current_goal.x == 8.0
        episode = drive_until_done(sim, DriveCommand(1.0, 0.0), 20.0)
    assert episode.status is EpisodeStatus.REACHED and episode.waypoint == 1
    assert episode.time == pytest.approx(time_to_travel(7.5 - FRONT), abs=0.02)


def test_a_vehicle_at_rest_travels_no_path():
    with make_sim() as sim:
        sim.advance(10.0)
        assert sim.episode.path_length < 1e-3


def test_time_limit_ends_the_episode_as_timeout():
    with make_sim(time_limit=1.5) as sim:
        episode = drive_until_done(sim, DriveCommand(0.0, 0.0), 10.0)
    assert episode.status is EpisodeStatus.TIMEOUT and episode.time == pytest.approx(1.5)


def test_min_clearance_is_the_body_to_obstacle_distance():
    # a wall along y = 1.0 (its face at 0.9), driven past on y = 0: clearance 0.9 - body half width
    with make_sim([wall(2.0, 1.0, 6.0, 1.0)]) as sim:
        assert sim.episode.min_clearance > 0.9  # at the start the wall is ahead and to the side
        sim.command(DriveCommand(1.0, 0.0))
        sim.advance(8.0)
        episode = sim.episode
    assert episode.status is EpisodeStatus.RUNNING
    assert episode.min_clearance == pytest.approx(0.9 - MANTA.half_width, abs=0.005)


def test_min_clearance_equals_the_minimum_over_every_step():
    """The simulator skips steps on which the minimum cannot change; brute force over every step must agree."""
    obstacles = [
        wall(3.0, 1.2, 9.0, 1.2),
        {'type': 'cylinder', 'x': 6.0, 'y': -2.5, 'radius': 0.4},
        {'type': 'box', 'x': 10.0, 'y': 4.0, 'yaw': 0.7, 'size_x': 1.0, 'size_y': 3.0},
    ]
    with make_sim(obstacles) as sim:
        boxes, cylinders = boxes_array(sim.world_shapes()[0]), cylinders_array(sim.world_shapes()[1])
        brute = math.inf
        sim.command(DriveCommand(1.0, 0.25))
        for _ in range(1200):
            sim.step()
            footprint = vehicle_footprint(sim.pose, MANTA.body_length, MANTA.body_width, MANTA.body_rear_overhang)
            brute = min(brute, box_clearance(footprint, boxes, cylinders))
        assert sim.episode.status is EpisodeStatus.RUNNING
        assert sim.episode.min_clearance == pytest.approx(brute, abs=1e-12) and brute < 1.0


def test_world_shapes_are_the_scenarios_obstacles():
    scenario = load_scenario('paper_like')
    with Simulator(scenario, MANTA) as sim:
        boxes, cylinders = sim.world_shapes()
    assert len(boxes) == 4 and len(cylinders) == 4  # 3 boxes and a wall; 4 cylinders
    assert {(c.x, c.y, c.radius) for c in cylinders} >= {(13.0, -2.5, 0.8)}


def lockstep_run(seed):
    """paper_like with a scan-driven controller: steer away from the nearer side, as a lock-step loop would."""
    config = SimConfig(laser=LaserConfig(noise_std=0.02))
    with Simulator(load_scenario('paper_like'), MANTA, config, np.random.default_rng(seed)) as sim:
        for _ in range(60):  # 3 s at 20 Hz
            ranges = sim.scan()
            right, left = (
                np.nanmin(np.where(np.isfinite(ranges[:90]), ranges[:90], 80.0)),
                np.nanmin(np.where(np.isfinite(ranges[91:]), ranges[91:], 80.0)),
            )
            sim.command(DriveCommand(1.0, 0.3 * math.tanh(right - left)))
            sim.advance_scan_period()
        return np.array(sim.trajectory)


def test_same_scenario_and_seed_give_identical_trajectories():
    first, second = lockstep_run(11), lockstep_run(11)
    assert first.shape == (61, 6)
    assert np.array_equal(first, second)
    assert not np.array_equal(first, lockstep_run(12))  # the noise, hence the commands, differ
