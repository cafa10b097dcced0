#!/usr/bin/env python3
"""Benchmark of VPH+ with vph_node's default configuration: the core's compute time per scan, and vph_node's
scan-to-heading latency over DDS.

Both run what the node runs: the parameters are vph_node's defaults for its default vehicle (``robot_radius``,
``brake_deceleration`` and ``origin_offset`` from the vehicle file: P_r at the body centre, 0.45 m behind the laser
on the manta) with ``config/vph.yaml`` on top, for the paper's laser (181 beams, −90°…+90°, 20 Hz) and a 1081-beam
270° scanner at 40 Hz (Hokuyo UST-10LX class).

Core (:func:`vphmpc_ros.core.vph.compute_direction`, in this process): ``--scans`` scans per repetition,
``--repetitions`` repetitions, on two scan families:

- ``scenes``: ray-cast synthetic worlds (a forest of cylinders, a corridor with boxes, a room with pillars; 80 m
  range, 1 cm Gaussian noise, 1 % NaN beams), seen from random poses;
- ``random``: uniformly random ranges 0.3–12 m with 30 % misses, a worst case for §A (many near points).

Per scan it times the whole ``compute_direction`` call, wall clock and thread CPU time (CPU time leaves out the
time the process waits for a core on a shared machine). Prints p50/p99 per repetition, their medians over the
repetitions, and pooled; then, as a yardstick of the machine's speed at the moment, the medians of the
``scenes`` family with P_r at the laser (``origin_offset`` 0: evenly spaced beams, eq. 8's cheapest path), which
is not what the node runs.

Node: ``--node-runs`` times, starts ``python -m vphmpc_ros.nodes.vph_node --ros-args --params-file
config/vph.yaml`` as a separate process in an isolated DDS domain (localhost only), sends it a goal and then, at the
scanner's rate, the odometry and the scan of each step of a drive (:func:`drive_scans`: base_link along a 2 m lane
through a forest at DRIVE_SPEED, as vph_node's UGV drives at mpc_node's reference speed; the goal GOAL_AHEAD beyond
the drive's end) from a driver-like publisher node in this process (``ranges`` filled from a float32 buffer as an
``array('f')``, as a driver fills its message), and times each scan from just before ``publish`` to the arrival of
the ``vph/desired_heading`` with the scan's stamp (scans that are not ``ok`` are counted, not timed). A drive, not
scans of unrelated worlds (the former harness, its odometry jumping 10 m between scans so that the turning mask's
memory held one world's points): the scans and odometry a driving UGV's node gets, its seen map, memory and local
planner working as on a drive. Prints p50/p99 per run and their medians. Asserts nothing.

Floor (with the node): the same harness, scans and rates against a *responder* instead of vph_node
(``tools/bench_vph.py --responder``, a separate process spinning the nodes' executor) that answers each scan at
once with an ``ok`` status and a heading of the same message types and sizes, computing nothing. Its latency is
the two DDS hops, rclpy's executors and message conversion on both ends: the part of the node's figure that no
change inside vph_node can remove on this machine. Printed after the node's figures, with vph_node's figure less
the floor's (per percentile, a rough estimate of the node's own share).
Usage:

    .venv/bin/python tools/bench_vph.py [--scans 1000] [--repetitions 5] [--node-scans 400] [--node-runs 3]
        [--no-node] [--no-floor] [--stages]

``--stages`` also prints the mean time of each step of ``compute_direction`` (REP 117, recentring, §A, §B-§C,
§D-§E) on ``--scans`` scenes: where the core's time goes.
"""

from __future__ import annotations

import argparse
import array
import contextlib
import dataclasses
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from vphmpc_ros.core.paths import config_dir
from vphmpc_ros.core.status import VphState
from vphmpc_ros.core.vph import VphParams, compute_direction

