"""vph_node: VPH+ (paper §III.A–E) on every laser scan -> the desired heading, and a status the controller obeys.

Subscribes ``scan`` (``sensor_msgs/LaserScan``, sensor-data QoS), ``odom`` (``nav_msgs/Odometry``) and ``goal_pose``
(``geometry_msgs/PoseStamped`` in the odom frame, reliable + transient local, as RViz's "2D Goal Pose" sends it).
For each scan it publishes exactly one ``vph/status`` (``diagnostic_msgs/DiagnosticArray``, stamp = the scan's) and,
only when that status is ``ok``, one ``vph/desired_heading`` (``geometry_msgs/PoseStamped``, same stamp), in that
order; then ``vph/histogram`` and ``vph/markers`` for RViz (built only while subscribed). A timer on the node clock
(sim time with ``use_sim_time``) publishes ``scan_stale`` while no scan has arrived for ``scan_timeout``;
``/diagnostics`` reports health and compute time every ``diagnostic_period``. Topic names are relative: remap or
namespace them.

Episodes and time sanity (beyond the paper, :mod:`vphmpc_ros.core.time_sanity`): a new episode id on
``sim/episode`` (``diagnostic_msgs/DiagnosticArray``, transient local, optional: a real robot has none) or the node
clock going back begins a new episode: the odometry, the scan waiting for it, the previous direction, the staleness
clock and the counters are dropped (the goal stays: the next episode's goal comes before its id). A scan or odometry
stamped more than ``clock_ahead_tolerance`` ahead of the node clock is rejected and counted; such a scan is answered
with ``clock_ahead``, stamped now.

The node is a thin shell over :func:`vphmpc_ros.core.vph.compute_direction`. The scan is in the laser frame, the
laser sitting ``laser_x`` ahead of ``base_link`` on the centre line (from ``config/vehicles/<vehicle>.yaml``); the
node gives the goal's bearing and distance from the laser, with the odometry of the scan's stamp
(:class:`~vphmpc_ros.core.stamp_sync.OdometryWait`), and VPH+ plans from P_r, its origin ``origin_offset`` behind the
laser (by default the body centre): the goal distance, the goal tolerance and the reported goal values are measured
from P_r.

    ros2 run vphmpc_ros vph_node --ros-args --params-file config/vph.yaml
    python -m vphmpc_ros.nodes.vph_node --ros-args -p vehicle:=f1tenth
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.time import Time
from rclpy.timer import Timer
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import MarkerArray

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.stamp_sync import OdometryWait
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.time_sanity import EpisodeTrigger, EpisodeWatch, stamp_ahead
from vphmpc_ros.core.vehicle import VehicleParams, load_vehicle
from vphmpc_ros.core.vph import (
    VphParams,
    VphResult,
    compute_direction,
    goal_in_laser_frame,
    heading_free_distance,
)
from vphmpc_ros.ros.conversions import (
    desired_heading_to_msg,
    diagnostics_to_msg,
    laser_scan_to_polar,
    msg_to_episode_id,
    odometry_to_pose2d,
    pose_stamped_to_xy,
    stamp_to_ns,
    stamp_to_sec,
    vph_histogram_to_msg,
    vph_markers_to_msg,
    vph_status_to_msg,
)
from vphmpc_ros.ros.events import advertise, subscribe
from vphmpc_ros.ros.node_main import run_node
from vphmpc_ros.ros.params import ParamSpec, declare_params, install_validating_callback
from vphmpc_ros.ros.timers import DeadlineTimer

NODE_NAME = 'vph_node'
_LOG_THROTTLE = 5.0  # [s] (steady clock) at most one repeated warning per this long

VEHICLE_SPEC = ParamSpec(
    'vehicle',
    'manta',
    'vehicle name (config/vehicles/<name>.yaml) or path of a vehicle '
    'YAML: gives laser_x and the defaults of robot_radius and brake_deceleration',
    read_only=True,
)


def vehicle_radius(vehicle: VehicleParams) -> float:
    """The paper's R read as the radius of the smallest circle around the body, √(l² + w²)/2 [m], to the mm."""
    return round(0.5 * math.hypot(vehicle.body_length, vehicle.body_width), 3)


def body_centre_offset(vehicle: VehicleParams) -> float:
    """How far the body's centre lies behind the laser [m]: the default P_r of VPH+ (``vph.recentre``)."""
    return round(vehicle.laser_x - (0.5 * vehicle.body_length - vehicle.body_rear_overhang), 3)


