"""vph_node: VPH+ (paper §III.A–E) on every laser scan -> the desired heading, and a status the controller obeys.

Subscribes ``scan`` (``sensor_msgs/LaserScan``, sensor-data QoS), ``odom`` (``nav_msgs/Odometry``) and ``goal_pose``
(``geometry_msgs/PoseStamped`` in the odometry frame, from a volatile publisher such as RViz's "2D Goal Pose" or a
latched one such as the simulator: :mod:`vphmpc_ros.ros.goals`). A goal in another frame is not used: the status is
``no_goal`` (the vehicle stops) until a goal in the odometry frame arrives.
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
laser sitting ``x`` ahead of ``base_link`` on the centre line: from ``/tf_static`` when it holds the scan's frame
(the simulator publishes it), else ``laser_x`` of ``config/vehicles/<vehicle>.yaml`` for a scan in ``laser_frame``;
``/diagnostics`` says which (:mod:`vphmpc_ros.core.laser_pose`; a scan in another frame gets ``unknown_frame``). The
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
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.time import Time
from rclpy.timer import Timer
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import MarkerArray

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.gap_approach import GapApproach, GapParams
from vphmpc_ros.core.kinematic_path import FollowParams, KinematicParams, PathFollower, body_discs
from vphmpc_ros.core.laser_pose import LaserPose, LaserPoses
from vphmpc_ros.core.laser_pose import describe as describe_laser_pose
from vphmpc_ros.core.local_planner import PlannerParams, SubgoalGuard
from vphmpc_ros.core.path_safety import scan_points_world
from vphmpc_ros.core.recovery import REVERSING_SPEED, StuckObstacles, way_behind
from vphmpc_ros.core.stamp_sync import OdometryWait
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.time_sanity import EpisodeTrigger, EpisodeWatch, stamp_ahead
from vphmpc_ros.core.turning_mask import TurningGuard, TurningLimits
from vphmpc_ros.core.vehicle import VehicleParams, load_vehicle
from vphmpc_ros.core.vph import (
    VphParams,
    VphResult,
    compute_direction,
    goal_in_laser_frame,
    heading_free_distance,
    recentre_goal,
)
from vphmpc_ros.ros.conversions import (
    COMPUTE_WINDOW,
    InputError,
    compute_time_values,
    desired_heading_to_msg,
    diagnostics_to_msg,
    laser_scan_to_polar,
    msg_to_episode_id,
    msg_to_episode_state,
    odometry_to_pose2d,
    pose_stamped_to_xy,
    stamp_to_ns,
    stamp_to_sec,
    vph_histogram_to_msg,
    vph_markers_to_msg,
    vph_status_to_msg,
)
from vphmpc_ros.ros.events import advertise, subscribe
from vphmpc_ros.ros.goals import LATCHED_GOAL_QOS, subscribe_goal
from vphmpc_ros.ros.node_main import run_node
from vphmpc_ros.ros.params import ParamSpec, declare_params, install_validating_callback
from vphmpc_ros.ros.tf_static import static_transform_reader
from vphmpc_ros.ros.timers import DeadlineTimer

NODE_NAME = 'vph_node'
ODOM_FRAME = 'odom'  # the frame of goals while no odometry has told its frame
_LOG_THROTTLE = 5.0  # [s] (steady clock) at most one repeated warning per this long

VEHICLE_SPEC = ParamSpec(
    'vehicle',
    'manta',
    'vehicle name (config/vehicles/<name>.yaml) or path of a vehicle '
    'YAML: gives laser_x and the defaults of robot_radius and brake_deceleration',
    read_only=True,
)
LASER_FRAME_SPEC = ParamSpec(
    'laser_frame',
    'laser',
    "the scan frame the vehicle file's laser_x describes, used while /tf_static has no transform from base_link to "
    'it; a scan in a frame that neither knows is not used (unknown_frame)',
    read_only=True,
)


def vehicle_radius(vehicle: VehicleParams) -> float:
    """The paper's R read as the radius of the smallest circle around the body, √(l² + w²)/2 [m], to the mm."""
    return round(0.5 * math.hypot(vehicle.body_length, vehicle.body_width), 3)


KINEMATIC_DISCS = 5  # [-] discs covering the body in the kinematic search (1 cm over the F1TENTH's sides)
STRIP_CLEARANCE = 0.05  # [m] the default strip's clearance on each side of the body: the path check's (mpc.yaml)


