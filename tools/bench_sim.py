"""Benchmark of the simulator core: real-time factor with a fixed command and the laser at 20 Hz, and the cost of
one 181-beam scan in the forest of 200 cylinders (config/scenarios/forest.yaml). Prints figures, asserts nothing.

    .venv/bin/python tools/bench_sim.py [--runs 5] [--seconds 20]

Real-time factor: per run, simulated time / wall time of ``advance_scan_period() + scan()`` over ``--seconds`` of
simulated time, driving a circle clear of every obstacle; p50 and p99 are over the runs' laser cycles (a cycle's
factor = laser period / its wall time), plus the median of the runs' overall factors, by wall time and by this
process's CPU time (which other load on the machine does not inflate). Scan cost: wall time of
``Simulator.scan()`` (one ``rayTestBatch`` plus noise) from poses spread through the forest, p50/p99 over every scan
of every run; for comparison the same rays against the 200 cylinders as separate PyBullet bodies (the naive world).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np
import pybullet

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.geometry import Pose2D
from vphmpc_sim.laser import beam_segments, laser_origin
from vphmpc_sim.scenario import ScenarioError, check_start_clear, load_scenario
from vphmpc_sim.simulator import SimConfig, Simulator

RTF_SCENARIOS = ('empty', 'paper_like', 'forest')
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


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=5, help='runs (and forest poses) per figure')
    parser.add_argument('--seconds', type=float, default=20.0, help='simulated seconds per real-time-factor run')
    parser.add_argument('--scans', type=int, default=200, help='scans per forest pose')
    args = parser.parse_args()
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


if __name__ == '__main__':
    main()
