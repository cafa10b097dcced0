#!/usr/bin/env python3
"""Profile of one lock-step cycle of the ``vphmpc`` stack: the cores and the simulator in one loop, without DDS.

Each episode runs as ``vphmpc-bench --controllers vphmpc`` runs it, but in this thread: the BARN world loaded as the
bench loads it (the scenario YAML it writes, ``vphmpc_ros.bench.suites``), the simulator as sim_node builds it
(``config/sim.yaml``, seed 0), vph_node's and mpc_node's steps with their default parameters (``config/vph.yaml``,
``config/mpc.yaml`` and what ``vphmpc-run`` sets: the vehicle, variant ``ours``, ``guards``), in the order the nodes
call the cores (``nodes/vph_node.py`` ``_process_scan``, ``nodes/mpc_node.py`` through the input pairing), and every
value that crosses a topic passed through its ROS message and back (the scan's and the command's float32, the
status's text; each message serialised to CDR and back, :func:`wire`), so that the commands are those of the
stack's lock-step run. What the lock-step loop does not need is left out: timers, diagnostics, visualisation, the
episode topic.

Prints, per world, the outcome, the sim time, the cycles and a hash of the commands (each cycle's stamp and the
four float32 fields of ``/drive``): a change of the code that keeps every hash keeps every trajectory. Then, over
the cycles of every world, the thread CPU time per stage [ms] (p50, p99, mean; ``time.thread_time``: the waits for
a core on a shared machine are left out), the sum of the stages' means, and the mean CPU per cycle.

Stages (in cycle order): ``sim.raycast`` (the scan), ``sim.state`` (odometry), ``messages`` (every message built
and read), ``vph.map`` and ``vph.plan`` (the local planner's map update and sub-goal), ``vph.stuck`` (the stuck
places), ``vph.turning`` (the turning mask), ``vph.vph`` (VPH+ and the gap approach's line-up), ``vph.kinematic``
(the kinematic path's search and its following, while the local planner is engaged), ``mpc.points``
(the scan's points in the world), ``mpc.memory`` (the obstacle memory), ``mpc.qp`` (the MPC: linearisation, QP,
solve), ``mpc.path`` (the path check: the plan's path and its free length, and the retrace's check), ``mpc.rest``
(the rest of the guarded step: pairing, recovery, trail), ``sim.physics`` (the command and one laser period of
physics).

With ``--trace DIR`` each episode's cycles are also written to ``DIR/<scenario>.tsv``, one row per cycle with the
columns of :data:`TRACE_COLUMNS` (what the nodes decided; ``tools/steering_breakdown.py`` reads them).

    .venv/bin/python tools/profile_cycle.py [--worlds barn_163 barn_1 ... | --limit N | --scenarios empty ...]
        [--max-cycles N] [--seed K] [--trace DIR]
"""

from __future__ import annotations

import argparse
import collections
import functools
import hashlib
import math
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from rclpy.serialization import deserialize_message, serialize_message

from vphmpc_ros.apps.runner import LOCKSTEP_ODOM_WAIT
from vphmpc_ros.bench.barn import barn_dir
from vphmpc_ros.bench.suites import barn_suite, write_scenario
from vphmpc_ros.core import guards
from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.controllers import build_controller
from vphmpc_ros.core.pairing import Brake, InputPairing
from vphmpc_ros.core.paths import config_dir
from vphmpc_ros.core.recovery import REVERSING_SPEED
from vphmpc_ros.core.registry import GUARDED_CONTROLLERS, family_of, vph_variant_of
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.core.vph import goal_in_laser_frame, heading_free_distance, recentre_goal
from vphmpc_ros.nodes import mpc_node, vph_node
from vphmpc_ros.ros.conversions import (
    desired_heading_to_msg,
    drive_command_to_msg,
    laser_scan_to_arrays,
    laser_scan_to_polar,
    msg_to_vph_status,
    odometry_to_pose2d,
    pose_stamped_to_xy,
    pose_stamped_to_yaw,
    sec_to_stamp,
    stamp_to_ns,
    stamp_to_sec,
    vph_status_to_msg,
)
from vphmpc_sim.conversions import drive_msg_to_command, goal_to_msg, sim_scan_to_msg, vehicle_state_to_odometry
from vphmpc_sim.scenario import load_scenario
from vphmpc_sim.sim_node import build_config as sim_build_config
from vphmpc_sim.simulator import Simulator