def body_strip_half_width(vehicle: VehicleParams) -> float:
    """Beyond the paper (vphmpc): the half-width [m] of what the body sweeps driving straight along a direction,
    half its width plus :data:`STRIP_CLEARANCE`, to the mm (0.275 m on the manta's 0.45 m body).
    """
    return round(0.5 * vehicle.body_width + STRIP_CLEARANCE, 3)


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
            'variant',
            core.variant,
            "VPH+ variant: 'ours' (our reading of §B-§E, with its exemptions) or 'paper' (§B-§E as printed: "
            'clustering and merging on the raw points, B = 0 over merged concave blocks, D uncapped in eq. 13); '
            "vphmpc-run sets 'paper' for the paper controller",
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
        ParamSpec(
            'guards',
            True,
            "beyond the paper: vphmpc's guards of VPH+ (turning_mask, concave_fallback, body_strip, "
            'stuck_obstacles, stuck_attempts), each also switchable alone; false = none of them, '
            "the paper's VPH+ (vph_only)",
        ),
        ParamSpec(
            'turning_mask',
            True,
            'beyond the paper (vphmpc): only directions the car can turn to past the obstacles inside its '
            "turning circles are admissible (VFH+'s masked histogram); false = the paper's VPH+",
        ),
        ParamSpec(
            'concave_fallback',
            True,
            'beyond the paper (vphmpc): when every direction lies on a concave block (clutter denser than the '
            "window), choose among them instead of blocked; false = the paper's VPH+",
        ),
        ParamSpec(
            'turning_clearance',
            0.05,
            'beyond the paper: clearance added to every side of the body in the turning mask',
            'm',
            0.0,
            1.0,
        ),
        ParamSpec(
            'stuck_obstacles',
            True,
            'beyond the paper (vphmpc): where the UGV began to reverse (a recovery), a virtual obstacle at the '
            'front of its body, so that VPH+ does not lead it back there',
        ),
        ParamSpec(
            'stuck_obstacle_radius',
            0.3,
            'beyond the paper: radius of the virtual obstacle of a place the UGV got stuck',
            'm',
            0.01,
            5.0,
        ),
        ParamSpec(
            'stuck_attempts',
            4,
            'beyond the paper (vphmpc): recoveries (the UGV reversing) begun near one place after which the status '
            'is stuck for the rest of the episode and the UGV stops; 0 = never',
            '',
            0,
            1000,
        ),
        ParamSpec(
            'stuck_futile',
            6,
            'beyond the paper (vphmpc): recoveries begun anywhere without the goal distance getting stuck_progress '
            'shorter, after which the status is stuck for the rest of the episode and the UGV stops; 0 = never',
            '',
            0,
            1000,
        ),
        ParamSpec(
            'stuck_progress',
            1.0,
            'beyond the paper: the goal distance must get this much shorter for recoveries to count as not futile',
            'm',
            0.0,
            100.0,
        ),
        ParamSpec(
            'stuck_timeout',
            20.0,
            'beyond the paper (vphmpc): the status is stuck once the UGV has stayed within stuck_radius of one '
            'place this long; 0 = never',
            's',
            0.0,
            3600.0,
        ),
        ParamSpec(
            'stuck_radius',
            0.5,
            'beyond the paper: recoveries begun this near each other are at one place',
            'm',
            0.0,
            10.0,
        ),
        ParamSpec(
            'turning_beside',
            True,
            'beyond the paper (vphmpc): in the turning mask, a point beside the body ahead of the rear axle that the '
            'full-lock sweep towards it covers blocks every turn that way (the side would swing into it)',
        ),
        ParamSpec(
            'body_strip',
            True,
            'beyond the paper (vphmpc): the strip of eqs. 8-10 is what the body sweeps driving straight, R = '
            'strip_half_width, not the circumscribed radius robot_radius (which closes gaps the body fits through); '
            "the turning mask and mpc_node's path check cover the turning sweep; false = the paper's R",
        ),
        ParamSpec(
            'strip_half_width',
            body_strip_half_width(vehicle),
            'beyond the paper: half-width of the strip of eq. 8 with body_strip; default: half the body width + 0.05 m',
            'm',
            0.01,
            5.0,
        ),
        ParamSpec(
            'local_planner',
            True,
            'beyond the paper (vphmpc): when VPH+ leads nowhere (the goal outside its window, no progress), '
            'plan on the seen map (core/local_planner.py) and give VPH+ a sub-goal on that path instead of the goal',
        ),
        ParamSpec(
            'planner_in_sight',
            True,
            "beyond the paper (vphmpc): the local planner's sub-goal no farther along its path than the last point in "
            'sight of P_r (core/local_planner.subgoal_in_sight)',
        ),
        ParamSpec(
            'planner_on_reversing',
            True,
            'beyond the paper (vphmpc): the local planner engages when the odometry shows the UGV reversing (a '
            'recovery began)',
        ),
        ParamSpec(
            'planner_on_hidden',
            True,
            'beyond the paper (vphmpc): the local planner engages when the goal lies within window_radius and the '
            "straight line to it passes nearer than the body's half width + planner_clearance to what the laser has "
            'seen (the goal is round a corner)',
        ),
        ParamSpec(
            'planner_clearance',
            0.05,
            "beyond the paper: the local planner keeps its path this far beyond the body's half width from what the "
            'laser saw',
            'm',
            0.0,
            1.0,
        ),
        ParamSpec(
            'planner_lookahead',
            0.0,
            "beyond the paper: the local planner's sub-goal lies this far along its path; 0 = three minimum turning "
            'radii (a pure-pursuit target nearer than two circles the car round it)',
            'm',
            0.0,
            20.0,
        ),
        ParamSpec(
            'planner_kinematic',
            True,
            'beyond the paper (vphmpc): while the local planner is engaged, a forward path the car can drive '
            '(Hybrid A*, the body kept kinematic_margin from what was seen) to its path kinematic_reach along; the UGV '
            'follows it: the direction to its point kinematic_lookahead along, the path itself in the status for '
            "mpc_node's reference (core/kinematic_path.py)",
        ),
        ParamSpec(
            'kinematic_lookahead',
            1.0,
            'beyond the paper: the direction given while following the kinematic path is to its point this far along',
            'm',
            0.1,
            5.0,
        ),
        ParamSpec(
            'kinematic_reach',
            3.0,
            "beyond the paper: the kinematic path ends at the local planner's path this far along from the UGV",
            'm',
            0.5,
            10.0,
        ),
        ParamSpec(
            'kinematic_margin',
            0.05,
            'beyond the paper: the kinematic path keeps the body (five discs covering it) this far from what the laser '
            'saw',
            'm',
            0.0,
            0.5,
        ),
        ParamSpec(
            'gap_approach',
            True,
            'beyond the paper (vphmpc): a passage narrower than twice (strip_half_width + gap_margin) that the UGV '
            'heads at more than gap_align_angle off its axis is entered along the axis: VPH+ is given sub-goals on '
            'the axis line first (core/gap_approach.py)',
        ),
        ParamSpec(
            'gap_margin',
            0.2,
            "beyond the paper: a passage is tight (lined up for) when narrower than twice VPH+'s strip half width "
            'plus this',
            'm',
            0.0,
            2.0,
        ),
        ParamSpec(
            'gap_align_angle',
            0.2,
            "beyond the paper: the heading more than this off a tight passage's axis: line up first",
            'rad',
            0.01,
            1.5,
        ),
        ParamSpec(
            'turning_memory',
            True,
            'beyond the paper: the turning mask also uses the points of earlier scans still near the UGV '
            '(beside and behind the body, out of the laser view)',
        ),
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
    guards: bool = True  # beyond the paper: the switches below count only with it
    turning_mask: bool = True  # beyond the paper: the car's masked histogram (core/turning_mask.py)
    turning_clearance: float = 0.05  # [m]
    concave_fallback: bool = True  # beyond the paper: vph.concave_fallback_cost
    turning_memory: bool = True
    turning_beside: bool = True  # beyond the paper: rule 5 of core/turning_mask.py
    stuck_obstacles: bool = True  # beyond the paper: core/recovery.StuckObstacles
    stuck_obstacle_radius: float = 0.3  # [m]
    stuck_attempts: int = 4  # [-]
    stuck_timeout: float = 20.0  # [s]
    stuck_futile: int = 6  # [-]
    stuck_progress: float = 1.0  # [m]
    stuck_radius: float = 0.5  # [m]
    body_strip: bool = True  # beyond the paper: vph.strip_half_width set, the body's straight sweep
    local_planner: bool = True  # beyond the paper: core/local_planner.SubgoalGuard
    planner_in_sight: bool = True  # beyond the paper: core/local_planner.subgoal_in_sight
    planner_on_reversing: bool = True  # beyond the paper: PlannerParams.engage_reversing
    planner_on_hidden: bool = True  # beyond the paper: PlannerParams.engage_hidden
    planner_clearance: float = 0.05  # [m]
    planner_lookahead: float = 0.0  # [m] 0: 3·r_min
    planner_kinematic: bool = True  # beyond the paper: core/kinematic_path.PathFollower
    kinematic_lookahead: float = 1.0  # [m]
    kinematic_reach: float = 3.0  # [m]
    kinematic_margin: float = 0.05  # [m]
    gap_approach: bool = True  # beyond the paper: core/gap_approach.GapApproach
    gap_margin: float = 0.2  # [m]
    gap_align_angle: float = 0.2  # [rad]


