"""Beyond the paper: the guards of ``vphmpc``, one layer around the MPC (:class:`GuardedController`).

Why (measured failures of the paper's method in this simulator, see :mod:`vphmpc_ros.core.path_safety` and the
README): VPH+ checks straight strips from P_r, but a car-like UGV drives arcs, and its laser does not see beside the
body's rear; and a UGV that VPH+ finds no direction for stops for good. The two guards:

- **path check**: the MPC's steering plan, rolled out at v_r (not at the commanded speed, so that the checked length
  does not shrink with the speed), is checked against the scan points of the last ``path_memory`` metres travelled
  (:class:`~vphmpc_ros.core.path_safety.PointMemory`) and the speed limited to stop before the first contact,
  v ≤ √(2·a·s) (:func:`~vphmpc_ros.core.path_safety.path_speed`). The body enters through one function, a
  :class:`FreeLength`: today :func:`~vphmpc_ros.core.path_safety.path_free_length` with three discs
  (:func:`~vphmpc_ros.core.controllers.build_controller`); any function of the same call can replace it.
- **recovery**: a UGV with no way forward (VPH+ ``blocked``, or a predicted contact at once) for ``recovery_delay``
  reverses ``recovery_distance`` (:class:`~vphmpc_ros.core.path_safety.ReverseRecovery`), checked against the
  remembered points.

Pure: numpy only; frames: world (the odometry's) for poses and points.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Protocol

import numpy as np

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.control import CommandSource, ControlInputs, ControlResult, held_steering
from vphmpc_ros.core.mpc import (
    NX,
    MpcController,
    acceleration_limit,
    plan_path,
    rate_limited_steering,
    rollout,
)
from vphmpc_ros.core.path_safety import PointMemory, RecoveryParams, ReverseRecovery, path_speed, scan_points_world

POINT_MEMORY_RESOLUTION = 0.05  # [m] grid of the remembered scan points (one per cell)
PATH_CHECK_MARGIN = 2.0  # [m] beyond the checked path's length: covers the body's length and discs
NO_POINTS = np.empty((0, 2))  # [m] the obstacles without a path check (never looked at: there is no check)
NO_POINTS.flags.writeable = False


class FreeLength(Protocol):
    """The body, as the path check sees it: the arc length [m] along ``poses`` (N+1, 3) [m, m, rad] (world, the
    first the UGV's pose now) before the body touches one of ``points`` (K, 2) [m] (0: at once, inf: never); with
    ``receding``, points touched at the first pose count only where they come closer (the recovery's reverse).
    """

    def __call__(self, poses: np.ndarray, points: np.ndarray, receding: bool = False) -> float:
        """The free length [m] (see the class)."""


class GuardedController:
    """The MPC (:class:`~vphmpc_ros.core.mpc.MpcController`) with the path check (``free_length`` None: none) and
    the recovery (off when ``recovery_distance`` or ``recovery_speed`` is 0); the controller interface of
    :mod:`vphmpc_ros.core.control`. ``laser_x`` [m]: the laser ahead of base_link, to place the scan's points.
    """

    def __init__(self, mpc: MpcController, free_length: FreeLength | None, laser_x: float) -> None:
        p = mpc.params
        self.mpc = mpc
        self.stats = mpc.stats
        self.recovery = ReverseRecovery(RecoveryParams(p.recovery_delay, p.recovery_speed, p.recovery_distance))
        self._free_length = free_length
        self._laser_x = laser_x
        self._memory = PointMemory(p.path_memory, POINT_MEMORY_RESOLUTION)
        self._odometer = 0.0  # [m] distance travelled, the memory's clock
        self._last_position: tuple[float, float] | None = None

    @property
    def params(self):
        """The MPC's parameters (guards' settings included)."""
        return self.mpc.params

    def brake(self, applied_steering: float, reason: str) -> ControlResult:
        """The MPC's brake (its plan forgotten)."""
        return self.mpc.brake(applied_steering, reason)

    def step(self, inputs: ControlInputs) -> ControlResult:
        """The MPC's command, its speed limited by the path check, or the recovery's reverse; for a status without a
        direction a brake, or once stuck for ``recovery_delay``, the reverse.
        """
        pose = inputs.pose
        if self._last_position is not None:
            self._odometer += math.dist(self._last_position, pose[:2])
        self._last_position = (pose[0], pose[1])
        heading = inputs.desired_heading
        if heading is None:
            return self._no_direction(inputs)
        obstacles = self._obstacles(inputs)
        result = self.mpc.step(inputs)
        if result.source is not CommandSource.MPC:  # a brake or the fallback: as the MPC gave it
            return result
        return self._guard(inputs, heading, result, obstacles)

    def _obstacles(self, inputs: ControlInputs) -> np.ndarray:
        """The scan's points, remembered, and those of the last ``path_memory`` metres within reach of the checked
        path (K, 2) [m]; none (0, 2) without a path check.
        """
        if self._free_length is None:
            return NO_POINTS
        p = self.params
        reach = p.reference_speed * p.prediction_horizon * p.sample_time + PATH_CHECK_MARGIN  # [m] farther: no contact
        if inputs.scan is not None:
            ranges, angles = inputs.scan
            self._memory.add(self._odometer, scan_points_world(ranges, angles, inputs.pose, self._laser_x, reach))
        return self._memory.recall(self._odometer, inputs.pose[:2], reach)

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
        free_length = math.inf
        if self._free_length is not None:
            checked = plan_path(p, state, heading, plan, p.reference_speed)
            free_length = self._free_length(checked, obstacles)
            speed = min(speed, path_speed(free_length, p.path_deceleration))
            acceleration = acceleration_limit(p, speed, inputs.speed)
        if math.isfinite(inputs.stamp) and self.recovery.update(
            inputs.stamp, state[:2], speed <= 0.0, float(wrap_angle(heading - state[2]))
        ):
            return self._reverse(state, held_steering(inputs.steering, p.max_steering_angle), obstacles)
        # the path the UGV is predicted to drive: the plan at the speed commanded (after the path check's limit)
        predicted = result.predicted
        if speed != result.command.speed:
            predicted = plan_path(p, state, heading, plan, speed)
        command = replace(result.command, speed=speed, acceleration=acceleration)
        return replace(result, command=command, predicted=predicted, path_free_length=free_length)

    def _no_direction(self, inputs: ControlInputs) -> ControlResult:
        """A scan on which VPH+ found no direction (``blocked``): a brake, or, once the UGV has been stuck for
        ``recovery_delay``, the reverse; VPH+'s goal bearing sets the side to turn to while no direction was ever
        chosen.
        """
        p = self.params
        applied = held_steering(inputs.steering, p.max_steering_angle)
        state = np.asarray(inputs.pose, dtype=float)
        obstacles = NO_POINTS
        if self._free_length is not None:
            obstacles = self._memory.recall(self._odometer, inputs.pose[:2], PATH_CHECK_MARGIN)
        goal_bearing = inputs.status.goal_bearing
        if math.isfinite(inputs.stamp) and state.shape == (NX,) and np.all(np.isfinite(state)):
            side = 0.0 if self.recovery.turn_side or not math.isfinite(goal_bearing) else goal_bearing
            if self.recovery.update(inputs.stamp, state[:2], True, side):
                return self._reverse(state, applied, obstacles)
        return self.mpc.brake(applied, 'blocked')

    def _reverse(self, state: np.ndarray, applied: float, obstacles: np.ndarray) -> ControlResult:
        """The recovery's command: −recovery_speed, steering towards full lock opposite to the wanted turn (the nose
        swings towards it). When that would sweep the body into one of ``obstacles`` (K, 2) [m] within
        ``recovery_distance``: the steering held (back along the arc it came), straight back, full lock the other
        way, in that order; a brake (and the recovery given up) when every one would.
        """
        p = self.params
        self.mpc.reset()
        steps = max(1, math.ceil(p.recovery_distance / (p.recovery_speed * p.sample_time)))
        opposite = self.recovery.reverse_steering_target(p.max_steering_angle)
        for target in dict.fromkeys((opposite, applied, 0.0, -opposite)):  # in order, without repeats
            inputs = np.empty(steps)
            steering = applied
            for k in range(steps):  # the steering servo's ramp towards the target
                inputs[k] = steering = rate_limited_steering(target, steering, p)
            if self._free_length is None or math.isinf(
                self._free_length(
                    rollout(state, inputs, -p.recovery_speed, p.wheelbase, p.sample_time), obstacles, receding=True
                )
            ):
                command = DriveCommand(
                    speed=-p.recovery_speed,
                    steering_angle=float(inputs[0]),
                    steering_angle_velocity=p.max_steering_rate,
                    acceleration=p.max_acceleration,
                )
                return ControlResult(command, CommandSource.RECOVERY, f'reversing ({self.recovery.count})')
        self.recovery.reset()
        return self.mpc.brake(applied, 'no_way_back')
