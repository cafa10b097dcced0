"""Episode bookkeeping, fed one vehicle pose per physics step: the status (running until the goal is reached, an
obstacle is hit or the time limit passes), the waypoints passed, the path length and the minimum clearance.

Pure (numpy): contacts come from the caller (:meth:`vphmpc_sim.world.PhysicsWorld.obstacle_contact`). The
vehicle's body is its chassis rectangle (:func:`~vphmpc_sim.geometry.vehicle_footprint`); lengths [m], angles
[rad], times [s] of simulated time, world (``odom``) frame.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from vphmpc_ros.core.vehicle import VehicleParams
from vphmpc_sim.geometry import Box, Pose2D, box_clearance, point_to_box_distance, vehicle_footprint
from vphmpc_sim.scenario import Waypoint

CLEARANCE_SLACK = 0.5  # [m] measure obstacles up to this much beyond the minimum clearance, then skip steps
NEAR_MARGIN = 1.0  # [m] the cylinders kept near the body reach this much farther than a measurement needs
NEAR_ROUNDING = 1e-6  # [m] slack for the rounding of the distances that decide what is near (far above it)
TIME_LIMIT_SLACK = 1e-9  # [s] the limit counts as reached this early: step_count * dt may land a hair below it


class EpisodeStatus(enum.Enum):
    """How the episode stands (the ``message`` of ``/sim/episode``)."""

    RUNNING = 'running'
    REACHED = 'reached'
    COLLISION = 'collision'
    TIMEOUT = 'timeout'
    STUCK = 'stuck'  # the controller reported that it gave up (``stuck`` on /vph/status)


@dataclass(frozen=True)
class Collision:
    """The first contact between the vehicle and an obstacle: when [s] and where (contact point) [m]."""

    time: float
    x: float
    y: float


@dataclass(frozen=True)
class EpisodeState:
    """The episode so far."""

    status: EpisodeStatus
    time: float  # [s] simulated time (the time it ended, once done)
    path_length: float  # [m] distance travelled by base_link
    waypoint: int  # index of the current goal (the last index once reached)
    min_clearance: float  # [m] smallest body-to-obstacle distance so far (+inf without obstacles, 0 on collision)
    collision: Collision | None = None

    @property
    def done(self) -> bool:
        """True once reached, collided or timed out."""
        return self.status is not EpisodeStatus.RUNNING


def body_reach(vehicle: VehicleParams) -> float:
    """Distance from base_link to the farthest point of the chassis rectangle [m]: the farther end (front or rear)
    and the half width.
    """
    front = vehicle.body_length - vehicle.body_rear_overhang
    return math.hypot(max(front, vehicle.body_rear_overhang), vehicle.half_width)


def pose_change_bound(a: Pose2D, b: Pose2D, reach: float) -> float:
    """Upper bound on how far any point of a rigid body within ``reach`` [m] of its reference point moves from
    pose ``a`` to pose ``b`` [m]: |Δp| + |Δyaw| · reach (Δyaw wrapped to [-pi, pi]).
    """
    dyaw = math.atan2(math.sin(b.yaw - a.yaw), math.cos(b.yaw - a.yaw))
    return math.hypot(b.x - a.x, b.y - a.y) + abs(dyaw) * reach


class Episode:
    """One episode's bookkeeping from the start pose on. Call :meth:`update` after every physics step."""

    def __init__(
        self,
        waypoints: tuple[Waypoint, ...],
        time_limit: float,
        vehicle: VehicleParams,
        boxes: np.ndarray,
        cylinders: np.ndarray,
        start: Pose2D,
    ) -> None:
        """``waypoints`` in order (the last is the goal), ``time_limit`` [s], obstacles ``boxes`` (N, 5) and
        ``cylinders`` (M, 3) as :func:`~vphmpc_sim.geometry.boxes_array` and ``cylinders_array``, base_link at
        ``start`` at time 0. Waypoints already within reach at the start are passed at time 0.
        """
        if not waypoints:
            raise ValueError('an episode needs at least one waypoint')
        self.waypoints = waypoints
        self.time_limit = time_limit  # [s]
        self.vehicle = vehicle
        self._boxes, self._cylinders = boxes, cylinders
        self._has_obstacles = len(boxes) + len(cylinders) > 0
        self._near: tuple[float, float, float, np.ndarray] | None = None  # (x, y, reach [m], cylinders near there)
        self._body_reach = body_reach(vehicle)  # [m]
        self._status = EpisodeStatus.RUNNING
        self._waypoint = 0
        self._path_length = 0.0  # [m]
        self._path_from = start  # pose at the end of the last chord
        self._collision: Collision | None = None
        self._end_time: float | None = None  # [s]
        self._min_clearance = self._clearance(start)  # [m]
        # clearance is re-measured only once the body may have moved close enough to beat the minimum
        self._clearance_floor, self._clearance_pose = self._min_clearance, start
        self._pass_waypoints(start, 0.0)

    @property
    def running(self) -> bool:
        """True until reached, collided, timed out or given up."""
        return self._status is EpisodeStatus.RUNNING

    @property
    def current_goal(self) -> Waypoint:
        """The waypoint being driven to now (the last one once reached)."""
        return self.waypoints[self._waypoint]

    def state(self, time: float) -> EpisodeState:
        """The episode at simulated time ``time`` [s] (frozen at the time it ended)."""
        t = self._end_time if self._end_time is not None else time
        return EpisodeState(self._status, t, self._path_length, self._waypoint, self._min_clearance, self._collision)

    def give_up(self, time: float) -> None:
        """The controller reported at ``time`` [s] that it gave up: the running episode ends as ``stuck``."""
        if self.running:
            self._finish(EpisodeStatus.STUCK, time)

    def update(self, time: float, pose: Pose2D, contact: tuple[float, float] | None, sample_path: bool) -> None:
        """One physics step: base_link at ``pose`` at ``time`` [s]; ``contact`` is where the body touches an
        obstacle (x, y) [m], or None. In order: a contact ends the episode as a collision (clearance 0); otherwise
        the clearance is tracked, waypoints are passed and the time limit checked. The path grows by a chord when
        ``sample_path`` (once per laser period) and on the step that ends the episode. Nothing changes once done.
        """
        if self._status is not EpisodeStatus.RUNNING:
            return
        if contact is not None:
            self._collision = Collision(time, contact[0], contact[1])
            self._min_clearance = 0.0
            self._finish(EpisodeStatus.COLLISION, time)
        else:
            if self._has_obstacles:
                self._track_clearance(pose)
            self._pass_waypoints(pose, time)
            if self._status is EpisodeStatus.RUNNING and time >= self.time_limit - TIME_LIMIT_SLACK:
                self._finish(EpisodeStatus.TIMEOUT, time)
        if sample_path or self._status is not EpisodeStatus.RUNNING:
            self._add_chord(pose)

    def _footprint(self, pose: Pose2D) -> Box:
        v = self.vehicle
        return vehicle_footprint(pose, v.body_length, v.body_width, v.body_rear_overhang)

    def _clearance(self, pose: Pose2D, below: float = math.inf) -> float:
        """Body-to-obstacle distance [m] when it may be < ``below``, else +inf (see :func:`box_clearance`)."""
        footprint = self._footprint(pose)
        return box_clearance(footprint, self._boxes, self._near_cylinders(footprint, below), below)

    def _near_cylinders(self, footprint: Box, below: float) -> np.ndarray:
        """The cylinders that :func:`box_clearance` of ``footprint`` measures with ``below`` [m] (those whose
        centre lies less than ``below`` + half the footprint's diagonal + their radius from its centre), among
        others, in their order: the cylinders near where the last were chosen, while that covers them (by the
        triangle inequality), else those near the footprint now, with :data:`NEAR_MARGIN` to spare. The same
        measurement on fewer cylinders: one pass over a BARN world's 300 cost as much as the rest.
        """
        if not math.isfinite(below) or not len(self._cylinders):
            return self._cylinders
        reach = below + 0.5 * math.hypot(footprint.size_x, footprint.size_y)  # [m] as box_clearance's
        near = self._near
        if near is not None:
            x, y, near_reach, cylinders = near
            if reach + math.hypot(footprint.x - x, footprint.y - y) + NEAR_ROUNDING <= near_reach:
                return cylinders
        c = self._cylinders
        near_reach = reach + NEAR_MARGIN
        cylinders = c[np.hypot(c[:, 0] - footprint.x, c[:, 1] - footprint.y) - c[:, 2] < near_reach]
        self._near = (footprint.x, footprint.y, near_reach, cylinders)
        return cylinders

    def _track_clearance(self, pose: Pose2D) -> None:
        """Keep the minimum clearance exact at every physics step without measuring every step: no body point
        moves farther than :func:`pose_change_bound`, so while the last measured clearance minus that bound still
        exceeds the minimum, the minimum cannot have changed.
        """
        moved = pose_change_bound(self._clearance_pose, pose, self._body_reach)
        if self._clearance_floor - moved > self._min_clearance:
            return
        below = self._min_clearance + CLEARANCE_SLACK
        measured = self._clearance(pose, below=below)  # exact when < below, else +inf
        self._min_clearance = min(self._min_clearance, measured)
        self._clearance_floor, self._clearance_pose = min(measured, below), pose

    def _pass_waypoints(self, pose: Pose2D, time: float) -> None:
        """Pass every waypoint within tolerance of the vehicle body (distance <= tolerance); the last one ends the
        episode.
        """
        footprint = self._footprint(pose)
        wps = self.waypoints
        while True:
            wp = wps[self._waypoint]
            if point_to_box_distance(wp.x, wp.y, footprint) > wp.tolerance:
                return
            if self._waypoint == len(wps) - 1:
                self._finish(EpisodeStatus.REACHED, time)
                return
            self._waypoint += 1

    def _add_chord(self, pose: Pose2D) -> None:
        """Path length in chords of one laser period: summing every physics step would add up the contact jitter
        of a vehicle at rest. A chord of s = 10 cm (2 m/s at 20 Hz) on the tightest turn of the shipped vehicles
        (R = 0.74 m) is shorter than its arc by s^2 / (24 R^2) < 0.1 %.
        """
        self._path_length += math.hypot(pose.x - self._path_from.x, pose.y - self._path_from.y)
        self._path_from = pose

    def _finish(self, status: EpisodeStatus, time: float) -> None:
        self._status = status
        self._end_time = time
