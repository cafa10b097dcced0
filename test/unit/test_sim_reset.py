"""New episodes without a new simulator (vphmpc_sim/simulator.py): Simulator.reset (same world, the current or a
given start) and Simulator.load (another scenario; the static world kept when its obstacles are the same). An
episode begun either way must be the same, bit for bit, as that episode in a fresh Simulator; a refused one must
leave the running episode as it was."""

import math

import numpy as np
import pybullet
import pytest
from sim_worlds import make_scenario, make_sim, wall

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.episode import EpisodeStatus
from vphmpc_sim.geometry import Pose2D
from vphmpc_sim.laser import LaserConfig
from vphmpc_sim.scenario import ScenarioError
from vphmpc_sim.simulator import SimConfig, Simulator

MANTA = load_vehicle('manta')
NOISY = SimConfig(laser=LaserConfig(noise_std=0.02))  # noise: the laser's generator must restart too
OBSTACLES = [wall(6.0, -3.0, 6.0, 3.0), {'type': 'cylinder', 'x': 3.0, 'y': 1.5, 'radius': 0.4}]
SEED = 7


def scan_driven(sim, cycles):
    """``cycles`` laser periods under a controller steering away from the nearer side (every command depends on
    the scans) -> (scans (cycles, beams), trajectory rows, episode state at the end).
    """
    scans = []
    for _ in range(cycles):
        ranges = sim.scan()
        scans.append(ranges)
        seen = np.where(np.isfinite(ranges), ranges, 80.0)
        sim.command(DriveCommand(1.0, 0.3 * math.tanh(seen[:90].min() - seen[91:].min())))
        sim.advance_scan_period()
    return np.array(scans), np.array(sim.trajectory), sim.episode


def fresh(scenario, cycles):
    with Simulator(scenario, MANTA, NOISY, np.random.default_rng(SEED)) as sim:
        return scan_driven(sim, cycles)


def assert_same_episode(a, b):
    scans_a, trajectory_a, episode_a = a
    scans_b, trajectory_b, episode_b = b
    assert np.array_equal(scans_a, scans_b) and np.array_equal(trajectory_a, trajectory_b)
    assert episode_a == episode_b


def test_an_episode_after_a_collision_and_a_reset_is_the_fresh_episode_bit_for_bit():
    scenario = make_scenario(OBSTACLES)
    expected = fresh(scenario, 80)
    with Simulator(scenario, MANTA, NOISY, np.random.default_rng(SEED)) as sim:
        sim.command(DriveCommand(1.5, 0.0))  # straight into the wall: the body rests against it, in contact
        while sim.episode.status is EpisodeStatus.RUNNING:
            sim.advance_scan_period()
        assert sim.episode.status is EpisodeStatus.COLLISION
        sim.reset(np.random.default_rng(SEED))
        assert_same_episode(scan_driven(sim, 80), expected)


def test_a_reset_restarts_time_actuators_counters_and_bookkeeping():
    with make_sim(OBSTACLES) as sim:
        sim.command(DriveCommand(math.nan, 0.0))
        sim.command(DriveCommand(99.0, 0.2))  # saturated
        sim.advance(2.0)
        assert sim.pose.x > 0.5 and sim.commands_ignored == 1 and sim.commands_saturated == 1
        sim.command(DriveCommand(1.0, 0.0))  # still pending at the reset: it must not act afterwards
        sim.reset()
        assert sim.time == 0.0 and sim.step_count == 0
        assert (sim.commands_ignored, sim.commands_saturated) == (0, 0)
        assert (sim.pose.x, sim.pose.y, sim.pose.yaw) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
        episode = sim.episode
        assert episode.status is EpisodeStatus.RUNNING and episode.path_length == 0.0 and episode.waypoint == 0
        assert len(sim.trajectory) == 1 and sim.trajectory[0][4:] == (0.0, 0.0)  # at rest, wheels straight
        sim.advance(1.0)  # nothing commanded since the reset: it stays where it was put
        assert abs(sim.pose.x) < 1e-3 and sim.state().v_x == pytest.approx(0.0, abs=1e-3)


