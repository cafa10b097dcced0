"""Small worlds for the simulator's unit tests (not a test module: shared helpers)."""

from __future__ import annotations

import numpy as np

from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.laser import LaserConfig
from vphmpc_sim.scenario import Scenario, scenario_from_dict
from vphmpc_sim.simulator import SimConfig, Simulator


def make_scenario(
    obstacles=(),
    vehicle='manta',
    start=(0.0, 0.0, 0.0),
    goal=(1000.0, 0.0, 1.0),
    waypoints=None,
    time_limit=100.0,
    check_vehicle=True,
) -> Scenario:
    """A scenario built in code: ``start`` (x, y, yaw), ``goal`` or ``waypoints`` as (x, y, tolerance);
    ``check_vehicle`` as :func:`~vphmpc_sim.scenario.scenario_from_dict`'s.
    """
    data = {
        'name': 'test',
        'time_limit': time_limit,
        'vehicle': vehicle,
        'start': {'x': start[0], 'y': start[1], 'yaw': start[2]},
        'world': {'obstacles': list(obstacles)},
    }
    if waypoints is None:
        data['goal'] = {'x': goal[0], 'y': goal[1], 'tolerance': goal[2]}
    else:
        data['waypoints'] = [{'x': x, 'y': y, 'tolerance': t} for x, y, t in waypoints]
    return scenario_from_dict(data, check_vehicle=check_vehicle)


def make_sim(
    obstacles=(),
    vehicle='manta',
    start=(0.0, 0.0, 0.0),
    goal=(1000.0, 0.0, 1.0),
    waypoints=None,
    time_limit=100.0,
    noise_std=0.0,
    seed=0,
    params=None,
    **config,
) -> Simulator:
    """A simulator on a scenario built in code (:func:`make_scenario`); ``params`` overrides the loaded
    VehicleParams.
    """
    laser = LaserConfig(noise_std=noise_std, **config.pop('laser', {}))
    return Simulator(
        make_scenario(obstacles, vehicle, start, goal, waypoints, time_limit),
        params or load_vehicle(vehicle),
        SimConfig(laser=laser, **config),
        np.random.default_rng(seed),
    )


def wall(x1, y1, x2, y2, thickness=0.2):
    """A wall obstacle entry."""
    return {'type': 'wall', 'x1': x1, 'y1': y1, 'x2': x2, 'y2': y2, 'thickness': thickness}
