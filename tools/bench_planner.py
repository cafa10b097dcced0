#!/usr/bin/env python3
"""Benchmark of the local planner (``vphmpc_ros/core/local_planner.py``, beyond the paper): the time of one plan
(:func:`plan_path`) and of one scan's map update (:meth:`SubgoalGuard.observe`) on the seen maps of BARN and
built-in worlds.

No simulator and no ROS: each world is rasterised (``vphmpc_ros.bench.rasterize``, 0.05 m cells), a 181-beam 180°
laser is ray-cast on that raster from the laser's pose, and the UGV "drives" its own plans: from the start it
plans to the goal, moves ``--step`` metres along the plan (heading along it), takes the next scan, plans again,
until it is within 0.5 m of the goal, no plan is found, or ``--max-plans``. So every plan is made on a map as
the UGV would have seen it at that place, growing as in an episode; the planner's parameters are vph_node's
(``config/vph.yaml``'s ``planner_clearance``, the vehicle's half width, the lookahead 3 r_min).

Prints, per suite, p50 / p99 / max of the plan time and of the map update per scan [ms] (wall clock and thread CPU
time; CPU time leaves out the waits for a core on a shared machine), the plans' crop and graph sizes, and the
worlds whose walk ended without reaching the goal. Asserts nothing. Usage:

    .venv/bin/python tools/bench_planner.py [--barn 50] [--builtin-seed 0] [--families u_dead_end ...]
        [--step 0.5] [--max-plans 60]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import yaml

from vphmpc_ros.bench.barn import barn_dir
from vphmpc_ros.bench.rasterize import parse_scenario, rasterize
from vphmpc_ros.bench.suites import barn_suite, builtin_suite
from vphmpc_ros.core import local_planner
from vphmpc_ros.core.local_planner import PlannerParams, SubgoalGuard, plan_path
from vphmpc_ros.core.paths import config_dir
from vphmpc_ros.core.vehicle import load_vehicle

BEAMS = 181  # [-] the paper's laser (section IV), -90°..+90°
CAST_RANGE = 6.0  # [m] beams are cast this far (the seen map uses 5 m: free_range); farther: no return (+inf)
CAST_STEP = 0.02  # [m] ray-marching step on the 0.05 m raster
GOAL_REACHED = 0.5  # [m] the walk ends this near the goal


def planner_params(vehicle) -> PlannerParams:
    """vph_node's local planner settings for ``vehicle`` (as ``vph_node.subgoal_guard``, from config/vph.yaml)."""
    values = yaml.safe_load((config_dir() / 'vph.yaml').read_text())['vph_node']['ros__parameters']
    r_min = vehicle.wheelbase / math.tan(vehicle.max_steering_angle)  # [m] eq. (1) at full lock
    return PlannerParams(
        inflation=0.5 * vehicle.body_width + float(values.get('planner_clearance', 0.05)),
        lookahead=float(values.get('planner_lookahead', 0.0)) or 3.0 * r_min,
        avoid_radius=float(values.get('stuck_obstacle_radius', 0.3)),
    )


def cast(blocked: np.ndarray, origin, resolution: float, pose, angles: np.ndarray) -> np.ndarray:
    """Ranges (n,) [m] of beams ``angles`` (n,) [rad, laser frame] from the laser ``pose`` (x, y, θ) on the raster
    ``blocked`` (H, W) bool, ``[iy, ix]``, cell (0, 0)'s corner at ``origin`` (x, y) [m], axis-aligned; +inf without
    a blocked cell within :data:`CAST_RANGE`; off the raster counts as blocked (the generated worlds are walled).
    """
    steps = np.arange(CAST_STEP, CAST_RANGE, CAST_STEP)  # [m]
    a = pose[2] + angles
    px = pose[0] + steps[None, :] * np.cos(a)[:, None]
    py = pose[1] + steps[None, :] * np.sin(a)[:, None]
    ix = np.floor((px - origin[0]) / resolution).astype(int)
    iy = np.floor((py - origin[1]) / resolution).astype(int)
    h, w = blocked.shape
    outside = (ix < 0) | (ix >= w) | (iy < 0) | (iy >= h)
    hit = outside | blocked[np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)]
    first = np.argmax(hit, axis=1)
    return np.where(hit.any(axis=1), steps[first], np.inf)