def param_specs(vehicle: VehicleParams) -> list[ParamSpec]:
    """Every run-time parameter of vph_node; ``robot_radius`` and ``brake_deceleration`` default from ``vehicle``."""
    core = VphParams()
    return [
        ParamSpec(
            'robot_radius',
            vehicle_radius(vehicle),
            'R: half-width of the strip the UGV sweeps along a '
            'direction and margin kept at its end (eqs. 8-10); default: radius of the circle around the body',
            'm',
            0.01,
            5.0,
        ),
        ParamSpec(
            'origin_offset',
            body_centre_offset(vehicle),
            'P_r, the point VPH+ plans from, this far behind '
            'the laser; default: the body centre, so that the disc of radius R holds the whole body',
            'm',
            0.0,
            5.0,
        ),
        ParamSpec(
            'k_previous',
            core.k_previous,
            'beyond the paper: weight of the deviation from the previous '
            "direction in S (VFH+'s hysteresis; 0 = the paper's eq. 14)",
            '1/rad',
            0.0,
            100.0,
        ),
        ParamSpec(
            'puffed_distance',
            core.puffed_distance,
            'Δd: puffed distance; blocks closer than R_Thr = R + 2Δd are one obstacle (§B)',
            'm',
            0.0,
            5.0,
        ),
        ParamSpec(
            'window_radius',
            core.window_radius,
            'L: rolling-window radius; beams with D < L are obstacle '
            'points (§B), and D is capped at L in the cost (§E)',
            'm',
            0.1,
            100.0,
        ),
        ParamSpec(
            'brake_deceleration',
            vehicle.max_deceleration,
            'a_brake in D_safe = v²/(2 a_brake) + v t_react '
            '+ margin (§D); default: max_deceleration of the vehicle file',
            'm/s^2',
            0.01,
            50.0,
        ),
        ParamSpec('reaction_time', core.reaction_time, 't_react in D_safe (§D)', 's', 0.0, 5.0),
        ParamSpec('safety_margin', core.safety_margin, 'margin in D_safe (§D)', 'm', 0.0, 5.0),
        ParamSpec(
            'k1',
            core.k1,
            'weight of the angle to the goal in S = k1 hg + k2 ho + k3 (eq. 14); > k2',
            '1/rad',
            0.001,
            100.0,
        ),
        ParamSpec(
            'k2', core.k2, 'weight of the angle to the current heading in S (eq. 14); < k1', '1/rad', 0.001, 100.0
        ),
        ParamSpec('k3', core.k3, 'constant of S (eq. 14)', '1', 0.001, 100.0),
        ParamSpec(
            'max_direction_angle',
            core.max_direction_angle,
            'directions farther than this from the heading are never chosen',
            'rad',
            0.01,
            math.pi,
        ),
        ParamSpec(
            'goal_tolerance',
            core.goal_tolerance,
            'goal within this distance of P_r (the origin of VPH+, see origin_offset): goal_reached',
            'm',
            0.0,
            10.0,
        ),
        ParamSpec('scan_timeout', 0.5, 'a scan older than this, or no scan for this long: scan_stale', 's', 0.01, 60.0),
        ParamSpec('odom_timeout', 0.5, 'odometry older than this relative to the scan: no_odom', 's', 0.01, 60.0),
        ParamSpec(
            'odom_wait',
            0.05,
            'wall time a scan waits for the odometry of its stamp before it is used with '
            'the newest older one (pairing by stamp keeps lock-step runs deterministic)',
            's',
            0.0,
            1.0,
        ),
        ParamSpec(
            'clock_ahead_tolerance',
            0.5,
            'beyond the paper: a scan or odometry stamped more than this ahead of the node clock is rejected '
            '(a scan is answered with clock_ahead, stamped now)',
            's',
            0.001,
            3600.0,
        ),
        ParamSpec('diagnostic_period', 1.0, 'period of the /diagnostics report', 's', 0.1, 60.0),
        ParamSpec('publish_visualization', True, 'publish vph/histogram and vph/markers'),
    ]


@dataclass(frozen=True)
class VphNodeSettings:
    """Validated parameters of vph_node: the core's and the node's own."""

    vph: VphParams
    scan_timeout: float  # [s]
    odom_timeout: float  # [s]
    odom_wait: float  # [s] wall
    clock_ahead_tolerance: float  # [s]
    diagnostic_period: float  # [s]
    publish_visualization: bool