SCANNERS = {181: math.radians(180.0), 1081: math.radians(270.0)}  # beams -> field of view [rad]
SCAN_RATES = {181: 20.0, 1081: 40.0}  # beams -> [Hz] the paper's laser; a Hokuyo UST-10LX class scanner
RANGE_MAX = 80.0  # [m] the paper's laser
NOISE = 0.01  # [m] range noise, standard deviation
NAN_SHARE = 0.01  # share of NaN beams
DRIVE_SPEED = 1.0  # [m/s] the node benchmark's drive: vph_node's UGV at mpc_node's reference speed v_r
LANE = 1.0  # [m] half width of the drive's lane, kept clear of trees (the manta is 0.45 m wide)
FOREST_DENSITY = 0.05  # [trees / m^2] beside the lane, radii 0.1-0.6 m (the scenes' forest: 0.012-0.074)
FOREST_WIDTH = 12.0  # [m] trees up to this far beside the lane's centre line
GOAL_AHEAD = 20.0  # [m] the goal lies this far beyond the drive's end, on the lane


# --- synthetic scans ---------------------------------------------------------------------------------------------


def ray_cast(angles: np.ndarray, circles: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Range [m] along each ray from the origin to the nearest circle (cx, cy, r) or segment (x1, y1, x2, y2)."""
    ux, uy = np.cos(angles)[:, None], np.sin(angles)[:, None]
    best = np.full(angles.size, np.inf)
    if len(circles):
        cx, cy, r = circles.T
        along = ux * cx + uy * cy
        disc = along**2 - (cx**2 + cy**2 - r**2)
        with np.errstate(invalid='ignore'):
            t = along - np.sqrt(disc)
        t = np.where((disc >= 0.0) & (t > 0.0), t, np.inf)
        best = np.minimum(best, t.min(axis=1))
    if len(segments):
        x1, y1, x2, y2 = segments.T
        ex, ey = x2 - x1, y2 - y1
        den = ux * ey - uy * ex
        with np.errstate(divide='ignore', invalid='ignore'):
            t = (x1 * ey - y1 * ex) / den
            u = (x1 * uy - y1 * ux) / den
        t = np.where((np.abs(den) > 1e-12) & (t > 0.0) & (u >= 0.0) & (u <= 1.0), t, np.inf)
        best = np.minimum(best, t.min(axis=1))
    return best


def box_segments(x: float, y: float, w: float, h: float) -> list[tuple[float, float, float, float]]:
    """The four sides of an axis-aligned box centred at (x, y), w x h [m]."""
    corners = [(x - w / 2, y - h / 2), (x + w / 2, y - h / 2), (x + w / 2, y + h / 2), (x - w / 2, y + h / 2)]
    return [(*corners[k], *corners[(k + 1) % 4]) for k in range(4)]


def random_world(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Circles (k, 3) and segments (m, 4) [m] of one world around the origin, kept clear within 0.6 m."""
    kind = rng.integers(3)
    circles, segments = [], []
    if kind == 0:  # forest
        for _ in range(rng.integers(10, 60)):
            circles.append((rng.uniform(-2.0, 25.0), rng.uniform(-15.0, 15.0), rng.uniform(0.1, 0.6)))
    elif kind == 1:  # corridor with boxes
        half = rng.uniform(0.8, 3.0)
        length = rng.uniform(5.0, 40.0)
        segments += [(-1.0, half, length, half), (-1.0, -half, length, -half), (length, -half, length, half)]
        for _ in range(rng.integers(0, 6)):
            segments += box_segments(rng.uniform(1.0, length), rng.uniform(-half, half), 0.4, 0.4)
    else:  # room with pillars
        w, h = rng.uniform(4.0, 20.0), rng.uniform(4.0, 20.0)
        x0, y0 = -rng.uniform(0.6, w - 0.6), -rng.uniform(0.6, h - 0.6)
        segments += box_segments(x0 + w / 2, y0 + h / 2, w, h)
        for _ in range(rng.integers(0, 10)):
            circles.append((rng.uniform(x0, x0 + w), rng.uniform(y0, y0 + h), rng.uniform(0.1, 0.4)))
    circles = np.array([c for c in circles if math.hypot(c[0], c[1]) > c[2] + 0.6]).reshape(-1, 3)
    return circles, np.array(segments, dtype=float).reshape(-1, 4)


def scene_scans(n_beams: int, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``count`` scans (n_beams,) [m] of random worlds, with noise, NaN beams and misses beyond RANGE_MAX."""
    angles = beam_angles(n_beams)
    scans = []
    for _ in range(count):
        ranges = ray_cast(angles, *random_world(rng))
        ranges = ranges + rng.normal(0.0, NOISE, n_beams)
        ranges[ranges > RANGE_MAX] = np.inf
        ranges[rng.random(n_beams) < NAN_SHARE] = np.nan
        scans.append(ranges)
    return scans


def drive_scans(n_beams: int, count: int, rate: float, laser_x: float, rng: np.random.Generator):
    """A drive along a lane through a forest: base_link at x_k = DRIVE_SPEED * k / rate [m] (y = 0, heading +x),
    the laser ``laser_x`` [m] ahead of it, for k < ``count``; returns (x_k (count,) [m], the ``count`` scans
    (n_beams,) [m] from there, with noise, NaN beams and misses beyond RANGE_MAX) and the drive's length [m].
    """
    length = DRIVE_SPEED * count / rate
    x_lo, x_hi = -5.0, length + GOAL_AHEAD + 5.0
    trees = rng.poisson(FOREST_DENSITY * (x_hi - x_lo) * 2.0 * (FOREST_WIDTH - LANE))
    side = rng.choice((-1.0, 1.0), trees)
    radius = rng.uniform(0.1, 0.6, trees)
    circles = np.column_stack(
        (rng.uniform(x_lo, x_hi, trees), side * (LANE + radius + rng.uniform(0.0, FOREST_WIDTH - LANE, trees)), radius)
    )
    angles = beam_angles(n_beams)
    xs = DRIVE_SPEED * np.arange(count) / rate
    scans = []
    for x in xs:
        seen = circles - (x + laser_x, 0.0, 0.0)
        ranges = ray_cast(angles, seen[np.hypot(seen[:, 0], seen[:, 1]) < RANGE_MAX + 1.0], np.empty((0, 4)))
        ranges = ranges + rng.normal(0.0, NOISE, n_beams)
        ranges[ranges > RANGE_MAX] = np.inf
        ranges[rng.random(n_beams) < NAN_SHARE] = np.nan
        scans.append(ranges)
    return xs, scans, length


def random_scans(n_beams: int, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``count`` scans (n_beams,) [m] of uniformly random ranges 0.3-12 m, 30 % misses."""
    scans = []
    for _ in range(count):
        ranges = rng.uniform(0.3, 12.0, n_beams)
        ranges[rng.random(n_beams) < 0.3] = np.inf
        scans.append(ranges)
    return scans


def beam_angles(n_beams: int) -> np.ndarray:
    """Beam angles [rad] of the scanner with ``n_beams`` beams, as a LaserScan gives them."""
    fov = SCANNERS[n_beams]
    return -fov / 2 + np.arange(n_beams) * (fov / (n_beams - 1))


# --- the core ----------------------------------------------------------------------------------------------------


def node_config_file() -> Path:
    """``config/vph.yaml``: the parameter file vph_node is started with."""
    return config_dir() / 'vph.yaml'


def node_vehicle():
    """vph_node's vehicle as ``config/vph.yaml`` names it (the node's default when it names none), and the file's
    vph_node values.
    """
    from vphmpc_ros.core.vehicle import load_vehicle
    from vphmpc_ros.nodes.vph_node import VEHICLE_SPEC  # rclpy: imported, not started

    values = yaml.safe_load(node_config_file().read_text())['vph_node']['ros__parameters']
    return load_vehicle(values.get(VEHICLE_SPEC.name, VEHICLE_SPEC.default)), values


def node_default_params() -> VphParams:
    """The core's parameters as vph_node runs them by default: the node's defaults for the vehicle named in
    ``config/vph.yaml`` (R, a_brake and origin_offset from the vehicle file), with the file's values on top.
    """
    from vphmpc_ros.nodes.vph_node import build_settings, param_specs  # rclpy: imported, not started

    vehicle, values = node_vehicle()
    defaults = {spec.name: spec.default for spec in param_specs(vehicle)}
    return build_settings({**defaults, **{k: v for k, v in values.items() if k in defaults}}).vph


def percentiles_ms(samples_s) -> tuple[float, float]:
    """(p50, p99) [ms] of durations [s]."""
    values = np.asarray(samples_s) * 1e3
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


def format_ms(p50_p99: tuple[float, float]) -> str:
    """'p50 … ms  p99 … ms'."""
    return f'p50 {p50_p99[0]:7.3f} ms  p99 {p50_p99[1]:7.3f} ms'


def bench_core(
    n_beams: int, family: str, scans_per_rep: int, repetitions: int, seed: int, params: VphParams, label: str = ''
) -> None:
    """Time compute_direction on ``repetitions`` x ``scans_per_rep`` scans of ``family``; print the figures."""
    rng = np.random.default_rng(seed)
    make = scene_scans if family == 'scenes' else random_scans
    angles = beam_angles(n_beams)
    pooled_wall, pooled_cpu, statuses, per_rep = [], [], {}, []
    for ranges in random_scans(n_beams, 3, np.random.default_rng(seed + 1)):  # warm the per-scanner caches
        compute_direction(ranges, angles, 0.0, 10.0, 1.0, params, range_max=RANGE_MAX)
    for rep in range(repetitions):
        scans = make(n_beams, scans_per_rep, rng)
        goals = rng.uniform(-math.pi, math.pi, scans_per_rep)
        speeds = rng.uniform(0.0, 2.0, scans_per_rep)
        wall, cpu = [], []
        for ranges, goal, speed in zip(scans, goals, speeds):
            w0, c0 = time.perf_counter(), time.thread_time()
            result = compute_direction(ranges, angles, goal, 20.0, speed, params, range_max=RANGE_MAX)
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - w0)
            statuses[result.status.value] = statuses.get(result.status.value, 0) + 1
        pooled_wall += wall
        pooled_cpu += cpu
        per_rep.append((*percentiles_ms(wall), *percentiles_ms(cpu)))
        if not label:
            print(
                f'  core {n_beams:5d} beams {family:6s} rep {rep + 1}: wall {format_ms(percentiles_ms(wall))} | '
                f'cpu {format_ms(percentiles_ms(cpu))}'
            )
    median = np.median(np.array(per_rep), axis=0)
    print(
        f'  core {n_beams:5d} beams {family:6s}{label} median of {repetitions} reps: wall {format_ms(median[:2])} | '
        f'cpu {format_ms(median[2:])}'
    )
    if not label:
        print(
            f'  core {n_beams:5d} beams {family:6s} pooled ({len(pooled_wall)} scans): wall '
            f'{format_ms(percentiles_ms(pooled_wall))} | cpu {format_ms(percentiles_ms(pooled_cpu))} | {statuses}'
        )


def stage_times(n_beams: int, scans_count: int, seed: int, params: VphParams) -> dict[str, float]:
    """Mean thread CPU time [s] per scan of each step of ``compute_direction`` on ``scans_count`` scenes, the steps
    called one after the other as ``compute_direction`` calls them (without its input checks, the turning mask and
    the concave fallback): §A is ``strip_distances``, both strips when ``strip_half_width`` is set (the node's
    default, the body strip).
    """
    from vphmpc_ros.core import vph
    from vphmpc_ros.core.angles import wrap_angle

    rng = np.random.default_rng(seed)
    angles = beam_angles(n_beams)
    scans = scene_scans(n_beams, scans_count, rng)
    goals = rng.uniform(-math.pi, math.pi, scans_count)
    speeds = rng.uniform(0.0, 2.0, scans_count)
    totals: dict[str, float] = {}

    def step(name: str, started: float) -> float:
        now = time.thread_time()
        totals[name] = totals.get(name, 0.0) + now - started
        return now

    for ranges, goal, speed in zip(scans, goals, speeds):
        t = time.thread_time()
        d, is_hit, is_known = vph.interpret_ranges(ranges, angles, 0.0, RANGE_MAX)
        t = step('REP 117 (interpret_ranges)', t)
        d, recentred = vph.recentre(d, angles, params.origin_offset)
        bearing, distance = vph.recentre_goal(goal, 20.0, params.origin_offset)
        t = step('recentring on P_r', t)
        reach = min(params.window_radius, distance)
        reachable = vph.strip_distances(d, is_hit, recentred, params.robot_radius, params.strip_half_width, reach)
        t = step('§A eq. 8-10 (strip_distances)', t)
        _, symbol = vph.symbol_blocks(d, is_hit, reachable, recentred, params, distance)
        t = step('§B-§C (symbol_blocks)', t)
        d_safe = vph.safe_distance(speed, params.brake_deceleration, params.reaction_time, params.safety_margin)
        threshold = vph.threshold_function(reachable, d_safe)
        bearing = wrap_angle(bearing)
        admissible = vph.admissible_directions(recentred, is_known, params.max_direction_angle)
        cost = vph.cost_function(reachable, recentred, symbol, threshold, admissible, bearing, params)
        vph.select_direction(cost, recentred, bearing)
        step('§D-§E (threshold, cost, direction)', t)
    return {name: total / scans_count for name, total in totals.items()}


def print_stages(n_beams: int, scans_count: int, seed: int, params: VphParams) -> None:
    """Print :func:`stage_times`: mean [ms] and share of each step."""
    times = stage_times(n_beams, scans_count, seed, params)
    whole = sum(times.values())
    print(f'  steps of compute_direction, {n_beams} beams, {scans_count} scenes (mean cpu per scan):')
    for name, seconds in times.items():
        print(f'    {name:38s} {seconds * 1e3:7.3f} ms  {100.0 * seconds / whole:5.1f} %')


def driver_scan_message(msg, ranges: np.ndarray) -> None:
    """Fill ``msg.ranges`` as a driver does: from a float32 buffer, as an ``array('f')`` (no list, no per-value
    checks in the message's setter).
    """
    buffer = array.array('f')
    buffer.frombytes(np.ascontiguousarray(ranges, dtype=np.float32).tobytes())
    msg.ranges = buffer


# --- the node over DDS -------------------------------------------------------------------------------------------


def bench_node(
    n_beams: int, count: int, rate: float, seed: int, env: dict, responder: bool = False
) -> tuple[float, float] | None:
    """Time vph_node (a separate process in ``env``, started with config/vph.yaml; ``responder``: the floor's
    responder instead, see the module docstring) from scan to heading over DDS, ``count`` scans at ``rate`` [Hz];
    print the figures and return (p50, p99) [ms] (None without a heading).
    """
    import rclpy  # here, after main() has isolated this process's DDS environment
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan

    from vphmpc_ros.ros.conversions import msg_to_vph_status, stamp_key
    from vphmpc_ros.ros.executor import node_executor
    from vphmpc_ros.ros.processes import NodeProcess, python_module_command, spin_until

    laser_x = node_vehicle()[0].laser_x  # [m] where vph_node places the laser (no /tf_static here)
    log_dir = tempfile.TemporaryDirectory(prefix='bench_vph_')
    args = ['--ros-args', '--params-file', str(node_config_file())]
    if responder:
        command = [sys.executable, str(Path(__file__).resolve()), '--responder']
    else:
        command = python_module_command('vphmpc_ros.nodes.vph_node', *args)
    proc = NodeProcess('vph_node', command, env, log_dir.name)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_vph', context=context)
    executor = node_executor(context=context)  # what the nodes spin in
    executor.add_node(node)
    try:
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        scan_pub = node.create_publisher(LaserScan, '/scan', qos_profile_sensor_data)
        odom_pub = node.create_publisher(Odometry, '/odom', 10)
        goal_pub = node.create_publisher(PoseStamped, '/goal_pose', latched)
        arrivals, states = {}, {}
        node.create_subscription(
            PoseStamped,
            '/vph/desired_heading',
            lambda m: arrivals.setdefault(stamp_key(m.header.stamp), time.perf_counter()),
            10,
        )

        def on_status(msg):
            report = msg_to_vph_status(msg)
            states[stamp_key(msg.header.stamp)] = report.state

        node.create_subscription(DiagnosticArray, '/vph/status', on_status, 10)
        spin_until(
            executor,
            lambda: scan_pub.get_subscription_count() > 0
            and odom_pub.get_subscription_count() > 0
            and node.count_subscribers('/goal_pose') > 0
            and node.count_publishers('/vph/status') > 0,
            60.0,
            'vph_node to start',
        )
        rng = np.random.default_rng(seed)
        xs, scans, length = drive_scans(n_beams, count, rate, laser_x, rng)
        goal = PoseStamped()
        goal.header.frame_id = 'odom'
        goal.pose.position.x = length + GOAL_AHEAD
        goal.pose.orientation.w = 1.0
        goal_pub.publish(goal)
        fov = SCANNERS[n_beams]
        sent, lost = {}, 0
        period = 1.0 / rate
        warm_up = 10  # scans sent before timing starts (the first ones may meet an unmatched reader)
        next_time = time.perf_counter()
        for k, (x, ranges) in enumerate(zip([xs[0]] * warm_up + list(xs), [scans[0]] * warm_up + scans)):
            stamp = node.get_clock().now().to_msg()
            odom = Odometry()
            odom.header.stamp, odom.header.frame_id = stamp, 'odom'
            odom.pose.pose.position.x = float(x)
            odom.pose.pose.orientation.w = 1.0
            odom.twist.twist.linear.x = DRIVE_SPEED
            odom_pub.publish(odom)
            msg = LaserScan()
            msg.header.stamp, msg.header.frame_id = stamp, 'laser'
            msg.angle_min, msg.angle_max, msg.angle_increment = -fov / 2, fov / 2, fov / (n_beams - 1)
            msg.range_min, msg.range_max = 0.05, RANGE_MAX
            driver_scan_message(msg, ranges)
            key = stamp_key(stamp)
            start = time.perf_counter()
            scan_pub.publish(msg)
            try:
                spin_until(
                    executor,
                    lambda key=key: key in states and (states[key] is not VphState.OK or key in arrivals),
                    1.0,
                    'the answer to a scan',
                )
                if k >= warm_up:
                    sent[key] = start
            except AssertionError:
                lost += k >= warm_up  # best-effort scan QoS: a scan may be dropped
            next_time += period
            while time.perf_counter() < next_time:
                executor.spin_once(timeout_sec=max(0.0, next_time - time.perf_counter()))
        latencies = [arrivals[k] - sent[k] for k in sent if k in arrivals]
        counts = {}
        for k in sent:
            counts[states[k].value] = counts.get(states[k].value, 0) + 1
        label = f'  {"floor" if responder else "node"} {n_beams:5d} beams at {rate:g} Hz, seed {seed}:'
        if not latencies:
            print(f'{label} no heading | statuses {counts}, lost {lost}')
            return None
        figures = percentiles_ms(latencies)
        print(f'{label} scan -> heading {format_ms(figures)} over {len(latencies)} headings | {counts}, lost {lost}')
        return figures
    except AssertionError:
        print(f'vph_node printed:\n{proc.log()}', file=sys.stderr)
        raise
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.stop()
        log_dir.cleanup()


def run_responder() -> int:
    """The floor's responder (``--responder``): a node named vph_node with vph_node's topics and QoS that answers
    each scan at once with an ``ok`` status (the scan's stamp) and a desired heading, computing nothing; spun by the
    nodes' executor until SIGINT/SIGTERM.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan

    from vphmpc_ros.core.status import VphStatusReport
    from vphmpc_ros.ros.conversions import desired_heading_to_msg, stamp_to_sec, vph_status_to_msg
    from vphmpc_ros.ros.executor import node_executor, spin_until_shutdown

    rclpy.init()
    node = rclpy.create_node('vph_node')
    status_pub = node.create_publisher(DiagnosticArray, 'vph/status', 10)
    heading_pub = node.create_publisher(PoseStamped, 'vph/desired_heading', 10)

    def answer(msg: LaserScan) -> None:
        report = VphStatusReport(state=VphState.OK, stamp=stamp_to_sec(msg.header.stamp))
        status_pub.publish(vph_status_to_msg(report, msg.header.stamp))
        heading_pub.publish(desired_heading_to_msg(0.0, 0.0, 0.0, msg.header.stamp, 'odom'))

    node.create_subscription(LaserScan, 'scan', answer, qos_profile_sensor_data)
    node.create_subscription(Odometry, 'odom', lambda _msg: None, 10)
    node.create_subscription(PoseStamped, 'goal_pose', lambda _msg: None, 10)
    executor = node_executor()
    executor.add_node(node)
    with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):  # how a stop ends the spin
        spin_until_shutdown(executor)
    return 0


def commit() -> str:
    """The checkout's commit (with ``+`` when the tree has changes), for the figures' provenance."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=here, capture_output=True, text=True)
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'], cwd=here, capture_output=True)
    except OSError:
        return 'unknown'
    return head.stdout.strip() + ('+' if dirty.stdout.strip() else '') if head.returncode == 0 else 'unknown'


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scans', type=int, default=1000, help='scans per repetition of the core (>= 1000)')
    parser.add_argument('--repetitions', type=int, default=5)
    parser.add_argument('--node-scans', type=int, default=400, help='scans sent to vph_node per run')
    parser.add_argument('--node-runs', type=int, default=3, help='vph_node runs (a fresh process each) per scanner')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--no-node', action='store_true', help='only the core')
    parser.add_argument('--no-floor', action='store_true', help="not the DDS floor's responder after the node")
    parser.add_argument('--responder', action='store_true', help=argparse.SUPPRESS)  # the floor's child process
    parser.add_argument(
        '--stages', action='store_true', help="also the mean time of each step of compute_direction (P_r's defaults)"
    )
    args = parser.parse_args(argv)
    if args.responder:
        return run_responder()

    reservation = None
    if not args.no_node:
        from vphmpc_ros.ros.env import isolated_env, reserve_domain

        reservation = reserve_domain()
        env = isolated_env(reservation.domain_id)
        os.environ.update(env)  # this process too, before rclpy loads (node_default_params imports it)
    params = node_default_params()
    print(
        f"VPH+ with vph_node's defaults (config/vph.yaml; R {params.robot_radius} m, origin_offset "
        f'{params.origin_offset} m), commit {commit()}, numpy {np.__version__}, {os.cpu_count()} cores:'
    )
    for n_beams in SCANNERS:
        for family in ('scenes', 'random'):
            bench_core(n_beams, family, args.scans, args.repetitions, args.seed, params)
    # not what the node runs: P_r at the laser, whose evenly spaced beams take eq. 8's cheapest path; a yardstick
    # of this machine's speed at the moment (the machine is often shared)
    laser_origin = dataclasses.replace(params, origin_offset=0.0)
    for n_beams in SCANNERS:
        bench_core(
            n_beams, 'scenes', args.scans, args.repetitions, args.seed, laser_origin, ', reference P_r at the laser,'
        )
    if args.stages:
        for n_beams in SCANNERS:
            print_stages(n_beams, args.scans, args.seed, params)
    if reservation is None:
        return 0
    print(f'vph_node over DDS (domain {reservation.domain_id}, localhost only), {args.node_runs} runs per scanner:')
    node_medians = {}
    for n_beams in SCANNERS:
        rate = SCAN_RATES[n_beams]
        runs = [bench_node(n_beams, args.node_scans, rate, args.seed + run, env) for run in range(args.node_runs)]
        runs = [figures for figures in runs if figures is not None]
        if runs:
            node_medians[n_beams] = np.median(np.array(runs), axis=0)
            median = format_ms(node_medians[n_beams])
            print(f'  node {n_beams:5d} beams at {rate:g} Hz, median of {len(runs)} runs: {median}')
    if not args.no_floor:
        print('floor: the same harness against a responder that computes nothing (module docstring):')
        for n_beams in SCANNERS:
            rate = SCAN_RATES[n_beams]
            runs = [
                bench_node(n_beams, args.node_scans, rate, args.seed + run, env, responder=True)
                for run in range(args.node_runs)
            ]
            runs = [figures for figures in runs if figures is not None]
            if not runs:
                continue
            floor = np.median(np.array(runs), axis=0)
            line = f'  floor {n_beams:5d} beams at {rate:g} Hz, median of {len(runs)} runs: {format_ms(floor)}'
            if n_beams in node_medians:
                line += f' | vph_node less the floor: {format_ms(node_medians[n_beams] - floor)}'
            print(line)
    reservation.release()
    return 0


if __name__ == '__main__':
    sys.exit(main())
