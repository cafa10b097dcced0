"""The simulator core: one PyBullet world (DIRECT mode unless a GUI is asked for) with the scenario's static
obstacles, the vehicle built from its vehicle file, a planar laser, and the episode's bookkeeping.

No ROS here: commands are :class:`~vphmpc_sim.actuators.DriveCommand`, outputs are arrays and dataclasses.
Time advances in fixed physics steps of ``physics_dt``; the simulation time is ``step_count * physics_dt`` [s].
The same scenario, vehicle, configuration, seed and command sequence give the same trajectory bit for bit.
"""

from __future__ import annotations

import contextlib
import enum
import math
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet

from vphmpc_ros.core.vehicle import VehicleParams
from vphmpc_sim.actuators import (
    DriveCommand,
    SpeedRamp,
    SteeringServo,
    ackermann_wheel_angles,
    bicycle_angle,
    differential_wheel_speeds,
    saturate,
)
from vphmpc_sim.geometry import (
    Box,
    Cylinder,
    Pose2D,
    box_clearance,
    boxes_array,
    boxes_corners,
    cylinders_array,
    point_to_box_distance,
    shapes_extent,
    vehicle_footprint,
)
from vphmpc_sim.scenario import Scenario, check_start_clear
from vphmpc_sim.vehicle_urdf import FRONT_WHEELS, REAR_WHEELS, STEERING, vehicle_layout, vehicle_urdf
from vphmpc_sim.world_mesh import OBSTACLE_HEIGHT, obstacle_mesh

GRAVITY = 9.81  # [m/s^2]
TYRE_FRICTION = 1.0  # [-] Coulomb friction of wheels on the ground (rubber on asphalt)
STEERING_TORQUE = 50.0  # [N*m] steering servo torque limit: enough to turn the wheels at standstill
STEERING_POSITION_GAIN = 1.0  # [-] Bullet's position gain: 1 = reach the servo's angle within one step
SOLVER_ITERATIONS = 20  # [-] constraint solver iterations per step (PyBullet's 50 cost 2x for < 0.3 % in speed)
CLEARANCE_SLACK = 0.5  # [m] measure obstacles up to this much beyond the minimum clearance, then skip steps
RAY_MARGIN = 1.0  # [m] rays reach this far past the farthest obstacle (shorter rays, same answer)
# Collision filter groups: rays test only obstacles, never the ground or the vehicle itself. Bullet's ray
# callbacks carry group 1 (btBroadphaseProxy::DefaultFilter), so obstacles must accept that group.
_RAY_QUERY_GROUP, _GROUND_GROUP, _OBSTACLE_GROUP, _VEHICLE_GROUP = 1, 2, 4, 8


@dataclass(frozen=True)
class LaserConfig:
    """A planar laser scanner centred on the vehicle's heading (paper §IV: 181 beams, 0..180°, 80 m)."""

    num_beams: int = 181  # [-]
    fov: float = math.pi  # [rad] from the first to the last beam
    range_min: float = 0.0  # [m] closer hits are reported as -inf (REP 117)
    range_max: float = 80.0  # [m] no hit within it: +inf (REP 117)
    rate: float = 20.0  # [Hz]
    noise_std: float = 0.01  # [m] standard deviation of the Gaussian range noise

    @property
    def angle_increment(self) -> float:
        """Angle between neighbouring beams [rad]."""
        return self.fov / (self.num_beams - 1) if self.num_beams > 1 else 0.0

    def angles(self) -> np.ndarray:
        """Beam angles relative to the heading, shape (num_beams,), from -fov/2 (right) to +fov/2 [rad]."""
        return -0.5 * self.fov + self.angle_increment * np.arange(self.num_beams)


