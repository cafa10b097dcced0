"""Beyond the paper: the guards of ``vphmpc``, one layer around the MPC (:class:`GuardedController`).

Why (measured failures of the paper's method in this simulator, see :mod:`vphmpc_ros.core.path_safety`,
:mod:`vphmpc_ros.core.recovery` and the README): VPH+ checks straight strips from P_r, but a car-like UGV drives
arcs, and its laser does not see beside the body's rear; and a UGV that VPH+ finds no direction for stops for good.
The guards, each switchable by parameter:

- **path check** (``path_check``): the MPC's steering plan, rolled out at v_r (not at the commanded speed, so that
  the checked length does not shrink with the speed), is checked against the obstacle points the UGV has seen and
  the speed limited to stop before the first contact, v ≤ √(2·a·s) (:func:`~vphmpc_ros.core.path_safety.path_speed`).
  The body is its exact rectangle grown by ``path_clearance`` (:mod:`vphmpc_ros.core.footprint`). With
  ``path_receding``, a point the grown rectangle already holds at the current pose (inside the clearance, not
  touching) is a contact only at the poses where it lies deeper than now (the retrace's rule): the UGV may drive
  on along or away from it, not towards it; a point inside the body itself (the rectangle without the clearance)
  is a contact wherever it lies. Without it such a point makes the free length 0 where the UGV stands,
  for good (measured: paper_like, the thin wall's end 4.4 cm beside the body after a full-lock turn round it; the
  UGV stopped and the recovery reversed 37 steps, 45.75 s instead of 40.9 s).
- **obstacle memory** (``memory_radius``): the points are those of every scan, kept while they lie within the
  memory radius of the UGV (:class:`~vphmpc_ros.core.obstacle_memory.ObstacleMemory`, forgets by place, not by
  odometer: a UGV shuttling in place keeps what is beside it).
- **recovery** (``recovery_distance``): a UGV with no way forward (VPH+ ``blocked``, or a predicted contact at once)
  for ``recovery_delay`` retraces the path its body has just swept, farther each time near one place
  (:class:`~vphmpc_ros.core.recovery.Recovery`); vph_node sees the recoveries in the odometry, avoids their places
  and, after ``stuck_attempts``, reports ``stuck``, on which this controller brakes like on any status without a
  direction.
- **turn-round** (``recovery_turn_round``): where vph_node says the way lies behind (``way_behind``), a recovery
  first tries a k-point turn (:mod:`vphmpc_ros.core.turn_round`) planned on the memory and on the space the laser
  or the body has seen, and drives it segment by segment (stopping to steer at rest, replanning from the pose
  reached after each segment) until the sub-goal's bearing is within ``turn_round_tolerance``; without a plan it
  retraces, trying again every :data:`TURN_RETRY_DISTANCE`, and once more (straight first segments included) when
  the retrace is over. A UGV that drives forward on a direction of VPH+ tries one only when that drive leads away
  (``turn_round_away``, :meth:`GuardedController._leads_away`): straight on with the way behind and the goal that
  much farther than at its nearest since; with the goal coming no farther it tries none: the local planner's
  sub-goal swings behind the car in clutter that VPH+ drives through (BARN), while past a door the drive takes the
  car away from its goal (MRPB).

Pure: numpy only; frames: world (the odometry's) for poses and points.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.control import CommandSource, ControlInputs, ControlResult, held_steering
from vphmpc_ros.core.footprint import Footprint, free_length, swept_free_length
from vphmpc_ros.core.mpc import NX, MpcController, acceleration_limit, plan_path, rate_limited_steering, rollout
from vphmpc_ros.core.obstacle_memory import ObstacleMemory, default_memory_radius
from vphmpc_ros.core.path_safety import path_speed, scan_points_world
from vphmpc_ros.core.recovery import (
    Recovery,
    RecoveryParams,
    RecoveryPhase,
    SweptTrail,
    reverse_pursuit_steering,
)
from vphmpc_ros.core.turn_round import (
    SeenGrid,
    SeenScans,
    Segment,
    TurnRoundParams,
    body_samples,
    covered_by_bodies,
    drivable_length,
    plan_turn_round,
    seen_length,
)

TRAIL_RETRACES = 5  # [-] longest retraces the trail holds
PATH_CHECK_MARGIN = 2.0  # [m] beyond the checked path's length: covers the body's length
FORWARD_SPEED = 0.02  # [m/s] measured speed above which the UGV drives forward (its poses join the trail)
RETRACE_CHECK_LENGTH = 0.3  # [m] of the reverse arc ahead checked against the memory at each retrace step
RETRACE_SEEN_TOLERANCE = 0.02  # [m] the body's outline tested for seen space lies this far inside it: retracing the
# trail exactly, the outline runs on the edge of the corridor the body swept (and the pursuit wobbles by mm)
SEEN_EVERY = 4  # [scans] every 4th scan is kept for the turn-round's seen space (the UGV moves <= 0.2 m between)
SEEN_SCANS = 60  # [scans] kept: the last 12 s at 20 Hz
SEEN_BODY_RADIUS = 4.0  # [m] trail poses this near base_link count as body-covered space for the turn-round
SEEN_GRID_RADIUS = 2.5  # [m] half side of the square of seen space rasterised for a turn-round plan
SEEN_RESOLUTION = 0.05  # [m] its cells (the obstacle memory's)
QUICK_TURN_SEGMENTS = 3  # [-] the most segments of a turn-round begun while the retrace could go on: a three-point
# turn; a longer one only once backing out is over (the stack's dead_end, manta in 1.6 m: a k-point turn inside
# shuttled until stuck where main backed out and reached)
GOAL_JUMP = 0.5  # [m] the goal distance grown more than this in one status (5 steps at 2 m/s): a new goal
TURN_RETRY_DISTANCE = 0.25  # [m] travelled with the way behind between two attempts to plan a turn-round
TURN_STEERING_TOLERANCE = 0.01  # [rad] a segment drives once the applied steering is this near its full lock
TURN_SETTLED_SPEED = 0.02  # [m/s] measured speed below which the UGV is at rest between two segments
TURN_CREEP_SPEED = 0.05  # [m/s] the least speed of a segment while it has length left
TURN_END_TOLERANCE = 0.01  # [m] a segment with less than this left is done
NO_POINTS = np.empty((0, 2))  # [m] the obstacles without a path check (never looked at: there is no check)
NO_POINTS.flags.writeable = False


def min_turning_radius(wheelbase: float, max_steering_angle: float) -> float:
    """r_min = L / tan δ_max [m] of the bicycle model (eq. 1) at full lock."""
    return wheelbase / math.tan(max_steering_angle)


def _shrunk(footprint: Footprint | None, clearance: float) -> Footprint | None:
    """``footprint`` with every side pulled in by ``clearance`` [m] (the body without the path check's clearance);
    None without a footprint or when nothing would be left.
    """
    if footprint is None or not footprint.half_width > clearance or not footprint.half_length > clearance:
        return None
    return Footprint(footprint.rear + clearance, footprint.front - clearance, footprint.half_width - clearance)


class GuardedController:
    """The MPC (:class:`~vphmpc_ros.core.mpc.MpcController`) with the path check on the exact ``footprint`` (None:
    no path check, and the recovery's retrace is checked against nothing), the obstacle memory and the recovery (off
    when ``recovery_distance`` or ``recovery_speed`` is 0); the controller interface of :mod:`vphmpc_ros.core.control`.
    ``laser_x`` [m]: the laser ahead of base_link, to place the scan's points.
    """

    def __init__(self, mpc: MpcController, footprint: Footprint | None, laser_x: float) -> None:
        p = mpc.params
        self.mpc = mpc
        self.stats = mpc.stats
        self.footprint = footprint
        self.body = _shrunk(footprint, p.path_clearance) if p.path_receding else None
        recovery = RecoveryParams(
            p.recovery_delay,
            p.recovery_speed,
            p.recovery_distance,
            p.recovery_max_distance,
            p.stuck_radius,
            p.recovery_behind_distance,
        )
        self.recovery = Recovery(recovery)
        longest_retrace = max(p.recovery_distance, p.recovery_max_distance)  # [m]
        # the trail holds several longest retraces: recoveries one after the other back out farther than one
        # (measured: a 1.6 m wide dead end, 4 m deep, took five; a trail of one retrace was used up inside it)
        # and one backing out of a dead end (recovery_behind_distance) must find its trail whole
        self.trail = SweptTrail(TRAIL_RETRACES * max(longest_retrace, p.recovery_behind_distance, 1.0))
        self._laser_x = laser_x
        radius = p.memory_radius
        if radius == 0.0 and footprint is not None:
            radius = default_memory_radius(
                footprint, min_turning_radius(p.wheelbase, p.max_steering_angle), longest_retrace
            )
        self.memory = ObstacleMemory(radius) if radius > 0.0 else None
        self.bare_body = _shrunk(footprint, p.path_clearance) or footprint
        self.turn_params = None
        if p.recovery_turn_round and footprint is not None and self.recovery.params.enabled:
            self.turn_params = TurnRoundParams(
                p.wheelbase,
                p.max_steering_angle,
                max_segments=p.turn_round_segments,
                heading_tolerance=p.turn_round_tolerance,
            )
        self.seen_scans = SeenScans(SEEN_SCANS)
        # the outline points the retrace tests for seen space (_leaves_seen), base_link; None without a footprint
        outline = _shrunk(footprint if self.body is None else self.body, RETRACE_SEEN_TOLERANCE)
        self._retrace_outline = None if outline is None else body_samples(outline)
        self._scans = 0  # scans given since the controller was built
        self.turn: _Turn | None = None  # the turn-round under way
        self._turn_tried_at: np.ndarray | None = None  # [m] where the last turn-round plan was tried
        self._behind_nearest: float | None = None  # [m] the goal distance's least since the way lies behind
        self._behind_last: float | None = None  # [m] the goal distance of the last status with the way behind

    @property
    def params(self):
        """The MPC's parameters (guards' settings included)."""
        return self.mpc.params

    def brake(self, applied_steering: float, reason: str) -> ControlResult:
        """The MPC's brake (its plan forgotten); a turn-round under way ends."""
        self.turn = None
        return self.mpc.brake(applied_steering, reason)

    def step(self, inputs: ControlInputs) -> ControlResult:
        """The MPC's command, its speed limited by the path check, or the recovery's retrace; for a status without a
        direction a brake, or once stuck for ``recovery_delay``, the retrace.
        """
        pose = np.asarray(inputs.pose, dtype=float)
        valid_pose = pose.shape == (NX,) and bool(np.all(np.isfinite(pose)))
        obstacles = self._obstacles(inputs, pose) if valid_pose else NO_POINTS
        applied = held_steering(inputs.steering, self.params.max_steering_angle)
        if valid_pose and inputs.scan is not None:
            self._keep_seen(inputs.scan, pose)
        if valid_pose and inputs.speed > FORWARD_SPEED:  # the turn-round's forward segments too: swept space
            self.trail.add(pose)
        if self.turn is not None:
            if valid_pose and math.isfinite(inputs.stamp):
                turned = self._turn_step(inputs, pose, applied, obstacles)
                if turned is not None:
                    return turned
            self.turn = None
        reversing = self.recovery.phase is RecoveryPhase.REVERSING and valid_pose and math.isfinite(inputs.stamp)
        behind = inputs.status.way_behind
        if reversing and self.recovery.update(inputs.stamp, pose[:2], True, behind) is RecoveryPhase.REVERSING:
            return self._retrace(pose, applied, obstacles, inputs)
        if reversing and (turned := self._try_turn(inputs, pose, applied, obstacles, force=True)) is not None:
            return turned  # the retrace is over with the way still behind: backing out did not bring it ahead
        heading = inputs.desired_heading
        if heading is None:
            return self._no_direction(inputs, pose, valid_pose, applied, obstacles)
        result = self.mpc.step(inputs)
        if result.source is not CommandSource.MPC:  # a brake or the fallback: as the MPC gave it
            return result
        return self._guard(inputs, heading, result, obstacles)

    def _obstacles(self, inputs: ControlInputs, pose: np.ndarray) -> np.ndarray:
        """The scan's points within reach of the checked path, with the remembered ones (K, 2) [m]; none (0, 2)
        without a path check.
        """
        if self.footprint is None:
            return NO_POINTS
        p = self.params
        reach = p.reference_speed * p.prediction_horizon * p.sample_time + PATH_CHECK_MARGIN  # [m] farther: no contact
        seen = NO_POINTS
        if inputs.scan is not None:
            ranges, angles = inputs.scan
            limit = reach if self.memory is None else max(reach, self.memory.radius)
            seen = scan_points_world(ranges, angles, pose, self._laser_x, limit)
        if self.memory is None:
            return seen
        self.memory.add(seen, pose[:2])
        return self.memory.within(pose[:2], reach)

    def _guard(
        self, inputs: ControlInputs, heading: float, result: ControlResult, obstacles: np.ndarray
    ) -> ControlResult:
        """The path check's speed limit on a solved MPC step towards ``heading`` [rad] (the inputs' desired one),
        then the recovery's look at it.
        """
        p = self.params
        plan = self.mpc.plan
        if plan is None:  # the MPC keeps the plan of every solved step (source MPC); None only after a brake
            raise RuntimeError('path check: a solved MPC step without its steering plan')
        state = np.asarray(inputs.pose, dtype=float)
        speed, acceleration = result.command.speed, result.command.acceleration
        free = math.inf
        if self.footprint is not None:
            checked = plan_path(p, state, heading, plan, p.reference_speed)
            free = free_length(self.footprint, checked, obstacles, receding=p.path_receding)
            if self.body is not None:  # a point inside the body itself stops the UGV, deeper or not
                free = min(free, free_length(self.body, checked, obstacles))
            speed = min(speed, path_speed(free, p.path_deceleration))
            acceleration = acceleration_limit(p, speed, inputs.speed)
        reverse = math.isfinite(inputs.stamp) and (
            self.recovery.update(inputs.stamp, state[:2], speed <= 0.0) is RecoveryPhase.REVERSING
        )
        if reverse:
            return self._retrace(state, held_steering(inputs.steering, p.max_steering_angle), obstacles, inputs)
        # the path the UGV is predicted to drive: the plan at the speed commanded (after the path check's limit)
        predicted = result.predicted
        if speed != result.command.speed:
            predicted = plan_path(p, state, heading, plan, speed)
        # straight on only: a car VPH+ steers round is turning round by itself (built-in wall_gap_0_009)
        if self._leads_away(inputs) and abs(wrap_angle(heading - state[2])) <= p.turn_round_tolerance:
            applied = held_steering(inputs.steering, p.max_steering_angle)
            if (turned := self._try_turn(inputs, state, applied, obstacles)) is not None:
                return turned
        command = replace(result.command, speed=speed, acceleration=acceleration)
        return replace(result, command=command, predicted=predicted, path_free_length=free)

    def _leads_away(self, inputs: ControlInputs) -> bool:
        """Whether driving forward with the way behind has taken the UGV ``turn_round_away`` farther from its goal
        than it was at the nearest since the way lies behind (a new goal, farther by more than a step could take
        it, starts the count anew).
        """
        away = self.params.turn_round_away
        distance = inputs.status.goal_distance
        last, nearest = self._behind_last, self._behind_nearest
        if away <= 0.0 or not inputs.status.way_behind or not math.isfinite(distance):
            self._behind_nearest = self._behind_last = None
            return False
        if nearest is None or last is None or distance > last + GOAL_JUMP:
            nearest = distance
        self._behind_last = distance
        self._behind_nearest = nearest = min(nearest, distance)
        return distance - nearest >= away

    def _no_direction(
        self, inputs: ControlInputs, pose: np.ndarray, valid_pose: bool, applied: float, obstacles: np.ndarray
    ) -> ControlResult:
        """A scan on which VPH+ found no direction (``blocked``): a brake, or, once the UGV has been stuck for
        ``recovery_delay``, the retrace.
        """
        reverse = math.isfinite(inputs.stamp) and valid_pose
        if reverse and self.recovery.update(inputs.stamp, pose[:2], True) is RecoveryPhase.REVERSING:
            return self._retrace(pose, applied, obstacles, inputs)
        return self.mpc.brake(applied, 'blocked')

    def _keep_seen(self, scan: tuple[np.ndarray, np.ndarray], pose: np.ndarray) -> None:
        """Every :data:`SEEN_EVERY`-th scan into the turn-round's seen space (nothing without the turn-round)."""
        if self.turn_params is None:
            return
        self._scans += 1
        if (self._scans - 1) % SEEN_EVERY:
            return
        ranges, angles = scan
        if len(angles) < 2 or np.shape(ranges) != np.shape(angles):  # one beam sees no sector: not kept
            return
        theta = float(pose[2])
        laser = (pose[0] + self._laser_x * math.cos(theta), pose[1] + self._laser_x * math.sin(theta), theta)
        self.seen_scans.add(ranges, angles, laser)

    def _seen_from(self, pose: np.ndarray) -> SeenGrid:
        """The turn-round's seen space around ``pose`` for one plan (:class:`SeenGrid`, cells of
        :data:`SEEN_RESOLUTION` within :data:`SEEN_GRID_RADIUS`, evaluated as the plan needs them) of
        :meth:`_seen_points`.
        """
        return SeenGrid(self._seen_points(pose), pose[:2], SEEN_GRID_RADIUS, SEEN_RESOLUTION)

    def _seen_points(self, pose: np.ndarray):
        """Which points (N, 2) [m] lie in seen space, (N,) bool: where a kept scan saw free space or the bare body
        stood (a trail pose within :data:`SEEN_BODY_RADIUS` of ``pose``, or ``pose`` itself).
        """
        trail = self.trail.poses
        near = trail[np.hypot(trail[:, 0] - pose[0], trail[:, 1] - pose[1]) <= SEEN_BODY_RADIUS]
        bodies = np.vstack((near, pose.reshape(1, 3)))
        body = self.bare_body

        def seen(points: np.ndarray) -> np.ndarray:
            covered = self.seen_scans.covered(points)
            rest = ~covered
            if rest.any() and body is not None:
                covered[rest] = covered_by_bodies(body, bodies, points[rest])
            return covered

        return seen

    def _no_way_back(
        self, inputs: ControlInputs | None, pose: np.ndarray, applied: float, obstacles: np.ndarray
    ) -> ControlResult:
        """The retrace cannot go on: a turn-round if the way lies behind and one is planned, else a brake."""
        if inputs is not None and (turned := self._try_turn(inputs, pose, applied, obstacles, force=True)) is not None:
            return turned
        return self.mpc.brake(applied, 'no_way_back')

    def _try_turn(
        self, inputs: ControlInputs, pose: np.ndarray, applied: float, obstacles: np.ndarray, force: bool = False
    ) -> ControlResult | None:
        """The first command of a turn-round if one begins here (:meth:`_start_turn`), else None."""
        if not self._start_turn(inputs, pose, obstacles, force):
            return None
        turned = self._turn_step(inputs, pose, applied, obstacles)
        if turned is None:
            self.turn = None
        return turned

    def _start_turn(self, inputs: ControlInputs, pose: np.ndarray, obstacles: np.ndarray, force: bool = False) -> bool:
        """Begin a turn-round when the status says the way lies behind and a k-point turn to the sub-goal's
        direction is planned (at most one attempt per :data:`TURN_RETRY_DISTANCE` of travel unless ``force``: the
        retrace is over); True when begun.
        """
        if self.turn_params is None or self.footprint is None or not inputs.status.way_behind:
            return False
        tried = self._turn_tried_at
        if not force and tried is not None and math.dist(pose[:2], tried) < TURN_RETRY_DISTANCE:
            return False
        self._turn_tried_at = pose[:2].copy()
        target = sub_goal_heading(pose, inputs.status)
        if not math.isfinite(target):
            return False
        seen = self._seen_from(pose)
        params = self.turn_params
        if not force:
            params = replace(params, max_segments=min(params.max_segments, QUICK_TURN_SEGMENTS))
        plan = plan_turn_round(pose, target, self.footprint, obstacles, seen, params, straight=force)
        if plan is None or not plan.segments:
            return False
        self.turn = _Turn(target, params.max_segments)
        self.recovery.end_reversing()
        return True

    def _turn_step(
        self, inputs: ControlInputs, pose: np.ndarray, applied: float, obstacles: np.ndarray
    ) -> ControlResult | None:
        """One command of the turn-round under way; None when it is over (the heading within
        ``turn_round_tolerance`` of the sub-goal's direction, no segment can be planned, or all are used): the UGV
        drives on as without it. Between two segments it brakes to rest and plans the next from the pose reached;
        before a segment it steers at rest to the segment's full lock (within the rate limit); along it it drives at
        most ``recovery_speed``, slowing to stop at the segment's end or before the bare body would touch a point
        within :data:`RETRACE_CHECK_LENGTH`.
        """
        turn, p, tp = self.turn, self.params, self.turn_params
        if turn is None or tp is None or self.footprint is None:
            return None
        target = sub_goal_heading(pose, inputs.status)
        if math.isfinite(target):
            turn.target = target
        if abs(wrap_angle(turn.target - pose[2])) <= tp.heading_tolerance:
            self._end_turn()
            return None
        if turn.last is not None:
            turn.travelled += math.dist(pose[:2], turn.last)
        turn.last = pose[:2].copy()
        segment = turn.segment
        if segment is not None and segment.length - turn.travelled <= TURN_END_TOLERANCE:
            turn.segment = segment = None
        if segment is None:
            if abs(inputs.speed) > TURN_SETTLED_SPEED:
                return self._turn_command(0.0, applied, 'turning round: stopping')
            if turn.begun >= turn.budget:
                self._end_turn()
                return None
            remaining = replace(tp, max_segments=turn.budget - turn.begun)
            plan = plan_turn_round(pose, turn.target, self.footprint, obstacles, self._seen_from(pose), remaining)
            if plan is None or not plan.segments:
                self._end_turn()
                return None
            turn.segment = segment = plan.segments[0]
            turn.begun, turn.travelled = turn.begun + 1, 0.0
        steering = rate_limited_steering(segment.steering, applied, p)
        if abs(steering - segment.steering) > TURN_STEERING_TOLERANCE:
            return self._turn_command(0.0, steering, f'turning round ({turn.begun}): steering')
        left = segment.length - turn.travelled  # [m]
        curvature = math.tan(segment.steering) / p.wheelbase
        body = self.bare_body if self.bare_body is not None else self.footprint
        free = drivable_length(
            pose, segment.gear, curvature, body, obstacles, None, tp, min(left, RETRACE_CHECK_LENGTH)
        )
        if free < TURN_END_TOLERANCE:  # something in the way: the segment ends here, the next is planned
            turn.segment = None
            return self._turn_command(0.0, steering, f'turning round ({turn.begun}): blocked')
        speed = max(TURN_CREEP_SPEED, min(p.recovery_speed, math.sqrt(2.0 * p.path_deceleration * min(left, free))))
        return self._turn_command(segment.gear * speed, steering, f'turning round ({turn.begun})')

    def _turn_command(self, speed: float, steering: float, status: str) -> ControlResult:
        """A turn-round command: ``speed`` [m/s] (signed) with ``steering`` [rad] (already rate limited)."""
        p = self.params
        command = DriveCommand(
            speed=speed,
            steering_angle=steering,
            steering_angle_velocity=p.max_steering_rate,
            acceleration=p.max_acceleration if speed != 0.0 else p.max_deceleration,
        )
        return ControlResult(command, CommandSource.RECOVERY, status)

    def _end_turn(self) -> None:
        """The turn-round is over (the trail keeps its forward segments: a later retrace backs along the last)."""
        self.turn = None

    def _retrace(
        self, pose: np.ndarray, applied: float, obstacles: np.ndarray, inputs: ControlInputs | None = None
    ) -> ControlResult:
        """The recovery's command: −recovery_speed, steering by reverse pure pursuit of the trail
        (:func:`~vphmpc_ros.core.recovery.reverse_pursuit_steering`) within the rate limit. The retrace ends (a
        brake, and forward driving next) when the trail is used up or the next ``RETRACE_CHECK_LENGTH`` of the
        reverse arc would sweep the body into one of ``obstacles`` (K, 2) [m] (a point it already touches counts
        only where it comes closer).
        """
        p = self.params
        self.mpc.reset()
        if inputs is not None and (turned := self._try_turn(inputs, pose, applied, obstacles)) is not None:
            return turned
        target = self.trail.pursuit_target(pose)
        if target is None:
            self.recovery.end_reversing()
            return self._no_way_back(inputs, pose, applied, obstacles)
        wanted = reverse_pursuit_steering(pose, target, p.wheelbase, p.max_steering_angle)
        steering = rate_limited_steering(wanted, applied, p)
        if self.footprint is not None:
            steps = max(2, math.ceil(RETRACE_CHECK_LENGTH / (p.recovery_speed * p.sample_time)))
            ramp = np.empty(steps)
            current = steering
            for k in range(steps):  # the steering servo's ramp towards the pursuit's angle
                ramp[k] = current
                current = rate_limited_steering(wanted, current, p)
            arc = rollout(pose, ramp, -p.recovery_speed, p.wheelbase, p.sample_time)
            # the bare body: the retrace drives back slowly through the corridor the body swept forward, so the
            # path clearance (the forward tracking error at speed) would only stop it beside what it passed
            swept = self.footprint if self.body is None else self.body
            if not math.isinf(swept_free_length(swept, arc, obstacles, receding=True)) or self._leaves_seen(arc):
                self.recovery.end_reversing()
                return self._no_way_back(inputs, pose, applied, obstacles)
        command = DriveCommand(
            speed=-p.recovery_speed,
            steering_angle=steering,
            steering_angle_velocity=p.max_steering_rate,
            acceleration=p.max_acceleration,
        )
        return ControlResult(command, CommandSource.RECOVERY, f'retracing ({self.recovery.count})')

    def _leaves_seen(self, arc: np.ndarray) -> bool:
        """The retrace's next poses ``arc`` (K, 3) put a point of the retraced body's outline (the bare body,
        :data:`RETRACE_SEEN_TOLERANCE` inside it) in space neither a kept scan saw free nor the body stood on (only
        while the turn-round keeps scans: its seen space). Why: the obstacle points are the faces the laser saw;
        an obstacle's far side lies deeper, unseen, and the reverse pursuit cuts inside the trail's curves, out of
        the corridor the body swept (measured: ``barn_286`` with §A's last digits changed, ``6421059``'s
        arithmetic on ``00b0fbe``: the retrace backed the rear corner into the unseen north side of a 0.15 m trunk
        whose seen points lay on its south side, ``no_way_back`` 1 cm from it, a collision).
        """
        if self.turn_params is None or not len(self.seen_scans) or self._retrace_outline is None:
            return False
        return not math.isinf(seen_length(arc, self._retrace_outline, self._seen_points(arc[0])))


def sub_goal_heading(pose: np.ndarray, status) -> float:
    """The world direction [rad] from the UGV to the local planner's sub-goal: θ plus the status's
    ``subgoal_bearing`` (from P_r); NaN without a sub-goal. Not the goal's bearing: a single status without a
    sub-goal (the planner between two plans) ended a turn-round, the goal lying straight ahead beyond a dead end's
    wall (``mrpb_maze_1``, 19.9 s).
    """
    bearing = status.subgoal_bearing
    return float(pose[2] + bearing) if math.isfinite(bearing) else math.nan


class _Turn:
    """A turn-round under way: the target heading [rad, world], its budget of segments, the segment driven (None
    between two), the distance [m] driven in it, the position [m] of the last step and the segments begun.
    """

    def __init__(self, target: float, budget: int) -> None:
        self.target = target
        self.budget = budget
        self.segment: Segment | None = None
        self.travelled = 0.0
        self.last: np.ndarray | None = None
        self.begun = 0