CONTROLLER = 'vphmpc'
DEFAULT_WORLDS = ('barn_163', 'barn_1', 'barn_86', 'barn_181', 'barn_117')  # reached fast, recoveries, a timeout
SEED = 0  # the bench's default --seed: the laser noise's generator
STAGES = (
    'sim.raycast',
    'sim.state',
    'messages',
    'vph.map',
    'vph.plan',
    'vph.stuck',
    'vph.turning',
    'vph.vph',
    'vph.kinematic',
    'mpc.points',
    'mpc.memory',
    'mpc.qp',
    'mpc.path',
    'mpc.rest',
    'sim.physics',
)


TRACE_COLUMNS = (
    'time',  # [s] sim time of the cycle's scan
    'x',  # [m] base_link, odom frame
    'y',  # [m]
    'yaw',  # [rad]
    'speed',  # [m/s] odometry
    'vph_state',  # vph_node's status
    'planner',  # 1 while the local planner gives VPH+ a sub-goal, else 0
    'subgoal_bearing',  # [rad] the status's (NaN without a sub-goal)
    'way_behind',  # 1 when the status says the way lies behind
    'direction',  # [rad] VPH+'s chosen direction from the heading (NaN when not ok)
    'source',  # mpc_node's command source (mpc, brake, recovery, ...)
    'detail',  # its solver status or the recovery's phase text
    'turn_round',  # 1 while a turn-round is under way
    'command_speed',  # [m/s] /drive as sim_node reads it
    'command_steering',  # [rad]
    'waypoint',  # index of the goal being driven to
)


class StageClock:
    """Thread CPU time [s] per stage within the current cycle; :meth:`cycle_done` keeps the cycle's times."""

    def __init__(self) -> None:
        self.cycle: dict[str, float] = collections.defaultdict(float)
        self.cycles: list[dict[str, float]] = []

    def add(self, stage: str, began: float) -> float:
        """Charge the CPU time since ``began`` to ``stage``; returns now (the next stage's start)."""
        now = time.thread_time()
        self.cycle[stage] += now - began
        return now

    def timed(self, stage: str, fn):
        """``fn`` wrapped so that each call's CPU time is charged to ``stage``."""

        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            began = time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.add(stage, began)

        return wrapper

    def cycle_done(self) -> None:
        """The current cycle is over: keep its stage times, begin the next."""
        self.cycles.append(dict(self.cycle))
        self.cycle = collections.defaultdict(float)


def node_values(specs, config_file: str, node: str, overrides: dict) -> dict:
    """A node's parameter values as the runner starts it: the specs' defaults, its config file, the overrides."""
    values = {spec.name: spec.default for spec in specs}
    values.update(yaml.safe_load((config_dir() / config_file).read_text())[node]['ros__parameters'])
    values.update(overrides)
    return values


def instrument(controller, clock: StageClock) -> None:
    """Charge the guarded controller's inner steps to their stages: its methods and the functions the guards
    module calls (timing wrappers only: the values pass through unchanged).
    """
    controller.mpc.step = clock.timed('mpc.qp', controller.mpc.step)
    if controller.memory is not None:
        controller.memory.add = clock.timed('mpc.memory', controller.memory.add)
        controller.memory.within = clock.timed('mpc.memory', controller.memory.within)