_CORE_FIELDS = tuple(f.name for f in dataclasses.fields(VphParams))


def build_settings(values: dict[str, Any]) -> VphNodeSettings:
    """Parameter values by name -> :class:`VphNodeSettings`; ``ValueError`` naming the parameter when invalid.
    With ``guards`` and ``body_strip`` VPH+'s strip (eq. 8) is ``strip_half_width`` wide each side (at most R), the
    margin at its end and R_Thr stay ``robot_radius`` (``vph.strip_distances``).
    """
    core = {name: values[name] for name in _CORE_FIELDS if name != 'strip_half_width'}
    body_strip = values['guards'] and values['body_strip']
    if body_strip:  # narrower than R only: a wider strip than the paper's disc is not what this guard is for
        core['strip_half_width'] = min(values['strip_half_width'], values['robot_radius'])
    return VphNodeSettings(
        vph=VphParams(**core),
        scan_timeout=values['scan_timeout'],
        odom_timeout=values['odom_timeout'],
        odom_wait=values['odom_wait'],
        clock_ahead_tolerance=values['clock_ahead_tolerance'],
        diagnostic_period=values['diagnostic_period'],
        publish_visualization=values['publish_visualization'],
        guards=values['guards'],
        turning_mask=values['turning_mask'],
        turning_clearance=values['turning_clearance'],
        concave_fallback=values['concave_fallback'],
        turning_memory=values['turning_memory'],
        turning_beside=values['turning_beside'],
        stuck_obstacles=values['stuck_obstacles'],
        stuck_obstacle_radius=values['stuck_obstacle_radius'],
        stuck_attempts=values['stuck_attempts'],
        stuck_timeout=values['stuck_timeout'],
        stuck_futile=values['stuck_futile'],
        stuck_progress=values['stuck_progress'],
        stuck_radius=values['stuck_radius'],
        body_strip=body_strip,
        local_planner=values['local_planner'],
        planner_in_sight=values['planner_in_sight'],
        planner_on_reversing=values['planner_on_reversing'],
        planner_on_hidden=values['planner_on_hidden'],
        planner_clearance=values['planner_clearance'],
        planner_lookahead=values['planner_lookahead'],
        planner_kinematic=values['planner_kinematic'],
        kinematic_lookahead=values['kinematic_lookahead'],
        kinematic_reach=values['kinematic_reach'],
        kinematic_margin=values['kinematic_margin'],
        gap_approach=values['gap_approach'],
        gap_margin=values['gap_margin'],
        gap_align_angle=values['gap_align_angle'],
    )


