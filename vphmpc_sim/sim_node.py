"""``sim_node``: the PyBullet simulator on ROS 2. A thin node over :class:`vphmpc_sim.simulator.Simulator`.

Publishes ``/clock``, ``/odom``, ``/tf`` (odom -> base_link), ``/tf_static`` (base_link -> laser, latched, at each
episode's start: vph_node and mpc_node take the laser's pose from it), ``/scan`` (sensor-data QoS), the
current goal on ``/goal_pose`` and the episode on ``/sim/episode`` (both reliable, transient local, depth 1; the
episode when its status or waypoint changes and every second of sim time), and
its health on ``/diagnostics``; subscribes ``/drive`` and, as the benchmark's referee, ``/vph/status``: a ``stuck``
status of the episode (the controller gave up) ends it as ``stuck``. Every laser period it publishes clock,
odometry and tf, then the scan, all stamped with the same simulated time t.

Time: ``real_time_factor`` > 0 advances one laser period every period / factor of wall time. 0 is lock-step, as
fast as the controller answers: after the scan stamped t the simulation waits until a ``/drive`` stamped >= t
arrives (or ``lockstep_timeout`` of wall time passes: a missed deadline), then advances one laser period. Before
the first scan, in both modes (the episode clock starts when the controller is connected), it waits (up to
``startup_timeout``) for ``/scan`` subscribers, a ``/drive`` publisher, ``/goal_pose`` subscribers that have
acknowledged the goal and ``/sim/episode`` subscribers (``min_scan_subscribers``, ``min_goal_subscribers``,
``min_episode_subscribers``).
Commands act ``actuation_delay`` after they arrive (in simulated time). A non-finite command still answers its scan
but is ignored (the previous command stays in force) and counted. When the episode ends the simulation stops; the result
JSON (``result_path``) is written then and again at exit, with the episode's wall time (first scan to end) and, in
lock-step, the wall time from each scan's publication to the arrival of its /drive (p50, p99).

Episodes (ids 0, 1, 2, ... in ``/sim/episode``, the result and ``/diagnostics``): the first begins at start-up;
each of these begins the next, without a restart of the process, in the same way as the first: sim time from 0
(the clock jumps back), the vehicle at rest at its start, the noise generator reseeded with ``seed``, the goal
republished, and the same wait as at start-up (the goal, and the new ``/sim/episode``, acknowledged
by their subscribers) before the first scan. So an episode is the same, bit for bit, whether it is a process's
first or follows others. ``/drive`` commands that arrive before an episode's first scan are dropped (counted):
they answer the previous episode.

- ``sim/reset`` (``std_srvs/srv/Trigger``): the current episode again, from its start.
- the ``scenario`` parameter (``ros2 param set /sim_node scenario forest``): loads that scenario (name or file)
  and begins its first episode; the static world is kept when its obstacles are the same. A scenario that fails to
  load is rejected in the parameter's result, with the message naming the file and the field, and reported on
  ``/diagnostics``; the simulator goes on in its previous world. Setting the value it has does nothing.
- ``initialpose`` (``geometry_msgs/PoseWithCovarianceStamped``, RViz's "2D Pose Estimate"): a new episode of the
  scenario from that pose of base_link in ``odom``, which later resets restart from. A pose in another frame, or
  whose vehicle body touches an obstacle, is rejected: a throttled warning, counted on ``/diagnostics``.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from ackermann_msgs.msg import AckermannDriveStamped
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.task import Future
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import LaserScan
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from vphmpc_ros.core.status import VphState
from vphmpc_ros.core.vehicle import VehicleConfigError, load_vehicle
from vphmpc_ros.ros.conversions import (
    diagnostics_to_msg,
    msg_to_vph_status,
    sec_to_stamp,
    stamp_key,
    stamp_to_sec,
)
from vphmpc_ros.ros.events import advertise, subscribe
from vphmpc_ros.ros.executor import spin_until_done
from vphmpc_ros.ros.node_main import CONFIGURATION_ERRORS, run_node
from vphmpc_ros.ros.params import ParameterError, ParamSpec, declare_params, install_validating_callback
from vphmpc_ros.ros.tf_static import TF_STATIC_QOS
from vphmpc_sim.conversions import (
    clock_to_msg,
    drive_msg_to_command,
    episode_to_msg,
    goal_to_msg,
    initialpose_to_pose2d,
    planar_transform_to_msg,
    sim_scan_to_msg,
    transforms_to_tf_message,
    vehicle_state_to_odometry,
)
from vphmpc_sim.laser import LaserConfig
from vphmpc_sim.scenario import ScenarioError, load_scenario
from vphmpc_sim.simulator import SimConfig, Simulator
from vphmpc_sim.world import SimulatorError

ODOM_FRAME, BASE_FRAME, LASER_FRAME = 'odom', 'base_link', 'laser'
STARTUP_SETTLE = 0.3  # [s] wall time from seeing the peers (and sending them the pose) to the first scan, at most
STARTUP_POLL = 0.01  # [s] wall time between looks for the peers before the first scan
DIAGNOSTICS_PERIOD = 1.0  # [s] wall time between /diagnostics reports
EPISODE_PERIOD = 1.0  # [s] sim time between /sim/episode messages while nothing but time and path change
WARNING_THROTTLE = 5.0  # [s] wall time between two warnings of one kind (a stream of bad input logs once)

SPECS = (
    ParamSpec(
        'scenario',
        'paper_like',
        'scenario name in config/scenarios, or a path to a scenario YAML; set at run time, it is loaded and its '
        'first episode begins (a scenario that fails to load is rejected and the current one goes on)',
    ),
    ParamSpec('vehicle', '', "vehicle name in config/vehicles or a YAML path; empty: the scenario's", read_only=True),
    ParamSpec(
        'seed',
        0,
        'seed of the laser-noise generator, reseeded at each episode (a change acts from the next)',
        low=0,
        high=2**31 - 1,
    ),
    ParamSpec(
        'real_time_factor', 0.0, 'simulated time per wall time; 0 = lock-step with the controller', '-', 0.0, 1000.0
    ),
    ParamSpec('physics_dt', 0.01, 'fixed physics time step', 's', 1e-4, 0.05, read_only=True),
    ParamSpec(
        'laser_rate',
        20.0,
        'scans per simulated second (the period must be whole physics steps)',
        'Hz',
        0.1,
        1000.0,
        read_only=True,
    ),
    ParamSpec('laser_beams', 181, 'number of beams', '-', 1, 10000, read_only=True),
    ParamSpec(
        'laser_fov',
        math.pi,
        'angle from the first to the last beam, centred on the heading',
        'rad',
        1e-3,
        2.0 * math.pi,
        read_only=True,
    ),
    ParamSpec('laser_range_min', 0.0, 'closer hits are reported as -inf', 'm', 0.0, 10.0, read_only=True),
    ParamSpec('laser_range_max', 80.0, 'no hit within it is reported as +inf', 'm', 0.1, 1000.0, read_only=True),
    ParamSpec('laser_noise_std', 0.01, 'standard deviation of the Gaussian range noise', 'm', 0.0, 1.0, read_only=True),
    ParamSpec(
        'lockstep_timeout', 1.0, 'lock-step: wall time to wait for a /drive before advancing anyway', 's', 1e-3, 60.0
    ),
    ParamSpec(
        'startup_timeout',
        10.0,
        'wall time to wait for a /scan subscriber and a /drive '
        'publisher before the first scan, in lock-step and in real time (0 = do not wait)',
        's',
        0.0,
        600.0,
        read_only=True,
    ),
    ParamSpec(
        'min_scan_subscribers',
        1,
        '/scan subscribers to wait for before the first scan (the '
        'episode runner counts vph_node, mpc_node, itself and the recorder, so that none misses the start)',
        '-',
        0,
        100,
        read_only=True,
    ),
    ParamSpec(
        'min_goal_subscribers',
        0,
        '/goal_pose subscribers to wait for, and to have acknowledged the '
        'goal, before the first scan (the episode runner counts vph_node, the scan baselines and the '
        'recorder: a first scan before vph_node had the goal was answered with a brake, and the run differed '
        'from the next one; a latched sample missed at the match is resent only at the next DDS heartbeat, '
        'seen 3 s later)',
        '-',
        0,
        100,
        read_only=True,
    ),
    ParamSpec(
        'min_episode_subscribers',
        0,
        '/sim/episode subscribers to wait for before the first scan (the episode runner counts vph_node, '
        'mpc_node, its own monitor and the recorder: a monitor that matched only after a short episode ended '
        'learnt of the end 1.3-2.6 s late, from the latched sample resent at the match)',
        '-',
        0,
        100,
        read_only=True,
    ),
    ParamSpec(
        'actuation_delay',
        0.0,
        'simulated time from receiving a command to acting on it (whole physics steps)',
        's',
        0.0,
        1.0,
        read_only=True,
    ),
    ParamSpec('result_path', '', 'JSON file written when the episode ends and at exit; empty = none'),
    ParamSpec('shutdown_on_done', False, 'exit once the episode has ended (after writing the result)'),
    ParamSpec('gui', False, 'open the PyBullet GUI (needs a display)', read_only=True),
)


@dataclass(frozen=True)
class SimNodeConfig:
    """The validated parameters of sim_node."""

    scenario: str
    vehicle: str
    seed: int
    real_time_factor: float  # [-]
    sim: SimConfig
    lockstep_timeout: float  # [s] wall
    startup_timeout: float  # [s] wall
    min_scan_subscribers: int
    min_goal_subscribers: int
    min_episode_subscribers: int
    result_path: str
    shutdown_on_done: bool


def build_config(v: dict[str, Any]) -> SimNodeConfig:
    """Parameter values (already type/range checked) -> :class:`SimNodeConfig`; raises :class:`ParameterError`
    naming the parameters of a combination that does not work.
    """
    steps = 1.0 / (v['laser_rate'] * v['physics_dt'])
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        raise ParameterError(
            f"parameters 'laser_rate' ({v['laser_rate']} Hz) and 'physics_dt' ({v['physics_dt']} s):"
            ' the laser period must be a whole number of physics steps'
        )
    if v['laser_range_min'] >= v['laser_range_max']:
        raise ParameterError("parameters 'laser_range_min' and 'laser_range_max': need range_min < range_max")
    if not v['scenario']:
        raise ParameterError("parameter 'scenario': must name a scenario")
    laser = LaserConfig(
        num_beams=v['laser_beams'],
        fov=v['laser_fov'],
        range_min=v['laser_range_min'],
        range_max=v['laser_range_max'],
        rate=v['laser_rate'],
        noise_std=v['laser_noise_std'],
    )
    sim = SimConfig(physics_dt=v['physics_dt'], laser=laser, actuation_delay=v['actuation_delay'], gui=v['gui'])
    return SimNodeConfig(
        scenario=v['scenario'],
        vehicle=v['vehicle'],
        seed=v['seed'],
        real_time_factor=v['real_time_factor'],
        sim=sim,
        lockstep_timeout=v['lockstep_timeout'],
        startup_timeout=v['startup_timeout'],
        min_scan_subscribers=v['min_scan_subscribers'],
        min_goal_subscribers=v['min_goal_subscribers'],
        min_episode_subscribers=v['min_episode_subscribers'],
        result_path=v['result_path'],
        shutdown_on_done=v['shutdown_on_done'],
    )


class SimNode(Node):
    """The simulator node; ``finished`` completes once the episode has ended when ``shutdown_on_done`` is set."""

    def __init__(self, **kwargs) -> None:
        super().__init__('sim_node', **kwargs)
        self._sim: Simulator | None = None  # built in _setup, closed in destroy_node
        try:
            self._setup()
        except Exception:
            self.destroy_node()
            raise

    @property
    def sim(self) -> Simulator:
        """The simulator of this node (RuntimeError once the node is destroyed)."""
        if self._sim is None:
            raise RuntimeError('sim_node: the simulator is closed')
        return self._sim

    def _setup(self) -> None:
        self.cfg = build_config(declare_params(self, SPECS))
        install_validating_callback(self, SPECS, self._validate_and_load, self._apply_config)
        scenario = load_scenario(self.cfg.scenario)
        vehicle = load_vehicle(self.cfg.vehicle or scenario.vehicle)
        self._sim = Simulator(scenario, vehicle, self.cfg.sim, np.random.default_rng(self.cfg.seed))
        self._loaded_scenario = self.cfg.scenario  # the parameter value the running scenario was loaded from
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self._scan_pub = advertise(self, LaserScan, 'scan', qos_profile_sensor_data)
        self._odom_pub = advertise(self, Odometry, 'odom', 10)
        self._tf_pub = advertise(self, TFMessage, '/tf', 100)
        self._tf_static_pub = advertise(self, TFMessage, '/tf_static', TF_STATIC_QOS)
        self._clock_pub = advertise(self, ClockMsg, '/clock', 10)
        self._goal_pub = advertise(self, PoseStamped, 'goal_pose', latched)
        self._episode_pub = advertise(self, DiagnosticArray, 'sim/episode', latched)
        self._diag_pub = advertise(self, DiagnosticArray, '/diagnostics', 10)
        self._drive_sub = subscribe(self, AckermannDriveStamped, 'drive', self._on_drive, 10)
        subscribe(self, PoseWithCovarianceStamped, 'initialpose', self._on_initialpose, 10)
        # the referee's one look at the controller: an episode whose controller reports stuck ends as stuck
        subscribe(self, DiagnosticArray, 'vph/status', self._on_vph_status, 10)
        self.create_service(Trigger, 'sim/reset', self._on_reset)
        self.finished = Future()
        # process lifetime counters (/diagnostics); those of one episode are in _begin_node_episode
        self.missed_deadlines = 0
        self.commands_received = 0
        self.scans_published = 0
        self.commands_before_first_scan = 0  # dropped: they answer the previous episode
        self.initialpose_rejected = 0
        self.scenario_load_failures = 0
        self._past_ignored = self._past_saturated = 0  # the simulator's counters of the episodes before this one
        self._simulated = 0.0  # [s] sim time advanced over every episode
        self._last_problem = ''  # the last rejected scenario or initial pose, for /diagnostics
        self._scan_sent_at = 0.0  # [s] wall (monotonic) time the last scan left publish()
        self._published_at = 0.0  # [s] wall (monotonic) time of the last scan
        self._wall_start = time.monotonic()
        self._compute_times: list[float] = []  # [s] per cycle since the last report
        self._report = {'simulated': 0.0, 'wall': time.monotonic(), 'ignored': 0, 'missed': 0, 'problems': 0}
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._step_timer: Timer | None = None
        # polls for the peers until the start; then, in lock-step, fires only when a scan's deadline passes
        self._watchdog = self.create_timer(STARTUP_POLL, self._on_watchdog, clock=self._steady)
        self.create_timer(DIAGNOSTICS_PERIOD, self._on_diagnostics, clock=self._steady)
        self.episode_id = -1
        self.get_logger().info(
            f'scenario {scenario.name!r} ({scenario.source}), vehicle {vehicle.name}, seed {self.cfg.seed}, '
            + ('lock-step' if self.cfg.real_time_factor == 0.0 else f'real-time factor {self.cfg.real_time_factor}')
        )
        self._begin_node_episode()

    # --- episodes ---------------------------------------------------------------------------------------------

    def _begin_node_episode(self) -> None:
        """The node's side of a new episode, once the simulator has begun it: stop stepping, the next id, this
        episode's counters and timings afresh, the start-up wait again (see :meth:`_on_watchdog`), and the goal
        and the episode published.
        """
        if self._step_timer is not None:
            self.destroy_timer(self._step_timer)
            self._step_timer = None
        self.episode_id += 1
        self._awaiting: tuple[int, int] | None = None  # stamp key of the scan waiting for its /drive
        self._started = False
        self._done = False
        self._waiting_since = time.monotonic()  # [s] wall: the start-up wait began
        self._peers_seen_at: float | None = None
        self._episode_counts = {'missed_deadlines': 0, 'commands_received': 0}
        self._answer_times: list[float] = []  # [s] wall, lock-step: scan sent -> its /drive received
        self._commands: list[tuple[float, float, float]] = []  # (stamp [s], steering [rad], speed [m/s]) acted on
        self._episode_wall: tuple[float, float | None] | None = None  # [s] monotonic: first scan, end
        self._goal_index = -1
        laser = self.sim.layout.laser  # fixed on the body: one static transform (REP 105), latched
        self._tf_static_pub.publish(
            transforms_to_tf_message(
                [planar_transform_to_msg(laser[0], laser[1], laser[2], 0.0, self._stamp(), BASE_FRAME, LASER_FRAME)]
            )
        )
        self._episode_sent: tuple[str, int, float] | None = None  # (status, waypoint, sim time [s]) last published
        period_ns = int(STARTUP_POLL * 1e9)
        if self._watchdog.timer_period_ns != period_ns:
            self._watchdog.timer_period_ns = period_ns
        self._watchdog.reset()
        if self.episode_id > 0:
            start = self.sim.start
            self.get_logger().info(
                f'episode {self.episode_id}: scenario {self.sim.scenario.name!r} from ({start.x:.3f}, '
                f'{start.y:.3f}, {start.yaw:.3f}), seed {self.cfg.seed}, sim time 0'
            )
        self._publish_goal()
        self._publish_episode()

    def _new_episode(self, begin: Callable[[], Any]) -> Any:
        """Call ``begin``, which begins a new episode in the simulator (or raises having changed nothing), then
        the node's side of it. Returns what ``begin`` returns.
        """
        ignored, saturated = self.sim.commands_ignored, self.sim.commands_saturated
        outcome = begin()
        self._past_ignored += ignored
        self._past_saturated += saturated
        self._begin_node_episode()
        return outcome

    def _rng(self, seed: int | None = None) -> np.random.Generator:
        """A new laser-noise generator seeded with ``seed`` (default: the ``seed`` parameter)."""
        return np.random.default_rng(self.cfg.seed if seed is None else seed)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """``sim/reset``: the current episode again from its start, as a new episode."""
        try:
            self._new_episode(lambda: self.sim.reset(self._rng()))
        except Exception as exc:  # a failing reset must not take the long-lived node down
            response.success, response.message = False, f'reset failed: {type(exc).__name__}: {exc}'
            self.get_logger().error(response.message)
            return response
        start = self.sim.start
        response.success = True
        response.message = (
            f'episode {self.episode_id}: scenario {self.sim.scenario.name!r} from ({start.x}, {start.y}, '
            f'{start.yaw}), sim time 0'
        )
        return response

    def _on_initialpose(self, msg: PoseWithCovarianceStamped) -> None:
        """``initialpose``: a new episode from that pose of base_link in ``odom``; rejected (counted) in another
        frame, with a non-finite field, or when the body there touches an obstacle (the scenario's start check).
        """
        try:
            frame, pose = initialpose_to_pose2d(msg)
            if frame != ODOM_FRAME:
                raise ValueError(f'frame {frame!r}: poses must be in {ODOM_FRAME!r}')
            self._new_episode(lambda: self.sim.reset(self._rng(), pose))  # ScenarioError: touches an obstacle
        except Exception as exc:  # bad input must not take the long-lived node down
            detail = str(exc) if isinstance(exc, ValueError) else f'{type(exc).__name__}: {exc}'
            self.initialpose_rejected += 1
            self._last_problem = f'/initialpose rejected: {detail}'
            self.get_logger().warning(self._last_problem, throttle_duration_sec=WARNING_THROTTLE)

    def _validate_and_load(self, values: dict[str, Any]) -> SimNodeConfig:
        """The parameter callback's build step: :func:`build_config`, then, when ``scenario`` is set to a new value,
        the scenario is loaded and its first episode begun. The load is here, the last step of the validation, so
        that a failure rejects the change with its message (``install_validating_callback`` applies the config
        at once when this returns).
        """
        cfg = build_config(values)
        if cfg.scenario != self._loaded_scenario:
            self._load(cfg)
        return cfg

    def _load(self, cfg: SimNodeConfig) -> None:
        """Load ``cfg.scenario`` (with ``cfg.vehicle`` or its own) and begin its first episode; on any failure the
        running episode goes on, and a :class:`ParameterError` naming the parameter, the file and the field is
        raised and reported on /diagnostics.
        """
        began = time.perf_counter()
        try:
            scenario = load_scenario(cfg.scenario)
            vehicle = load_vehicle(cfg.vehicle or scenario.vehicle)
            kept = self._new_episode(lambda: self.sim.load(scenario, vehicle, self._rng(cfg.seed)))
        except Exception as exc:  # whatever the file holds, the long-lived node must not die of it
            detail = (
                str(exc) if isinstance(exc, (ScenarioError, VehicleConfigError)) else f'{type(exc).__name__}: {exc}'
            )
            self.scenario_load_failures += 1
            self._last_problem = (
                f"parameter 'scenario': cannot load {cfg.scenario!r}: {detail}; still running scenario "
                f'{self.sim.scenario.name!r}, episode {self.episode_id}'
            )
            self.get_logger().error(self._last_problem)
            self._on_diagnostics()
            raise ParameterError(self._last_problem) from exc
        self._loaded_scenario = cfg.scenario
        self.get_logger().info(
            f'loaded scenario {scenario.name!r} ({scenario.source}), vehicle {vehicle.name}, static world '
            f'{"kept" if kept else "built"}, in {time.perf_counter() - began:.3f} s'
        )

    # --- parameters -----------------------------------------------------------------------------------------

    def _apply_config(self, cfg: SimNodeConfig) -> None:
        """Run-time changes (only the non-read-only parameters can differ; a new scenario is already loaded)."""
        rtf_changed = cfg.real_time_factor != self.cfg.real_time_factor
        timeout_changed = cfg.lockstep_timeout != self.cfg.lockstep_timeout
        self.cfg = cfg
        if rtf_changed and self._started:
            self._start_stepping()
        elif timeout_changed and self._awaiting is not None:
            self._arm_deadline()

    # --- the loop ---------------------------------------------------------------------------------------------

    def _start(self) -> None:
        self._started = True
        self._episode_wall = (time.monotonic(), None)
        self._publish_cycle()
        self._start_stepping()

    def _start_stepping(self) -> None:
        if self._step_timer is not None:
            self.destroy_timer(self._step_timer)
            self._step_timer = None
        if self.cfg.real_time_factor > 0.0:
            self._awaiting = None
            self._watchdog.cancel()
            period = 1.0 / (self.cfg.sim.laser.rate * self.cfg.real_time_factor)
            self._step_timer = self.create_timer(period, self._advance, clock=self._steady)
        else:
            self._arm_deadline()

    def _arm_deadline(self) -> None:
        """Lock-step: wait for the /drive answering the scan just published, at most ``lockstep_timeout``. The
        watchdog timer is re-armed to fire once at the deadline rather than polling: a timer firing every few ms
        would cost each step an executor wake-up.
        """
        self._awaiting = (self._stamp().sec, self._stamp().nanosec)
        self._published_at = time.monotonic()
        period_ns = int(self.cfg.lockstep_timeout * 1e9)
        if self._watchdog.timer_period_ns != period_ns:
            self._watchdog.timer_period_ns = period_ns
        self._watchdog.reset()

    def _stamp(self):
        return sec_to_stamp(self.sim.time)

    def _peers_ready(self) -> bool:
        """The start of an episode (lock-step and real time): enough /scan subscribers, a /drive publisher, and the
        /goal_pose subscribers (and, from the second episode on, those of /sim/episode, which tells the controllers
        that a new episode began) have acknowledged the latest sample. At start-up /sim/episode is not waited for: a
        latched sample missed at the match is resent only at the next DDS heartbeat (seen 3 s later).
        """
        return (
            self._scan_pub.get_subscription_count() >= max(1, self.cfg.min_scan_subscribers)
            and self._goal_pub.get_subscription_count() >= self.cfg.min_goal_subscribers
            and self._goal_pub.wait_for_all_acked(Duration(seconds=0))
            and self._episode_pub.get_subscription_count() >= self.cfg.min_episode_subscribers
            and (self.episode_id == 0 or self._episode_pub.wait_for_all_acked(Duration(seconds=0)))
            and self.count_publishers(self._drive_sub.topic_name) > 0  # resolved: remaps count
        )

    def _on_watchdog(self) -> None:
        if self._done:
            return
        now = time.monotonic()
        if not self._started:
            # in real time too: the episode clock starts once the controller is connected, so that its first
            # seconds are not driven by nobody (beyond startup_timeout it starts anyway, with a warning)
            if self.cfg.startup_timeout == 0.0:
                self._start()
            elif self._peers_ready():
                if self._peers_seen_at is None:
                    self._peers_seen_at = now
                    self._publish_state()  # so that the controller knows the pose before the first scan
                # every reader holds the pose (reliable odometry, acknowledged): the first scan needs no more wait
                held = self._odom_pub.wait_for_all_acked(Duration(seconds=0))
                if held or now - self._peers_seen_at >= STARTUP_SETTLE:
                    self._start()
            elif now - self._waiting_since > self.cfg.startup_timeout:
                self.get_logger().warning(
                    f'no /scan subscriber and /drive publisher after {self.cfg.startup_timeout} s; starting anyway'
                )
                self._start()
            return
        if (
            self._awaiting is not None
            and self.cfg.real_time_factor == 0.0
            and now - self._published_at >= self.cfg.lockstep_timeout
        ):
            self.missed_deadlines += 1
            self._episode_counts['missed_deadlines'] += 1
            self._advance()

    def _on_vph_status(self, msg: DiagnosticArray) -> None:
        """End the episode as ``stuck`` on a ``stuck`` status of one of its scans (a stamp after the clock now is
        one of an earlier episode, whose clock ran further).
        """
        if self._done or not self._started:
            return
        try:
            report = msg_to_vph_status(msg)
        except ValueError:
            return  # not the referee's business: mpc_node reports unreadable statuses
        if report.state is VphState.STUCK and report.stamp <= self.sim.time:
            self.sim.controller_gave_up()
            self._finish()

    def _on_drive(self, msg) -> None:
        self.commands_received += 1
        self._episode_counts['commands_received'] += 1
        if self._done:
            return
        if not self._started:
            self.commands_before_first_scan += 1
            return
        command = drive_msg_to_command(msg)
        if self.sim.command(command):
            self._commands.append((stamp_to_sec(msg.header.stamp), command.steering_angle, command.speed))
        else:
            self.get_logger().warning(
                'ignored a /drive command with a non-finite field', throttle_duration_sec=WARNING_THROTTLE
            )
        if (
            self._awaiting is not None
            and self.cfg.real_time_factor == 0.0
            and stamp_key(msg.header.stamp) >= self._awaiting
        ):
            self._answer_times.append(time.monotonic() - self._scan_sent_at)
            self._advance()

    def _advance(self) -> None:
        """One laser period of simulation, then the next cycle's messages."""
        if self._done:
            return
        self._awaiting = None
        began, before = time.perf_counter(), self.sim.time
        self.sim.advance_scan_period()
        self._compute_times.append(time.perf_counter() - began)
        self._simulated += self.sim.time - before
        self._publish_cycle()
        if self.sim.episode.done:
            self._finish()
        elif self.cfg.real_time_factor == 0.0:
            self._arm_deadline()

    def _state_messages(self) -> list[tuple[Any, Any]]:
        """(publisher, message) of clock, odometry and tf, stamped with the simulated time now. The tf message is
        built only while /tf has a subscriber (RViz, the live view, the recorder; none of the stack's nodes reads it):
        volatile, it reaches only the readers matched when it is sent, so nobody misses one.
        """
        stamp, state = self._stamp(), self.sim.state()
        messages = [
            (self._clock_pub, clock_to_msg(self.sim.time)),
            (self._odom_pub, vehicle_state_to_odometry(state, stamp, ODOM_FRAME, BASE_FRAME)),
        ]
        if self._tf_pub.get_subscription_count() > 0:
            transform = planar_transform_to_msg(
                state.pose.x, state.pose.y, state.z, state.pose.yaw, stamp, ODOM_FRAME, BASE_FRAME
            )
            messages.append((self._tf_pub, transforms_to_tf_message([transform])))
        return messages

    def _publish_state(self) -> None:
        """Clock, odometry and tf, stamped with the simulated time now."""
        for publisher, msg in self._state_messages():
            publisher.publish(msg)

    def _publish_cycle(self) -> None:
        """Clock, odometry and tf, then the scan, all stamped with the simulated time now; then the episode. Every
        message is built (the scan cast) before the first is sent: sent as they were built, the first woke the
        controller's nodes, on the other core or preempting this one, while the scan was still being cast, and they
        woke again for each message (a wake-up costs an rclpy executor ~0.15 ms); sent in a burst, they find them
        together.
        """
        stamp = self._stamp()
        began = time.perf_counter()
        ranges = self.sim.scan()
        if self._compute_times:
            self._compute_times[-1] += time.perf_counter() - began
        messages = self._state_messages()
        scan = sim_scan_to_msg(ranges, self.sim.config.laser, stamp, LASER_FRAME)
        for publisher, msg in messages:
            publisher.publish(msg)
        self._scan_pub.publish(scan)
        self._scan_sent_at = time.monotonic()
        self.scans_published += 1
        self._publish_goal()
        self._publish_episode()

    def _publish_goal(self) -> None:
        if self.sim.episode.waypoint != self._goal_index:
            self._goal_index = self.sim.episode.waypoint
            goal = self.sim.current_goal
            self._goal_pub.publish(goal_to_msg(goal.x, goal.y, self._stamp(), ODOM_FRAME))

    def _publish_episode(self) -> None:
        """The episode, when its status or waypoint changes and every EPISODE_PERIOD of sim time: at every scan it
        cost each step a message for a reader (the runner) that needs only the changes and the end.
        """
        episode, sent = self.sim.episode, self._episode_sent
        if (
            sent is not None
            and (episode.status.value, episode.waypoint) == sent[:2]
            and self.sim.time - sent[2] < EPISODE_PERIOD - 1e-9
        ):
            return
        self._episode_sent = (episode.status.value, episode.waypoint, self.sim.time)
        self._episode_pub.publish(episode_to_msg(episode, self._stamp(), self.episode_id))

    def _finish(self) -> None:
        # an end outside a cycle (the controller gave up) has not been published yet: every reader of sim/episode
        # (the runner of a long-lived stack, the controllers' final reports) learns of the end from this message
        self._publish_episode()
        self._done = True
        self._awaiting = None
        self._watchdog.cancel()
        if self._episode_wall is not None:
            self._episode_wall = (self._episode_wall[0], time.monotonic())
        if self._step_timer is not None:
            self.destroy_timer(self._step_timer)
            self._step_timer = None
        episode = self.sim.episode
        self.get_logger().info(
            f'episode {self.episode_id} {episode.status.value} at t = {episode.time:.2f} s, path '
            f'{episode.path_length:.2f} m, min clearance {episode.min_clearance:.3f} m'
        )
        self.write_result()
        if self.cfg.shutdown_on_done and not self.finished.done():
            self.finished.set_result(episode.status.value)

    # --- reporting --------------------------------------------------------------------------------------------

    def _on_diagnostics(self) -> None:
        """The /diagnostics report: counters over the process' lifetime, the episode and its sim time; WARN when
        commands were ignored, deadlines missed, or a scenario or an initial pose rejected since the last report
        (the message then says the latest rejection).
        """
        now, rep = time.monotonic(), self._report
        rtf = (self._simulated - rep['simulated']) / max(now - rep['wall'], 1e-9)
        ignored, missed = self._past_ignored + self.sim.commands_ignored, self.missed_deadlines
        problems = self.initialpose_rejected + self.scenario_load_failures
        level = 'warn' if ignored > rep['ignored'] or missed > rep['missed'] or problems > rep['problems'] else 'ok'
        message = 'done' if self._done else ('running' if self._started else 'waiting for the controller')
        if problems > rep['problems']:
            message = f'{message}; {self._last_problem}'
        values = [
            ('episode', self.episode_id),
            ('scenario', self.sim.scenario.name),
            ('sim_time', float(self.sim.time)),
            ('real_time_factor', float(rtf)),
            ('missed_deadlines', missed),
            ('commands_received', self.commands_received),
            ('commands_ignored_nonfinite', ignored),
            ('commands_saturated', self._past_saturated + self.sim.commands_saturated),
            ('commands_before_first_scan', self.commands_before_first_scan),
            ('scans_published', self.scans_published),
            ('initialpose_rejected', self.initialpose_rejected),
            ('scenario_load_failures', self.scenario_load_failures),
        ]
        if self._last_problem:
            values.append(('last_rejection', self._last_problem))
        if self._compute_times:
            values.append(('compute_time_ms', float(np.mean(self._compute_times) * 1e3)))
        self._compute_times = []
        self._report = {
            'simulated': self._simulated,
            'wall': now,
            'ignored': ignored,
            'missed': missed,
            'problems': problems,
        }
        self._diag_pub.publish(
            diagnostics_to_msg(
                'sim_node: simulator', level, message, values, self.get_clock().now().to_msg(), 'sim_node'
            )
        )

    def result(self) -> dict[str, Any]:
        """The current episode's result as written to ``result_path`` (infinities as null); ``wall_time`` is the
        process' lifetime so far.
        """
        episode, scenario, start = self.sim.episode, self.sim.scenario, self.sim.start
        collision = episode.collision
        return {
            'episode': self.episode_id,
            'scenario': scenario.name,
            'scenario_file': scenario.source,
            'vehicle': self.sim.vehicle.name,
            'seed': self.cfg.seed,
            'start': {'x': start.x, 'y': start.y, 'yaw': start.yaw},
            'outcome': episode.status.value,
            'time': episode.time,
            'path_length': episode.path_length,
            'waypoint': episode.waypoint,
            'waypoints': len(scenario.waypoints),
            'min_clearance': episode.min_clearance if math.isfinite(episode.min_clearance) else None,
            'collision': None if collision is None else {'time': collision.time, 'x': collision.x, 'y': collision.y},
            'missed_deadlines': self._episode_counts['missed_deadlines'],
            'commands_received': self._episode_counts['commands_received'],
            'commands_ignored_nonfinite': self.sim.commands_ignored,
            'commands_saturated': self.sim.commands_saturated,
            'real_time_factor': self.cfg.real_time_factor,
            'wall_time': time.monotonic() - self._wall_start,
            'episode_wall_time': self._episode_wall_time(),
            'scan_to_drive_ms': self._answer_percentiles_ms(),
            'trajectory': {
                'columns': ['t', 'x', 'y', 'yaw', 'speed_setpoint', 'steering_angle'],
                'rows': [list(row) for row in self.sim.trajectory],
            },
            'commands': {'columns': ['stamp', 'steering_angle', 'speed'], 'rows': [list(c) for c in self._commands]},
        }

    def _episode_wall_time(self) -> float | None:
        """Wall time [s] from the first scan to the end of the episode (to now while it runs; None before it)."""
        if self._episode_wall is None:
            return None
        began, ended = self._episode_wall
        return (time.monotonic() if ended is None else ended) - began

    def _answer_percentiles_ms(self) -> dict[str, float]:
        """Lock-step: p50 and p99 [ms] of the wall time from a scan's publication to the arrival of the /drive
        answering it, measured here, in one process on one clock (empty without answers).
        """
        if not self._answer_times:
            return {}
        ms = np.asarray(self._answer_times) * 1e3
        return {'p50': float(np.percentile(ms, 50)), 'p99': float(np.percentile(ms, 99)), 'n': int(ms.size)}

    def write_result(self) -> None:
        """Write :meth:`result` to ``result_path`` (atomically), if one is set."""
        if not self.cfg.result_path or self._sim is None:
            return
        path = Path(self.cfg.result_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + '.tmp')
        tmp.write_text(json.dumps(self.result(), indent=1))
        os.replace(tmp, path)

    def destroy_node(self) -> None:
        """Write the result, close the simulator, then destroy the node."""
        if self._sim is not None:
            if hasattr(self, '_episode_counts'):  # an episode began
                self.write_result()
            self._sim.close()
            self._sim = None
        super().destroy_node()


def spin_until_finished(node: SimNode, executor) -> None:
    """Spin the simulator alone until its episode ends (``shutdown_on_done``) or the context shuts down."""
    executor.add_node(node)
    spin_until_done(executor, node.finished)


def main(args: list[str] | None = None) -> int:
    """Entry point (``ros2 run vphmpc_ros sim_node``); exit code 2 for bad parameters, scenario or vehicle files,
    or a simulator that cannot start. It returns when the episode ends (``shutdown_on_done``) or at shutdown.
    """
    return run_node(
        'sim_node',
        SimNode,
        args,
        configuration_errors=(*CONFIGURATION_ERRORS, SimulatorError),
        spin=spin_until_finished,
    )


if __name__ == '__main__':
    sys.exit(main())