_CORE_FIELDS = tuple(f.name for f in dataclasses.fields(VphParams))


def build_settings(values: dict[str, Any]) -> VphNodeSettings:
    """Parameter values by name -> :class:`VphNodeSettings`; ``ValueError`` naming the parameter when invalid."""
    return VphNodeSettings(
        vph=VphParams(**{name: values[name] for name in _CORE_FIELDS}),
        scan_timeout=values['scan_timeout'],
        odom_timeout=values['odom_timeout'],
        odom_wait=values['odom_wait'],
        clock_ahead_tolerance=values['clock_ahead_tolerance'],
        diagnostic_period=values['diagnostic_period'],
        publish_visualization=values['publish_visualization'],
    )


@dataclass(frozen=True)
class _Odometry:
    stamp: float  # [s]
    frame_id: str
    x: float  # [m] base_link in the odom frame
    y: float  # [m]
    yaw: float  # [rad]
    speed: float  # [m/s] forward


@dataclass
class _Counters:
    """What /diagnostics reports, since the episode began (counts) and over the last period (compute times)."""

    scans: int = 0
    states: dict = dataclasses.field(default_factory=lambda: {state: 0 for state in VphState})
    bad_scans: int = 0
    bad_odometry: int = 0
    bad_goals: int = 0
    bad_episodes: int = 0  # unreadable sim/episode messages
    clock_ahead_scans: int = 0
    clock_ahead_odometry: int = 0
    compute_times: list = dataclasses.field(default_factory=list)  # [s] this period
    last_state: VphState | None = None
    last_bad_scan: bool = False
    last_beams: int = 0