def turning_guard(vehicle: VehicleParams, settings: VphNodeSettings) -> TurningGuard | None:
    """The turning mask of ``settings`` for ``vehicle`` (None when off), with its memory of earlier scans."""
    if not (settings.guards and settings.turning_mask):
        return None
    return TurningGuard.for_vehicle(
        vehicle,
        settings.turning_clearance,
        settings.vph.origin_offset,
        with_memory=settings.turning_memory,
        beside=settings.turning_beside,
    )


def stuck_obstacles(vehicle: VehicleParams, settings: VphNodeSettings) -> StuckObstacles | None:
    """The virtual obstacles of the places the UGV got stuck (None when off)."""
    wanted = settings.stuck_obstacles or settings.stuck_attempts or settings.stuck_timeout or settings.stuck_futile
    if not settings.guards or not wanted:
        return None
    return StuckObstacles(
        vehicle.body_length - vehicle.body_rear_overhang,
        settings.stuck_obstacle_radius,
        settings.stuck_attempts,
        settings.stuck_radius,
        marks=settings.stuck_obstacles,
        timeout=settings.stuck_timeout,
        futile=settings.stuck_futile,
        progress=settings.stuck_progress,
    )


def subgoal_guard(vehicle: VehicleParams, settings: VphNodeSettings) -> SubgoalGuard | None:
    """The local planner of ``settings`` for ``vehicle`` (None when off): the path kept the body's half width plus
    ``planner_clearance`` from what was seen; the body's centre line marked free where the UGV stands.
    """
    if not (settings.guards and settings.local_planner):
        return None
    r_min = vehicle.min_turning_radius  # [m] eq. (1) at full lock
    params = PlannerParams(
        inflation=0.5 * vehicle.body_width + settings.planner_clearance,
        lookahead=settings.planner_lookahead or 3.0 * r_min,
        max_direction_angle=settings.vph.max_direction_angle,
        goal_tolerance=settings.vph.goal_tolerance,
        avoid_radius=settings.stuck_obstacle_radius,  # the stuck marks as VPH+ sees them
        in_sight=settings.planner_in_sight,
        engage_reversing=settings.planner_on_reversing,
        engage_hidden=settings.planner_on_hidden,
        hidden_range=settings.vph.window_radius,  # VPH+ weighs what it sees within L: a goal beyond is not 'hidden'
    )
    rear, front = vehicle.body_rear_overhang, vehicle.body_length - vehicle.body_rear_overhang  # [m] from base_link
    follower = None
    if settings.planner_kinematic:
        discs, radius = body_discs(rear, front, 0.5 * vehicle.body_width, KINEMATIC_DISCS)
        follower = PathFollower(
            KinematicParams(vehicle.wheelbase, vehicle.max_steering_angle, margin=settings.kinematic_margin),
            FollowParams(lookahead=settings.kinematic_lookahead, reach=settings.kinematic_reach),
            discs,
            radius,
        )
    return SubgoalGuard(params, -rear, front, follower)


def followed(planner: SubgoalGuard, result: VphResult, base_pose: tuple[float, float, float], stamp: float):
    """Beyond the paper: ``result`` (VPH+'s on the scan of ``stamp`` [s]) and the kinematic path's poses for the
    status, with base_link at ``base_pose`` (x, y, θ) [m, m, rad]: while the local planner has a kinematic path
    (:meth:`SubgoalGuard.follow`), an ok result with the direction to its pure-pursuit point (laser frame: from
    the heading) and its remaining length as the free distance, and the path's poses from the UGV's place on;
    else ``result`` unchanged and ``()``. The path was planned with the body clear of what the laser saw, and
    mpc_node's path check still stops the UGV before any contact; VPH+'s choice is not used while it is followed.
    """
    reference = planner.follow(stamp, base_pose)
    if reference is None:
        return result, ()
    direction = wrap_angle(reference.heading - base_pose[2])
    index = None
    if len(result.angles):
        index = int(np.argmin(np.abs(wrap_angle(np.asarray(result.angles) - direction))))
    ok = dataclasses.replace(
        result, status=VphState.OK, direction=direction, direction_index=index, free_distance=reference.remaining
    )
    return ok, tuple((float(x), float(y), float(yaw)) for x, y, yaw in reference.poses)


def gap_guard(vehicle: VehicleParams, settings: VphNodeSettings) -> GapApproach | None:
    """The passage approach of ``settings`` for ``vehicle`` (None when off): tight below twice VPH+'s strip half
    width (R without ``body_strip``) plus ``gap_margin``; the sub-goal 1.2 minimum turning radii along the axis (a
    pure-pursuit target the car can turn onto), released a body length beyond the passage's centre.
    """
    if not (settings.guards and settings.gap_approach):
        return None
    half_width = settings.vph.strip_half_width or settings.vph.robot_radius  # [m]
    params = GapParams(
        tight_width=2.0 * (half_width + settings.gap_margin),
        min_width=2.0 * half_width,
        align_angle=settings.gap_align_angle,
        lookahead=1.2 * vehicle.min_turning_radius,
        reach=settings.vph.window_radius,
        through=vehicle.body_length,
        target_window=settings.vph.max_direction_angle,
    )
    return GapApproach(params)