def patch_guards(clock: StageClock) -> None:
    """Timing wrappers around the path check's functions as :mod:`vphmpc_ros.core.guards` calls them."""
    for name, stage in (
        ('scan_points_world', 'mpc.points'),
        ('plan_path', 'mpc.path'),
        ('free_length', 'mpc.path'),
        ('swept_free_length', 'mpc.path'),
    ):
        setattr(guards, name, clock.timed(stage, getattr(guards, name)))


def wire(msg):
    """``msg`` as a subscriber receives it: serialised to CDR and back. rclpy keeps the Python float given to a
    float32 field (the LaserScan's angles, every AckermannDrive field) until it serialises it; without this the loop's
    simulator drove the unrounded command and, ~1e-8 m off after 0.45 s of ``barn_206``, the gap approach's decision
    flipped a scan earlier than in the stack (reached in 8.8 s against the stack's stuck at 73.85 s, main
    ``7ed4d60``).
    """
    return deserialize_message(serialize_message(msg), type(msg))


def episode(
    scenario_file: Path, clock: StageClock, max_cycles: int | None, seed: int = SEED, trace: list | None = None
) -> dict:
    """One lock-step episode of ``scenario_file`` with the laser noise of ``seed`` (the bench's ``--seed``); its
    outcome, sim time, cycle count and command hash. With ``trace`` a list, one tuple of :data:`TRACE_COLUMNS` per
    cycle that sent a command is appended to it.
    """
    scenario = load_scenario(scenario_file)
    vehicle = load_vehicle(scenario.vehicle)
    sim_values = node_values(
        [], 'sim.yaml', 'sim_node', {'scenario': str(scenario_file), 'seed': seed, 'real_time_factor': 0.0}
    )
    sim_cfg = sim_build_config(sim_values)
    sim = Simulator(scenario, vehicle, sim_cfg.sim, np.random.default_rng(sim_cfg.seed))
    laser_x = sim.layout.laser[0]  # [m] what /tf_static tells the nodes (base_link -> laser)

    vph_values = node_values(
        vph_node.param_specs(vehicle),
        'vph.yaml',
        'vph_node',
        {
            'vehicle': vehicle.name,
            'variant': vph_variant_of(CONTROLLER),
            'guards': CONTROLLER in GUARDED_CONTROLLERS,
            'odom_wait': LOCKSTEP_ODOM_WAIT,
        },
    )
    settings = vph_node.build_settings(vph_values)
    turning = vph_node.turning_guard(vehicle, settings)
    stuck = vph_node.stuck_obstacles(vehicle, settings)
    planner = vph_node.subgoal_guard(vehicle, settings)
    gap = vph_node.gap_guard(vehicle, settings)
    if planner is not None:
        planner.observe = clock.timed('vph.map', planner.observe)
        planner.subgoal = clock.timed('vph.plan', planner.subgoal)

    mpc_values = node_values(
        mpc_node.SPECS,
        'mpc.yaml',
        'mpc_node',
        {'controller': CONTROLLER, 'vehicle': vehicle.name, 'odom_wait': LOCKSTEP_ODOM_WAIT},
    )
    config = mpc_node.build_config(mpc_values, vehicle)
    if laser_x != vehicle.laser_x:
        raise RuntimeError(f'the simulated laser at {laser_x} m, the vehicle file says {vehicle.laser_x} m')
    controller = build_controller(config.controller, config.mpc, vehicle)
    instrument(controller, clock)
    pairing = InputPairing(family_of(config.controller), config.watchdog_timeout, config.odom_wait)

    goal_index, goal_xy = -1, None  # vph_node's goal (odom frame) [m]
    previous_heading: float | None = None  # [rad] vph_node's last chosen direction
    last_state: VphState | None = None  # vph_node's state of the previous scan
    steering = 0.0  # [rad] mpc_node's last commanded steering angle
    digest = hashlib.sha256()
    cycles = 0
    while not sim.episode.done and (max_cycles is None or cycles < max_cycles):
        began = time.thread_time()
        # sim_node._publish_cycle: the scan, then clock, odometry, tf, the scan message, the goal when it changed
        stamp = sec_to_stamp(sim.time)
        ranges = sim.scan()
        began = clock.add('sim.raycast', began)
        state = sim.state()
        began = clock.add('sim.state', began)
        odom_msg = wire(vehicle_state_to_odometry(state, stamp, 'odom', 'base_link'))
        scan_msg = wire(sim_scan_to_msg(ranges, sim.config.laser, stamp, 'laser'))
        # sim_node sends a new waypoint's goal after the cycle's scan (the episode's first before its first scan):
        # vph_node answers the scan with the goal it has, then takes the new one (vph_node._on_goal)
        new_goal = None
        if sim.episode.waypoint != goal_index:
            goal_index = sim.episode.waypoint
            new_goal = pose_stamped_to_xy(wire(goal_to_msg(sim.current_goal.x, sim.current_goal.y, stamp, 'odom')))
            if goal_xy is None:
                goal_xy, new_goal = new_goal, None
        x, y, yaw, speed = odometry_to_pose2d(odom_msg)
        scan_stamp, key = stamp_to_sec(scan_msg.header.stamp), stamp_to_ns(scan_msg.header.stamp)
        scan = laser_scan_to_polar(scan_msg)
        began = clock.add('messages', began)

        # vph_node._process_scan (the odometry of the scan's stamp is here: lock-step)
        bearing, distance = goal_in_laser_frame(x, y, yaw, laser_x, *goal_xy)
        driving = last_state in (VphState.OK, VphState.BLOCKED)
        subgoal = None
        vph_ranges = scan.ranges
        if planner is not None:
            avoid = () if stuck is None else stuck.points
            subgoal = vph_node.planned_goal(
                planner,
                scan,
                (x, y, yaw),
                laser_x,
                settings.vph.origin_offset,
                goal_xy,
                scan_stamp,
                driving,
                avoid,
                speed < -REVERSING_SPEED,
            )
        began = time.thread_time()
        if stuck is not None:
            goal_distance = math.hypot(goal_xy[0] - x, goal_xy[1] - y)
            stuck.observe((x, y, yaw), speed, scan_stamp if driving else None, goal_distance)
            vph_ranges = stuck.ranges(vph_ranges, scan.angles, vph_node.laser_pose_of(x, y, yaw, laser_x))
        began = clock.add('vph.stuck', began)
        previous = None if previous_heading is None else wrap_angle(previous_heading - yaw)
        limits = None if turning is None else turning.limits(scan.ranges, scan.angles, (x, y, yaw))
        began = clock.add('vph.turning', began)

        vph_towards = functools.partial(vph_node.vph_direction, vph_ranges, scan, speed, settings, previous, limits)
        result = vph_towards(subgoal if subgoal is not None else (bearing, distance))
        if subgoal is not None and planner is not None and result.status is VphState.GOAL_REACHED:
            planner.release()
            subgoal, result = None, vph_towards((bearing, distance))
        if planner is not None and subgoal is None:
            planner.report_blocked(result.status is VphState.BLOCKED)
        if gap is not None:
            aligning = vph_node.gap_goal(
                gap,
                result,
                vph_ranges,
                scan,
                (x, y, yaw),
                laser_x,
                settings.vph.origin_offset,
                scan_stamp,
                speed >= -REVERSING_SPEED,
            )
            axis_point, result = vph_node.lined_up(gap, aligning, result, vph_towards)
            subgoal = axis_point if axis_point is not None else subgoal
        began = clock.add('vph.vph', began)
        reference_path: tuple = ()
        if planner is not None:
            result, reference_path = vph_node.followed(planner, result, (x, y, yaw), scan_stamp)
        began = clock.add('vph.kinematic', began)
        vph_state = VphState.STUCK if stuck is not None and stuck.stuck else result.status
        ok = vph_state is VphState.OK
        heading = wrap_angle(yaw + result.direction) if ok else math.nan
        previous_heading = heading if ok else None
        goal_bearing, goal_distance = result.goal_bearing, result.goal_distance
        if subgoal is not None:
            goal_bearing, goal_distance = recentre_goal(bearing, distance, settings.vph.origin_offset)
        subgoal_bearing, behind = vph_node.subgoal_status(subgoal, limits, settings)
        report = VphStatusReport(
            state=vph_state,
            stamp=scan_stamp,
            free_distance=result.free_distance if ok else 0.0,
            goal_distance=goal_distance,
            desired_heading=heading,
            goal_bearing=goal_bearing,
            heading_free_distance=heading_free_distance(result.reachable, result.angles),
            subgoal_bearing=subgoal_bearing,
            way_behind=behind,
            reference_path=reference_path if ok else (),
        )
        last_state = vph_state
        if new_goal is not None and new_goal != goal_xy:  # vph_node._on_goal, after this scan
            goal_xy = new_goal
            vph_node.begin_goal(stuck, gap)
        if vph_state is VphState.STUCK:  # sim_node ends the episode on a stuck status of its scan
            sim.controller_gave_up()
            clock.cycle_done()
            break
        began = clock.add('vph.vph', began)

        # mpc_node: the messages of the cycle through the pairing (odometry, scan, heading, status), then the step
        status = msg_to_vph_status(wire(vph_status_to_msg(report, scan_msg.header.stamp)))
        heading_yaw = pose_stamped_to_yaw(wire(desired_heading_to_msg(x, y, heading, stamp, 'odom'))) if ok else None
        mpc_scan = laser_scan_to_arrays(scan_msg)
        began = clock.add('messages', began)
        actions = pairing.odometry(key, ((x, y, yaw), speed, 'odom'), scan_stamp)
        actions += pairing.scan(key, mpc_scan, scan_stamp, 0.0)
        if heading_yaw is not None:
            actions += pairing.heading(key, heading_yaw, scan_stamp, 0.0)
        actions += pairing.status(key, status, scan_stamp, 0.0)
        command, source, detail = None, '', ''
        for action in actions:
            if isinstance(action, Brake):
                answer = controller.brake(steering, action.reason)
            else:
                answer = controller.step(mpc_node.control_inputs(action, steering, None))
            steering = answer.command.steering_angle
            command = answer.command
            source, detail = answer.source.value, answer.solver_status
        if command is None:
            raise RuntimeError(f'no command for the scan at {scan_stamp} s')
        inner = sum(clock.cycle[s] for s in ('mpc.points', 'mpc.memory', 'mpc.qp', 'mpc.path'))
        began = clock.add('mpc.rest', began)
        clock.cycle['mpc.rest'] -= inner
        drive = drive_msg_to_command(wire(drive_command_to_msg(command, stamp, 'base_link')))
        began = clock.add('messages', began)
        if trace is not None:
            trace.append(
                (
                    round(sim.time, 3),
                    x,
                    y,
                    yaw,
                    speed,
                    vph_state.value,
                    int(subgoal is not None),
                    status.subgoal_bearing,
                    int(status.way_behind),
                    float(result.direction) if ok else math.nan,
                    source,
                    detail,
                    int(getattr(controller, 'turn', None) is not None),
                    drive.speed,
                    drive.steering_angle,
                    goal_index,
                )
            )
        digest.update(
            struct.pack(
                '<q4f', key, drive.speed, drive.steering_angle, drive.steering_angle_velocity, drive.acceleration
            )
        )

        # sim_node._on_drive -> _advance
        sim.command(drive)
        sim.advance_scan_period()
        clock.add('sim.physics', began)
        clock.cycle_done()
        cycles += 1
    outcome = sim.episode
    sim.close()
    return {
        'outcome': outcome.status.value,
        'time': round(outcome.time, 2),
        'cycles': cycles,
        'hash': digest.hexdigest()[:16],
    }