def walk(scenario: dict, step: float, max_plans: int, stats: dict) -> bool:
    """Drive ``scenario``'s world on the planner's own plans (module docstring), timing into ``stats``; True when
    the walk came within :data:`GOAL_REACHED` of the goal.
    """
    parsed = parse_scenario(scenario)
    if parsed.world.grid is not None and parsed.world.grid.origin.yaw != 0.0:
        raise ValueError(f'{parsed.name}: a rotated map; this benchmark ray-casts axis-aligned rasters only')
    grid = rasterize(parsed)
    vehicle = load_vehicle(parsed.vehicle)
    params = planner_params(vehicle)
    guard = SubgoalGuard(params, -vehicle.body_rear_overhang, vehicle.body_length - vehicle.body_rear_overhang)
    angles = np.linspace(-0.5 * math.pi, 0.5 * math.pi, BEAMS)
    goal = (parsed.goal.x, parsed.goal.y)
    x, y, yaw = parsed.start.x, parsed.start.y, parsed.start.yaw
    origin = (grid.origin.x, grid.origin.y)
    for _ in range(max_plans):
        laser = (x + vehicle.laser_x * math.cos(yaw), y + vehicle.laser_x * math.sin(yaw), yaw)
        ranges = cast(grid.blocked, origin, grid.resolution, laser, angles)
        for _scan in range(local_planner.FREE_EVERY):  # the scans between two plans: each kind of update
            wall, cpu = time.perf_counter(), time.thread_time()
            guard.observe(ranges, angles, laser, (x, y, yaw))
            stats['observe'].append((time.perf_counter() - wall, time.thread_time() - cpu))
        wall, cpu = time.perf_counter(), time.thread_time()
        plan = plan_path(guard.map, (x, y), goal, params)
        stats['plan'].append((time.perf_counter() - wall, time.thread_time() - cpu))
        if plan is None:
            return False
        stats['cells'].append(getattr(plan, 'nodes', 0))
        path = plan.path
        along = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))))
        k = int(np.searchsorted(along, step))
        if k >= len(path) - 1:
            x, y = path[-1]
        else:
            yaw = math.atan2(path[k + 1, 1] - path[k - 1, 1], path[k + 1, 0] - path[k - 1, 0]) if k > 0 else yaw
            x, y = path[k]
        if math.hypot(goal[0] - x, goal[1] - y) <= GOAL_REACHED:
            return True
    return False


def percentiles(samples) -> str:
    """p50 / p99 / max [ms] of (wall, cpu) samples [s], wall then cpu."""
    a = np.asarray(samples, dtype=float).reshape(-1, 2) * 1e3
    wall, cpu = a[:, 0], a[:, 1]
    return (
        f'wall p50 {np.percentile(wall, 50):6.2f}  p99 {np.percentile(wall, 99):6.2f}  max {wall.max():6.2f} | '
        f'cpu p50 {np.percentile(cpu, 50):6.2f}  p99 {np.percentile(cpu, 99):6.2f}  max {cpu.max():6.2f} ms'
    )


def main(argv: list[str] | None = None) -> int:
    """Walk the worlds of the chosen suites and print the timings (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--barn', type=int, default=50, help='the first BARN worlds of the bench (0: none)')
    parser.add_argument('--builtin-seed', type=int, default=0, help='seed of the built-in suite')
    parser.add_argument('--families', nargs='*', default=None, help='built-in families (default: all; none: skip)')
    parser.add_argument('--step', type=float, default=0.5, help='[m] advance along each plan')
    parser.add_argument('--max-plans', type=int, default=60, help='plans per world at most')
    args = parser.parse_args(argv)
    suites = []
    if args.families is None or args.families:
        scenarios = builtin_suite(args.builtin_seed).scenarios
        if args.families:
            scenarios = tuple(s for s in scenarios if any(str(s['name']).startswith(f) for f in args.families))
        suites.append((f'builtin seed {args.builtin_seed}', scenarios))
    if args.barn > 0:
        suites.append((f'barn {args.barn}', barn_suite(barn_dir(), 'barn', args.barn).scenarios))
    for label, scenarios in suites:
        stats: dict = {'plan': [], 'observe': [], 'cells': []}
        unfinished = [s['name'] for s in scenarios if not walk(s, args.step, args.max_plans, stats)]
        print(f'{label}: {len(scenarios)} worlds, {len(stats["plan"])} plans')
        print(f'  plan        {percentiles(stats["plan"])}')
        print(f'  map update  {percentiles(stats["observe"])}')
        if any(stats['cells']):
            cells = np.asarray(stats['cells'])
            print(f'  graph nodes p50 {np.percentile(cells, 50):.0f}  max {cells.max()}')
        print(f'  walks not at the goal ({len(unfinished)}): {" ".join(unfinished) or "-"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