def test_a_reset_to_a_pose_is_a_fresh_simulator_started_there_and_later_resets_return_there():
    pose = Pose2D(1.0, -1.0, 0.4)
    expected = fresh(make_scenario(OBSTACLES, start=(pose.x, pose.y, pose.yaw)), 40)
    with Simulator(make_scenario(OBSTACLES), MANTA, NOISY, np.random.default_rng(SEED)) as sim:
        scan_driven(sim, 10)
        sim.reset(np.random.default_rng(SEED), pose)
        assert sim.start == pose
        assert_same_episode(scan_driven(sim, 40), expected)
        sim.reset(np.random.default_rng(SEED))  # the current episode's start, not the scenario's
        assert_same_episode(scan_driven(sim, 40), expected)


def test_a_reset_into_an_obstacle_is_refused_and_the_episode_goes_on_unchanged():
    scenario = make_scenario(OBSTACLES)
    with Simulator(scenario, MANTA, NOISY, np.random.default_rng(SEED)) as uninterrupted:
        expected = scan_driven(uninterrupted, 40)
    with Simulator(scenario, MANTA, NOISY, np.random.default_rng(SEED)) as sim:
        scan_driven(sim, 20)
        # base_link 0.3 m before the wall's face (x = 5.9): the body reaches 0.75 m ahead, into the wall
        with pytest.raises(ScenarioError, match=r'\(5\.6, 0\.0, 0\.0\).*touches an obstacle'):
            sim.reset(np.random.default_rng(SEED), Pose2D(5.6, 0.0, 0.0))
        assert sim.start == scenario.start and sim.time == pytest.approx(20 * 0.05)
        scans, trajectory, episode = scan_driven(sim, 20)
    assert (
        np.array_equal(scans, expected[0][20:]) and np.array_equal(trajectory, expected[1]) and episode == expected[2]
    )


def test_loading_a_scenario_of_the_same_obstacles_keeps_the_world_and_equals_a_fresh_simulator():
    other = make_scenario(OBSTACLES, start=(0.0, 2.0, -0.3), goal=(10.0, 2.0, 0.5))
    expected = fresh(other, 60)
    with Simulator(make_scenario(OBSTACLES), MANTA, NOISY, np.random.default_rng(SEED)) as sim:
        world = sim.world
        scan_driven(sim, 30)
        assert sim.load(other, MANTA, np.random.default_rng(SEED)) is True
        assert sim.world is world and sim.scenario is other and sim.current_goal.y == 2.0
        assert_same_episode(scan_driven(sim, 60), expected)


def test_loading_a_scenario_of_other_obstacles_builds_its_world_and_equals_a_fresh_simulator():
    f1tenth = load_vehicle('f1tenth')
    other = make_scenario([wall(8.0, -3.0, 8.0, 3.0)], vehicle='f1tenth')
    with Simulator(other, f1tenth, NOISY, np.random.default_rng(SEED)) as sim:
        expected = scan_driven(sim, 60)
    with Simulator(make_scenario(OBSTACLES), MANTA, NOISY, np.random.default_rng(SEED)) as sim:
        old = sim.world
        scan_driven(sim, 30)
        assert sim.load(other, f1tenth, np.random.default_rng(SEED)) is False
        assert old.client == -1 and sim.world is not old and sim.vehicle is f1tenth
        ahead = sim.laser.true_ranges(sim.laser.origin(sim.pose))[90]
        assert ahead == pytest.approx(7.9 - f1tenth.laser_x, abs=1e-6)  # the new wall's face, x = 7.9
        assert_same_episode(scan_driven(sim, 60), expected)


def test_a_refused_load_leaves_the_running_episode_in_its_world():
    scenario = make_scenario(OBSTACLES)
    with Simulator(scenario, MANTA, NOISY, np.random.default_rng(SEED)) as uninterrupted:
        expected = scan_driven(uninterrupted, 40)
    blocked = make_scenario(
        [wall(0.3, -2.0, 0.3, 2.0)], check_vehicle=False
    )  # a wall across the start: the body overlaps it
    with Simulator(scenario, MANTA, NOISY, np.random.default_rng(SEED)) as sim:
        world, bodies = sim.world, pybullet.getNumBodies(physicsClientId=sim.world.client)
        scan_driven(sim, 20)
        with pytest.raises(ScenarioError, match="field 'start'"):
            sim.load(blocked, MANTA, np.random.default_rng(SEED))
        assert sim.world is world and sim.scenario is scenario and sim.time == pytest.approx(20 * 0.05)
        assert pybullet.getNumBodies(physicsClientId=world.client) == bodies
        scans, trajectory, episode = scan_driven(sim, 20)
    assert (
        np.array_equal(scans, expected[0][20:]) and np.array_equal(trajectory, expected[1]) and episode == expected[2]
    )
