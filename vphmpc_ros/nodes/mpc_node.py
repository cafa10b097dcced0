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
from collections.abc import Callable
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

from vphmpc_ros.core.baselines import SCAN_CONTROLLERS, ScanController, goal_in_base_link
from vphmpc_ros.core.mpc import CONTROLLERS as MPC_CONTROLLERS
from vphmpc_ros.core.mpc import CommandSource, MpcCommand, MpcController, MpcParams, params_for_vehicle
from vphmpc_ros.core.path_safety import PointMemory, body_discs, scan_points_world
from vphmpc_ros.core.stamp_sync import OdometryBuffer
from vphmpc_ros.core.status import VphState
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.ros.conversions import (
    diagnostics_to_msg,
    drive_command_to_msg,
    laser_scan_to_arrays,
    msg_to_vph_status,
    odometry_to_pose2d,
    pose_stamped_to_xy,
    predicted_path_to_msg,
    quaternion_to_yaw,
    stamp_key,
    stamp_to_sec,
)
from vphmpc_ros.ros.events import advertise, subscribe
from vphmpc_ros.ros.node_main import run_node
from vphmpc_ros.ros.params import ParamSpec, declare_params, install_validating_callback

NODE_NAME = 'mpc_node'
QOS_DEPTH = 10
POINT_MEMORY_RESOLUTION = 0.05  # [m] grid of the remembered scan points (one per cell)
PATH_CHECK_MARGIN = 2.0  # [m] beyond the checked path's length: covers the body's length and discs
MAX_PENDING = 20  # headings (scans) kept waiting for their status; older ones are dropped
GOAL_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
NODE_CONTROLLERS = MPC_CONTROLLERS + SCAN_CONTROLLERS
PERIOD_WINDOW = 20  # statuses over which the scan period is measured
COMPUTE_WINDOW = 20000  # commands over which /diagnostics gives the compute-time percentiles (16 min at 20 Hz)
DIAGNOSTIC_PERIOD = 1.0  # [s] wall (steady clock, so that reports go on while sim time stands still)
DEFAULTS = MpcParams()

