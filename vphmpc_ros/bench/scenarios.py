"""Benchmark scenario dicts: the simulator's scenario format plus one ``benchmark`` entry of metadata.

A benchmark scenario is exactly what ``vphmpc_sim.scenario.scenario_from_dict`` reads (name, time_limit, vehicle,
start, goal, world: map and/or obstacles; lengths [m], angles [rad], time [s]) plus a ``benchmark`` mapping that the
simulator does not know and :func:`sim_scenario` strips:

- ``suite``: ``generated``, ``barn`` or ``mrpb``; ``family``: the scenario family (``forest_dense``, ``barn``, ...);
- ``reference_path_length``: L* [m], the length of the reference path from start to goal (None when there is none);
  the path-length ratio of an episode is travelled / L*;
- optional ``variant`` (free text) and ``source`` (the data file it came from).
"""

from __future__ import annotations

import copy
import math

BENCHMARK_KEY = 'benchmark'
TIME_LIMIT_BASE = 20.0  # [s] fixed part of a generated time limit
TIME_LIMIT_SPEED = 0.5  # [m/s] the reference path must be driven at least this fast on average


def time_limit_for(reference_length: float) -> float:
    """Time limit [s] of a scenario whose reference path is ``reference_length`` [m] long:
    ``TIME_LIMIT_BASE + L / TIME_LIMIT_SPEED``, rounded up to whole seconds.
    """
    if not math.isfinite(reference_length) or reference_length < 0.0:
        raise ValueError(f'time_limit_for: reference_length must be a finite length >= 0, got {reference_length!r}')
    return float(math.ceil(TIME_LIMIT_BASE + reference_length / TIME_LIMIT_SPEED))


def make_scenario(
    name: str,
    *,
    vehicle: str,
    time_limit: float,
    start: tuple[float, float, float],
    goal: tuple[float, float, float],
    suite: str,
    family: str,
    obstacles: list[dict] | None = None,
    map_path: str | None = None,
    description: str = '',
    reference_path_length: float | None = None,
    **metadata,
) -> dict:
    """Build one benchmark scenario dict. ``start`` = (x [m], y [m], yaw [rad]) of base_link, ``goal`` =
    (x [m], y [m], tolerance [m]), ``obstacles`` in the simulator's primitive format, ``map_path`` an absolute
    map_server YAML; ``metadata`` (e.g. ``variant``, ``source``) goes into the ``benchmark`` entry.
    """
    world: dict = {}
    if map_path is not None:
        world['map'] = str(map_path)
    if obstacles:
        world['obstacles'] = list(obstacles)
    scenario = {
        'name': name,
        'time_limit': float(time_limit),
        'vehicle': vehicle,
        'start': {'x': float(start[0]), 'y': float(start[1]), 'yaw': float(start[2])},
        'goal': {'x': float(goal[0]), 'y': float(goal[1]), 'tolerance': float(goal[2])},
        'world': world,
        BENCHMARK_KEY: {'suite': suite, 'family': family, 'reference_path_length': reference_path_length, **metadata},
    }
    if description:
        scenario['description'] = description
    return scenario


def sim_scenario(scenario: dict) -> dict:
    """The scenario as the simulator reads it: a deep copy without the ``benchmark`` entry."""
    return copy.deepcopy({k: v for k, v in scenario.items() if k != BENCHMARK_KEY})


def reference_length(scenario: dict) -> float | None:
    """L* [m] of a benchmark scenario, or None when it has none."""
    value = scenario.get(BENCHMARK_KEY, {}).get('reference_path_length')
    return None if value is None else float(value)