class VphNode(Node):
    """VPH+ over ROS 2: scan + odometry + goal -> status and desired heading (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        try:
            vehicle_name = declare_params(self, [VEHICLE_SPEC])['vehicle']
            self._vehicle = load_vehicle(vehicle_name)
            specs = param_specs(self._vehicle)
            self._settings = build_settings(declare_params(self, specs))
        except (ValueError, ParameterException):
            self.destroy_node()
            raise
        install_validating_callback(self, specs, build_settings, self._apply)

        self._steady_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._odom_timer = DeadlineTimer(self, self._steady_clock, lambda: self._process(self._odom_wait.expire()))
        # the goal is the latest of goal_pose, not episode state: a new episode's goal comes before its id
        self._goal: tuple[str, float, float] | None = None  # (frame_id, x [m], y [m]) in odom
        self._episodes = EpisodeWatch()
        self._begin_episode(None)

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self._status_pub = advertise(self, DiagnosticArray, 'vph/status', reliable)
        self._heading_pub = advertise(self, PoseStamped, 'vph/desired_heading', reliable)
        self._histogram_pub = advertise(self, LaserScan, 'vph/histogram', qos_profile_sensor_data)
        self._markers_pub = advertise(self, MarkerArray, 'vph/markers', reliable)
        self._diagnostics_pub = advertise(self, DiagnosticArray, '/diagnostics', reliable)
        # episode, goal, then odometry, then scans: the executor takes ready messages in the order their
        # subscriptions were created, so a new episode id is acted on before the data of that episode, a goal and
        # the first scan that arrive together (a loaded machine at the start of a lock-step run) give a direction
        # instead of no_goal, and an odometry and a scan of the same stamp pair at once, without an odom_wait timer
        subscribe(self, DiagnosticArray, 'sim/episode', self._on_episode, latched)
        subscribe(self, PoseStamped, 'goal_pose', self._on_goal, latched)
        subscribe(self, Odometry, 'odom', self._on_odom, reliable)
        subscribe(self, LaserScan, 'scan', self._on_scan, qos_profile_sensor_data)
        self._stale_timer: Timer | None = None
        self._diagnostics_timer: Timer | None = None
        self._start_timers()
        p = self._settings.vph
        self.get_logger().info(
            f'vehicle {self._vehicle.name} (laser_x {self._vehicle.laser_x} m); R {p.robot_radius} m, '
            f'R_Thr {p.cluster_threshold:.3f} m, L {p.window_radius} m, a_brake {p.brake_deceleration} m/s^2'
        )

    # --- parameters and timers ----------------------------------------------------------------------------------

    def _apply(self, settings: VphNodeSettings) -> None:
        retime = (settings.scan_timeout, settings.diagnostic_period) != (
            self._settings.scan_timeout,
            self._settings.diagnostic_period,
        )
        self._settings = settings
        self._odom_wait.wait = settings.odom_wait
        if retime:
            self._start_timers()

    def _start_timers(self) -> None:
        for timer in (self._stale_timer, self._diagnostics_timer):
            if timer is not None:
                self.destroy_timer(timer)
        # checking twice per timeout reports staleness between 1 and 1.5 timeouts after the last scan
        self._stale_timer = self.create_timer(0.5 * self._settings.scan_timeout, self._check_stale)
        self._diagnostics_timer = self.create_timer(self._settings.diagnostic_period, self._publish_diagnostics)

    # --- episodes and time sanity (core/time_sanity.py) ---------------------------------------------------------

    def _begin_episode(self, trigger: EpisodeTrigger | None) -> None:
        """Drop every piece of state of the episode (``trigger`` None: the node's start): the odometry and the scan
        waiting for it, the previous direction, the staleness clock and the counters; the goal stays.
        """
        self._odom_wait: OdometryWait[LaserScan] = OdometryWait(self._settings.odom_wait)  # odometry by stamp
        self._odom_timer.follow(None)
        self._previous_heading: float | None = None  # [rad] odom frame: the last chosen direction (k_previous)
        self._counters = _Counters()
        self._last_scan_time: Time | None = None  # node clock time of the last scan; set at the first stale check too
        if trigger is not None:
            self.get_logger().info(
                f'new episode ({trigger.value}, episode id {self._episodes.episode_id}): state reset'
            )

    def _now(self) -> Time:
        """The node clock now; when it went back (a simulator reset, a bag in a loop), a new episode begins first."""
        now = self.get_clock().now()
        if self._episodes.clock(now.nanoseconds):
            self._begin_episode(EpisodeTrigger.CLOCK_BACK)
        return now

    def _ahead(self, stamp, now: Time, what: str) -> bool:
        """True (with a throttled warning) when ``stamp`` is more than ``clock_ahead_tolerance`` ahead of ``now``."""
        tolerance, stamp_s, now_s = self._settings.clock_ahead_tolerance, stamp_to_sec(stamp), now.nanoseconds * 1e-9
        if not stamp_ahead(stamp_s, now_s, tolerance):
            return False
        self.get_logger().warning(
            f'ignoring {what} stamped {stamp_s - now_s:.3f} s ahead of the clock (clock_ahead_tolerance {tolerance} s)',
            throttle_duration_sec=_LOG_THROTTLE,
        )
        return True

    def _on_episode(self, msg: DiagnosticArray) -> None:
        self._now()
        try:
            episode_id = msg_to_episode_id(msg)
        except ValueError as exc:
            self._counters.bad_episodes += 1
            self.get_logger().warning(f'ignoring sim/episode: {exc}', throttle_duration_sec=_LOG_THROTTLE)
            return
        if self._episodes.episode(episode_id):
            self._begin_episode(EpisodeTrigger.NEW_EPISODE)

    # --- inputs -------------------------------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        if self._ahead(msg.header.stamp, self._now(), 'odometry'):
            self._counters.clock_ahead_odometry += 1
            return
        x, y, yaw, speed = odometry_to_pose2d(msg)
        if not all(math.isfinite(v) for v in (x, y, yaw, speed)):
            self._counters.bad_odometry += 1
            self.get_logger().warning(
                'ignoring odometry with a non-finite pose or speed', throttle_duration_sec=_LOG_THROTTLE
            )
            return
        odom = _Odometry(stamp_to_sec(msg.header.stamp), msg.header.frame_id, x, y, yaw, speed)
        self._process(self._odom_wait.add_odometry(stamp_to_ns(msg.header.stamp), odom))

    def _on_goal(self, msg: PoseStamped) -> None:
        x, y = pose_stamped_to_xy(msg)
        if not (math.isfinite(x) and math.isfinite(y)):
            self._counters.bad_goals += 1
            self.get_logger().warning(f'ignoring a goal with a non-finite position ({x}, {y})')
            return
        self._goal = (msg.header.frame_id, x, y)
        self.get_logger().info(f'goal ({x:.2f}, {y:.2f}) in {msg.header.frame_id or "(no frame)"}')

    def _on_scan(self, msg: LaserScan) -> None:
        now = self._now()
        if self._ahead(msg.header.stamp, now, 'a scan'):
            # answered, as every scan, but stamped now: a stamp ahead would be ahead for the controller too
            self._counters.clock_ahead_scans += 1
            self._counters.states[VphState.CLOCK_AHEAD] += 1
            self._counters.last_state = VphState.CLOCK_AHEAD
            self._publish_status(
                VphStatusReport(state=VphState.CLOCK_AHEAD, stamp=now.nanoseconds * 1e-9), now.to_msg()
            )
            return
        self._last_scan_time = now
        wall = self._steady_clock.now().nanoseconds * 1e-9
        self._process(self._odom_wait.offer(stamp_to_ns(msg.header.stamp), msg, wall))

    def _process(self, scans: list[LaserScan]) -> None:
        """Process the scans whose odometry is here (or whose wait is over), then arm or drop the timer of the
        odometry wait's deadline (a scan whose odometry is in flight waits, at most ``odom_wait`` of wall time).
        """
        for msg in scans:
            self._process_scan(msg)
        self._odom_timer.follow(self._odom_wait.deadline)

    def _process_scan(self, msg: LaserScan) -> None:
        now = self.get_clock().now()
        scan_stamp = stamp_to_sec(msg.header.stamp)
        settings = self._settings
        odom = self._fresh_odometry(scan_stamp, stamp_to_ns(msg.header.stamp))
        goal = self._goal_from_laser(odom)
        bearing, distance = goal if goal is not None else (None, None)

        scan = laser_scan_to_polar(msg)
        start = time.perf_counter()
        try:
            previous = (
                None
                if self._previous_heading is None or odom is None
                else wrap_angle(self._previous_heading - odom.yaw)
            )
            result = compute_direction(
                scan.ranges,
                scan.angles,
                bearing,
                distance,
                odom.speed if odom is not None else 0.0,
                settings.vph,
                range_min=scan.range_min,
                range_max=scan.range_max,
                previous_direction=previous,
            )
        except ValueError as exc:  # a malformed scan (range limits): no direction, the vehicle brakes
            result = None
            self.get_logger().warning(f'cannot use the scan: {exc}', throttle_duration_sec=_LOG_THROTTLE)
        self._counters.compute_times.append(time.perf_counter() - start)

        age = now.nanoseconds * 1e-9 - scan_stamp
        if age > settings.scan_timeout:
            state = VphState.SCAN_STALE
            self.get_logger().warning(
                f'scan {age:.3f} s old (> scan_timeout {settings.scan_timeout} s)', throttle_duration_sec=_LOG_THROTTLE
            )
        elif result is None:
            state = VphState.BLOCKED
        elif odom is None:
            state = VphState.NO_ODOM
        elif goal is None:
            state = VphState.NO_GOAL
        else:
            state = result.status

        ok = state is VphState.OK
        heading, free_distance = math.nan, 0.0  # [rad], [m]: only an ok status has a direction
        heading_msg: PoseStamped | None = None  # /vph/desired_heading, published after the status
        if ok:
            # ok is VPH+'s state (with a direction), given only with odometry (the chain above)
            if odom is None or result is None or result.direction is None:
                raise RuntimeError('vph_node: an ok status without its odometry or VPH+ direction')
            heading, free_distance = wrap_angle(odom.yaw + result.direction), result.free_distance
            heading_msg = desired_heading_to_msg(odom.x, odom.y, heading, msg.header.stamp, odom.frame_id or 'odom')
        self._previous_heading = heading if ok else None
        self._publish_status(
            VphStatusReport(
                state=state,
                stamp=scan_stamp,
                free_distance=free_distance,
                goal_distance=math.nan if goal is None or result is None else result.goal_distance,
                desired_heading=heading,
                goal_bearing=math.nan if goal is None or result is None else result.goal_bearing,
                heading_free_distance=0.0 if result is None else heading_free_distance(result.reachable, result.angles),
            ),
            msg.header.stamp,
        )
        if heading_msg is not None:
            self._heading_pub.publish(heading_msg)
        self._count_scan(state, result, scan.ranges.size)
        if result is not None and settings.publish_visualization:
            # built only for a subscriber (RViz, a recorder): unsubscribed they would cost each scan for nothing
            if self._histogram_pub.get_subscription_count() > 0:
                self._histogram_pub.publish(vph_histogram_to_msg(result, msg))
            if self._markers_pub.get_subscription_count() > 0:
                self._markers_pub.publish(
                    vph_markers_to_msg(result, result.angles, msg.header, settings.vph.window_radius)
                )

    def _fresh_odometry(self, scan_stamp: float, key: int) -> _Odometry | None:
        """The newest odometry stamped at or before the scan (``scan_stamp`` [s], ``key`` its stamp in ns), unless
        older than ``odom_timeout`` relative to it.
        """
        odom = self._odom_wait.odometry.at(key)
        if odom is None or scan_stamp - odom.stamp > self._settings.odom_timeout:
            return None
        return odom

    def _goal_from_laser(self, odom: _Odometry | None) -> tuple[float, float] | None:
        """(bearing [rad], distance [m]) of the goal from the laser, or None without odometry or goal."""
        if odom is None or self._goal is None:
            return None
        frame_id, x, y = self._goal
        if frame_id and odom.frame_id and frame_id != odom.frame_id:
            self.get_logger().warning(
                f'goal is in frame {frame_id!r}, odometry in {odom.frame_id!r}: no goal '
                '(send the goal in the odometry frame)',
                throttle_duration_sec=_LOG_THROTTLE,
            )
            return None
        return goal_in_laser_frame(odom.x, odom.y, odom.yaw, self._vehicle.laser_x, x, y)

    # --- outputs ------------------------------------------------------------------------------------------------

    def _publish_status(self, report: VphStatusReport, stamp) -> None:
        self._status_pub.publish(vph_status_to_msg(report, stamp))

    def _count_scan(self, state: VphState, result: VphResult | None, beams: int) -> None:
        counters = self._counters
        counters.scans += 1
        counters.states[state] += 1
        counters.last_state = state
        counters.last_bad_scan = result is None
        counters.bad_scans += result is None
        counters.last_beams = beams

    def _check_stale(self) -> None:
        now = self._now()
        if self._last_scan_time is None or now < self._last_scan_time:
            # the first check (with sim time, the first after /clock starts) or the clock went back (a new
            # episode): a grace period of one scan_timeout before reporting scan_stale
            self._last_scan_time = now
            return
        silent = (now - self._last_scan_time).nanoseconds * 1e-9
        if silent > self._settings.scan_timeout:
            self.get_logger().warning(
                f'no scan for {silent:.2f} s (scan_timeout {self._settings.scan_timeout} s)',
                throttle_duration_sec=_LOG_THROTTLE,
            )
            self._counters.states[VphState.SCAN_STALE] += 1
            self._counters.last_state = VphState.SCAN_STALE
            self._publish_status(VphStatusReport(state=VphState.SCAN_STALE, stamp=now.nanoseconds * 1e-9), now.to_msg())

    def _publish_diagnostics(self) -> None:
        c = self._counters
        times_ms = sorted(1e3 * t for t in c.compute_times)
        c.compute_times = []
        state = c.last_state
        if c.last_bad_scan:
            level = 'error'
        else:
            level = 'ok' if state in (VphState.OK, VphState.GOAL_REACHED) else 'warn'
        values = [
            ('state', state.value if state else 'no scan yet'),
            ('scans', c.scans),
            ('beams', c.last_beams),
            *((f'reports_{s.value}', n) for s, n in c.states.items()),
            ('bad_scans', c.bad_scans),
            ('bad_odometry', c.bad_odometry),
            ('bad_goals', c.bad_goals),
            ('bad_episodes', c.bad_episodes),
            ('clock_ahead_scans', c.clock_ahead_scans),
            ('clock_ahead_odometry', c.clock_ahead_odometry),
            *self._episodes.diagnostic_values(),
            ('compute_time_mean_ms', sum(times_ms) / len(times_ms) if times_ms else math.nan),
            ('compute_time_max_ms', times_ms[-1] if times_ms else math.nan),
            ('compute_scans_in_period', len(times_ms)),
        ]
        message = 'malformed scan' if c.last_bad_scan else (state.value if state else 'no scan yet')
        self._diagnostics_pub.publish(
            diagnostics_to_msg(f'{NODE_NAME}: VPH+', level, message, values, self.get_clock().now().to_msg(), 'vph')
        )


def main(args: list[str] | None = None) -> int:
    """Entry point (``ros2 run vphmpc_ros vph_node``); exit code 2 (a message naming the parameter) for an invalid
    configuration.
    """
    return run_node(NODE_NAME, VphNode, args)


if __name__ == '__main__':
    sys.exit(main())