def gap_goal(
    gap: GapApproach,
    result: VphResult,
    ranges,
    scan,
    base_pose: tuple[float, float, float],
    laser_x: float,
    origin_offset: float,
    stamp: float,
    forward: bool,
) -> tuple[float, float] | None:
    """Beyond the paper: the passage approach's step on one scan, after VPH+ chose ``result`` on ``ranges`` of
    ``scan`` (base_link at ``base_pose`` (x, y, θ) [m, m, rad], the laser ``laser_x`` [m] ahead, P_r
    ``origin_offset`` [m] behind it): (bearing [rad], distance [m]) from the laser of the point on a tight
    passage's axis VPH+ is to steer to instead, or None (VPH+'s own way). A passage is looked for only along an ok
    direction while the UGV is not reversing (``forward``); reversing (a recovery) releases it.
    """
    x, y, yaw = base_pose
    origin = origin_position(base_pose, laser_x, origin_offset)
    if gap.engaged and not forward:
        gap.release()  # a recovery backs out: the passage is not being entered
    if not gap.engaged and forward and result.status is VphState.OK and result.direction is not None:
        # the points within reach of P_r: those of the window beyond P_r, seen from the laser ahead of it
        points = scan_points_world(ranges, scan.angles, base_pose, laser_x, gap.params.reach + laser_x)
        gap.consider(stamp, origin, yaw, points, yaw + result.direction, result.free_distance, result.goal_bearing)
    point = gap.subgoal(stamp, origin)
    if point is None:
        return None
    return goal_in_laser_frame(x, y, yaw, laser_x, point[0], point[1])


def begin_goal(stuck: StuckObstacles | None, gap: GapApproach | None) -> None:
    """A new goal: progress counts towards it from now on (``stuck``), and a passage lined up for on the way to the
    previous one is dropped (``gap``).
    """
    if stuck is not None:
        stuck.new_goal()
    if gap is not None:
        gap.reset()


def origin_position(base_pose: tuple[float, float, float], laser_x: float, origin_offset: float) -> tuple[float, float]:
    """P_r (x, y) [m, world]: ``origin_offset`` [m] behind the laser, which sits ``laser_x`` [m] ahead of base_link
    at ``base_pose`` (x, y, θ) [m, m, rad].
    """
    x, y, yaw = base_pose
    ahead = laser_x - origin_offset  # [m] P_r ahead of base_link
    return x + ahead * math.cos(yaw), y + ahead * math.sin(yaw)


def lined_up(
    gap: GapApproach, aligning, result: VphResult, vph_towards
) -> tuple[tuple[float, float] | None, VphResult]:
    """Beyond the paper: VPH+ towards the passage's axis point ``aligning`` (bearing [rad], distance [m] from the
    laser; None: no passage) instead of ``result``, its own way, by ``vph_towards`` (target -> VphResult). Returns
    (the sub-goal VPH+ steered to, or None, and the result to act on). The passage is released, and VPH+'s own way
    kept, at the axis point (never goal_reached for it) and when the axis has no way but VPH+'s own way has one
    (the passage is closed beyond).
    """
    if aligning is None:
        return None, result
    along = vph_towards(aligning)
    if along.status is VphState.GOAL_REACHED or (along.status is VphState.BLOCKED and result.status is VphState.OK):
        gap.release()
        return None, result
    return aligning, along


def planned_goal(
    planner: SubgoalGuard,
    scan,
    base_pose: tuple[float, float, float],
    laser_x: float,
    origin_offset: float,
    goal_xy: tuple[float, float],
    stamp: float,
    driving: bool,
    avoid=(),
    reversing: bool = False,
) -> tuple[float, float] | None:
    """Beyond the paper: the local planner's step on one scan (``scan`` with ``ranges``, ``angles``, ``range_max``,
    laser frame) taken with base_link at ``base_pose`` (x, y, θ) [m, m, rad], the laser ``laser_x`` [m] ahead, P_r
    ``origin_offset`` [m] behind the laser: the scan goes into the seen map, then (bearing [rad], distance [m]) from
    the laser of the sub-goal VPH+ is to steer to instead of ``goal_xy`` (x, y) [m], or None (steer to the goal).
    ``avoid`` (P, 2) [m]: places the UGV got stuck; ``reversing``: the odometry says the UGV reverses.
    """
    x, y, yaw = base_pose
    planner.report_reversing(reversing)
    planner.observe(scan.ranges, scan.angles, laser_pose_of(x, y, yaw, laser_x), base_pose, scan.range_max)
    origin = origin_position(base_pose, laser_x, origin_offset)
    subgoal = planner.subgoal(stamp, origin, yaw, goal_xy, driving, avoid)
    if subgoal is None:
        return None
    return goal_in_laser_frame(x, y, yaw, laser_x, subgoal[0], subgoal[1])


def vph_direction(ranges, scan, speed: float, settings: VphNodeSettings, previous, turning, target) -> VphResult:
    """VPH+ on one scan as vph_node runs it: ``ranges`` (the stuck marks' shortened ones) of ``scan`` (with
    ``angles``, ``range_min``, ``range_max``), the UGV's ``speed`` [m/s], the ``previous`` direction [rad, laser
    frame] or None, the turning mask's limits (or None), towards ``target`` (bearing [rad], distance [m]) from the
    laser.
    """
    return compute_direction(
        ranges,
        scan.angles,
        target[0],
        target[1],
        speed,
        settings.vph,
        range_min=scan.range_min,
        range_max=scan.range_max,
        previous_direction=previous,
        concave_fallback=settings.guards and settings.concave_fallback,
        turning=turning,
    )