def write_trace(path: Path, rows: list) -> None:
    """``rows`` of :data:`TRACE_COLUMNS` as a tab-separated file with a header line (floats in full: repr)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ['\t'.join(TRACE_COLUMNS)]
    lines += ['\t'.join(repr(v) if isinstance(v, float) else str(v) for v in row) for row in rows]
    path.write_text('\n'.join(lines) + '\n')


def percentiles(values: list[float]) -> tuple[float, float, float]:
    """p50, p99, mean of ``values`` [s] -> [ms]."""
    a = 1e3 * np.asarray(values)
    return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.mean())


def main(argv: list[str] | None = None) -> int:
    """Run the worlds, print their rows and the stage table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--worlds', nargs='+', default=list(DEFAULT_WORLDS), help='BARN world names')
    parser.add_argument('--limit', type=int, help="instead of --worlds: the bench's --suite barn --limit N worlds")
    parser.add_argument(
        '--scenarios', nargs='+', help='instead of --worlds: scenario names in config/scenarios or YAML paths'
    )
    parser.add_argument('--max-cycles', type=int, help='stop each episode after this many cycles')
    parser.add_argument('--seed', type=int, default=SEED, help="the laser noise's seed, as the bench's --seed")
    parser.add_argument('--trace', type=Path, help="write each episode's cycles to DIR/<scenario>.tsv")
    args = parser.parse_args(argv)
    if args.scenarios:
        return profile([scenario_path(name) for name in args.scenarios], args.max_cycles, args.seed, args.trace)
    if args.limit is not None:
        suite = barn_suite(barn_dir(), 'barn', limit=args.limit)
    else:
        suite = barn_suite(barn_dir(), 'barn', names=tuple(args.worlds))
    with tempfile.TemporaryDirectory() as tmp:
        paths = [write_scenario(s, Path(tmp) / f'{s["name"]}.yaml') for s in suite.scenarios]
        return profile(paths, args.max_cycles, args.seed, args.trace)


