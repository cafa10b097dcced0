"""Benchmark of the simulator core: real-time factor with a fixed command and the laser at 20 Hz, the cost of
one 181-beam scan in the forest of 200 cylinders (config/scenarios/forest.yaml), and the cost of beginning a new
episode. Prints figures, asserts nothing.

    .venv/bin/python tools/bench_sim.py [--runs 5] [--seconds 20] [--only rtf|scan|episode]

Real-time factor: per run, simulated time / wall time of ``advance_scan_period() + scan()`` over ``--seconds`` of
simulated time, driving a circle clear of every obstacle; p50 and p99 are over the runs' laser cycles (a cycle's
factor = laser period / its wall time), plus the median of the runs' overall factors, by wall time and by this
process's CPU time (which other load on the machine does not inflate). Scan cost: wall time of
``Simulator.scan()`` (one ``rayTestBatch`` plus noise) from poses spread through the forest, p50/p99 over every scan
of every run; for comparison the same rays against the 200 cylinders as separate PyBullet bodies (the naive world).

New episodes, p50 of wall time over the runs, on ``office`` (a map world) and ``forest``: ``Simulator.reset()``
(same world, the vehicle reloaded); loading the scenario as sim_node does, ``load_scenario`` (file to validated
scenario) then ``Simulator.load`` into a simulator of the same scenario (the world kept) or of another (the world
built); and a new ``Simulator`` (what a new sim_node would build after ``load_scenario``). Then the cost of the big
worlds of the benchmark suites, read from the shared benchmark data when it is there: a BARN world (cylinders) and
the MRPB ``track`` map (380 x 380 cells, the F1TENTH-track-like map): validating the scenario (for a map, merging
its cells into boxes) and building its PyBullet world.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np
import pybullet

from vphmpc_ros.bench import BenchmarkDataError, benchmarks_dir
from vphmpc_ros.bench.barn import barn_dir, load_barn_world
from vphmpc_ros.bench.scenarios import make_scenario, sim_scenario
from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.geometry import Pose2D
from vphmpc_sim.laser import beam_segments, laser_origin
from vphmpc_sim.scenario import ScenarioError, check_start_clear, load_scenario, scenario_from_dict
from vphmpc_sim.simulator import SimConfig, Simulator
from vphmpc_sim.world import PhysicsWorld

RTF_SCENARIOS = ('empty', 'paper_like', 'forest')
EPISODE_SCENARIOS = ('office', 'forest')  # a map world and the biggest primitive world
OTHER_SCENARIO = 'paper_like'  # loaded from: its world differs from both
EPISODE_DRIVE = 2.0  # [s] sim time driven before each reset or load, so that it starts from a moving vehicle
COMMAND = DriveCommand(speed=1.0, steering_angle=0.3)  # [m/s, rad] a circle of 1.9 m radius, clear of all obstacles


def percentiles(values) -> tuple[float, float]:
    """(p50, p99) of ``values``."""
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


def real_time_factor(name: str, runs: int, seconds: float) -> tuple[list[float], list[float], list[float]]:
    """Per-cycle factors, per-run factors (wall time) and per-run factors (this process's CPU time, which other
    load on the machine does not inflate) on scenario ``name``.
    """
    scenario = load_scenario(name)
    vehicle = load_vehicle(scenario.vehicle)
    period = 1.0 / SimConfig().laser.rate
    cycles, totals, cpu = [], [], []
    for run in range(runs):
        with Simulator(scenario, vehicle, SimConfig(), np.random.default_rng(run)) as sim:
            sim.command(COMMAND)
            began, began_cpu = time.perf_counter(), time.process_time()
            while sim.time < seconds:
                t0 = time.perf_counter()
                sim.advance_scan_period()
                sim.scan()
                cycles.append(period / (time.perf_counter() - t0))
            totals.append(sim.time / (time.perf_counter() - began))
            cpu.append(sim.time / (time.process_time() - began_cpu))
    return cycles, totals, cpu


def forest_poses(scenario, vehicle, count: int, rng: np.random.Generator) -> list[Pose2D]:
    """``count`` clear poses inside the forest, facing random directions."""
    poses = []
    while len(poses) < count:
        pose = Pose2D(rng.uniform(5.0, 65.0), rng.uniform(-12.0, 12.0), rng.uniform(-math.pi, math.pi))
        try:
            check_start_clear(dataclasses.replace(scenario, start=pose), vehicle)
        except ScenarioError:
            continue
        poses.append(pose)
    return poses


def scan_costs(runs: int, scans: int, ray_threads: int) -> list[float]:
    """Wall times [s] of ``Simulator.scan()`` in the forest, ``scans`` per pose, one pose per run."""
    scenario = load_scenario('forest')
    vehicle = load_vehicle(scenario.vehicle)
    costs = []
    for pose in forest_poses(scenario, vehicle, runs, np.random.default_rng(1)):
        config = SimConfig(ray_threads=ray_threads)
        with Simulator(dataclasses.replace(scenario, start=pose), vehicle, config, np.random.default_rng(0)) as sim:
            for _ in range(scans):
                t0 = time.perf_counter()
                sim.scan()
                costs.append(time.perf_counter() - t0)
    return costs


def naive_scan_costs(runs: int, scans: int) -> list[float]:
    """The same beams against 200 separate cylinder bodies (one rayTestBatch each), from the same poses."""
    scenario = load_scenario('forest')
    vehicle = load_vehicle(scenario.vehicle)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        for c in scenario.world.cylinders:
            shape = pybullet.createCollisionShape(
                pybullet.GEOM_CYLINDER, radius=c.radius, height=1.0, physicsClientId=client
            )
            pybullet.createMultiBody(0.0, shape, basePosition=[c.x, c.y, 0.5], physicsClientId=client)
        laser = SimConfig().laser
        angles = laser.angles()
        costs = []
        for pose in forest_poses(scenario, vehicle, runs, np.random.default_rng(1)):
            origin = laser_origin(pose, vehicle.laser_x)
            a = origin.yaw + angles
            full = np.full(len(a), laser.range_max)  # [m] every beam at full range: no bounding box here
            starts, ends = beam_segments(origin, np.cos(a), np.sin(a), full, vehicle.laser_z)
            for _ in range(scans):
                t0 = time.perf_counter()
                pybullet.rayTestBatch(starts, ends, physicsClientId=client)
                costs.append(time.perf_counter() - t0)
        return costs
    finally:
        pybullet.disconnect(client)


def episode_costs(name: str, runs: int) -> dict[str, list[float]]:
    """Wall times [s] of beginning a new episode of scenario ``name`` in each way (see the module docstring)."""
    vehicle = load_vehicle(load_scenario(name).vehicle)
    other = load_scenario(OTHER_SCENARIO)
    costs: dict[str, list[float]] = {
        'reset': [],
        'load_scenario': [],
        'load, world kept': [],
        'load, world built': [],
        'new Simulator': [],
    }
    for run in range(runs):
        t0 = time.perf_counter()
        scenario = load_scenario(name)
        costs['load_scenario'].append(time.perf_counter() - t0)
        with Simulator(scenario, vehicle, SimConfig(), np.random.default_rng(run)) as sim:
            sim.command(COMMAND)
            sim.advance(EPISODE_DRIVE)
            t0 = time.perf_counter()
            sim.reset(np.random.default_rng(run))
            costs['reset'].append(time.perf_counter() - t0)
            sim.command(COMMAND)
            sim.advance(EPISODE_DRIVE)
            same = load_scenario(name)  # another Scenario object of the same file: its world is compared
            t0 = time.perf_counter()
            kept = sim.load(same, vehicle, np.random.default_rng(run))
            costs['load, world kept'].append(time.perf_counter() - t0)
            assert kept, f'{name}: the same scenario must keep its world'
        with Simulator(other, load_vehicle(other.vehicle), SimConfig(), np.random.default_rng(run)) as sim:
            sim.command(COMMAND)
            sim.advance(EPISODE_DRIVE)
            t0 = time.perf_counter()
            kept = sim.load(scenario, vehicle, np.random.default_rng(run))
            costs['load, world built'].append(time.perf_counter() - t0)
            assert not kept, f'{name}: the world of {OTHER_SCENARIO} must be rebuilt'
        t0 = time.perf_counter()
        with Simulator(scenario, vehicle, SimConfig(), np.random.default_rng(run)):
            costs['new Simulator'].append(time.perf_counter() - t0)
    return costs


def benchmark_worlds() -> list[tuple[str, dict]]:
    """(label, scenario dict) of the big benchmark worlds found in the shared data: BARN world 1 and a scenario on
    the MRPB track map (from its start area to the far side); an empty list without the data.
    """
    worlds = []
    try:
        worlds.append(('BARN world 1 (cylinders)', sim_scenario(load_barn_world(barn_dir() / 'barn_1.json'))))
    except BenchmarkDataError as exc:
        print(f'  (no BARN world: {exc})')
    track = benchmarks_dir() / 'mrpb' / 'track' / 'map.yaml'
    if track.is_file():
        scenario = make_scenario(
            'mrpb_track',
            vehicle='f1tenth',
            time_limit=100.0,
            start=(0.0, 0.0, 0.0),
            goal=(10.0, 0.0, 1.0),
            suite='mrpb',
            family='track',
            map_path=str(track),
        )
        worlds.append(('MRPB track map (380 x 380)', sim_scenario(scenario)))
    else:
        print(f'  (no MRPB track map at {track})')
    return worlds


def world_costs(data: dict, runs: int) -> tuple[list[float], list[float], int]:
    """Wall times [s] of validating the scenario ``data`` (no vehicle check: the start is not the point) and of
    building its PyBullet world, and its number of boxes and cylinders.
    """
    parse, build, shapes = [], [], 0
    for _ in range(runs):
        t0 = time.perf_counter()
        scenario = scenario_from_dict(data, 'benchmark world', check_vehicle=False)
        parse.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        world = PhysicsWorld.build(scenario.world, SimConfig().physics_dt)
        build.append(time.perf_counter() - t0)
        world.close()
        shapes = len(scenario.world.all_boxes) + len(scenario.world.cylinders)
    return parse, build, shapes


def print_real_time_factors(args) -> None:
    """The real-time factors of RTF_SCENARIOS."""
    print(
        f'simulator alone, fixed command {COMMAND.speed} m/s / {COMMAND.steering_angle} rad, laser 20 Hz, '
        f'physics dt {SimConfig().physics_dt} s, {args.runs} runs x {args.seconds} s'
    )
    for name in RTF_SCENARIOS:
        cycles, totals, cpu = real_time_factor(name, args.runs, args.seconds)
        # a slow cycle (the 99th percentile of cycle time) is the 1st percentile of the factor
        slow = float(np.percentile(cycles, 1))
        print(
            f'  {name:<11} real-time factor: median of runs {np.median(totals):6.1f}x (CPU time '
            f'{np.median(cpu):6.1f}x)   per cycle p50 {np.percentile(cycles, 50):6.1f}x   p99 (slow cycles) '
            f'{slow:6.1f}x'
        )


def print_scan_costs(args) -> None:
    """The cost of one scan in the forest, against the naive world."""
    print(
        f'one scan, {SimConfig().laser.num_beams} beams of {SimConfig().laser.range_max:.0f} m, forest of 200 '
        f'cylinders, {args.runs} poses x {args.scans} scans'
    )
    for label, costs in (
        ('static mesh, 1 thread ', scan_costs(args.runs, args.scans, 1)),
        ('static mesh, 2 threads', scan_costs(args.runs, args.scans, 2)),
        ('200 separate bodies   ', naive_scan_costs(args.runs, args.scans)),
    ):
        p50, p99 = percentiles(costs)
        print(f'  {label}: p50 {p50 * 1e3:6.3f} ms   p99 {p99 * 1e3:6.3f} ms')


def print_episode_costs(args) -> None:
    """The costs of new episodes and of the big benchmark worlds."""
    print(f'beginning a new episode, p50 of {args.runs} runs (sim_node loads with load_scenario + Simulator.load)')
    for name in EPISODE_SCENARIOS:
        figures = '   '.join(
            f'{label} {np.percentile(costs, 50) * 1e3:6.1f} ms'
            for label, costs in episode_costs(name, args.runs).items()
        )
        print(f'  {name:<7} {figures}')
    print(f'big benchmark worlds, p50 of {args.runs} runs')
    for label, data in benchmark_worlds():
        parse, build, shapes = world_costs(data, args.runs)
        print(
            f'  {label:<27} {shapes:4d} shapes: validate the scenario {np.percentile(parse, 50) * 1e3:6.1f} ms   '
            f'build the PyBullet world {np.percentile(build, 50) * 1e3:6.1f} ms'
        )


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=5, help='runs (and forest poses) per figure')
    parser.add_argument('--seconds', type=float, default=20.0, help='simulated seconds per real-time-factor run')
    parser.add_argument('--scans', type=int, default=200, help='scans per forest pose')
    parser.add_argument('--only', choices=('rtf', 'scan', 'episode'), help='only this part (default: all)')
    args = parser.parse_args()
    parts = {'rtf': print_real_time_factors, 'scan': print_scan_costs, 'episode': print_episode_costs}
    for name, part in parts.items():
        if args.only in (None, name):
            part(args)


if __name__ == '__main__':
    main()
