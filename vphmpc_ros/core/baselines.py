"""The scan-deciding baselines ``ftg`` and ``dwa`` behind the controller interface of :mod:`vphmpc_ros.core.control`.

Pure core (numpy): :class:`FtgController` wraps :func:`vphmpc_ros.core.ftg.ftg_command` and :class:`DwaController`
:func:`vphmpc_ros.core.dwa.dwa_command`; they answer like :class:`vphmpc_ros.core.mpc.MpcController`: one
:class:`~vphmpc_ros.core.control.ControlResult` per :meth:`ScanBaseline.step`, :meth:`ScanBaseline.brake`, and
:class:`~vphmpc_ros.core.control.ControllerStats` counters, so the node publishes and reports them the same way.

Choices:

- The goal is given from ``base_link`` (bearing in the vehicle frame, distance), as both cores take it; mpc_node
  computes it from ``/goal_pose`` and the odometry of the scan's stamp (:func:`goal_in_base_link`), not from the
  VPH+ status, whose goal values are seen from VPH+'s own origin P_r (a vph_node parameter).
- Both baselines drive at most ``max_speed``, which the node sets to the MPC's ``reference_speed``: every controller
  mode of the benchmark then has the same top speed, and times compare how they drive, not how fast they may go.
- DWA's dynamic window spans one control period, the scan period ``sample_time``, and its rollouts are sampled at
  that period too, so its chosen trajectory is published like the MPC's prediction (one pose per period).
- A blocked decision of the baseline (FTG: no free beam; DWA: no admissible sample) is its own brake: speed 0, the
  steering held, ``CommandSource.BRAKE``. DWA also brakes without a goal bearing (it scores the heading to the goal);
  FTG then follows the gap centre (its classic form).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.control import CommandSource, ControlInputs, ControllerStats, ControlResult, brake_result
from vphmpc_ros.core.dwa import DWA_OK, DwaParams, dwa_command
from vphmpc_ros.core.ftg import FTG_OK, FtgParams, ftg_command


def goal_in_base_link(goal_xy, pose) -> tuple[float, float]:
    """Bearing [rad] (vehicle frame, wrapped to (-pi, pi]) and distance [m] of the goal ``goal_xy`` (2,) [m] from
    base_link at ``pose`` (3,) (x [m], y [m], yaw [rad]), both in the same world frame. NaN in, NaN out.
    """
    dx, dy = float(goal_xy[0]) - float(pose[0]), float(goal_xy[1]) - float(pose[1])
    return wrap_angle(math.atan2(dy, dx) - float(pose[2])), math.hypot(dx, dy)


def body_to_world(poses: np.ndarray, pose) -> np.ndarray:
    """Poses (K, 3) (x [m], y [m], psi [rad]) in the frame of ``pose`` (3,) (world x, y, yaw) -> world (K, 3)."""
    x0, y0, yaw = (float(v) for v in pose)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.column_stack(
        (x0 + c * poses[:, 0] - s * poses[:, 1], y0 + s * poses[:, 0] + c * poses[:, 1], yaw + poses[:, 2])
    )


class ScanBaseline:
    """What ``ftg`` and ``dwa`` share: the vehicle's limits, one scan and the goal in, one command out (the controller
    interface of :mod:`vphmpc_ros.core.control`).
    """

    name = ''
    source: CommandSource
    needs_goal = False  # True: brakes without a goal bearing and distance; False: decides without them

    def __init__(self, vehicle, sample_time: float, max_speed: float) -> None:
        """``vehicle``: a :class:`~vphmpc_ros.core.vehicle.VehicleParams`; ``sample_time`` [s] the scan period;
        ``max_speed`` [m/s] the top speed (at most the vehicle's). ``ValueError`` naming the parameter when invalid.
        """
        self.vehicle = vehicle
        self.stats = ControllerStats()
        self.params = self._params(vehicle, sample_time, min(float(max_speed), vehicle.max_speed))

    def _params(self, vehicle, sample_time: float, speed: float):
        raise NotImplementedError

    #: the baseline's decision on one scan (ftg_command, dwa_command: the same keyword call)
    command_function: Callable[..., Any]

    def _decide(self, ranges, angles, bearing: float, distance: float, speed: float, steering: float):
        return type(self).command_function(
            ranges,
            angles,
            goal_bearing=bearing,
            goal_distance=distance,
            speed=speed,
            steering_angle=steering,
            params=self.params,
        )

    def _predicted(self, decision, pose) -> np.ndarray | None:
        """The decision's trajectory in the world (K, 3), or None."""
        return None

    def brake(self, applied_steering: float, reason: str) -> ControlResult:
        """Speed 0 with the steering angle held (clipped to its limit; 0 if not finite)."""
        self.stats.brakes += 1
        v = self.vehicle
        return brake_result(applied_steering, reason, v.max_steering_angle, v.max_steering_rate, v.max_deceleration)

    def step(self, inputs: ControlInputs) -> ControlResult:
        """The decision on the scan of ``inputs`` towards its goal, seen from base_link at the pose of the scan's
        stamp; a brake while no goal has arrived (``no_goal``).
        """
        if inputs.goal is None:
            return self.brake(inputs.steering, 'no_goal')
        if inputs.scan is None:  # the pairing answers a scan-family status only once its scan is here
            raise ValueError('a scan-deciding controller needs the scan of its inputs, got None')
        bearing, distance = goal_in_base_link(inputs.goal, inputs.pose)
        ranges, angles = inputs.scan
        return self.decide(ranges, angles, bearing, distance, inputs.speed, inputs.steering, inputs.pose)

    def decide(
        self,
        ranges,
        angles,
        goal_bearing: float,
        goal_distance: float,
        measured_speed: float,
        applied_steering: float,
        pose=None,
    ) -> ControlResult:
        """One decision on one scan: ``ranges`` (N,) [m] (REP 117) and ``angles`` (N,) [rad, laser frame];
        ``goal_bearing`` [rad] and ``goal_distance`` [m] from base_link (NaN: no goal); the measured speed [m/s] and
        the steering angle commanded last [rad]; ``pose`` (3,) world x [m], y [m], yaw [rad] of base_link, to place
        DWA's trajectory in the world (``predicted``; None without a pose). A malformed scan brakes
        (``invalid_input``).
        """
        started = time.perf_counter()
        self.stats.steps += 1
        bearing, distance = goal_bearing, goal_distance
        speed = measured_speed if math.isfinite(measured_speed) else 0.0
        steering = applied_steering if math.isfinite(applied_steering) else 0.0
        if self.needs_goal and not (math.isfinite(bearing) and math.isfinite(distance)):
            self.stats.invalid_inputs += 1
            return self.brake(steering, 'no_goal_bearing')
        if not math.isfinite(distance):
            distance = math.inf  # no goal: no goal-approach speed cap
        try:
            decision = self._decide(ranges, angles, bearing, distance, speed, steering)
        except ValueError:
            self.stats.invalid_inputs += 1
            return self.brake(steering, 'invalid_input')
        elapsed = time.perf_counter() - started
        self.stats.last_solve_time = elapsed
        self.stats.solve_times.append(elapsed)
        self.stats.last_status = decision.status
        if decision.status not in (FTG_OK, DWA_OK):
            return self.brake(decision.steering_angle, decision.status)
        self.stats.solved += 1
        predicted = None if pose is None else self._predicted(decision, pose)
        acceleration = self.vehicle.max_deceleration if decision.speed < speed else self.vehicle.max_acceleration
        command = DriveCommand(
            speed=decision.speed,
            steering_angle=decision.steering_angle,
            steering_angle_velocity=self.vehicle.max_steering_rate,
            acceleration=acceleration,
        )
        return ControlResult(command, self.source, decision.status, elapsed, 0, predicted)


class FtgController(ScanBaseline):
    """Follow-the-gap (:func:`vphmpc_ros.core.ftg.ftg_command`); without a goal it follows the gap centre."""

    name = 'ftg'
    source = CommandSource.FTG
    command_function = staticmethod(ftg_command)

    def _params(self, vehicle, sample_time: float, speed: float) -> FtgParams:
        return FtgParams.from_vehicle(vehicle, max_speed=speed, min_speed=min(FtgParams.min_speed, speed))


class DwaController(ScanBaseline):
    """The dynamic window (:func:`vphmpc_ros.core.dwa.dwa_command`), over one scan period; it brakes without a goal
    bearing (it scores the heading to the goal); its chosen trajectory is the predicted path.
    """

    name = 'dwa'
    source = CommandSource.DWA
    command_function = staticmethod(dwa_command)
    needs_goal = True

    def _params(self, vehicle, sample_time: float, speed: float) -> DwaParams:
        return DwaParams.from_vehicle(vehicle, max_speed=speed, control_period=sample_time, rollout_step=sample_time)

    def _predicted(self, decision, pose) -> np.ndarray:
        return body_to_world(decision.trajectory, pose)