#: Controller settings (``config/mpc.yaml``); defaults are those of :class:`~vphmpc_ros.core.mpc.MpcParams`.
CONTROLLER_SPECS = (
    ParamSpec(
        'controller',
        DEFAULTS.controller,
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

    controller: str  # one of NODE_CONTROLLERS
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
    if controller not in NODE_CONTROLLERS:
        raise ValueError(f"parameter 'controller': must be one of {NODE_CONTROLLERS}, got {controller!r}")
    settings = {spec.name: values[spec.name] for spec in CONTROLLER_SPECS}
    if controller in SCAN_CONTROLLERS:
        settings['controller'] = 'vph_only'  # MpcParams validates the shared settings; no QP is built
    return MpcNodeConfig(
        controller, params_for_vehicle(vehicle, **settings), values['watchdog_timeout'], values['odom_wait']
    )


@dataclass
class _PendingStatus:
    report: object  # VphStatusReport
    stamp: object  # builtin_interfaces/Time
    arrived: float  # [s] node clock


Odom = tuple  # ((x [m], y [m], yaw [rad]), speed [m/s], frame_id, child_frame_id)
InputCallback = Callable[[object, object], None]  # (stamp, the paired input)


class HeadingMode:
    """``vphmpc``, ``vph_only``: an ``ok`` status pairs with the desired heading of its stamp, which the
    :class:`~vphmpc_ros.core.mpc.MpcController` follows; a ``blocked`` status is answered without one
    (:meth:`~vphmpc_ros.core.mpc.MpcController.no_direction`: a brake, or the recovery's reverse). For the path check
    the heading also waits for the scan of its stamp (``/scan``, sensor-data QoS), joined here by stamp: the two
    arrive in either order, and lock-step runs stay deterministic.
    """

    controllers = MPC_CONTROLLERS
    drives = frozenset({VphState.OK, VphState.BLOCKED})  # statuses answered with the controller's command
    unpaired = frozenset({VphState.BLOCKED})  # ... of these without a heading
    from_vph = True  # its input comes from vph_node (feeds the watchdog)
    missing = 'heading_missing'  # brake reason when the input of a status never comes

    def __init__(self, node: Node, on_input: InputCallback) -> None:
        self._on_input = on_input
        self._headings: dict[tuple[int, int], float] = {}  # stamp key -> desired heading [rad], waiting for its scan
        self._scans: dict[tuple[int, int], tuple] = {}  # stamp key -> (ranges, angles), waiting for its heading
        self._laser_x = 0.0  # [m] set by controller()
        self._memory: PointMemory | None = None  # recent scan points, set by controller()
        self._odometer = 0.0  # [m] distance travelled, for the memory
        self._last_position: tuple[float, float] | None = None
        subscribe(node, PoseStamped, 'vph/desired_heading', self._on_heading, QOS_DEPTH)
        subscribe(node, LaserScan, 'scan', self._on_scan, qos_profile_sensor_data)

    def _on_heading(self, msg: PoseStamped) -> None:
        key = stamp_key(msg.header.stamp)
        heading = quaternion_to_yaw(msg.pose.orientation)
        scan = self._scans.pop(key, None)
        if scan is None:
            _keep(self._headings, key, heading)
        else:
            self._on_input(msg.header.stamp, (heading, scan))

    def _on_scan(self, msg: LaserScan) -> None:
        key = stamp_key(msg.header.stamp)
        heading = self._headings.pop(key, None)
        if heading is None:
            _keep(self._scans, key, laser_scan_to_arrays(msg))
        else:
            self._on_input(msg.header.stamp, (heading, laser_scan_to_arrays(msg)))

    def controller(self, config: MpcNodeConfig, vehicle) -> MpcController:
        """The controller of ``config``, with the vehicle's body for the path check."""
        self._laser_x = vehicle.laser_x
        self._memory = PointMemory(config.mpc.path_memory, POINT_MEMORY_RESOLUTION)
        body = body_discs(
            vehicle.body_length, vehicle.body_width, vehicle.body_rear_overhang, config.mpc.path_clearance
        )
        return MpcController(config.mpc, body)

    def command(self, controller: MpcController, report, paired, odom: Odom, steering: float) -> MpcCommand:
        """The MPC's (or vph_only's) command for a status ``report`` and its (desired heading [rad], scan); the
        recovery's or a brake for a status without a direction (``paired`` None).
        """
        pose, speed = odom[0], odom[1]
        if self._last_position is not None:
            self._odometer += math.dist(self._last_position, pose[:2])
        self._last_position = tuple(pose[:2])
        if paired is None:
            return controller.no_direction(
                report.stamp,
                np.array(pose),
                steering,
                report.goal_bearing,
                self._memory.recall(self._odometer, pose[:2], PATH_CHECK_MARGIN),
            )
        heading, (ranges, angles) = paired
        p = controller.params
        reach = p.reference_speed * p.prediction_horizon * p.sample_time + PATH_CHECK_MARGIN  # [m] farther: no contact
        self._memory.add(self._odometer, scan_points_world(ranges, angles, pose, self._laser_x, reach))
        obstacles = self._memory.recall(self._odometer, pose[:2], reach)
        return controller.step(
            np.array(pose),
            heading,
            steering,
            report.free_distance,
            report.goal_distance,
            speed,
            obstacles,
            report.stamp,
        )


def _keep(waiting: dict, key, value) -> None:
    """Keep ``value`` under ``key``, dropping the oldest beyond MAX_PENDING."""
    waiting[key] = value
    for old in sorted(waiting)[:-MAX_PENDING]:
        del waiting[old]


class ScanMode:
    """``ftg``, ``dwa``: an ``ok`` or ``blocked`` status pairs with the scan of its stamp, on which the
    :class:`~vphmpc_ros.core.baselines.ScanController` decides, towards the goal of ``/goal_pose`` seen from base_link
    with the odometry of that stamp.
    """

    controllers = SCAN_CONTROLLERS
    drives = frozenset({VphState.OK, VphState.BLOCKED})
    unpaired = frozenset()
    from_vph = False  # scans come from the laser: they must not hide a dead vph_node from the watchdog
    missing = 'scan_missing'

    def __init__(self, node: Node, on_input: InputCallback) -> None:
        self._goal: tuple[float, float] | None = None  # [m] in the odometry's frame
        self._logger = node.get_logger()
        # the goal before the scans: of a goal and a scan ready together the executor takes the first-created first
        subscribe(node, PoseStamped, 'goal_pose', self._on_goal, GOAL_QOS)
        subscribe(
            node,
            LaserScan,
            'scan',
            lambda msg: on_input(msg.header.stamp, laser_scan_to_arrays(msg)),
            qos_profile_sensor_data,
        )

    def _on_goal(self, msg: PoseStamped) -> None:
        goal = pose_stamped_to_xy(msg)
        if all(math.isfinite(v) for v in goal):
            self._goal = goal
        else:
            self._logger.warn(f'ignoring a goal that is not finite: {goal}', throttle_duration_sec=5.0)

    def controller(self, config: MpcNodeConfig, vehicle) -> ScanController:
        """The baseline of ``config``, at most as fast as the MPC's reference speed."""
        return ScanController(config.controller, vehicle, config.mpc.sample_time, config.mpc.reference_speed)

    def command(self, controller: ScanController, report, scan, odom: Odom, steering: float) -> MpcCommand:
        """The baseline's command on ``scan`` (ranges, angles); a brake while no goal has arrived."""
        if self._goal is None:
            return controller.brake(steering, 'no_goal')
        pose, speed = odom[0], odom[1]
        bearing, distance = goal_in_base_link(self._goal, pose)
        return controller.step(scan[0], scan[1], bearing, distance, speed, steering, pose)


def mode_for(controller: str) -> type[HeadingMode] | type[ScanMode]:
    """The mode class of a controller name."""
    return ScanMode if controller in SCAN_CONTROLLERS else HeadingMode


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
        # odometry first: the executor takes ready messages in the order their subscriptions were created, so the
        # odometry of a stamp that arrives with its status is there when the status is answered (no odom_wait timer)
        subscribe(self, Odometry, 'odom', self._on_odom, QOS_DEPTH)
        self._mode = mode_for(config.controller)(self, self._on_input)
        self._apply(config)
        install_validating_callback(self, SPECS, lambda v: self._same_mode(build_config(v, self._vehicle)), self._apply)
        self._drive_pub = advertise(self, AckermannDriveStamped, 'drive', QOS_DEPTH)
        self._path_pub = advertise(self, Path, 'mpc/predicted_path', QOS_DEPTH)
        self._diag_pub = advertise(self, DiagnosticArray, '/diagnostics', QOS_DEPTH)
        subscribe(self, DiagnosticArray, 'vph/status', self._on_status, QOS_DEPTH)

        self._steering = 0.0  # [rad] the last commanded steering angle (held when braking)
        self._odom = None  # ((x, y, yaw), speed, frame_id, child_frame_id), the newest
        self._odoms = OdometryBuffer()  # the same by stamp: each heading uses the odometry of its scan
        self._awaiting_odom = None  # (pending status, heading) whose odometry is still in flight
        self._odom_wait_timer = None
        self._steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._odom_arrived = None  # [s] node clock
        self._vph_arrived = None  # [s] node clock, last status or heading
        self._inputs: dict[tuple[int, int], object] = {}  # stamp key -> desired heading [rad] or scan
        self._statuses: dict[tuple[int, int], _PendingStatus] = {}  # statuses waiting for their heading or scan
        self._answered: tuple[int, int] | None = None  # stamp key of the newest answered status
        self._counters = dict(
            commands=0, status_answers=0, watchdog_brakes=0, bad_messages=0, missing_headings=0, missing_scans=0
        )
        self._watchdog_reason = ''
        self._last_status_stamp: float | None = None  # [s] stamp of the previous status
        self._scan_periods: deque[float] = deque(maxlen=PERIOD_WINDOW)  # [s] between consecutive statuses
        self._last_command: MpcCommand | None = None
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
        if config.controller not in self._mode.controllers:
            raise ValueError(
                f"parameter 'controller': {self._config.controller!r} -> {config.controller!r} changes "
                'the topics the node subscribes; restart the node with it'
            )
        return config

    def _apply(self, config: MpcNodeConfig) -> None:
        """Use a new validated configuration: the controller (and its QP) is rebuilt once."""
        previous = getattr(self, '_config', None)
        self._config = config
        self._controller = self._mode.controller(config, self._vehicle)
        if previous is not None and previous.mpc.sample_time != config.mpc.sample_time:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(config.mpc.sample_time, self._on_timer)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- inputs ----------------------------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        x, y, yaw, speed = odometry_to_pose2d(msg)
        if not all(math.isfinite(v) for v in (x, y, yaw, speed)):
            self._counters['bad_messages'] += 1
            return
        self._odom = ((x, y, yaw), speed, msg.header.frame_id or 'odom', msg.child_frame_id or 'base_link')
        self._odoms.add(stamp_to_sec(msg.header.stamp), self._odom)
        self._odom_arrived = self._now()
        if self._awaiting_odom is not None and self._odoms.covers(stamp_to_sec(self._awaiting_odom[0].stamp)):
            self._answer_awaiting()

    def _on_input(self, stamp, value) -> None:
        """A heading (or, in the scan modes, a scan) stamped ``stamp``: answer its waiting status, or keep it."""
        key = stamp_key(stamp)
        if self._mode.from_vph:
            self._vph_arrived = self._now()
        pending = self._statuses.pop(key, None)
        if pending is not None:
            self._answer(pending, value)
        elif self._answered is None or key > self._answered:
            _keep(self._inputs, key, value)

    def _on_status(self, msg: DiagnosticArray) -> None:
        key = stamp_key(msg.header.stamp)
        self._vph_arrived = self._now()
        self._check_scan_period(stamp_to_sec(msg.header.stamp))
        for old in [k for k in self._statuses if k < key]:  # its heading never came, and a newer scan did
            self._brake_answer(self._statuses.pop(old), self._mode.missing)
        try:
            report = msg_to_vph_status(msg)
        except ValueError as exc:
            self._counters['bad_messages'] += 1
            self.get_logger().warn(f'unreadable /vph/status: {exc}; braking', throttle_duration_sec=5.0)
            self._brake_answer(_PendingStatus(None, msg.header.stamp, self._now()), 'bad_status')
            return
        pending = _PendingStatus(report, msg.header.stamp, self._now())
        if report.state not in self._mode.drives:
            self._inputs.pop(key, None)
            self._brake_answer(pending, report.state.value)
        elif report.state in self._mode.unpaired:
            self._inputs.pop(key, None)
            self._answer(pending, None)
        elif key in self._inputs:
            self._answer(pending, self._inputs.pop(key))
        else:
            self._statuses[key] = pending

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

    # --- outputs ---------------------------------------------------------------------------------------------

    def _odom_fresh(self) -> bool:
        return self._odom_arrived is not None and self._now() - self._odom_arrived <= self._config.watchdog_timeout

    def _answer(self, pending: _PendingStatus, paired) -> None:
        """Answer a status and its heading (or scan) once the odometry of their stamp is here (or ``odom_wait``
        has passed).
        """
        if self._awaiting_odom is not None:  # a newer pair came first: the older one goes with what is there
            self._answer_awaiting()
        if len(self._odoms) == 0 or self._odoms.covers(stamp_to_sec(pending.stamp)):
            self._solve(pending, paired)
            return
        self._awaiting_odom = (pending, paired)
        self._odom_wait_timer = self.create_timer(
            self._config.odom_wait, self._answer_awaiting, clock=self._steady_clock
        )

    def _answer_awaiting(self) -> None:
        awaiting, self._awaiting_odom = self._awaiting_odom, None
        if self._odom_wait_timer is not None:
            self.destroy_timer(self._odom_wait_timer)
            self._odom_wait_timer = None
        if awaiting is not None:
            self._solve(*awaiting)

    def _solve(self, pending: _PendingStatus, paired) -> None:
        """The controller's command for a status and its heading (or scan), published stamped with them."""
        started = time.perf_counter()
        if not self._odom_fresh():
            self._brake_answer(pending, 'no_odom' if self._odom is None else 'odom_stale')
            return
        odom = self._odoms.at(stamp_to_sec(pending.stamp))
        frame_id = odom[2]
        command = self._mode.command(self._controller, pending.report, paired, odom, self._steering)
        self._publish(command, pending.stamp, started)
        if command.predicted is not None and self._path_pub.get_subscription_count() > 0:  # built only for a reader
            self._path_pub.publish(
                predicted_path_to_msg(command.predicted, pending.stamp, frame_id, self._config.mpc.sample_time)
            )

    def _brake_answer(self, pending: _PendingStatus, reason: str) -> None:
        if reason == 'heading_missing':
            self._counters['missing_headings'] += 1
        elif reason == 'scan_missing':
            self._counters['missing_scans'] += 1
        self._publish(self._controller.brake(self._steering, reason), pending.stamp, time.perf_counter())

    def _publish(self, command: MpcCommand, stamp, started: float, answers_status: bool = True) -> None:
        frame = self._odom[3] if self._odom is not None else 'base_link'
        self._drive_pub.publish(drive_command_to_msg(command, stamp, frame))
        self._steering = command.steering_angle
        self._counters['commands'] += 1
        if answers_status:
            self._counters['status_answers'] += 1
            key = stamp_key(stamp)
            self._answered = key if self._answered is None else max(self._answered, key)
            for old in [k for k in self._inputs if k <= self._answered]:
                del self._inputs[old]
        self._last_command = command
        self._compute_times.append(1e3 * (time.perf_counter() - started))
        if (command.source, *self._health(command)) != self._reported:
            self._publish_diagnostics()

    def _missing_data(self, now: float) -> str:
        """Why the watchdog brakes ('' when the data is fresh)."""
        timeout = self._config.watchdog_timeout
        if self._vph_arrived is None:
            return 'no VPH+ data yet'
        if now - self._vph_arrived > timeout:
            return f'no VPH+ status or heading for more than {timeout} s'
        if self._odom is None:
            return 'no odometry yet'
        if not self._odom_fresh():
            return f'no odometry for more than {timeout} s'
        return ''

    def _on_timer(self) -> None:
        """Watchdog: answer statuses whose heading is overdue; brake while VPH+ or odometry data are missing."""
        clock_now = self.get_clock().now()
        now = clock_now.nanoseconds * 1e-9
        for key in [k for k, p in self._statuses.items() if now - p.arrived > self._config.watchdog_timeout]:
            self._brake_answer(self._statuses.pop(key), self._mode.missing)
        reason = self._missing_data(now)
        if reason and reason != self._watchdog_reason:
            self.get_logger().warn(f'watchdog: {reason}; braking until data returns')
        elif not reason and self._watchdog_reason:
            self.get_logger().info('watchdog: data is back')
        self._watchdog_reason = reason
        if reason and self._vph_arrived is not None:  # before the first status: silence (see the module docstring)
            self._counters['watchdog_brakes'] += 1
            self._publish(
                self._controller.brake(self._steering, 'watchdog'),
                clock_now.to_msg(),
                time.perf_counter(),
                answers_status=False,
            )

    def _health(self, command: MpcCommand) -> tuple[str, str]:
        """(level, message) of the /diagnostics report after ``command``."""
        if self._watchdog_reason:
            return 'warn', f'watchdog: {self._watchdog_reason}'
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