def scenario_path(name: str) -> Path:
    """A scenario of ``config/scenarios`` by name, or a YAML path as given."""
    named = config_dir() / 'scenarios' / f'{name}.yaml'
    return named if named.is_file() else Path(name)


def profile(paths: list[Path], max_cycles: int | None, seed: int = SEED, trace_dir: Path | None = None) -> int:
    """Run the scenario files one after another (laser noise ``seed``), print their rows and the stage table;
    with ``trace_dir``, write each episode's trace there (:func:`write_trace`).
    """
    clock = StageClock()
    patch_guards(clock)
    for path in paths:
        wall = time.perf_counter()
        trace: list | None = None if trace_dir is None else []
        row = episode(path, clock, max_cycles, seed, trace)
        if trace_dir is not None and trace is not None:
            write_trace(trace_dir / f'{path.stem}.tsv', trace)
        row['wall'] = round(time.perf_counter() - wall, 1)
        print(path.stem, ' '.join(f'{k}={v}' for k, v in row.items()), flush=True)
    cycles = clock.cycles
    print(f'\n{len(cycles)} cycles; thread CPU time per cycle [ms]:')
    print(f'{"stage":<12} {"p50":>7} {"p99":>7} {"mean":>7}')
    total = 0.0
    for stage in STAGES:
        p50, p99, mean = percentiles([c.get(stage, 0.0) for c in cycles])
        total += mean
        print(f'{stage:<12} {p50:7.3f} {p99:7.3f} {mean:7.3f}')
    p50, p99, mean = percentiles([sum(c.values()) for c in cycles])
    print(f'{"cycle":<12} {p50:7.3f} {p99:7.3f} {mean:7.3f}  (sum of the stage means {total:.3f})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