@dataclass(frozen=True)
class SimConfig:
    """How the world is simulated (the vehicle and the world come from the scenario)."""

    physics_dt: float = 0.01  # [s] fixed physics step
    laser: LaserConfig = field(default_factory=LaserConfig)
    actuation_delay: float = 0.0  # [s] from receiving a command to acting on it (rounded to physics steps)
    gui: bool = False
    ray_threads: int = 1  # [-] rayTestBatch threads; 1: the machine's cores are for the controllers

    def __post_init__(self) -> None:
        laser = self.laser
        if not self.physics_dt > 0.0:
            raise ValueError(f'physics_dt must be > 0, got {self.physics_dt}')
        if laser.num_beams < 1 or not 0.0 < laser.fov <= 2.0 * math.pi:
            raise ValueError('laser: need num_beams >= 1 and 0 < fov <= 2 pi')
        if not 0.0 <= laser.range_min < laser.range_max or not laser.rate > 0.0 or not laser.noise_std >= 0.0:
            raise ValueError('laser: need 0 <= range_min < range_max, rate > 0 and noise_std >= 0')
        steps = 1.0 / (laser.rate * self.physics_dt)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ValueError(
                f'laser period 1/{laser.rate} s must be a whole number of physics steps of {self.physics_dt} s'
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


class SimulatorError(RuntimeError):
    """The simulator could not start (e.g. no display for the GUI)."""


class EpisodeStatus(enum.Enum):
    """How the episode stands (the ``message`` of ``/sim/episode``)."""

    RUNNING = 'running'
    REACHED = 'reached'
    COLLISION = 'collision'
    TIMEOUT = 'timeout'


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
    time: float  # [s] simulated time
    path_length: float  # [m] distance travelled by base_link
    waypoint: int  # index of the current goal (the last index once reached)
    min_clearance: float  # [m] smallest distance seen between the vehicle body and an obstacle
    collision: Collision | None = None

    @property
    def done(self) -> bool:
        """True once reached, collided or timed out."""
        return self.status is not EpisodeStatus.RUNNING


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


def _yaw_of(q) -> float:
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class Simulator:
    """One simulated world. Use as a context manager, or call :meth:`close`."""

    def __init__(
        self,
        scenario: Scenario,
        vehicle: VehicleParams,
        config: SimConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        check_start_clear(scenario, vehicle)
        self.scenario = scenario
        self.vehicle = vehicle
        self.config = config or SimConfig()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.layout = vehicle_layout(vehicle)
        self._boxes = boxes_array(scenario.world.all_boxes)
        self._cylinders = cylinders_array(scenario.world.cylinders)
        self._extent = shapes_extent(self._boxes, self._cylinders)
        self._angles = self.config.laser.angles()
        if self.config.gui and sys.platform.startswith('linux') and not os.environ.get('DISPLAY'):
            # PyBullet would exit() the whole process on "cannot connect to X server"
            raise SimulatorError('gui requested but DISPLAY is not set')
        self._client = pybullet.connect(pybullet.GUI if self.config.gui else pybullet.DIRECT)
        if self._client < 0:
            raise SimulatorError('PyBullet could not connect')
        try:
            self._build_world()
        except Exception:
            pybullet.disconnect(self._client)
            raise
        self._servo = SteeringServo(vehicle)
        self._ramp = SpeedRamp(vehicle)
        self._pending: list[tuple[int, int, DriveCommand]] = []  # (apply step, arrival order, command)
        self._arrivals = 0
        self._motor_targets: tuple[float, float] | None = None  # (delta [rad], speed [m/s]) last sent
        self.step_count = 0
        self.commands_ignored = 0  # non-finite commands
        self.commands_saturated = 0  # commands clipped to the actuator limits
        self._waypoint = 0
        self._status = EpisodeStatus.RUNNING
        self._path_length = 0.0
        self._collision: Collision | None = None
        self._pose = self._path_from = self._read_pose()
        self._end_time: float | None = None
        self._min_clearance = self._clearance(self._pose)
        # clearance is re-measured only once the body may have moved close enough to beat the minimum
        self._clearance_floor, self._clearance_pose = self._min_clearance, self._pose
        v = vehicle
        self._body_reach = math.hypot(
            max(v.body_length - v.body_rear_overhang, v.body_rear_overhang), v.half_width
        )  # [m] farthest body point from base_link
        self.trajectory: list[tuple[float, float, float, float, float, float]] = []  # per laser period
        self._record()
        self._update_goal(self._pose)

    # --- construction ------------------------------------------------------------------------------------

    def _build_world(self) -> None:
        c = self._client
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=self.config.physics_dt,
            numSubSteps=0,
            numSolverIterations=SOLVER_ITERATIONS,
            deterministicOverlappingPairs=1,
            enableConeFriction=0,
            physicsClientId=c,
        )  # pyramid friction: -25 % time
        pybullet.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=c)
        ground = pybullet.createMultiBody(
            0.0, pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=c), physicsClientId=c
        )
        pybullet.changeDynamics(ground, -1, lateralFriction=TYRE_FRICTION, physicsClientId=c)
        pybullet.setCollisionFilterGroupMask(ground, -1, _GROUND_GROUP, _VEHICLE_GROUP, physicsClientId=c)
        self._obstacles = -1
        verts, tris = obstacle_mesh(
            boxes_corners(self._boxes) if len(self._boxes) else np.zeros((0, 4, 2)), self._cylinders
        )
        if len(tris):
            mesh = dict(
                shapeType=pybullet.GEOM_MESH, vertices=verts.tolist(), indices=tris.ravel().tolist(), physicsClientId=c
            )
            visual = pybullet.createVisualShape(rgbaColor=[0.5, 0.5, 0.55, 1.0], **mesh) if self.config.gui else -1
            self._obstacles = pybullet.createMultiBody(
                0.0, pybullet.createCollisionShape(**mesh), visual, physicsClientId=c
            )
            pybullet.setCollisionFilterGroupMask(
                self._obstacles, -1, _OBSTACLE_GROUP, _VEHICLE_GROUP | _RAY_QUERY_GROUP, physicsClientId=c
            )
        with tempfile.TemporaryDirectory(prefix='vphmpc_sim_') as tmp:
            urdf = Path(tmp) / f'{self.vehicle.name}.urdf'
            urdf.write_text(vehicle_urdf(self.vehicle))
            s = self.scenario.start
            self._body = pybullet.loadURDF(
                str(urdf),
                [s.x, s.y, self.vehicle.wheel_radius],
                pybullet.getQuaternionFromEuler([0.0, 0.0, s.yaw]),
                flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=c,
            )
        joints = {
            pybullet.getJointInfo(self._body, j, physicsClientId=c)[1].decode(): j
            for j in range(pybullet.getNumJoints(self._body, physicsClientId=c))
        }
        self._rear = [joints[n] for n in REAR_WHEELS]
        self._steer = [joints[n] for n in STEERING]
        front = [joints[n] for n in FRONT_WHEELS]
        wheels = set(self._rear + front)
        for link in [-1, *joints.values()]:
            touches = _GROUND_GROUP if link in wheels else _GROUND_GROUP | _OBSTACLE_GROUP
            pybullet.setCollisionFilterGroupMask(self._body, link, _VEHICLE_GROUP, touches, physicsClientId=c)
        for link in [-1, *joints.values()]:
            # no artificial drag: PyBullet's default damping (0.04) would eat ~5 % of the motor torque at 1 m/s
            pybullet.changeDynamics(self._body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
        for j in self._rear + front:
            pybullet.changeDynamics(self._body, j, lateralFriction=TYRE_FRICTION, physicsClientId=c)
        # free-rolling front wheels: switch off PyBullet's default velocity motor
        pybullet.setJointMotorControlArray(
            self._body, front, pybullet.VELOCITY_CONTROL, forces=[0.0, 0.0], physicsClientId=c
        )
        self._inertial_offset = tuple(pybullet.getDynamicsInfo(self._body, -1, physicsClientId=c)[3])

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
        self._arrivals += 1
        self._pending.append((self.step_count + self.config.delay_steps, self._arrivals, cmd))
        self._pending.sort()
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
        c, dt = self._client, self.config.physics_dt
        while self._pending and self._pending[0][0] <= self.step_count:
            cmd = self._pending.pop(0)[2]
            self._servo.command(cmd.steering_angle, cmd.steering_angle_velocity)
            self._ramp.command(cmd.speed, cmd.acceleration)
        delta = self._servo.update(dt)
        speed = self._ramp.update(dt)
        if (delta, speed) != self._motor_targets:  # Bullet keeps motor targets: send only changes
            self._motor_targets = (delta, speed)
            self._set_motors(delta, speed)
        pybullet.stepSimulation(physicsClientId=c)
        self.step_count += 1
        self._pose = pose = self._read_pose()
        if self._status is EpisodeStatus.RUNNING:
            self._update_episode(pose)
            if self.step_count % self.config.steps_per_scan == 0 or self._status is not EpisodeStatus.RUNNING:
                self._add_path(pose)
        if self.step_count % self.config.steps_per_scan == 0:
            self._record()

    def _set_motors(self, delta: float, speed: float) -> None:
        """Steering joints to the Ackermann angles of ``delta`` [rad]; rear wheels to ``speed`` [m/s] through the
        electronic differential, within the motor torque; at a set-point of 0 the wheels are held where they
        stopped (a velocity motor's residual lets a vehicle at rest creep ~0.2 mm/s): the motors act as brakes.
        """
        c, v = self._client, self.vehicle
        pybullet.setJointMotorControlArray(
            self._body,
            self._steer,
            pybullet.POSITION_CONTROL,
            targetPositions=ackermann_wheel_angles(delta, v.wheelbase, v.track),
            forces=[STEERING_TORQUE, STEERING_TORQUE],
            positionGains=[STEERING_POSITION_GAIN] * 2,
            physicsClientId=c,
        )
        torques = [v.max_motor_torque, v.max_motor_torque]
        if speed == 0.0:
            held = [state[0] for state in pybullet.getJointStates(self._body, self._rear, physicsClientId=c)]
            pybullet.setJointMotorControlArray(
                self._body,
                self._rear,
                pybullet.POSITION_CONTROL,
                targetPositions=held,
                forces=torques,
                physicsClientId=c,
            )
        else:
            pybullet.setJointMotorControlArray(
                self._body,
                self._rear,
                pybullet.VELOCITY_CONTROL,
                targetVelocities=differential_wheel_speeds(speed, delta, v.wheelbase, v.track, v.wheel_radius),
                forces=torques,
                physicsClientId=c,
            )

    def _add_path(self, pose: Pose2D) -> None:
        """Path length in chords of one laser period: summing every physics step would add up the contact jitter
        of a vehicle at rest. A chord of s = 10 cm (2 m/s at 20 Hz) on the tightest turn of the shipped vehicles
        (R = 0.74 m) is shorter than its arc by s^2 / (24 R^2) < 0.1 %.
        """
        self._path_length += math.hypot(pose.x - self._path_from.x, pose.y - self._path_from.y)
        self._path_from = pose

    # --- episode -------------------------------------------------------------------------------------------

    def _footprint(self, pose: Pose2D) -> Box:
        v = self.vehicle
        return vehicle_footprint(pose, v.body_length, v.body_width, v.body_rear_overhang)

    def _clearance(self, pose: Pose2D, below: float = math.inf) -> float:
        """Body-to-obstacle distance [m] when it may be < ``below``, else +inf (see :func:`box_clearance`)."""
        return box_clearance(self._footprint(pose), self._boxes, self._cylinders, below)

    def _update_episode(self, pose: Pose2D) -> None:
        if self._obstacles >= 0:
            contacts = [
                pt
                for pt in pybullet.getContactPoints(self._body, self._obstacles, physicsClientId=self._client)
                if pt[8] <= 0.0
            ]
            if contacts:
                where = contacts[0][6]  # position on the obstacle
                self._collision = Collision(self.time, float(where[0]), float(where[1]))
                self._min_clearance = 0.0
                self._finish(EpisodeStatus.COLLISION)
                return
            self._track_clearance(pose)
        self._update_goal(pose)
        if self._status is EpisodeStatus.RUNNING and self.time >= self.scenario.time_limit - 1e-9:
            self._finish(EpisodeStatus.TIMEOUT)

    def _track_clearance(self, pose: Pose2D) -> None:
        """Keep the minimum clearance exact at every physics step without measuring every step: no body point
        moves farther than |Δp| + |Δyaw| · body_reach, so while the last measured clearance minus that bound still
        exceeds the minimum, the minimum cannot have changed.
        """
        last = self._clearance_pose
        dyaw = math.atan2(math.sin(pose.yaw - last.yaw), math.cos(pose.yaw - last.yaw))
        moved = math.hypot(pose.x - last.x, pose.y - last.y) + abs(dyaw) * self._body_reach
        if self._clearance_floor - moved > self._min_clearance:
            return
        below = self._min_clearance + CLEARANCE_SLACK
        measured = self._clearance(pose, below=below)  # exact when < below, else +inf
        self._min_clearance = min(self._min_clearance, measured)
        self._clearance_floor, self._clearance_pose = min(measured, below), pose

    def _update_goal(self, pose: Pose2D) -> None:
        """Pass every waypoint within tolerance of the vehicle body; the last one ends the episode."""
        footprint = self._footprint(pose)
        wps = self.scenario.waypoints
        while True:
            wp = wps[self._waypoint]
            if point_to_box_distance(wp.x, wp.y, footprint) > wp.tolerance:
                return
            if self._waypoint == len(wps) - 1:
                self._finish(EpisodeStatus.REACHED)
                return
            self._waypoint += 1

    def _finish(self, status: EpisodeStatus) -> None:
        self._status = status
        self._end_time = self.time

    @property
    def episode(self) -> EpisodeState:
        """The episode so far (frozen at the time it ended)."""
        t = self._end_time if self._end_time is not None else self.time
        return EpisodeState(self._status, t, self._path_length, self._waypoint, self._min_clearance, self._collision)

    @property
    def current_goal(self):
        """The waypoint being driven to now (:class:`~vphmpc_sim.scenario.Waypoint`)."""
        return self.scenario.waypoints[self._waypoint]

    # --- sensors -------------------------------------------------------------------------------------------

    def _read_pose(self) -> Pose2D:
        """base_link from the base's centre of mass: base = com - R(q) * inertial_offset (plain floats: this runs
        every physics step).
        """
        com, q = pybullet.getBasePositionAndOrientation(self._body, physicsClientId=self._client)
        self._com, self._orientation = com, q
        x, y, z, w = q
        ox, oy, oz = self._inertial_offset
        # rows of the rotation matrix of q applied to the offset
        rx = (1 - 2 * (y * y + z * z)) * ox + 2 * (x * y - z * w) * oy + 2 * (x * z + y * w) * oz
        ry = 2 * (x * y + z * w) * ox + (1 - 2 * (x * x + z * z)) * oy + 2 * (y * z - x * w) * oz
        rz = 2 * (x * z - y * w) * ox + 2 * (y * z + x * w) * oy + (1 - 2 * (x * x + y * y)) * oz
        self._base_z = com[2] - rz
        return Pose2D(com[0] - rx, com[1] - ry, _yaw_of(q))

    @property
    def pose(self) -> Pose2D:
        """base_link now [m, m, rad]."""
        return self._pose

    def state(self) -> VehicleState:
        """Ground truth of the vehicle now."""
        c = self._client
        lin, ang = pybullet.getBaseVelocity(self._body, physicsClientId=c)
        r = np.array(pybullet.getMatrixFromQuaternion(self._orientation)).reshape(3, 3)
        # velocity of base_link = velocity of the centre of mass + omega x (base_link - com)
        v_base = np.array(lin) + np.cross(np.array(ang), -(r @ np.array(self._inertial_offset)))
        yaw = self._pose.yaw
        cy, sy = math.cos(yaw), math.sin(yaw)
        left, right = (s[0] for s in pybullet.getJointStates(self._body, self._steer, physicsClientId=c))
        return VehicleState(
            self.time,
            self._pose,
            self._base_z,
            float(cy * v_base[0] + sy * v_base[1]),
            float(-sy * v_base[0] + cy * v_base[1]),
            float(ang[2]),
            bicycle_angle(left, right),
        )

    def laser_pose(self) -> Pose2D:
        """The laser's planar pose in the world [m, m, rad]."""
        p = self._pose
        return Pose2D(p.x + self.vehicle.laser_x * math.cos(p.yaw), p.y + self.vehicle.laser_x * math.sin(p.yaw), p.yaw)

    def scan(self) -> np.ndarray:
        """One scan now: ranges (num_beams,) [m], beams at :meth:`LaserConfig.angles`; +inf for no hit within
        range_max, -inf for a hit closer than range_min (REP 117).

        The scanner is ideal-planar: its beams stay horizontal at ``laser_z`` whatever the chassis' pitch and
        roll, so that braking never makes it see the ground. All beams go into one ``rayTestBatch``; each beam ends
        where it leaves the obstacles' bounding box (grown by ``RAY_MARGIN``) when that is nearer than range_max:
        Bullet walks a ray's whole length through the mesh, so shorter rays are cheaper and hit the same.
        """
        laser = self.config.laser
        origin = self.laser_pose()
        a = origin.yaw + self._angles
        cos, sin = np.cos(a), np.sin(a)
        lengths = self._beam_lengths(origin, cos, sin)
        z = self.vehicle.laser_z
        starts = np.empty((len(a), 3))
        starts[:] = (origin.x, origin.y, z)
        ends = np.column_stack([origin.x + lengths * cos, origin.y + lengths * sin, np.full(len(a), z)])
        hits = pybullet.rayTestBatch(
            starts,
            ends,
            numThreads=self.config.ray_threads,
            collisionFilterMask=_OBSTACLE_GROUP,
            physicsClientId=self._client,
        )
        true = np.array([h[2] if h[0] >= 0 else math.inf for h in hits]) * lengths
        noise = self.rng.normal(0.0, laser.noise_std, len(a)) if laser.noise_std > 0.0 else 0.0
        ranges = np.clip(true + noise, laser.range_min, laser.range_max)
        ranges[~np.isfinite(true)] = math.inf
        ranges[true < laser.range_min] = -math.inf
        return ranges

    def _beam_lengths(self, origin: Pose2D, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
        """Per beam, the distance [m] at which it leaves the obstacles' bounding box grown by RAY_MARGIN (slab
        method: the nearest far-side crossing of the x and y slabs), capped at range_max; a short stub for beams
        that never meet the box.
        """
        range_max = self.config.laser.range_max
        if self._extent is None:
            return np.full(len(cos), range_max)
        x0, y0, x1, y1 = self._extent
        with np.errstate(divide='ignore', invalid='ignore'):
            tx = np.where(
                cos > 0,
                (x1 + RAY_MARGIN - origin.x) / cos,
                np.where(cos < 0, (x0 - RAY_MARGIN - origin.x) / cos, np.inf),
            )
            ty = np.where(
                sin > 0,
                (y1 + RAY_MARGIN - origin.y) / sin,
                np.where(sin < 0, (y0 - RAY_MARGIN - origin.y) / sin, np.inf),
            )
        return np.clip(np.minimum(tx, ty), 1e-3, range_max)

    # --- bookkeeping ---------------------------------------------------------------------------------------

    def _record(self) -> None:
        p = self._pose
        self.trajectory.append((self.time, p.x, p.y, p.yaw, self._ramp.speed, self._servo.angle))

    def world_shapes(self) -> tuple[tuple[Box, ...], tuple[Cylinder, ...]]:
        """Every static obstacle as planar shapes (boxes incl. walls and map boxes, cylinders), for plots."""
        return self.scenario.world.shapes()

    @property
    def obstacle_height(self) -> float:
        """Height of every obstacle [m]."""
        return OBSTACLE_HEIGHT

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self._client is not None and self._client >= 0:
            pybullet.disconnect(self._client)
            self._client = -1

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown pybullet may be gone
            self.close()
