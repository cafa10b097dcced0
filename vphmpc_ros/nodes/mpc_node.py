"""``mpc_node``: the desired heading of VPH+ in, steering and speed commands out (paper §III.F).

Subscribes ``/vph/desired_heading`` (``geometry_msgs/PoseStamped``), ``/vph/status``
(``diagnostic_msgs/DiagnosticArray``), ``/odom`` (``nav_msgs/Odometry``) and ``/scan`` (``sensor_msgs/LaserScan``,
sensor-data QoS, for the path check of :mod:`vphmpc_ros.core.path_safety`); publishes ``/drive``
(``ackermann_msgs/AckermannDriveStamped``), ``/mpc/predicted_path`` (``nav_msgs/Path``, built only while
subscribed) and ``/diagnostics`` (the last command, compute times of the last commands and solve times of the last
solves: at once when the command's
source or state changes, else every second of wall time).

Controller modes (parameter ``controller``), each a small strategy object (:class:`HeadingMode`,
:class:`ScanMode`) that says which message a status pairs with and turns the pair into a command:

- ``vphmpc`` (the MPC of eq. 16) and ``vph_only`` (the paper's baseline) follow the desired heading of VPH+;
- ``ftg`` (follow-the-gap) and ``dwa`` (dynamic window) are benchmark baselines that decide on the scan itself
  (:mod:`vphmpc_ros.core.baselines`): they subscribe ``/scan`` (``sensor_msgs/LaserScan``, ``qos_profile_sensor_data``)
  instead of the heading, and ``/goal_pose`` (``geometry_msgs/PoseStamped``, transient local) for the goal, which
  they see from base_link with the odometry of the scan's stamp. They still answer every ``/vph/status``, with the
  scan of the same stamp (vph_node stamps its status with its scan's): a ``blocked`` status is driven like an
  ``ok`` one (VPH+ finding no direction does not stop a baseline; its own blocked decision brakes), ``no_goal``,
  ``goal_reached``, ``scan_stale`` and ``no_odom`` brake. Switching between these two families needs a restart
  (they subscribe other topics); within a family the mode may change at run time.

Pairing (README topic contract): vph_node publishes one status per scan and, only when it is ``ok``, a heading with
the same stamp. The two (in the scan modes: the status and its scan) are paired by exact stamp; whichever arrives
second triggers the solve. Every status is
answered with exactly one ``/drive`` stamped with it: the MPC's command, or a brake (speed 0, steering held) when the
status is not ``ok``, the odometry is missing or stale, or the heading of an ``ok`` status has not arrived within
``watchdog_timeout`` (or a newer status came first). That one-to-one answer lets a lock-step simulator advance.

Watchdog: once VPH+ data has arrived, while no status or heading has arrived for ``watchdog_timeout``, or no
odometry, a brake stamped with the current time is published every ``sample_time``. At start-up, before the first
status, nothing is published: the vehicle stays at rest, and no brake stamped "now" can race the answer to the
first scan in a lock-step simulator (which would make lock-step runs non-deterministic). Times are the node's clock
(sim time with ``use_sim_time``), so a lock-step simulator that waits for a command never trips it.

Run: ``ros2 run vphmpc_ros mpc_node --ros-args --params-file config/mpc.yaml`` or
``python -m vphmpc_ros.nodes.mpc_node``.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
from ackermann_msgs.msg import AckermannDriveStamped
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

from vphmpc_ros.core.control import CommandSource, ControlInputs, ControlResult
from vphmpc_ros.core.controllers import build_controller
from vphmpc_ros.core.mpc import MpcParams, params_for_vehicle
from vphmpc_ros.core.pairing import Brake, InputPairing, Solve
from vphmpc_ros.core.registry import DEFAULT_CONTROLLER, Family, family_of
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.ros.conversions import (
    diagnostics_to_msg,
    drive_command_to_msg,
    laser_scan_to_arrays,
    msg_to_vph_status,
    ns_to_stamp,
    odometry_to_pose2d,
    pose_stamped_to_xy,
    predicted_path_to_msg,
    quaternion_to_yaw,
    stamp_to_ns,
    stamp_to_sec,
)
from vphmpc_ros.ros.events import advertise, subscribe
from vphmpc_ros.ros.node_main import run_node
from vphmpc_ros.ros.params import ParamSpec, declare_params, install_validating_callback

NODE_NAME = 'mpc_node'
QOS_DEPTH = 10
GOAL_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
PERIOD_WINDOW = 20  # statuses over which the scan period is measured
COMPUTE_WINDOW = 20000  # commands over which /diagnostics gives the compute-time percentiles (16 min at 20 Hz)
DIAGNOSTIC_PERIOD = 1.0  # [s] wall (steady clock, so that reports go on while sim time stands still)
DEFAULTS = MpcParams()

#: Controller settings (``config/mpc.yaml``); defaults are those of :class:`~vphmpc_ros.core.mpc.MpcParams`.
CONTROLLER_SPECS = (
    ParamSpec(
        'controller',
        DEFAULT_CONTROLLER,
        "'vphmpc': the MPC of eq. (16); 'vph_only': the paper's baseline, steering = desired heading minus "
        "heading, clipped, no prediction and no rate limit; 'ftg' (follow-the-gap) and 'dwa' (dynamic "
        'window): benchmark baselines deciding on /scan (a change between the heading and the scan modes '
        'needs a restart)',
    ),
    ParamSpec(
        'sample_time', DEFAULTS.sample_time, 'sampling time T of the prediction model; the scan period', 's', 0.005, 1.0
    ),
    ParamSpec('prediction_horizon', DEFAULTS.prediction_horizon, 'prediction horizon N_p', 'steps', 1, 200),
    ParamSpec(
        'control_horizon',
        DEFAULTS.control_horizon,
        'control horizon N_c (<= N_p); the steering is held after it',
        'steps',
        1,
        200,
    ),
    ParamSpec(
        'q_along', DEFAULTS.q_along, 'Q: weight of the along-track error to the reference points', '1/m^2', 0.0, 1e6
    ),
    ParamSpec(
        'q_cross', DEFAULTS.q_cross, 'Q: weight of the cross-track error to the reference points', '1/m^2', 0.0, 1e6
    ),
    ParamSpec(
        'q_heading', DEFAULTS.q_heading, 'Q: weight of the heading error to the desired direction', '1/rad^2', 0.0, 1e6
    ),
    ParamSpec(
        'r_steering_rate',
        DEFAULTS.r_steering_rate,
        'R: weight of each change of the steering angle',
        '1/rad^2',
        0.0,
        1e6,
    ),
    ParamSpec(
        's_steering', DEFAULTS.s_steering, 'S: weight of the steering angle (U - U_ref, U_ref = 0)', '1/rad^2', 0.0, 1e6
    ),
    ParamSpec(
        'terminal_weight',
        DEFAULTS.terminal_weight,
        'terminal cost Q_f = terminal_weight * Q on the last predicted state (0: none, as in the paper)',
        '',
        0.0,
        1e6,
    ),
    ParamSpec(
        'relinearize',
        DEFAULTS.relinearize,
        'linearise about the previous solution (shifted) instead of the straight reference of the paper',
    ),
    ParamSpec(
        'reference_speed',
        DEFAULTS.reference_speed,
        'speed v_r before the speed law reduces it (stopping within the free distance, near the goal); '
        "at most the vehicle's max_speed; the top speed of the ftg and dwa modes too",
        'm/s',
        0.0,
        10.0,
    ),
    ParamSpec(
        'stop_margin',
        DEFAULTS.stop_margin,
        'distance kept free when stopping along the chosen direction',
        'm',
        0.0,
        10.0,
    ),
    ParamSpec(
        'goal_deceleration',
        DEFAULTS.goal_deceleration,
        'deceleration planned for arriving at the goal: v <= sqrt(2 a d_goal)',
        'm/s^2',
        0.01,
        10.0,
    ),
    ParamSpec(
        'min_turning_speed',
        DEFAULTS.min_turning_speed,
        'floor of the turning reduction v <= v_r cos(m - theta) (beyond the paper); >= reference_speed: off',
        'm/s',
        0.0,
        10.0,
    ),
    ParamSpec(
        'path_check',
        DEFAULTS.path_check,
        'vphmpc: check the predicted path (at v_r) against the scan and stop before a contact (beyond the '
        'paper; needs /scan)',
    ),
    ParamSpec(
        'path_deceleration',
        DEFAULTS.path_deceleration,
        'vphmpc: planned deceleration before a predicted contact, v <= sqrt(2 a s)',
        'm/s^2',
        0.01,
        10.0,
    ),
    ParamSpec(
        'path_clearance',
        DEFAULTS.path_clearance,
        'vphmpc: clearance added to the three body discs of the path check',
        'm',
        0.0,
        1.0,
    ),
    ParamSpec(
        'path_memory',
        DEFAULTS.path_memory,
        'vphmpc: the path check also uses the points of the scans of the last metres travelled (beside the '
        'body, out of the laser view)',
        'm',
        0.0,
        30.0,
    ),
    ParamSpec(
        'recovery_delay',
        DEFAULTS.recovery_delay,
        'vphmpc: time at rest with no way forward before the recovery reverses',
        's',
        0.0,
        60.0,
    ),
    ParamSpec('recovery_speed', DEFAULTS.recovery_speed, 'vphmpc: reversing speed of the recovery', 'm/s', 0.0, 5.0),
    ParamSpec(
        'recovery_distance',
        DEFAULTS.recovery_distance,
        'vphmpc: distance reversed per recovery, blind (the laser looks forward); 0 = no recovery',
        'm',
        0.0,
        5.0,
    ),
    ParamSpec(
        'fallback_speed_factor',
        DEFAULTS.fallback_speed_factor,
        'speed factor of the fallback command when the QP does not solve',
        '',
        0.0,
        1.0,
    ),
    ParamSpec(
        'max_iterations',
        DEFAULTS.max_iterations,
        'OSQP iteration limit per step (deterministic, unlike a time limit)',
        '',
        1,
        100000,
    ),
    ParamSpec('solver_tolerance', DEFAULTS.solver_tolerance, 'OSQP eps_abs = eps_rel', '', 1e-9, 0.1),
)
NODE_SPECS = (
    ParamSpec(
        'vehicle', 'manta', 'vehicle name (config/vehicles/<name>.yaml) or path of a vehicle YAML file', read_only=True
    ),
    ParamSpec(
        'watchdog_timeout',
        0.25,
        'brake when no VPH+ status or heading, or no odometry, arrived for longer',
        's',
        0.01,
        10.0,
    ),
    ParamSpec(
        'odom_wait',
        0.05,
        'wall time a paired heading waits for the odometry of its stamp before it is '
        'used with the newest older one (pairing by stamp keeps lock-step runs deterministic)',
        's',
        0.0,
        1.0,
    ),
)
SPECS = NODE_SPECS + CONTROLLER_SPECS


@dataclass(frozen=True)
class MpcNodeConfig:
    """Everything the node needs, validated: the controller mode, the MPC's parameters (in the scan modes only
    their vehicle limits, ``sample_time`` and ``reference_speed`` are used), and the watchdog timeout [s].
    """

    controller: str  # a name of vphmpc_ros.core.registry
    mpc: MpcParams
    watchdog_timeout: float  # [s]
    odom_wait: float  # [s] wall


def build_config(values: dict, vehicle=None) -> MpcNodeConfig:
    """Parameter values by name -> :class:`MpcNodeConfig`; ``ValueError`` naming the parameter when invalid.
    ``vehicle`` (a loaded ``VehicleParams``) skips reading the vehicle file again.
    """
    if vehicle is None:
        try:
            vehicle = load_vehicle(values['vehicle'])
        except ValueError as exc:
            raise ValueError(f"parameter 'vehicle': {exc}") from exc
    controller = values['controller']
    family_of(controller)
    settings = {spec.name: values[spec.name] for spec in CONTROLLER_SPECS if spec.name != 'controller'}
    return MpcNodeConfig(
        controller, params_for_vehicle(vehicle, **settings), values['watchdog_timeout'], values['odom_wait']
    )


class MpcNode(Node):
    """The thin ROS wrapper of :class:`~vphmpc_ros.core.mpc.MpcController` and of the scan baselines."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_params(self, SPECS)
        try:
            self._vehicle = load_vehicle(values['vehicle'])
        except ValueError as exc:
            raise ValueError(f"parameter 'vehicle': {exc}") from exc
        config = build_config(values, self._vehicle)
        self._family = family_of(config.controller)
        self._goal: tuple[float, float] | None = None  # [m] of /goal_pose, in the odometry's frame (scan family)
        self._pairing = InputPairing(self._family, config.watchdog_timeout, config.odom_wait)
        self._steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        # odometry first, then the heading (the goal), then the scan: the executor takes ready messages in the order
        # their subscriptions were created, so the odometry of a stamp that arrives with its status is there when
        # the status is answered (no odom_wait timer), and a goal that arrives with the first scan is used for it
        subscribe(self, Odometry, 'odom', self._on_odom, QOS_DEPTH)
        if self._family is Family.HEADING:
            subscribe(self, PoseStamped, 'vph/desired_heading', self._on_heading, QOS_DEPTH)
        else:
            subscribe(self, PoseStamped, 'goal_pose', self._on_goal, GOAL_QOS)
        subscribe(self, LaserScan, 'scan', self._on_scan, qos_profile_sensor_data)
        self._apply(config)
        install_validating_callback(self, SPECS, lambda v: self._same_mode(build_config(v, self._vehicle)), self._apply)
        self._drive_pub = advertise(self, AckermannDriveStamped, 'drive', QOS_DEPTH)
        self._path_pub = advertise(self, Path, 'mpc/predicted_path', QOS_DEPTH)
        self._diag_pub = advertise(self, DiagnosticArray, '/diagnostics', QOS_DEPTH)
        subscribe(self, DiagnosticArray, 'vph/status', self._on_status, QOS_DEPTH)

        self._steering = 0.0  # [rad] the last commanded steering angle (held when braking)
        self._base_frame = 'base_link'  # child frame of the newest odometry: the frame of /drive
        self._odom_timer = None  # one-shot, on the steady clock, for the pairing's odom_deadline
        self._odom_timer_deadline: float | None = None
        self._counters = dict(
            commands=0, status_answers=0, watchdog_brakes=0, bad_messages=0, missing_headings=0, missing_scans=0
        )
        self._last_status_stamp: float | None = None  # [s] stamp of the previous status
        self._scan_periods: deque[float] = deque(maxlen=PERIOD_WINDOW)  # [s] between consecutive statuses
        self._last_command: ControlResult | None = None
        # [ms] status (or watchdog) -> command published, the last COMPUTE_WINDOW (bounded: nodes run for hours)
        self._compute_times: deque[float] = deque(maxlen=COMPUTE_WINDOW)
        self._reported = None  # (source, level, message) of the last /diagnostics report
        self._timer = self.create_timer(self._config.mpc.sample_time, self._on_timer)
        # a report on each change and a heartbeat, not one per command: that cost every step a message and its
        # readers' work
        self.create_timer(DIAGNOSTIC_PERIOD, self._publish_diagnostics, clock=self._steady_clock)
        self.get_logger().info(
            f'{self._config.controller} controller for vehicle {self._vehicle.name!r}, '
            f'T = {self._config.mpc.sample_time} s, N_p = {self._config.mpc.prediction_horizon}, '
            f'N_c = {self._config.mpc.control_horizon}'
        )

    # --- configuration ---------------------------------------------------------------------------------------

    def _same_mode(self, config: MpcNodeConfig) -> MpcNodeConfig:
        """``config``, unless it switches between the heading and the scan modes (``ValueError``)."""
        if family_of(config.controller) is not self._family:
            raise ValueError(
                f"parameter 'controller': {self._config.controller!r} -> {config.controller!r} changes "
                'the topics the node subscribes; restart the node with it'
            )
        return config

    def _apply(self, config: MpcNodeConfig) -> None:
        """Use a new validated configuration: the controller (and its QP) is rebuilt once."""
        previous = getattr(self, '_config', None)
        self._config = config
        self._controller = build_controller(config.controller, config.mpc, self._vehicle)
        self._pairing.set_timeouts(config.watchdog_timeout, config.odom_wait)
        if previous is not None and previous.mpc.sample_time != config.mpc.sample_time:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(config.mpc.sample_time, self._on_timer)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _wall(self) -> float:
        return self._steady_clock.now().nanoseconds * 1e-9

    # --- inputs: events of the pairing -----------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        x, y, yaw, speed = odometry_to_pose2d(msg)
        if not all(math.isfinite(v) for v in (x, y, yaw, speed)):
            self._counters['bad_messages'] += 1
            return
        self._base_frame = msg.child_frame_id or 'base_link'
        odom = ((x, y, yaw), speed, msg.header.frame_id or 'odom')
        self._act(self._pairing.odometry(stamp_to_ns(msg.header.stamp), odom, self._now()))

    def _on_heading(self, msg: PoseStamped) -> None:
        heading = quaternion_to_yaw(msg.pose.orientation)
        self._act(self._pairing.heading(stamp_to_ns(msg.header.stamp), heading, self._now(), self._wall()))

    def _on_scan(self, msg: LaserScan) -> None:
        scan = laser_scan_to_arrays(msg)
        self._act(self._pairing.scan(stamp_to_ns(msg.header.stamp), scan, self._now(), self._wall()))

    def _on_goal(self, msg: PoseStamped) -> None:
        goal = pose_stamped_to_xy(msg)
        if all(math.isfinite(v) for v in goal):
            self._goal = goal
        else:
            self.get_logger().warn(f'ignoring a goal that is not finite: {goal}', throttle_duration_sec=5.0)

    def _on_status(self, msg: DiagnosticArray) -> None:
        self._check_scan_period(stamp_to_sec(msg.header.stamp))
        try:
            report = msg_to_vph_status(msg)
        except ValueError as exc:
            self._counters['bad_messages'] += 1
            self.get_logger().warn(f'unreadable /vph/status: {exc}; braking', throttle_duration_sec=5.0)
            report = None
        self._act(self._pairing.status(stamp_to_ns(msg.header.stamp), report, self._now(), self._wall()))

    def _on_odom_wait_over(self) -> None:
        self._act(self._pairing.odom_wait_over(self._now()))

    def _on_timer(self) -> None:
        """Watchdog: answer statuses whose input is overdue; brake while VPH+ or odometry data are missing."""
        clock_now = self.get_clock().now()
        before = self._pairing.watchdog_reason
        actions = self._pairing.tick(clock_now.nanoseconds * 1e-9)
        reason = self._pairing.watchdog_reason
        if reason and reason != before:
            self.get_logger().warn(f'watchdog: {reason}; braking until data returns')
        elif not reason and before:
            self.get_logger().info('watchdog: data is back')
        self._act(actions, clock_now.to_msg())

    def _scan_period(self) -> float:
        """Median period of the last statuses [s] (NaN before two)."""
        return statistics.median(self._scan_periods) if self._scan_periods else math.nan

    def _check_scan_period(self, stamp: float) -> None:
        """The model's sampling time T should be the scan period: warn when the median period of the last
        statuses differs from it by more than 25 % (a single late or dropped scan does not count).
        """
        if self._last_status_stamp is not None and stamp > self._last_status_stamp:
            self._scan_periods.append(stamp - self._last_status_stamp)
            if len(self._scan_periods) == PERIOD_WINDOW:
                sample_time, period = self._config.mpc.sample_time, self._scan_period()
                if abs(period - sample_time) > 0.25 * sample_time:
                    self.get_logger().warn(
                        f'scans arrive every {period:.3f} s (median) but sample_time is '
                        f'{sample_time} s: the predictions are off',
                        throttle_duration_sec=30.0,
                    )
        self._last_status_stamp = stamp

    # --- outputs: the actions of the pairing -----------------------------------------------------------------

    def _act(self, actions: list, now_stamp=None) -> None:
        """Carry out the pairing's actions in order (a watchdog brake is stamped ``now_stamp``), then arm or drop
        the odometry-wait timer for its deadline.
        """
        for action in actions:
            if isinstance(action, Solve):
                self._solve(action)
            else:
                self._brake(action, now_stamp)
        deadline = self._pairing.odom_deadline
        if deadline != self._odom_timer_deadline:
            if self._odom_timer is not None:
                self.destroy_timer(self._odom_timer)
                self._odom_timer = None
            self._odom_timer_deadline = deadline
            if deadline is not None:
                period = max(0.0, deadline - self._wall())
                self._odom_timer = self.create_timer(period, self._on_odom_wait_over, clock=self._steady_clock)

    def _solve(self, solve: Solve) -> None:
        """The controller's command for a status and its inputs, published stamped with them."""
        started = time.perf_counter()
        pose, speed, frame_id = solve.odometry
        inputs = ControlInputs(
            solve.report.stamp, pose, speed, self._steering, solve.report, solve.heading, solve.scan, self._goal
        )
        result = self._controller.step(inputs)
        stamp = ns_to_stamp(solve.stamp)
        self._publish(result, stamp, started)
        if result.predicted is not None and self._path_pub.get_subscription_count() > 0:  # built only for a reader
            self._path_pub.publish(
                predicted_path_to_msg(result.predicted, stamp, frame_id, self._config.mpc.sample_time)
            )

    def _brake(self, brake: Brake, now_stamp) -> None:
        started = time.perf_counter()
        if brake.reason == 'heading_missing':
            self._counters['missing_headings'] += 1
        elif brake.reason == 'scan_missing':
            self._counters['missing_scans'] += 1
        elif brake.stamp is None:
            self._counters['watchdog_brakes'] += 1
        stamp = now_stamp if brake.stamp is None else ns_to_stamp(brake.stamp)
        command = self._controller.brake(self._steering, brake.reason)
        self._publish(command, stamp, started, answers_status=brake.stamp is not None)

    def _publish(self, result: ControlResult, stamp, started: float, answers_status: bool = True) -> None:
        self._drive_pub.publish(drive_command_to_msg(result.command, stamp, self._base_frame))
        self._steering = result.command.steering_angle
        self._counters['commands'] += 1
        if answers_status:
            self._counters['status_answers'] += 1
        self._last_command = result
        self._compute_times.append(1e3 * (time.perf_counter() - started))
        if (result.source, *self._health(result)) != self._reported:
            self._publish_diagnostics()

    def _health(self, command: ControlResult) -> tuple[str, str]:
        """(level, message) of the /diagnostics report after ``command``."""
        if self._pairing.watchdog_reason:
            return 'warn', f'watchdog: {self._pairing.watchdog_reason}'
        if command.source is CommandSource.FALLBACK:
            return 'warn', f'fallback: solver {command.solver_status}'
        if command.source is CommandSource.BRAKE:
            return 'ok', f'braking: {command.solver_status}'
        return 'ok', 'ok'

    def _publish_diagnostics(self) -> None:
        """The last command, and the compute times of the last ``COMPUTE_WINDOW`` commands and the solve times of the
        last 1000 solves (p50, p99) [ms].
        """
        command = self._last_command
        if command is None:  # nothing commanded yet: the vehicle stays at rest (see the module docstring)
            return
        stats = self._controller.stats
        times = np.array(stats.solve_times) * 1e3 if stats.solve_times else np.array([math.nan])
        compute = np.array(self._compute_times)
        level, message = self._health(command)
        self._reported = (command.source, level, message)
        values = [
            ('controller', self._config.controller),
            ('vehicle', self._vehicle.name),
            ('command_source', command.source.value),
            ('solver_status', command.solver_status or '-'),
            ('compute_time_ms', float(compute[-1])),
            ('compute_time_p50_ms', float(np.percentile(compute, 50))),
            ('compute_time_p99_ms', float(np.percentile(compute, 99))),
            ('solve_time_ms', command.solve_time * 1e3),
            ('solve_time_p50_ms', float(np.percentile(times, 50))),
            ('solve_time_p99_ms', float(np.percentile(times, 99))),
            ('iterations', command.iterations),
            ('steps', stats.steps),
            ('solved', stats.solved),
            ('fallbacks', stats.fallbacks),
            ('brakes', stats.brakes),
            ('invalid_inputs', stats.invalid_inputs),
            ('scan_period_s', self._scan_period()),
            *self._counters.items(),
        ]
        self._diag_pub.publish(
            diagnostics_to_msg(f'{NODE_NAME}: MPC', level, message, values, self.get_clock().now().to_msg(), NODE_NAME)
        )

    @property
    def config(self) -> MpcNodeConfig:
        """The configuration in use."""
        return self._config

    @property
    def counters(self) -> dict:
        """Commands published, statuses answered, watchdog brakes, bad messages, missing headings and scans."""
        return dict(self._counters)


def main(args: list[str] | None = None) -> int:
    """Entry point (``ros2 run vphmpc_ros mpc_node``); exit code 2 for invalid parameters or vehicle file."""
    return run_node(NODE_NAME, MpcNode, args)


if __name__ == '__main__':
    sys.exit(main())
