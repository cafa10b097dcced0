"""The laser: ranges against geometry (wall, box, cylinder, map walls), misses, noise, seeds, own body."""

import math

import numpy as np
import pytest
from sim_worlds import make_sim, wall

import vphmpc_sim.laser as laser_module
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.laser import LaserConfig
from vphmpc_sim.scenario import load_scenario
from vphmpc_sim.simulator import Simulator
from vphmpc_sim.world_mesh import CYLINDER_TOLERANCE

LASER_X = load_vehicle('manta').laser_x  # [m] the laser sits this far ahead of base_link
EXACT = 1e-6  # [m] boxes are meshed exactly


def ray_to_wall(angles, x_face):
    """Range along each beam (from the laser at (LASER_X, 0), heading 0) to the line x = x_face."""
    with np.errstate(divide='ignore'):
        r = (x_face - LASER_X) / np.cos(angles)
    return np.where(np.cos(angles) > 1e-9, r, np.inf)


def test_181_beams_one_degree_apart_over_180_degrees():
    laser = LaserConfig()
    assert laser.angles().shape == (181,)
    assert laser.angles()[0] == pytest.approx(-math.pi / 2) and laser.angles()[-1] == pytest.approx(math.pi / 2)
    assert laser.angle_increment == pytest.approx(math.radians(1.0))


def test_wall_ahead_box_right_cylinder_left_match_geometry():
    obstacles = [
        wall(10.75, -3.0, 10.75, 3.0),  # face at x = 10.65
        {'type': 'box', 'x': LASER_X, 'y': -4.0, 'size_x': 2.0, 'size_y': 1.0},  # face at y = -3.5
        {'type': 'cylinder', 'x': LASER_X, 'y': 5.0, 'radius': 0.5},
    ]  # nearest at y = 4.5
    with make_sim(obstacles) as sim:
        ranges = sim.scan()
    angles = sim.config.laser.angles()
    on_wall = np.abs(np.tan(angles)) * (10.65 - LASER_X) < 3.0 - 0.05  # beams that meet the wall's face
    assert np.allclose(ranges[on_wall], ray_to_wall(angles[on_wall], 10.65), atol=EXACT)
    assert ranges[0] == pytest.approx(3.5, abs=EXACT)  # -90 deg: the box
    assert ranges[180] == pytest.approx(4.5, abs=CYLINDER_TOLERANCE)  # +90 deg: the cylinder
    assert np.isposinf(ranges[150])  # +60 deg: nothing there


def test_empty_world_is_all_misses_the_body_never_appears():
    with make_sim() as sim:
        assert np.all(np.isposinf(sim.scan()))
        sim.step(50)
        assert np.all(np.isposinf(sim.scan()))


def test_beyond_range_max_is_a_miss_and_too_close_is_minus_inf():
    far = [wall(30.0, -2.0, 30.0, 2.0)]
    with make_sim(far, laser={'range_max': 20.0}) as sim:
        assert np.isposinf(sim.scan()[90])
    near = [wall(LASER_X + 0.15, -1.0, LASER_X + 0.15, 1.0)]  # face 0.05 m ahead of the laser
    with make_sim(near, laser={'range_min': 0.1}) as sim:
        assert np.isneginf(sim.scan()[90])


def test_short_rays_bounded_by_the_world_give_the_same_scan(monkeypatch):
    obstacles = [{'type': 'cylinder', 'x': 6.0 + 3 * k, 'y': 2.0 * (k % 3 - 1), 'radius': 0.4} for k in range(8)]
    with make_sim(obstacles) as sim:
        short = sim.scan()
    monkeypatch.setattr(laser_module, 'RAY_MARGIN', 1e6)  # rays of the full range_max
    with make_sim(obstacles) as sim:
        full = sim.scan()
    assert np.array_equal(np.isfinite(short), np.isfinite(full)) and np.isfinite(short).sum() > 10
    assert np.allclose(short[np.isfinite(short)], full[np.isfinite(full)], atol=1e-6)


def test_noise_is_gaussian_with_the_configured_deviation_and_seeded():
    sigma = 0.05
    obstacles = [wall(5.75, -20.0, 5.75, 20.0)]
    with make_sim(obstacles, noise_std=sigma, seed=3) as sim:
        scans = np.array([sim.scan() for _ in range(20)])
    angles = sim.config.laser.angles()
    truth = ray_to_wall(angles, 5.65)
    hit = np.abs(np.tan(angles)) * (5.65 - LASER_X) < 20.0 - 0.05  # beams that meet the wall's face
    residuals = (scans[:, hit] - truth[hit]).ravel()
    assert abs(residuals.mean()) < 4 * sigma / math.sqrt(residuals.size)
    assert residuals.std() == pytest.approx(sigma, rel=0.1)  # n > 2000 samples: std of the std ~1.5 %
    with make_sim(obstacles, noise_std=sigma, seed=3) as again, make_sim(obstacles, noise_std=sigma, seed=4) as other:
        assert np.array_equal(again.scan(), scans[0])
        assert not np.array_equal(other.scan(), scans[0])


def test_map_walls_appear_where_the_map_says():
    # office map (config/scenarios/maps/office.yaml): from base_link (2, 2.5) heading +x the laser at x = 2.75 sees
    # through the door at x = 8 (y = 2.0..3.5) the cabinet at x = 11; to the right the outer wall's inner face at
    # y = 0.2, to the left the one at y = 11.8 (the map is 0.1 m per cell, walls are cell-aligned)
    scenario = load_scenario('office')
    with Simulator(scenario, load_vehicle('manta')) as sim:
        ranges = sim.scan()
    noise = 5 * sim.config.laser.noise_std  # the default noise
    assert ranges[90] == pytest.approx(11.0 - 2.75, abs=noise)
    assert ranges[0] == pytest.approx(2.5 - 0.2, abs=noise)
    assert ranges[180] == pytest.approx(11.8 - 2.5, abs=noise)
