"""``mpc_node``: VPH+'s status and desired heading (or the scan) in, steering and speed commands out (paper §III.F).

Topics are relative (remap or namespace them), but ``/diagnostics``. Subscribes ``odom`` (``nav_msgs/Odometry``),
``vph/status`` (``diagnostic_msgs/DiagnosticArray``), ``scan`` (``sensor_msgs/LaserScan``, sensor-data QoS) and, by
the controller's family (:mod:`vphmpc_ros.core.registry`), ``vph/desired_heading`` (``geometry_msgs/PoseStamped``;
``vphmpc``, ``vph_only``) or ``goal_pose`` (``geometry_msgs/PoseStamped`` in the odometry frame, from a volatile or a
latched publisher: :mod:`vphmpc_ros.ros.goals`; ``ftg``, ``dwa``; a goal in another frame is not used: no goal, a
brake, until one in the odometry frame arrives). Publishes ``drive`` (``ackermann_msgs/AckermannDriveStamped``),
``mpc/predicted_path`` (``nav_msgs/Path``, built only while subscribed) and ``/diagnostics`` (the last command,
compute and solve times, counters: at once when the command's source or state changes, else every second of wall
time).

The topic contract (README): every status is answered with exactly one ``drive`` stamped with it, the controller's
command or a brake (speed 0, steering held) with a reason; while data is missing, a watchdog brake stamped now every
``sample_time``, never before the first status. The rules are :mod:`vphmpc_ros.core.pairing`'s, the controllers
:mod:`vphmpc_ros.core.controllers`'. This node is the adapter between them: messages into pairing events, the
pairing's actions into controller calls and messages, and the two timers the pairing needs (its tick every
``sample_time`` on the node clock, sim time with ``use_sim_time``; the odometry wait on the steady clock). The laser
sits ``laser_x`` ahead of base_link (where the controllers place the scan's points): from ``/tf_static`` when it
holds the scan's frame, else the vehicle file's for a scan in ``laser_frame``; scans in another frame are not used
(:mod:`vphmpc_ros.core.laser_pose`; ``/diagnostics`` says which). A change of
``controller`` within a family applies at run time; one between the families needs a restart (other topics).

Episodes and time sanity (beyond the paper, :mod:`vphmpc_ros.core.time_sanity`): a new episode id on
``sim/episode`` (``diagnostic_msgs/DiagnosticArray``, transient local, optional: a real robot has none) or the node
clock going back begins a new episode: the pairing, the controller (warm start, point memory, recovery), the steering
held and the counters are rebuilt as at start (the goal stays: the next episode's goal comes before its id).
Odometry, headings, scans and statuses stamped more than ``clock_ahead_tolerance`` ahead of the node clock are
dropped before the pairing and counted (``clock_ahead``): the next correctly stamped status is answered as usual.

Run: ``ros2 run vphmpc_ros mpc_node --ros-args --params-file config/mpc.yaml`` or
``python -m vphmpc_ros.nodes.mpc_node``.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from ackermann_msgs.msg import AckermannDriveStamped
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.timer import Timer
from sensor_msgs.msg import LaserScan

from vphmpc_ros.core.control import CommandSource, ControlInputs, ControlResult
from vphmpc_ros.core.controllers import build_controller
from vphmpc_ros.core.laser_pose import LaserPoses
from vphmpc_ros.core.laser_pose import describe as describe_laser_pose
from vphmpc_ros.core.mpc import MpcParams, params_for_vehicle
from vphmpc_ros.core.pairing import Brake, InputPairing, Solve
from vphmpc_ros.core.registry import DEFAULT_CONTROLLER, Family, family_of
from vphmpc_ros.core.status import VphStatusReport
from vphmpc_ros.core.time_sanity import EpisodeTrigger, EpisodeWatch, stamp_ahead
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.ros.conversions import (
    COMPUTE_WINDOW,
    InputError,
    compute_time_values,
    diagnostics_to_msg,
    drive_command_to_msg,
    laser_scan_to_arrays,
    msg_to_episode_id,
    msg_to_episode_state,
    msg_to_vph_status,
    ns_to_stamp,
    odometry_to_pose2d,
    pose_stamped_to_xy,
    pose_stamped_to_yaw,
    predicted_path_to_msg,
    stamp_to_ns,
    stamp_to_sec,
)
from vphmpc_ros.ros.events import advertise, subscribe
from vphmpc_ros.ros.goals import LATCHED_GOAL_QOS, subscribe_goal
from vphmpc_ros.ros.node_main import run_node
from vphmpc_ros.ros.params import ParamSpec, declare_params, install_validating_callback
from vphmpc_ros.ros.tf_static import static_transform_reader
from vphmpc_ros.ros.timers import DeadlineTimer

NODE_NAME = 'mpc_node'
QOS_DEPTH = 10
ODOM_FRAME = 'odom'  # the frame of goals while no odometry has told its frame
PERIOD_WINDOW = 20  # statuses over which the scan period is measured
DIAGNOSTIC_PERIOD = 1.0  # [s] wall (steady clock, so that reports go on while sim time stands still)
DEFAULTS = MpcParams()

#: Controller settings (``config/mpc.yaml``); defaults are those of :class:`~vphmpc_ros.core.mpc.MpcParams`.
CONTROLLER_SPECS = (
    ParamSpec(
        'controller',
        DEFAULT_CONTROLLER,
        "'vphmpc': the MPC of eq. (16) with our guards; 'paper': the MPC as printed (linearised about the "
        "reference, no guards; run it with vph_node's variant 'paper'); 'vph_only': VPH+ alone, steering = "
        "desired heading minus heading, clipped, no prediction and no rate limit (our law); 'ftg' "
        "(follow-the-gap) and 'dwa' (dynamic window): benchmark baselines deciding on /scan (a change between "
        'the heading and the scan families needs a restart)',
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
        'vphmpc: clearance added to every side of the body rectangle in the path check and the retrace',
        'm',
        0.0,
        1.0,
    ),
    ParamSpec(
        'path_receding',
        DEFAULTS.path_receding,
        'vphmpc: a point the grown body already holds at the current pose is a contact only where the path '
        'brings it deeper (as in the retrace); false = every such point stops the UGV where it stands',
    ),
    ParamSpec(
        'memory_radius',
        DEFAULTS.memory_radius,
        'vphmpc: obstacle points of earlier scans are kept while this near the UGV (beside the body, out of the '
        'laser view); 0 = what the body can sweep in a full retrace and a full-lock turn',
        'm',
        0.0,
        30.0,
    ),
    ParamSpec(
        'recovery_delay',
        DEFAULTS.recovery_delay,
        'vphmpc: time at rest with no way forward before the recovery retraces the path',
        's',
        0.0,
        60.0,
    ),
    ParamSpec('recovery_speed', DEFAULTS.recovery_speed, 'vphmpc: reversing speed of the recovery', 'm/s', 0.0, 5.0),
    ParamSpec(
        'recovery_distance',
        DEFAULTS.recovery_distance,
        'vphmpc: distance retraced (reversing along the path just driven) by the first recovery at a place, k '
        'times this by the k-th; 0 = no recovery',
        'm',
        0.0,
        5.0,
    ),
    ParamSpec(
        'recovery_max_distance',
        DEFAULTS.recovery_max_distance,
        'vphmpc: the most one recovery retraces (the k-th at one place: k times recovery_distance)',
        'm',
        0.0,
        20.0,
    ),
    ParamSpec(
        'recovery_behind_distance',
        DEFAULTS.recovery_behind_distance,
        "vphmpc: a retrace goes on, up to this distance, while vph_node's local planner has its sub-goal behind the "
        'UGV (|subgoal_bearing| > 90 deg: the way out is back along the path just driven); 0 = off',
        'm',
        0.0,
        20.0,
    ),
    ParamSpec(
        'stuck_radius',
        DEFAULTS.stuck_radius,
        'vphmpc: recoveries that start this near each other are at one place',
        'm',
        0.0,
        10.0,
    ),
    ParamSpec(
        'recovery_turn_round',
        DEFAULTS.recovery_turn_round,
        'vphmpc: where vph_node says the way lies behind (way_behind), the recovery turns the car round by a '
        'k-point turn planned on the obstacle memory and seen space (core/turn_round.py) before it retraces; '
        'false = retrace only',
    ),
    ParamSpec(
        'turn_round_segments',
        DEFAULTS.turn_round_segments,
        'vphmpc: the most forward/reverse full-lock segments of one turn-round (at most 3 while a retrace could go on)',
        '',
        1,
        30,
    ),
    ParamSpec(
        'turn_round_tolerance',
        DEFAULTS.turn_round_tolerance,
        "vphmpc: a turn-round ends when the local planner's sub-goal bearing is within this of straight ahead",
        'rad',
        0.05,
        1.5,
    ),
    ParamSpec(
        'turn_round_away',
        DEFAULTS.turn_round_away,
        'vphmpc: driving forward with the way behind (way_behind), the goal this much farther than at the nearest '
        'since: the forward drive leads away, a turn-round begins; 0 = never while driving forward',
        'm',
        0.0,
        10.0,
    ),
    ParamSpec(
        'subgoal_steering_rate',
        DEFAULTS.subgoal_steering_rate,
        "vphmpc: while VPH+ steers to the local planner's sub-goal (the status's subgoal_bearing), the MPC's "
        "steering changes by at most this fraction of the vehicle's max_steering_rate per step; 1 = the full rate "
        '(beyond the paper)',
        '',
        0.01,
        1.0,
    ),
    ParamSpec(
        'follow_reference_path',
        DEFAULTS.follow_reference_path,
        "vphmpc: where vph_node's status carries a kinematic path (reference_path), the MPC's reference points lie "
        "along it instead of on the paper's straight line along the desired heading (beyond the paper)",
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
        'laser_frame',
        'laser',
        "the scan frame the vehicle file's laser_x describes, used while /tf_static has no transform from base_link "
        'to it; scans in a frame that neither knows are not used',
        read_only=True,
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
    ParamSpec(
        'clock_ahead_tolerance',
        0.5,
        'beyond the paper: an odometry, heading, scan or status stamped more than this ahead of the node clock is '
        'rejected (counted as clock_ahead; the watchdog brakes while nothing else comes)',
        's',
        0.001,
        3600.0,
    ),
)
SPECS = NODE_SPECS + CONTROLLER_SPECS


@dataclass(frozen=True)
class MpcNodeConfig:
    """Everything the node needs, validated: the controller's name, the MPC's parameters (the scan family uses only
    their vehicle limits, ``sample_time`` and ``reference_speed``), the watchdog timeout, the odometry wait and the
    tolerance of stamps ahead of the clock [s].
    """

    controller: str  # a name of vphmpc_ros.core.registry
    mpc: MpcParams
    watchdog_timeout: float  # [s]
    odom_wait: float  # [s] wall
    clock_ahead_tolerance: float  # [s]


def vehicle_of(values: dict):
    """The vehicle file of the parameter values; ``ValueError`` naming the parameter when it does not load."""
    try:
        return load_vehicle(values['vehicle'])
    except ValueError as exc:
        raise ValueError(f"parameter 'vehicle': {exc}") from exc


def same_family(current: MpcNodeConfig, new: MpcNodeConfig) -> MpcNodeConfig:
    """``new``, unless its controller is of another family than the one in use (``ValueError``: that changes the
    subscribed topics).
    """
    if family_of(new.controller) is not family_of(current.controller):
        raise ValueError(
            f"parameter 'controller': {current.controller!r} -> {new.controller!r} changes "
            'the topics the node subscribes; restart the node with it'
        )
    return new


#: The odometry this node gives the pairing: ((x [m], y [m], yaw [rad]) of base_link, speed [m/s], frame_id).
_OdometrySample = tuple[tuple[float, float, float], float, str]
#: The scans this node gives the pairing: (ranges (N,) [m], angles (N,) [rad]) (laser_scan_to_arrays).
_ScanArrays = tuple[np.ndarray, np.ndarray]


def control_inputs(solve: Solve, steering: float, goal) -> ControlInputs:
    """The controller's inputs for the pairing's ``solve`` (odometry: ((x, y, yaw), speed, frame)), the steering
    commanded last [rad] and the goal of ``goal_pose`` (x, y) [m] (or None).
    """
    # the pairing carries odometry and scans opaquely; this node gives them as _OdometrySample and _ScanArrays
    pose, speed, _ = cast(_OdometrySample, solve.odometry)
    scan = cast('_ScanArrays | None', solve.scan)
    return ControlInputs(solve.report.stamp, pose, speed, steering, solve.report, solve.heading, scan, goal)


def build_config(values: dict, vehicle=None) -> MpcNodeConfig:
    """Parameter values by name -> :class:`MpcNodeConfig`; ``ValueError`` naming the parameter when invalid.
    ``vehicle`` (a loaded ``VehicleParams``) skips reading the vehicle file again.
    """
    vehicle = vehicle_of(values) if vehicle is None else vehicle
    controller = values['controller']
    family_of(controller)
    settings = {spec.name: values[spec.name] for spec in CONTROLLER_SPECS if spec.name != 'controller'}
    return MpcNodeConfig(
        controller,
        params_for_vehicle(vehicle, **settings),
        values['watchdog_timeout'],
        values['odom_wait'],
        values['clock_ahead_tolerance'],
    )


def read_status(msg: DiagnosticArray) -> tuple[VphStatusReport | None, str]:
    """A ``vph/status`` message -> (its report, ''), or (None, why it is unreadable)."""
    try:
        return msg_to_vph_status(msg), ''
    except ValueError as exc:
        return None, f'unreadable /vph/status: {exc}; braking'


def describe(config: MpcNodeConfig, vehicle: str) -> str:
    """The start-up log line."""
    p = config.mpc
    return (
        f'{config.controller} controller for vehicle {vehicle!r}, '
        f'T = {p.sample_time} s, N_p = {p.prediction_horizon}, N_c = {p.control_horizon}'
    )


def health(result: ControlResult, watchdog_reason: str) -> tuple[str, str]:
    """(level, message) of the /diagnostics report after ``result``, while the watchdog says ``watchdog_reason``."""
    if watchdog_reason:
        return 'warn', f'watchdog: {watchdog_reason}'
    if result.source is CommandSource.FALLBACK:
        return 'warn', f'fallback: solver {result.solver_status}'
    if result.source is CommandSource.BRAKE:
        return 'ok', f'braking: {result.solver_status}'
    return 'ok', 'ok'


@dataclass
class CommandLog:
    """What /diagnostics tells of the node's commands: counters since the episode began, the last command, its
    compute times and the scan period (pure; the node feeds it, and begins a new one with each episode).
    """

    counters: dict = field(
        default_factory=lambda: dict.fromkeys(
            (
                'commands',
                'status_answers',
                'watchdog_brakes',
                'bad_messages',
                'bad_goals',
                'unknown_frame_scans',
                'missing_headings',
                'missing_scans',
                'clock_ahead',
            ),
            0,
        )
    )
    last: ControlResult | None = None
    last_bad_message: str = ''  # '<topic>: <why>' of the last message not used (bad_messages counts them all)
    # [ms] status (or watchdog) -> command published, the last COMPUTE_WINDOW (bounded: nodes run for hours)
    compute_times: deque = field(default_factory=lambda: deque(maxlen=COMPUTE_WINDOW))
    periods: deque = field(default_factory=lambda: deque(maxlen=PERIOD_WINDOW))  # [s] between consecutive statuses
    last_stamp: float | None = None  # [s] of the previous status

    def command(self, result: ControlResult, compute_ms: float, brake: Brake | None = None) -> None:
        """Count a command (``brake``: the pairing's brake it carries out) and its compute time [ms]."""
        self.counters['commands'] += 1
        if brake is None or brake.stamp is not None:
            self.counters['status_answers'] += 1
        if brake is not None:
            counter = {'heading_missing': 'missing_headings', 'scan_missing': 'missing_scans'}.get(brake.reason)
            if counter is None and brake.stamp is None:
                counter = 'watchdog_brakes'
            if counter is not None:
                self.counters[counter] += 1
        self.last = result
        self.compute_times.append(compute_ms)

    def bad_message(self, topic: str, reason: str) -> str:
        """Count a message of ``topic`` that cannot be used because of ``reason``; the log line to write."""
        self.counters['bad_messages'] += 1
        self.last_bad_message = f'{topic}: {reason}'
        return f'ignoring a message on {self.last_bad_message}'

    def status(self, stamp: float, sample_time: float) -> str:
        """A status stamped ``stamp`` [s]: a warning when the median period of the last statuses differs from the
        model's sampling time T [s] by more than 25 % (a single late or dropped scan does not count), else ''.
        """
        previous, self.last_stamp = self.last_stamp, stamp
        if previous is None or stamp <= previous:
            return ''
        self.periods.append(stamp - previous)
        period = self.scan_period()
        if len(self.periods) == PERIOD_WINDOW and abs(period - sample_time) > 0.25 * sample_time:
            return f'scans arrive every {period:.3f} s (median) but sample_time is {sample_time} s: predictions are off'
        return ''

    def scan_period(self) -> float:
        """Median period of the last statuses [s] (NaN before two)."""
        return statistics.median(self.periods) if self.periods else math.nan


def diagnostic_values(
    log: CommandLog, controller: str, vehicle: str, stats, laser_pose: str = ''
) -> list[tuple[str, object]]:
    """The key-value pairs of the /diagnostics report: the last command (``log.last``, not None), the compute times
    of the last ``COMPUTE_WINDOW`` commands and the solve times of the last 1000 solves (``stats``, the controller's
    :class:`~vphmpc_ros.core.control.ControllerStats`), p50 and p99 [ms], where the laser pose comes from
    (``laser_pose``, :func:`vphmpc_ros.core.laser_pose.describe`) and the counters.
    """
    result = log.last
    if result is None:
        raise ValueError('diagnostic_values: no command yet (log.last is None)')
    times = np.array(stats.solve_times) * 1e3 if stats.solve_times else np.array([math.nan])
    return [
        ('controller', controller),
        ('vehicle', vehicle),
        ('command_source', result.source.value),
        ('solver_status', result.solver_status or '-'),
        *compute_time_values(log.compute_times),
        ('solve_time_ms', result.solve_time * 1e3),
        ('solve_time_p50_ms', float(np.percentile(times, 50))),
        ('solve_time_p99_ms', float(np.percentile(times, 99))),
        ('iterations', result.iterations),
        ('steps', stats.steps),
        ('solved', stats.solved),
        ('fallbacks', stats.fallbacks),
        ('brakes', stats.brakes),
        ('invalid_inputs', stats.invalid_inputs),
        ('scan_period_s', log.scan_period()),
        ('laser_pose', laser_pose or 'no scan yet'),
        *log.counters.items(),
        ('last_bad_message', log.last_bad_message or '-'),
    ]


class MpcNode(Node):
    """The ROS adapter of the pairing and the controllers (see the module docstring). ``config``: the configuration
    in use; ``log.counters``: commands, statuses answered, watchdog brakes, bad messages, missing headings and scans.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_params(self, SPECS)
        self._vehicle = vehicle_of(values)
        self._laser_poses = LaserPoses(self._vehicle.laser_x, values['laser_frame'])
        self._laser_x = self._vehicle.laser_x  # [m] ahead of base_link: the vehicle file's, or /tf_static's
        self._laser_pose = ''  # where the laser pose of the last scan came from, for /diagnostics
        config = build_config(values, self._vehicle)
        family = family_of(config.controller)
        self._steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._odom_frame = ODOM_FRAME  # header frame of the newest odometry: the frame goals must be in
        # the goal is the latest of goal_pose, not episode state: a new episode's goal comes before its id
        self._goal: tuple[float, float] | None = None  # [m] of goal_pose, in the odometry frame (scan family)
        # the pairing's odometry wait: when its deadline passes, the waiting status goes with the odometry there is
        self._odom_timer = DeadlineTimer(self, self._steady_clock, self._on_odom_wait_over)
        self._episodes = EpisodeWatch()
        self.config = config  # then replaced by _apply at each valid parameter change
        self._begin_episode(None)
        self._timer: Timer = self.create_timer(config.mpc.sample_time, self._on_timer)
        # the executor (ros/executor.py) runs callbacks in the order the messages arrive: sim_node has the new
        # episode's id acknowledged before its first scan, and a cycle's odometry goes out before its scan, so a new
        # episode id is acted on before the data of that episode, and the odometry and the goal that come with a
        # status are there when it is answered
        subscribe(self, DiagnosticArray, 'sim/episode', self._on_episode, LATCHED_GOAL_QOS)
        self._tf_static = static_transform_reader(self)
        subscribe(self, Odometry, 'odom', self._on_odom, QOS_DEPTH)
        if family is Family.HEADING:
            subscribe(self, PoseStamped, 'vph/desired_heading', self._on_heading, QOS_DEPTH)
        else:
            self._goal_copies = subscribe_goal(self, self._on_goal)
        subscribe(self, LaserScan, 'scan', self._on_scan, qos_profile_sensor_data)
        install_validating_callback(
            self, SPECS, lambda v: same_family(self.config, build_config(v, self._vehicle)), self._apply
        )
        self._drive_pub = advertise(self, AckermannDriveStamped, 'drive', QOS_DEPTH)
        self._path_pub = advertise(self, Path, 'mpc/predicted_path', QOS_DEPTH)
        self._diag_pub = advertise(self, DiagnosticArray, '/diagnostics', QOS_DEPTH)
        subscribe(self, DiagnosticArray, 'vph/status', self._on_status, QOS_DEPTH)
        # a report on each change and a heartbeat, not one per command (that cost every step a message)
        self.create_timer(DIAGNOSTIC_PERIOD, self._publish_diagnostics, clock=self._steady_clock)
        self.get_logger().info(describe(config, self._vehicle.name))

    def _apply(self, config: MpcNodeConfig) -> None:
        """Use a new validated configuration: the controller (and its QP) is rebuilt once."""
        if self.config.mpc.sample_time != config.mpc.sample_time:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(config.mpc.sample_time, self._on_timer)
        self.config = config
        self._controller = build_controller(config.controller, config.mpc, self._laser_vehicle())
        self._pairing.set_timeouts(config.watchdog_timeout, config.odom_wait)

    def _laser_vehicle(self):
        """The vehicle file with the laser where it is (``laser_x`` from /tf_static when that says so)."""
        if self._laser_x == self._vehicle.laser_x:
            return self._vehicle
        return dataclasses.replace(self._vehicle, laser_x=self._laser_x)

    def _scan_laser_x(self, frame_id: str) -> float | None:
        """The laser's position ahead of base_link [m] for a scan in ``frame_id``, None for an unknown frame; a new
        position (/tf_static differs from the vehicle file) rebuilds the controller once, before this scan.
        """
        pose, warnings = self._laser_poses.pose_for(frame_id, self._tf_static.static_tree(frame_id))
        for warning in warnings:
            self.get_logger().warn(warning)
        self._laser_pose = describe_laser_pose(pose, frame_id)
        if pose is None:
            self.log.counters['unknown_frame_scans'] += 1
            self.get_logger().warn(
                f'scan in frame {frame_id!r}: no /tf_static transform from base_link to it, and the vehicle file '
                f'describes {self._laser_poses.laser_frame!r} (parameter laser_frame): not used',
                throttle_duration_sec=5.0,
            )
            return None
        if pose.x != self._laser_x:
            self._laser_x = pose.x
            self._controller = build_controller(self.config.controller, self.config.mpc, self._laser_vehicle())
        return pose.x

    # --- episodes and time sanity (core/time_sanity.py) ---------------------------------------------------------

    def _begin_episode(self, trigger: EpisodeTrigger | None) -> None:
        """Drop every piece of state of the episode (``trigger`` None: the node's start): the pairing (statuses,
        inputs and odometry waiting, the watchdog), the controller (rebuilt: its warm start, point memory, recovery
        and statistics), the steering held, the counters of /diagnostics and the odometry-wait timer; the goal and
        the laser pose stay.
        """
        config = self.config
        self._pairing = InputPairing(family_of(config.controller), config.watchdog_timeout, config.odom_wait)
        self._controller = build_controller(config.controller, config.mpc, self._laser_vehicle())
        self.log = CommandLog()
        self._steering = 0.0  # [rad] the last commanded steering angle (held when braking)
        self._base_frame = 'base_link'  # child frame of the newest odometry: the frame of /drive
        self._reported: tuple[CommandSource, str, str] | None = None  # (source, level, message) last reported
        self._odom_timer.follow(None)
        if trigger is not None:
            self.get_logger().info(
                f'new episode ({trigger.value}, episode id {self._episodes.episode_id}): state reset'
            )

    def _times(self) -> tuple[float, float]:
        """(node clock, steady clock) now [s]. When the node clock went back (a simulator reset, a bag in a loop),
        a new episode begins first: call this before touching the pairing.
        """
        now = self.get_clock().now().nanoseconds
        if self._episodes.clock(now):
            self._begin_episode(EpisodeTrigger.CLOCK_BACK)
        return now * 1e-9, self._steady_clock.now().nanoseconds * 1e-9

    def _accepted(self, stamp, now: float, what: str) -> bool:
        """False (counted, with a throttled warning) when ``stamp`` is more than ``clock_ahead_tolerance`` ahead of
        the node clock ``now`` [s]: the message is dropped before the pairing, where it would outrank every later one.
        """
        tolerance, stamp_s = self.config.clock_ahead_tolerance, stamp_to_sec(stamp)
        if not stamp_ahead(stamp_s, now, tolerance):
            return True
        self.log.counters['clock_ahead'] += 1
        self.get_logger().warn(
            f'ignoring {what} stamped {stamp_s - now:.3f} s ahead of the clock (clock_ahead_tolerance {tolerance} s)',
            throttle_duration_sec=5.0,
        )
        return False

    def _on_episode(self, msg: DiagnosticArray) -> None:
        self._times()
        try:
            episode_id = msg_to_episode_id(msg)
        except ValueError as exc:
            self.log.counters['bad_messages'] += 1
            self.get_logger().warn(f'ignoring sim/episode: {exc}', throttle_duration_sec=5.0)
            return
        if self._episodes.episode(episode_id):
            self._begin_episode(EpisodeTrigger.NEW_EPISODE)
        if self._episodes.ended(msg_to_episode_state(msg)):  # its final report, which a benchmark waits for
            self._publish_diagnostics()

    # --- messages and timers in: events of the pairing -------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        now, _ = self._times()
        if not self._accepted(msg.header.stamp, now, 'odometry'):
            return
        try:
            x, y, yaw, speed = odometry_to_pose2d(msg)
        except InputError as exc:  # a non-finite pose or speed, a quaternion that is no rotation
            self._bad_message('odom', exc)
            return
        self._base_frame = msg.child_frame_id or 'base_link'
        self._odom_frame = msg.header.frame_id or ODOM_FRAME
        odom: _OdometrySample = ((x, y, yaw), speed, msg.header.frame_id or 'odom')
        self._act(self._pairing.odometry(stamp_to_ns(msg.header.stamp), odom, now))

    def _on_heading(self, msg: PoseStamped) -> None:
        now, wall = self._times()
        if not self._accepted(msg.header.stamp, now, 'a desired heading'):
            return
        try:
            yaw = pose_stamped_to_yaw(msg)
        except InputError as exc:  # its status is answered with a brake (heading_missing)
            self._bad_message('vph/desired_heading', exc)
            return
        self._act(self._pairing.heading(stamp_to_ns(msg.header.stamp), yaw, now, wall))

    def _on_scan(self, msg: LaserScan) -> None:
        now, wall = self._times()
        if not self._accepted(msg.header.stamp, now, 'a scan'):
            return
        if self._scan_laser_x(msg.header.frame_id) is None:
            return  # as if it never came: the pairing brakes for the missing scan where the controller needs one
        try:
            scan = laser_scan_to_arrays(msg)  # the header checked, the beams in increasing order
        except InputError as exc:  # vph_node answers the scan with bad_scan (a brake); no input for the pairing
            self._bad_message('scan', exc)
            return
        self._act(self._pairing.scan(stamp_to_ns(msg.header.stamp), scan, now, wall))

    def _on_odom_wait_over(self) -> None:
        now, _ = self._times()
        self._act(self._pairing.odom_wait_over(now))

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            goal = pose_stamped_to_xy(msg)
        except InputError as exc:  # the previous goal stays
            self._bad_message('goal_pose', exc)
            return
        frame_id = msg.header.frame_id
        if frame_id and frame_id != self._odom_frame:
            # no transform to the odometry frame here: stop rather than go on to the goal the sender replaced
            self.log.counters['bad_goals'] += 1
            self._goal = None
            self.get_logger().warn(
                f'goal ({goal[0]:.2f}, {goal[1]:.2f}) is in frame {frame_id!r}, not in the odometry frame '
                f'{self._odom_frame!r}: not used, no goal (braking) until one in the odometry frame arrives'
            )
        else:
            self._goal = goal

    def _bad_message(self, topic: str, reason: Exception) -> None:
        """A message of ``topic`` that cannot be used: counted (/diagnostics), a throttled warning naming the field."""
        self.get_logger().warn(self.log.bad_message(topic, str(reason)), throttle_duration_sec=5.0)

    def _on_status(self, msg: DiagnosticArray) -> None:
        now, wall = self._times()
        if not self._accepted(msg.header.stamp, now, 'a /vph/status'):
            return
        warning = self.log.status(stamp_to_sec(msg.header.stamp), self.config.mpc.sample_time)
        if warning:
            self.get_logger().warn(warning, throttle_duration_sec=30.0)
        report, error = read_status(msg)
        if error:
            self.log.counters['bad_messages'] += 1
            self.get_logger().warn(error, throttle_duration_sec=5.0)
        self._act(self._pairing.status(stamp_to_ns(msg.header.stamp), report, now, wall))

    def _on_timer(self) -> None:
        """The pairing's tick: overdue statuses and the watchdog."""
        self._times()
        now, before = self.get_clock().now(), self._pairing.watchdog_reason
        actions = self._pairing.tick(now.nanoseconds * 1e-9)
        reason = self._pairing.watchdog_reason
        if reason and reason != before:  # one call site per severity (rclpy)
            self.get_logger().warn(f'watchdog: {reason}; braking until data returns')
        elif before and not reason:
            self.get_logger().info('watchdog: data is back')
        self._act(actions, now.to_msg())

    # --- actions out: commands -------------------------------------------------------------------------------

    def _act(self, actions: list, now=None) -> None:
        """Carry out the pairing's actions in order (a watchdog brake is stamped ``now``), then follow the deadline
        of its odometry wait.
        """
        for action in actions:
            started = time.perf_counter()
            if isinstance(action, Solve):
                result = self._controller.step(control_inputs(action, self._steering, self._goal))
                # stamps and odometry are opaque to the pairing; this node gives int ns and _OdometrySample
                frame_id = cast(_OdometrySample, action.odometry)[2]
                self._publish(result, ns_to_stamp(cast(int, action.stamp)), started, frame_id=frame_id)
            else:
                stamp = now if action.stamp is None else ns_to_stamp(cast(int, action.stamp))
                self._publish(self._controller.brake(self._steering, action.reason), stamp, started, action)
        self._odom_timer.follow(self._pairing.odom_deadline)

    def _publish(self, result: ControlResult, stamp, started: float, brake: Brake | None = None, frame_id='') -> None:
        """``result`` on drive (and its predicted path, in ``frame_id``, while read), stamped ``stamp``."""
        self._drive_pub.publish(drive_command_to_msg(result.command, stamp, self._base_frame))
        self._steering = result.command.steering_angle
        self.log.command(result, 1e3 * (time.perf_counter() - started), brake)
        if result.predicted is not None and self._path_pub.get_subscription_count() > 0:
            path = predicted_path_to_msg(result.predicted, stamp, frame_id, self.config.mpc.sample_time)
            self._path_pub.publish(path)
        if (result.source, *health(result, self._pairing.watchdog_reason)) != self._reported:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        if self.log.last is None:  # nothing commanded yet: the vehicle stays at rest (see the module docstring)
            return
        level, message = health(self.log.last, self._pairing.watchdog_reason)
        self._reported = (self.log.last.source, level, message)
        values = diagnostic_values(
            self.log, self.config.controller, self._vehicle.name, self._controller.stats, self._laser_pose
        )
        values += [*self._episodes.diagnostic_values(), ('episode_state', self._episodes.state)]
        stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(diagnostics_to_msg(f'{NODE_NAME}: MPC', level, message, values, stamp, NODE_NAME))


def main(args: list[str] | None = None) -> int:
    """Entry point (``ros2 run vphmpc_ros mpc_node``); exit code 2 for invalid parameters or vehicle file."""
    return run_node(NODE_NAME, MpcNode, args)


if __name__ == '__main__':
    sys.exit(main())
