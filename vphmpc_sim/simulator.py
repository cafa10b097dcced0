"""The simulator: a coordinator over a :class:`~vphmpc_sim.world.PhysicsWorld` (ground, obstacle mesh, vehicle
body), a :class:`~vphmpc_sim.laser.Laser` and an :class:`~vphmpc_sim.episode.Episode`. It owns time, the actuation
queue with the steering servo and the speed ramp, the motors, and the vehicle's state.

An episode after :meth:`Simulator.reset` or :meth:`Simulator.load` is the same, bit for bit, as the same episode in
a new Simulator: the static world is kept (built anew only for other obstacles), the vehicle's body is reloaded,
and the time, the actuators, the bookkeeping and the laser's generator start afresh.

No ROS here: commands are :class:`~vphmpc_ros.core.command.DriveCommand`, outputs are arrays and dataclasses.
Time advances in fixed physics steps of ``physics_dt``; the simulation time is ``step_count * physics_dt`` [s].
The same scenario, vehicle, configuration, seed and command sequence give the same trajectory bit for bit.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pybullet

from vphmpc_ros.core.command import DriveCommand
from vphmpc_ros.core.vehicle import VehicleParams
from vphmpc_sim.actuators import (
    SpeedRamp,
    SteeringServo,
    ackermann_wheel_angles,
    bicycle_angle,
    differential_wheel_speeds,
    saturate,
)
from vphmpc_sim.episode import Episode, EpisodeState
from vphmpc_sim.geometry import Box, Cylinder, Pose2D
from vphmpc_sim.laser import Laser, LaserConfig
from vphmpc_sim.scenario import Scenario, ScenarioError, Waypoint, check_start_clear, footprint_clearance
from vphmpc_sim.vehicle_urdf import vehicle_layout
from vphmpc_sim.world import PhysicsWorld, VehicleBody

STEERING_TORQUE = 50.0  # [N*m] steering servo torque limit: enough to turn the wheels at standstill
STEERING_POSITION_GAIN = 1.0  # [-] Bullet's position gain: 1 = reach the servo's angle within one step


@dataclass(frozen=True)
class SimConfig:
    """How the world is simulated (the world and the start come from the scenario, the vehicle is given)."""

    physics_dt: float = 0.01  # [s] fixed physics step
    laser: LaserConfig = field(default_factory=LaserConfig)
    actuation_delay: float = 0.0  # [s] from receiving a command to acting on it (rounded to physics steps)
    gui: bool = False
    ray_threads: int = 1  # [-] rayTestBatch threads; 1: the machine's cores are for the controllers

    def __post_init__(self) -> None:
        if not self.physics_dt > 0.0:
            raise ValueError(f'physics_dt must be > 0, got {self.physics_dt}')
        steps = 1.0 / (self.laser.rate * self.physics_dt)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ValueError(
                f'laser period 1/{self.laser.rate} s must be a whole number of physics steps of {self.physics_dt} s'
            )
        if not self.actuation_delay >= 0.0:
            raise ValueError(f'actuation_delay must be >= 0, got {self.actuation_delay}')

    @property
    def steps_per_scan(self) -> int:
        """Physics steps per laser period [-]."""
        return int(round(1.0 / (self.laser.rate * self.physics_dt)))

    @property
    def delay_steps(self) -> int:
        """The actuation delay in physics steps [-]."""
        return int(round(self.actuation_delay / self.physics_dt))


@dataclass(frozen=True)
class VehicleState:
    """The vehicle at one instant (ground truth)."""

    time: float  # [s]
    pose: Pose2D  # base_link in the world (odom) frame [m, m, rad]
    z: float  # [m] base_link height above the ground
    v_x: float  # [m/s] base_link velocity, body frame, forward
    v_y: float  # [m/s] base_link velocity, body frame, to the left
    yaw_rate: float  # [rad/s]
    steering_angle: float  # [rad] bicycle-equivalent angle of the two front wheels' joints


def yaw_of_quaternion(q) -> float:
    """Rotation about z [rad] of the unit quaternion ``q`` = (x, y, z, w) (the yaw of its z-y-x Euler angles)."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def base_link_from_com(com, q, offset) -> tuple[float, float, float]:
    """base_link's position (x, y, z) [m] from the base's centre of mass ``com`` (3,) [m], orientation ``q`` =
    (x, y, z, w) and the centre of mass' ``offset`` (3,) [m] in base_link: base = com - R(q) offset. Plain floats:
    this runs every physics step.
    """
    x, y, z, w = q
    ox, oy, oz = offset
    # rows of the rotation matrix of q applied to the offset
    rx = (1 - 2 * (y * y + z * z)) * ox + 2 * (x * y - z * w) * oy + 2 * (x * z + y * w) * oz
    ry = 2 * (x * y + z * w) * ox + (1 - 2 * (x * x + z * z)) * oy + 2 * (y * z - x * w) * oz
    rz = 2 * (x * z - y * w) * ox + 2 * (y * z + x * w) * oy + (1 - 2 * (x * x + y * y)) * oz
    return com[0] - rx, com[1] - ry, com[2] - rz