def subgoal_status(subgoal, turning, settings: VphNodeSettings) -> tuple[float, bool]:
    """The status's ``subgoal_bearing`` [rad, from P_r; NaN without a sub-goal] and ``way_behind`` for the
    ``subgoal`` (bearing [rad], distance [m]) from the laser that VPH+ steered to (None: the goal), with the turning
    mask's limits ``turning`` (None without the mask).
    """
    if subgoal is None:
        return math.nan, False
    bearing = recentre_goal(subgoal[0], subgoal[1], settings.vph.origin_offset)[0]
    limits = () if turning is None else (turning.left, turning.right)
    return bearing, way_behind(bearing, settings.vph.max_direction_angle, *limits)


def laser_pose_of(x: float, y: float, yaw: float, laser_x: float) -> tuple[float, float, float]:
    """The laser's pose (world) for base_link at (x, y, yaw) [m, m, rad], the laser ``laser_x`` [m] ahead."""
    return x + laser_x * math.cos(yaw), y + laser_x * math.sin(yaw), yaw


class _UnknownFrameError(Exception):
    """The scan's frame has no laser pose: VPH+ is not run on it."""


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
    unknown_frame_scans: int = 0
    laser_pose: str = 'no scan yet'  # where the laser pose of the last scan came from (core.laser_pose.describe)
    compute_times: list = dataclasses.field(default_factory=list)  # [s] this period
    # [ms] of the last COMPUTE_WINDOW scans of the episode, for its percentiles (bounded: nodes run for hours)
    episode_compute_ms: deque = dataclasses.field(default_factory=lambda: deque(maxlen=COMPUTE_WINDOW))
    last_state: VphState | None = None
    last_bad_scan: str = ''  # why the last scan could not be used, '' when it could
    last_beams: int = 0


