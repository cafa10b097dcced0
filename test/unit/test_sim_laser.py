"""The laser: ranges against geometry (wall, box, cylinder, map walls), misses, noise, seeds, own body."""

import math

import numpy as np
import pytest
from sim_worlds import make_sim, wall

import vphmpc_sim.laser as laser_module
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.geometry import Pose2D
from vphmpc_sim.laser import (
    MIN_BEAM_LENGTH,
    LaserConfig,
    beam_lengths,
    beam_segments,
    laser_origin,
    rep117_ranges,
)
from vphmpc_sim.scenario import load_scenario
from vphmpc_sim.simulator import SimConfig, Simulator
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


# --- the laser model's pieces, without PyBullet --------------------------------------------------------------

# east, north, west, south and a 3-4-5 diagonal: exact directions
COS = np.array([1.0, 0.0, -1.0, 0.0, 0.6])
SIN = np.array([0.0, 1.0, 0.0, -1.0, 0.8])


def test_beams_end_where_they_leave_the_grown_bounding_box():
    # obstacles within x in [-1, 4], y in [-1, 2]; grown by 1 m: x in [-2, 5], y in [-2, 3]
    extent = (-1.0, -1.0, 4.0, 2.0)
    lengths = beam_lengths(Pose2D(0.0, 0.0), COS, SIN, extent, 80.0, margin=1.0)
    # the diagonal leaves the y slab first: 3 / 0.8 = 3.75 (the x slab only at 5 / 0.6 = 8.3)
    assert lengths == pytest.approx([5.0, 3.0, 2.0, 2.0, 3.75])
    assert beam_lengths(Pose2D(0.0, 0.0), COS, SIN, extent, 2.5, margin=1.0) == pytest.approx([2.5, 2.5, 2.0, 2.0, 2.5])


def test_beams_pointing_away_from_the_obstacles_get_a_stub_and_no_obstacles_the_full_range():
    extent = (-1.0, -1.0, 4.0, 2.0)
    # from x = 10, east of the box: the east beam leaves the grown box behind its start, the west one at x = -2
    lengths = beam_lengths(Pose2D(10.0, 0.0), COS[[0, 2]], SIN[[0, 2]], extent, 80.0, margin=1.0)
    assert lengths == pytest.approx([MIN_BEAM_LENGTH, 12.0])
    assert np.array_equal(beam_lengths(Pose2D(0.0, 0.0), COS, SIN, None, 80.0, margin=1.0), np.full(5, 80.0))


def test_beam_segments_are_horizontal_at_the_mount_height():
    starts, ends = beam_segments(Pose2D(1.0, 2.0, 0.3), COS, SIN, np.array([1.0, 2.0, 3.0, 4.0, 5.0]), z=0.25)
    assert starts.shape == ends.shape == (5, 3)
    assert np.array_equal(starts, np.tile([1.0, 2.0, 0.25], (5, 1)))
    assert ends == pytest.approx(np.array([[2, 2, 0.25], [1, 4, 0.25], [-2, 2, 0.25], [1, -2, 0.25], [4, 6, 0.25]]))


def test_laser_origin_is_mount_x_ahead_along_the_heading():
    origin = laser_origin(Pose2D(1.0, 2.0, math.pi / 2), 0.75)
    assert (origin.x, origin.y, origin.yaw) == pytest.approx((1.0, 2.75, math.pi / 2))


def test_rep117_values_misses_too_close_and_clipping():
    true = np.array([1.0, math.inf, 0.05, 79.99, 5.0])
    noise = np.array([0.1, 0.1, 0.1, 0.1, -6.0])
    ranges = rep117_ranges(true, noise, range_min=0.1, range_max=80.0)
    # a miss stays +inf; a true range below range_min is -inf though the noise lifts it to 0.15; noisy ranges
    # are clipped into [range_min, range_max]
    assert ranges[0] == pytest.approx(1.1) and np.isposinf(ranges[1]) and np.isneginf(ranges[2])
    assert ranges[3] == 80.0 and ranges[4] == 0.1
    assert np.array_equal(rep117_ranges(np.array([2.0, math.inf]), 0.0, 0.0, 80.0), [2.0, math.inf])


@pytest.mark.parametrize(
    'fields',
    [
        {'num_beams': 0},
        {'fov': 0.0},
        {'fov': 7.0},
        {'range_min': 5.0, 'range_max': 5.0},
        {'rate': 0.0},
        {'noise_std': -0.1},
    ],
)
def test_bad_laser_configurations_are_rejected(fields):
    with pytest.raises(ValueError, match='laser'):
        LaserConfig(**fields)


def test_the_laser_period_must_be_whole_physics_steps():
    with pytest.raises(ValueError, match='whole number of physics steps'):
        SimConfig(laser=LaserConfig(rate=7.0))  # 1/7 s is not a multiple of 10 ms
    assert SimConfig(laser=LaserConfig(rate=25.0)).steps_per_scan == 4