class Simulator:
    """Episodes of one vehicle in one scenario: the first begins at construction, :meth:`reset` begins another in
    the same world, :meth:`load` one in another scenario. Use as a context manager, or call :meth:`close`.
    """

    def __init__(
        self,
        scenario: Scenario,
        vehicle: VehicleParams,
        config: SimConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        """Build the world of ``scenario`` with ``vehicle`` at its start and begin the episode. ``rng`` draws the
        laser noise (default: seed 0). Raises :class:`~vphmpc_sim.scenario.ScenarioError` when the start touches
        an obstacle and :class:`~vphmpc_sim.world.SimulatorError` when PyBullet cannot start.
        """
        check_start_clear(scenario, vehicle)
        self.config = config or SimConfig()
        self._steps_per_scan = self.config.steps_per_scan  # [-] read every physics step: computed once
        world, body = self._build_world(scenario, vehicle)
        self._enter(scenario, vehicle, world, body, rng)

    def _build_world(self, scenario: Scenario, vehicle: VehicleParams) -> tuple[PhysicsWorld, VehicleBody]:
        """A new PhysicsWorld of ``scenario`` with ``vehicle`` at its start (disconnected again on a failure)."""
        world = PhysicsWorld.build(scenario.world, self.config.physics_dt, self.config.gui)
        try:
            return world, world.add_vehicle(vehicle, scenario.start)
        except Exception:
            world.close()
            raise

    def _enter(
        self,
        scenario: Scenario,
        vehicle: VehicleParams,
        world: PhysicsWorld,
        body: VehicleBody,
        rng: np.random.Generator | None,
    ) -> None:
        """Take ``scenario`` and ``vehicle`` (its ``body`` at the scenario's start in ``world``) and begin its first
        episode with a laser drawing from ``rng`` (default: seed 0).
        """
        self.scenario = scenario
        self.vehicle = vehicle
        self.layout = vehicle_layout(vehicle)
        self.world = world
        self._body = body
        self.start = scenario.start  # the current episode's start (base_link) [m, m, rad]
        self.laser = Laser(
            self.config.laser,
            world,
            vehicle.laser_x,
            vehicle.laser_z,
            rng if rng is not None else np.random.default_rng(0),
            self.config.ray_threads,
        )
        self._begin_episode()

    def _begin_episode(self) -> None:
        """Everything an episode starts afresh, the vehicle at rest where it stands: time 0, the actuators centred
        and at rest, no pending commands, the counters, the episode's bookkeeping and the trajectory.
        """
        self._servo = SteeringServo(self.vehicle)
        self._ramp = SpeedRamp(self.vehicle)
        self._pending: collections.deque[tuple[int, DriveCommand]] = collections.deque()  # (apply step, command)
        self._motor_targets: tuple[float, float] | None = None  # (delta [rad], speed [m/s]) last sent
        self.step_count = 0
        self.commands_ignored = 0  # non-finite commands
        self.commands_saturated = 0  # commands clipped to the actuator limits
        self._pose = self._read_pose()
        world = self.world
        self._episode = Episode(
            self.scenario.waypoints, self.scenario.time_limit, self.vehicle, world.boxes, world.cylinders, self._pose
        )
        self.trajectory: list[tuple[float, float, float, float, float, float]] = []  # per laser period
        self._record()

    # --- new episodes ----------------------------------------------------------------------------------------

    def reset(self, rng: np.random.Generator | None = None, start: Pose2D | None = None) -> None:
        """Begin a new episode in the same world: the vehicle at rest at ``start`` (default: the current
        episode's start), time 0, the laser drawing from ``rng`` (default: seed 0). The same ``rng`` state and
        commands give the same episode, bit for bit, as a new Simulator of the scenario started there.

        Raises :class:`~vphmpc_sim.scenario.ScenarioError`, and changes nothing, when the vehicle's footprint at
        ``start`` touches an obstacle (the scenario's start check).
        """
        pose = self.start if start is None else start
        if start is not None and footprint_clearance(self.scenario.world, self.vehicle, pose) <= 0.0:
            raise ScenarioError(
                f'{self.scenario.source}: start pose ({pose.x}, {pose.y}, {pose.yaw}): the {self.vehicle.name} '
                'footprint there touches an obstacle'
            )
        self._replace_vehicle(self.vehicle, pose)
        self.start = pose
        self.laser.rng = rng if rng is not None else np.random.default_rng(0)
        self._begin_episode()

    def load(self, scenario: Scenario, vehicle: VehicleParams, rng: np.random.Generator | None = None) -> bool:
        """Begin the first episode of another ``scenario`` with ``vehicle`` (as a new Simulator would, bit for
        bit). The static world is kept when ``scenario``'s obstacles are exactly the current ones (only the
        vehicle is reloaded), else built anew. Returns whether it was kept.

        On a failure nothing changes: :class:`~vphmpc_sim.scenario.ScenarioError` when the start touches an
        obstacle, :class:`~vphmpc_sim.world.SimulatorError` (or PyBullet's error) when the new world cannot be
        built; the new world is built before the old one is closed. With the GUI (PyBullet allows one GUI client
        per process) the old world is closed first and rebuilt when the new one fails.
        """
        check_start_clear(scenario, vehicle)
        kept = self.world.holds(scenario.world)
        if kept:
            self._replace_vehicle(vehicle, scenario.start)
            world, body = self.world, self._body
        else:
            if self.config.gui:
                self.world.close()
            try:
                world, body = self._build_world(scenario, vehicle)
            except Exception:
                if self.config.gui:
                    self._rebuild_current()
                raise
            self.world.close()
        self._enter(scenario, vehicle, world, body, rng)
        return kept

    def _rebuild_current(self) -> None:
        """Build the current scenario's world again and begin a new episode from the current start."""
        start, rng = self.start, self.laser.rng
        world, body = self._build_world(dataclasses.replace(self.scenario, start=start), self.vehicle)
        self._enter(self.scenario, self.vehicle, world, body, rng)
        self.start = start

    def _replace_vehicle(self, vehicle: VehicleParams, pose: Pose2D) -> None:
        """Swap the vehicle's body for a fresh one of ``vehicle`` at ``pose`` in the same world (see
        :meth:`~vphmpc_sim.world.PhysicsWorld.remove_vehicle` for why not reset it in place). Should loading fail,
        the previous vehicle is put back at the current episode's start, and the error raised.
        """
        self.world.remove_vehicle(self._body)
        try:
            self._body = self.world.add_vehicle(vehicle, pose)
        except Exception:
            self._body = self.world.add_vehicle(self.vehicle, self.start)
            self._begin_episode()
            raise

    # --- commands and time ---------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.step_count * self.config.physics_dt

    def command(self, cmd: DriveCommand) -> bool:
        """Queue ``cmd`` to act after the actuation delay; out-of-range values are saturated.

        Returns False (and counts it) for a command with a non-finite field: it is ignored and the previous one
        stays in force.
        """
        if not cmd.is_finite():
            self.commands_ignored += 1
            return False
        cmd, clipped = saturate(cmd, self.vehicle)
        self.commands_saturated += int(clipped)
        # the delay is constant and time only grows: appending keeps the queue in order of apply step
        self._pending.append((self.step_count + self.config.delay_steps, cmd))
        return True

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps (the episode's bookkeeping stops once it is done)."""
        for _ in range(n):
            self._physics_step()

    def advance(self, duration: float) -> None:
        """Advance by ``duration`` [s], rounded to whole physics steps."""
        self.step(int(round(duration / self.config.physics_dt)))

    def advance_scan_period(self) -> None:
        """Advance to the next laser time (a multiple of the laser period)."""
        k = self.config.steps_per_scan
        self.step(k - self.step_count % k)

    def _physics_step(self) -> None:
        """Apply the commands due, move the actuators by one step, step the physics, then the bookkeeping."""
        dt = self.config.physics_dt
        pending = self._pending
        while pending and pending[0][0] <= self.step_count:
            cmd = pending.popleft()[1]
            self._servo.command(cmd.steering_angle, cmd.steering_angle_velocity)
            self._ramp.command(cmd.speed, cmd.acceleration)
        delta = self._servo.update(dt)
        speed = self._ramp.update(dt)
        if (delta, speed) != self._motor_targets:  # Bullet keeps motor targets: send only changes
            self._motor_targets = (delta, speed)
            self._set_motors(delta, speed)
        pybullet.stepSimulation(physicsClientId=self.world.client)
        self.step_count += 1
        self._pose = pose = self._read_pose()
        end_of_period = self.step_count % self._steps_per_scan == 0
        episode = self._episode
        if episode.running:
            episode.update(self.step_count * dt, pose, self.world.obstacle_contact(self._body.body), end_of_period)
        if end_of_period:
            self._record()

    def _set_motors(self, delta: float, speed: float) -> None:
        """Steering joints to the Ackermann angles of ``delta`` [rad]; rear wheels to ``speed`` [m/s] through the
        electronic differential, within the motor torque; at a set-point of 0 the wheels are held where they
        stopped (a velocity motor's residual lets a vehicle at rest creep ~0.2 mm/s): the motors act as brakes.
        """
        c, v, body = self.world.client, self.vehicle, self._body
        pybullet.setJointMotorControlArray(
            body.body,
            body.steering,
            pybullet.POSITION_CONTROL,
            targetPositions=ackermann_wheel_angles(delta, v.wheelbase, v.track),
            forces=[STEERING_TORQUE, STEERING_TORQUE],
            positionGains=[STEERING_POSITION_GAIN] * 2,
            physicsClientId=c,
        )
        torques = [v.max_motor_torque, v.max_motor_torque]
        if speed == 0.0:
            held = [state[0] for state in pybullet.getJointStates(body.body, body.rear_wheels, physicsClientId=c)]
            pybullet.setJointMotorControlArray(
                body.body,
                body.rear_wheels,
                pybullet.POSITION_CONTROL,
                targetPositions=held,
                forces=torques,
                physicsClientId=c,
            )
        else:
            pybullet.setJointMotorControlArray(
                body.body,
                body.rear_wheels,
                pybullet.VELOCITY_CONTROL,
                targetVelocities=differential_wheel_speeds(speed, delta, v.wheelbase, v.track, v.wheel_radius),
                forces=torques,
                physicsClientId=c,
            )

    # --- episode -------------------------------------------------------------------------------------------

    @property
    def episode(self) -> EpisodeState:
        """The episode so far (frozen at the time it ended)."""
        return self._episode.state(self.time)

    def controller_gave_up(self) -> None:
        """End the running episode as ``stuck`` now (the controller says it cannot go on)."""
        self._episode.give_up(self.time)

    @property
    def current_goal(self) -> Waypoint:
        """The waypoint being driven to now."""
        return self._episode.current_goal

    # --- state and sensors ---------------------------------------------------------------------------------

    def _read_pose(self) -> Pose2D:
        """base_link now, from the base's centre of mass (see :func:`base_link_from_com`)."""
        com, q = pybullet.getBasePositionAndOrientation(self._body.body, physicsClientId=self.world.client)
        self._orientation = q
        x, y, self._base_z = base_link_from_com(com, q, self._body.inertial_offset)
        return Pose2D(x, y, yaw_of_quaternion(q))

    @property
    def pose(self) -> Pose2D:
        """base_link now [m, m, rad]."""
        return self._pose

    def state(self) -> VehicleState:
        """Ground truth of the vehicle now."""
        c, body = self.world.client, self._body
        lin, ang = pybullet.getBaseVelocity(body.body, physicsClientId=c)
        r = np.array(pybullet.getMatrixFromQuaternion(self._orientation)).reshape(3, 3)
        # velocity of base_link = velocity of the centre of mass + omega x (base_link - com); the cross product of
        # two 3-vectors in floats, as np.cross computes it (a1·b2 − a2·b1, ...), at a fraction of its cost
        ox, oy, oz = (-float(v) for v in r @ np.array(body.inertial_offset))
        wx, wy, wz = ang
        v_base = (lin[0] + (wy * oz - wz * oy), lin[1] + (wz * ox - wx * oz))
        yaw = self._pose.yaw
        cy, sy = math.cos(yaw), math.sin(yaw)
        left, right = (s[0] for s in pybullet.getJointStates(body.body, body.steering, physicsClientId=c))
        return VehicleState(
            self.time,
            self._pose,
            self._base_z,
            float(cy * v_base[0] + sy * v_base[1]),
            float(-sy * v_base[0] + cy * v_base[1]),
            float(ang[2]),
            bicycle_angle(left, right),
        )

    def scan(self) -> np.ndarray:
        """One scan now: ranges (num_beams,) [m] at :meth:`~vphmpc_sim.laser.LaserConfig.angles`, +inf for no hit
        within range_max, -inf for a hit closer than range_min (REP 117); see :meth:`vphmpc_sim.laser.Laser.scan`.
        """
        return self.laser.scan(self._pose)

    def _record(self) -> None:
        p = self._pose
        self.trajectory.append((self.time, p.x, p.y, p.yaw, self._ramp.speed, self._servo.angle))

    def world_shapes(self) -> tuple[tuple[Box, ...], tuple[Cylinder, ...]]:
        """Every static obstacle as planar shapes (boxes incl. walls and map boxes, cylinders)."""
        return self.scenario.world.shapes()

    # --- lifetime ------------------------------------------------------------------------------------------

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        self.world.close()

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown pybullet may be gone
            self.close()