class VphNode(Node):
    """VPH+ over ROS 2: scan + odometry + goal -> status and desired heading (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        try:
            fixed = declare_params(self, [VEHICLE_SPEC, LASER_FRAME_SPEC])
            self._vehicle = load_vehicle(fixed['vehicle'])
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
        self._laser_poses = LaserPoses(self._vehicle.laser_x, fixed['laser_frame'])
        self._episodes = EpisodeWatch()
        self._begin_episode(None)

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self._status_pub = advertise(self, DiagnosticArray, 'vph/status', reliable)
        self._heading_pub = advertise(self, PoseStamped, 'vph/desired_heading', reliable)
        self._histogram_pub = advertise(self, LaserScan, 'vph/histogram', qos_profile_sensor_data)
        self._markers_pub = advertise(self, MarkerArray, 'vph/markers', reliable)
        self._diagnostics_pub = advertise(self, DiagnosticArray, '/diagnostics', reliable)
        # the executor (ros/executor.py) runs callbacks in the order the messages arrive, and sim_node sends them
        # so: an episode's goal and id are acknowledged before its first scan, and a cycle's odometry goes out
        # before its scan, so a new episode id is acted on before the data of that episode, the first scan finds the
        # goal (a direction, not no_goal), and an odometry and a scan of the same stamp pair without an odom_wait
        subscribe(self, DiagnosticArray, 'sim/episode', self._on_episode, LATCHED_GOAL_QOS)
        self._tf_static = static_transform_reader(self)
        self._goal_copies = subscribe_goal(self, self._on_goal)
        subscribe(self, Odometry, 'odom', self._on_odom, reliable)
        subscribe(self, LaserScan, 'scan', self._on_scan, qos_profile_sensor_data)
        self._stale_timer: Timer | None = None
        self._diagnostics_timer: Timer | None = None
        self._start_timers()
        p = self._settings.vph
        self.get_logger().info(
            f'vehicle {self._vehicle.name} (laser_x {self._vehicle.laser_x} m in {fixed["laser_frame"]!r} unless '
            f'/tf_static says otherwise); R {p.robot_radius} m, '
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
        self._turning = turning_guard(self._vehicle, settings)
        self._stuck = stuck_obstacles(self._vehicle, settings)
        self._planner = subgoal_guard(self._vehicle, settings)
        self._gap = gap_guard(self._vehicle, settings)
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
        waiting for it, the previous direction, the turning mask's memory, the stuck places, the staleness clock and
        the counters; the goal stays.
        """
        self._odom_wait: OdometryWait[LaserScan] = OdometryWait(self._settings.odom_wait)  # odometry by stamp
        self._odom_timer.follow(None)
        self._previous_heading: float | None = None  # [rad] odom frame: the last chosen direction (k_previous)
        self._turning = turning_guard(self._vehicle, self._settings)  # its memory of earlier scans
        self._stuck = stuck_obstacles(self._vehicle, self._settings)  # the places the UGV got stuck
        self._planner = subgoal_guard(self._vehicle, self._settings)  # its map of what the laser has seen
        self._gap = gap_guard(self._vehicle, self._settings)  # the passage it lines up for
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
        if self._episodes.ended(msg_to_episode_state(msg)):  # its final report, which the runner waits for
            self._publish_diagnostics()

    # --- inputs -------------------------------------------------------------------------------------------------

    def _on_odom(self, msg: Odometry) -> None:
        if self._ahead(msg.header.stamp, self._now(), 'odometry'):
            self._counters.clock_ahead_odometry += 1
            return
        try:
            x, y, yaw, speed = odometry_to_pose2d(msg)
        except InputError as exc:  # a non-finite pose or speed, a quaternion that is no rotation
            self._counters.bad_odometry += 1
            self.get_logger().warning(f'ignoring odometry: {exc}', throttle_duration_sec=_LOG_THROTTLE)
            return
        odom = _Odometry(stamp_to_sec(msg.header.stamp), msg.header.frame_id, x, y, yaw, speed)
        self._process(self._odom_wait.add_odometry(stamp_to_ns(msg.header.stamp), odom))

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            x, y = pose_stamped_to_xy(msg)
        except InputError as exc:  # a non-finite position, a quaternion that is no rotation: the previous goal stays
            self._counters.bad_goals += 1
            self.get_logger().warning(f'ignoring a goal: {exc}', throttle_duration_sec=_LOG_THROTTLE)
            return
        frame_id = msg.header.frame_id
        odom = self._odom_wait.odometry.newest
        odom_frame = odom.frame_id if odom is not None and odom.frame_id else ODOM_FRAME
        if frame_id and frame_id != odom_frame:
            # no transform to odom here (a goal in map needs a localisation this stack does not have): stop rather
            # than drive to the previous goal, which the sender meant to replace
            self._counters.bad_goals += 1
            self.get_logger().warning(
                f'goal ({x:.2f}, {y:.2f}) is in frame {frame_id!r}, not in the odometry frame {odom_frame!r}: not '
                "used, no goal until one in the odometry frame arrives (RViz: set the Fixed Frame to 'odom')"
            )
        elif self._goal == (frame_id, x, y):
            return  # the same goal again (a latched publisher republishing it): nothing new to say
        self._goal = (frame_id, x, y)
        begin_goal(self._stuck, self._gap)
        if not frame_id or frame_id == odom_frame:
            self.get_logger().info(f'goal ({x:.2f}, {y:.2f}) in {frame_id or "(no frame: read as odometry frame)"}')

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

    def _laser_pose(self, frame_id: str) -> LaserPose | None:
        """The laser pose for a scan in ``frame_id`` (None: unknown frame), with its warnings said once."""
        pose, warnings = self._laser_poses.pose_for(frame_id, self._tf_static.static_tree(frame_id))
        for warning in warnings:
            self.get_logger().warning(warning)
        self._counters.laser_pose = describe_laser_pose(pose, frame_id)
        if pose is None:
            self._counters.unknown_frame_scans += 1
            self.get_logger().warning(
                f'scan in frame {frame_id!r}: no /tf_static transform from base_link to it, and the vehicle '
                f'file describes {self._laser_poses.laser_frame!r} (parameter laser_frame): not used, unknown_frame',
                throttle_duration_sec=_LOG_THROTTLE,
            )
        return pose

    def _process_scan(self, msg: LaserScan) -> None:
        now = self.get_clock().now()
        scan_stamp = stamp_to_sec(msg.header.stamp)
        settings = self._settings
        laser = self._laser_pose(msg.header.frame_id)
        odom = self._fresh_odometry(scan_stamp, stamp_to_ns(msg.header.stamp))
        goal = None if laser is None else self._goal_from_laser(odom, laser.x)
        bearing, distance = goal if goal is not None else (None, None)
        subgoal: tuple[float, float] | None = None  # (bearing [rad], distance [m]) from the laser: the local planner's
        turning: TurningLimits | None = None  # the turning mask's limits on this scan (vphmpc)

        start = time.perf_counter()
        result: VphResult | None = None
        reference_path: tuple[tuple[float, float, float], ...] = ()  # the kinematic path followed (vphmpc)
        bad_scan = ''  # why the scan cannot be used (naming the field), '' when it can
        try:
            scan = laser_scan_to_polar(msg)  # the header checked, the beams in increasing order
            if laser is None:
                raise _UnknownFrameError
            ranges = scan.ranges
            driving = self._counters.last_state in (VphState.OK, VphState.BLOCKED)  # meant to move: time counts
            if self._planner is not None and odom is not None and goal is not None and self._goal is not None:
                subgoal = planned_goal(
                    self._planner,
                    scan,
                    (odom.x, odom.y, odom.yaw),
                    laser.x,
                    settings.vph.origin_offset,
                    self._goal[1:],
                    scan_stamp,
                    driving,
                    () if self._stuck is None else self._stuck.points,
                    odom.speed < -REVERSING_SPEED,
                )
            if self._stuck is not None and odom is not None:
                goal_distance = (
                    math.nan if self._goal is None else math.hypot(self._goal[1] - odom.x, self._goal[2] - odom.y)
                )
                self._stuck.observe(
                    (odom.x, odom.y, odom.yaw), odom.speed, scan_stamp if driving else None, goal_distance
                )
                ranges = self._stuck.ranges(ranges, scan.angles, laser_pose_of(odom.x, odom.y, odom.yaw, laser.x))
            previous = (
                None
                if self._previous_heading is None or odom is None
                else wrap_angle(self._previous_heading - odom.yaw)
            )
            turning = (
                None
                if self._turning is None
                else self._turning.limits(
                    scan.ranges, scan.angles, None if odom is None else (odom.x, odom.y, odom.yaw)
                )
            )

            def vph_towards(target: tuple[float | None, float | None]) -> VphResult:
                speed = odom.speed if odom is not None else 0.0
                return vph_direction(ranges, scan, speed, settings, previous, turning, target)

            result = vph_towards(subgoal if subgoal is not None else (bearing, distance))
            if subgoal is not None and self._planner is not None and result.status is VphState.GOAL_REACHED:
                # at the sub-goal (the end of a short path): the goal again, never goal_reached for a sub-goal
                self._planner.release()
                subgoal, result = None, vph_towards((bearing, distance))
            if self._planner is not None and subgoal is None:
                self._planner.report_blocked(result.status is VphState.BLOCKED)
            if self._gap is not None and odom is not None and goal is not None:
                pose = (odom.x, odom.y, odom.yaw)
                forward = odom.speed >= -REVERSING_SPEED
                origin_offset = settings.vph.origin_offset
                aligning = gap_goal(self._gap, result, ranges, scan, pose, laser.x, origin_offset, scan_stamp, forward)
                axis_point, result = lined_up(self._gap, aligning, result, vph_towards)
                subgoal = axis_point if axis_point is not None else subgoal
            if self._planner is not None and odom is not None and goal is not None:
                result, reference_path = followed(self._planner, result, (odom.x, odom.y, odom.yaw), scan_stamp)
        except _UnknownFrameError:
            pass
        except ValueError as exc:  # a malformed scan (InputError: its header): no direction, the vehicle brakes
            bad_scan = str(exc)
            self.get_logger().warning(f'bad scan: {bad_scan}; braking', throttle_duration_sec=_LOG_THROTTLE)
        if laser is not None:
            elapsed = time.perf_counter() - start  # [s]
            self._counters.compute_times.append(elapsed)
            self._counters.episode_compute_ms.append(1e3 * elapsed)

        age = now.nanoseconds * 1e-9 - scan_stamp
        if bad_scan:
            state = VphState.BAD_SCAN
        elif laser is None:
            state = VphState.UNKNOWN_FRAME
        elif age > settings.scan_timeout:
            state = VphState.SCAN_STALE
            self.get_logger().warning(
                f'scan {age:.3f} s old (> scan_timeout {settings.scan_timeout} s)', throttle_duration_sec=_LOG_THROTTLE
            )
        elif self._stuck is not None and self._stuck.stuck:
            state = VphState.STUCK
        elif result is None:  # no direction computed (unreachable: every failure above has its state)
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
        goal_bearing = math.nan if goal is None or result is None else result.goal_bearing
        goal_distance = math.nan if goal is None or result is None else result.goal_distance
        steered_to_subgoal = subgoal is not None and goal is not None and result is not None
        if steered_to_subgoal and goal is not None:
            # VPH+ steered to a sub-goal: the status still tells the goal's bearing and distance (the speed law)
            goal_bearing, goal_distance = recentre_goal(goal[0], goal[1], settings.vph.origin_offset)
        subgoal_bearing, behind = subgoal_status(subgoal if steered_to_subgoal else None, turning, settings)
        self._publish_status(
            VphStatusReport(
                state=state,
                stamp=scan_stamp,
                free_distance=free_distance,
                goal_distance=goal_distance,
                desired_heading=heading,
                goal_bearing=goal_bearing,
                heading_free_distance=0.0 if result is None else heading_free_distance(result.reachable, result.angles),
                subgoal_bearing=subgoal_bearing,
                way_behind=behind,
                reason=bad_scan,
                reference_path=reference_path if ok else (),
            ),
            msg.header.stamp,
        )
        if heading_msg is not None:
            self._heading_pub.publish(heading_msg)
        self._count_scan(state, bad_scan, len(msg.ranges))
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

    def _goal_from_laser(self, odom: _Odometry | None, laser_x: float) -> tuple[float, float] | None:
        """(bearing [rad], distance [m]) of the goal from the laser ``laser_x`` [m] ahead of base_link, or None
        without odometry or goal.
        """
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
        return goal_in_laser_frame(odom.x, odom.y, odom.yaw, laser_x, x, y)

    # --- outputs ------------------------------------------------------------------------------------------------

    def _publish_status(self, report: VphStatusReport, stamp) -> None:
        self._status_pub.publish(vph_status_to_msg(report, stamp))

    def _count_scan(self, state: VphState, bad_scan: str, beams: int) -> None:
        counters = self._counters
        counters.scans += 1
        counters.states[state] += 1
        counters.last_state = state
        counters.last_bad_scan = bad_scan
        counters.bad_scans += bool(bad_scan)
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
            ('unknown_frame_scans', c.unknown_frame_scans),
            ('laser_pose', c.laser_pose),
            ('compute_time_mean_ms', sum(times_ms) / len(times_ms) if times_ms else math.nan),
            ('compute_time_max_ms', times_ms[-1] if times_ms else math.nan),
            ('compute_scans_in_period', len(times_ms)),
            *compute_time_values(c.episode_compute_ms),
            ('episode_state', self._episodes.state),
        ]
        if state is VphState.UNKNOWN_FRAME:
            level = 'error'
        message = f'bad scan: {c.last_bad_scan}' if c.last_bad_scan else (state.value if state else 'no scan yet')
        self._diagnostics_pub.publish(
            diagnostics_to_msg(f'{NODE_NAME}: VPH+', level, message, values, self.get_clock().now().to_msg(), NODE_NAME)
        )


def main(args: list[str] | None = None) -> int:
    """Entry point (``ros2 run vphmpc_ros vph_node``); exit code 2 (a message naming the parameter) for an invalid
    configuration.
    """
    return run_node(NODE_NAME, VphNode, args)


if __name__ == '__main__':
    sys.exit(main())
