"""The interface of every controller of mpc_node: what it decides on, what it answers, its counters.

A controller (:class:`Controller`) is built once per parameter set
(:func:`vphmpc_ros.core.controllers.build_controller`) and then called once per answered ``/vph/status``:
:meth:`Controller.step` with the :class:`ControlInputs` the pairing gathered (:mod:`vphmpc_ros.core.pairing`), or
:meth:`Controller.brake` when the status itself says stop. Both return a :class:`ControlResult`: the
:class:`~vphmpc_ros.core.command.DriveCommand` for ``/drive`` (the type the simulator acts on) and what
``/diagnostics`` and ``/mpc/predicted_path`` report about it.

Pure: numpy only.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.status import VphStatusReport


class CommandSource(enum.Enum):
    """Where a command came from."""

    MPC = 'mpc'  # the QP solved
    FALLBACK = 'fallback'  # the QP did not solve: rate-limited steer toward m at reduced speed
    VPH_ONLY = 'vph_only'  # the paper's baseline
    FTG = 'ftg'  # the follow-the-gap baseline (vphmpc_ros.core.baselines)
    DWA = 'dwa'  # the dynamic-window baseline (vphmpc_ros.core.baselines)
    BRAKE = 'brake'  # speed 0, steering held
    RECOVERY = 'recovery'  # reversing out of a spot with no way forward (vphmpc_ros.core.guards)


@dataclass(frozen=True)
class ControlInputs:
    """One scan's worth of what the controllers decide on; frames: the odometry's (world) and the laser's."""

    stamp: float  # [s] the scan's stamp (the status's); the recovery's time
    pose: tuple[float, float, float]  # base_link (x [m], y [m], yaw [rad]) from the odometry of the stamp
    speed: float  # [m/s] measured forward speed, same odometry
    steering: float  # [rad] the steering angle commanded last, applied now
    status: VphStatusReport  # VPH+'s report on the scan
    desired_heading: float | None = None  # [rad] world; None: VPH+ found no direction (a blocked status)
    scan: tuple[np.ndarray, np.ndarray] | None = None  # (ranges (N,) [m], angles (N,) [rad], laser frame)
    goal: tuple[float, float] | None = None  # [m] world, from /goal_pose (the scan-deciding controllers)


@dataclass(frozen=True)
class ControlResult:
    """A command and what the diagnostics need to know about it."""

    command: DriveCommand
    source: CommandSource
    solver_status: str = ''  # OSQP's status text, the baseline's decision, or why the command is a brake
    solve_time: float = 0.0  # [s] the controller's own computation (MPC: linearisation, QP update and solve)
    iterations: int = 0  # OSQP iterations (0 for the controllers without a solver)
    predicted: np.ndarray | None = None  # (K, 3) predicted poses (x [m], y [m], yaw [rad]) in the world frame
    path_free_length: float = math.inf  # [m] along the predicted path before the body touches a scan point


@dataclass
class ControllerStats:
    """Counters since the controller was built."""

    steps: int = 0
    solved: int = 0
    fallbacks: int = 0
    brakes: int = 0
    invalid_inputs: int = 0
    last_status: str = ''
    last_solve_time: float = 0.0  # [s]
    last_iterations: int = 0
    solve_times: deque = field(default_factory=lambda: deque(maxlen=1000), repr=False)  # [s] last 1000 solves


class Controller(Protocol):
    """What mpc_node needs of a controller."""

    stats: ControllerStats

    def step(self, inputs: ControlInputs) -> ControlResult:
        """The command for one answered status and its inputs."""

    def brake(self, applied_steering: float, reason: str) -> ControlResult:
        """Speed 0 with the steering angle ``applied_steering`` [rad] held; ``reason`` goes into ``solver_status``."""


def held_steering(applied_steering: float, max_steering_angle: float) -> float:
    """The steering angle applied now [rad], clipped to ±``max_steering_angle`` [rad]; 0 if it is not finite."""
    if not math.isfinite(applied_steering):
        return 0.0
    return float(np.clip(applied_steering, -max_steering_angle, max_steering_angle))


def brake_result(
    applied_steering: float, reason: str, max_steering_angle: float, max_steering_rate: float, max_deceleration: float
) -> ControlResult:
    """Speed 0 with the steering angle held (:func:`held_steering`), braking at ``max_deceleration`` [m/s^2], the
    steering moved at most at ``max_steering_rate`` [rad/s]; ``reason`` goes into ``solver_status``.
    """
    command = DriveCommand(
        speed=0.0,
        steering_angle=held_steering(applied_steering, max_steering_angle),
        steering_angle_velocity=max_steering_rate,
        acceleration=max_deceleration,
    )
    return ControlResult(command, CommandSource.BRAKE, reason)
