"""The PyBullet world of a scenario: the physics client, the ground, every static obstacle as one triangle mesh
(boxes, walls, cylinders and the map's boxes, see :mod:`vphmpc_sim.world_mesh`), and the vehicle's body from
:func:`~vphmpc_sim.vehicle_urdf.vehicle_urdf`.

Building is in two parts so that the static part can outlive an episode: :meth:`PhysicsWorld.build` makes the
client, the ground and the obstacles from the scenario's :class:`~vphmpc_sim.scenario.World` (for a big map the
costly part); :meth:`PhysicsWorld.add_vehicle` then loads the vehicle at its start pose, and
:meth:`PhysicsWorld.remove_vehicle` takes it out again for the next episode. Lengths [m], angles [rad], world
(``odom``) frame.
"""

from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet

from vphmpc_ros.core.vehicle import VehicleParams
from vphmpc_sim.geometry import Pose2D, boxes_array, boxes_corners, cylinders_array
from vphmpc_sim.scenario import World
from vphmpc_sim.vehicle_urdf import FRONT_WHEELS, REAR_WHEELS, STEERING, vehicle_urdf
from vphmpc_sim.world_mesh import obstacle_mesh

GRAVITY = 9.81  # [m/s^2]
TYRE_FRICTION = 1.0  # [-] Coulomb friction of wheels on the ground (rubber on asphalt)
# PyBullet's default of 50 constraint solver iterations costs more per step for no visible change in the vehicle's
# motion (tools/bench_sim.py times a step)
SOLVER_ITERATIONS = 20  # [-] constraint solver iterations per step
OBSTACLE_COLOUR = (0.5, 0.5, 0.55, 1.0)  # [-] RGBA of the obstacles in the GUI
# Collision filter groups: rays test only obstacles, never the ground or the vehicle itself. Bullet's ray
# callbacks carry group 1 (btBroadphaseProxy::DefaultFilter), so obstacles must accept that group.
RAY_QUERY_GROUP, GROUND_GROUP, OBSTACLE_GROUP, VEHICLE_GROUP, WHEEL_GROUP = 1, 2, 4, 8, 16
# PyBullet lets two bodies collide when either one's group is in the other's mask (its default filter is an OR):
# the wheels have a group of their own that no obstacle's mask holds, or they touch obstacles (the vehicle's)
RAY_FILTER_MASK = OBSTACLE_GROUP  # what a laser ray may hit


class SimulatorError(RuntimeError):
    """The simulator could not start (e.g. no display for the GUI)."""


@dataclass(frozen=True)
class VehicleBody:
    """The vehicle's multibody in a :class:`PhysicsWorld`: its id and the joint indices the simulator drives."""

    body: int  # PyBullet body id
    rear_wheels: tuple[int, int]  # (left, right) driven wheel joints
    steering: tuple[int, int]  # (left, right) steering knuckle joints
    front_wheels: tuple[int, int]  # (left, right) free-rolling wheel joints
    inertial_offset: tuple[float, float, float]  # [m] the base's centre of mass in base_link


def connect(gui: bool) -> int:
    """A new PyBullet client, with a GUI window or headless (DIRECT); raises :class:`SimulatorError`."""
    if gui and sys.platform.startswith('linux') and not os.environ.get('DISPLAY'):
        # PyBullet would exit() the whole process on "cannot connect to X server"
        raise SimulatorError('gui requested but DISPLAY is not set')
    client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
    if client < 0:
        raise SimulatorError('PyBullet could not connect')
    return client


def configure_physics(client: int, physics_dt: float) -> None:
    """Fixed steps of ``physics_dt`` [s] without sub-steps, a deterministic pair order, pyramid friction (faster
    than the cone model; ``tools/bench_sim.py`` times a step), gravity along -z.
    """
    pybullet.setPhysicsEngineParameter(
        fixedTimeStep=physics_dt,
        numSubSteps=0,
        numSolverIterations=SOLVER_ITERATIONS,
        deterministicOverlappingPairs=1,
        enableConeFriction=0,
        physicsClientId=client,
    )
    pybullet.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=client)


def add_ground(client: int) -> int:
    """The ground plane z = 0 with the tyres' friction, touching only the vehicle -> body id."""
    ground = pybullet.createMultiBody(
        0.0, pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=client), physicsClientId=client
    )
    pybullet.changeDynamics(ground, -1, lateralFriction=TYRE_FRICTION, physicsClientId=client)
    pybullet.setCollisionFilterGroupMask(ground, -1, GROUND_GROUP, VEHICLE_GROUP | WHEEL_GROUP, physicsClientId=client)
    return ground


def add_obstacles(client: int, boxes: np.ndarray, cylinders: np.ndarray, visual: bool) -> int | None:
    """Every obstacle as one static mesh body that the vehicle and the rays touch -> body id, None without
    obstacles. ``boxes`` (N, 5) as :func:`~vphmpc_sim.geometry.boxes_array`, ``cylinders`` (M, 3) as
    :func:`~vphmpc_sim.geometry.cylinders_array`; ``visual`` also gives it a visual shape (for the GUI).
    """
    verts, tris = obstacle_mesh(boxes_corners(boxes) if len(boxes) else np.zeros((0, 4, 2)), cylinders)
    if not len(tris):
        return None
    mesh = dict(
        shapeType=pybullet.GEOM_MESH, vertices=verts.tolist(), indices=tris.ravel().tolist(), physicsClientId=client
    )
    visual_shape = pybullet.createVisualShape(rgbaColor=list(OBSTACLE_COLOUR), **mesh) if visual else -1
    body = pybullet.createMultiBody(0.0, pybullet.createCollisionShape(**mesh), visual_shape, physicsClientId=client)
    pybullet.setCollisionFilterGroupMask(
        body, -1, OBSTACLE_GROUP, VEHICLE_GROUP | RAY_QUERY_GROUP, physicsClientId=client
    )
    return body


def load_vehicle_body(client: int, vehicle: VehicleParams, pose: Pose2D) -> VehicleBody:
    """Load ``vehicle``'s URDF with base_link at ``pose`` (on its wheels: base_link at axle height) and set it up.

    The chassis touches the ground and the obstacles, the wheels only the ground (their outline is inside the
    chassis'). No artificial drag: PyBullet's default damping (0.04) would eat ~5 % of the motor torque at 1 m/s.
    The front wheels roll freely: PyBullet's default velocity motor on every joint is switched off there.
    """
    with tempfile.TemporaryDirectory(prefix='vphmpc_sim_') as tmp:
        urdf = Path(tmp) / f'{vehicle.name}.urdf'
        urdf.write_text(vehicle_urdf(vehicle))
        body = pybullet.loadURDF(
            str(urdf),
            [pose.x, pose.y, vehicle.wheel_radius],
            pybullet.getQuaternionFromEuler([0.0, 0.0, pose.yaw]),
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
    joints = {
        pybullet.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
        for j in range(pybullet.getNumJoints(body, physicsClientId=client))
    }
    rear = _joint_pair(joints, REAR_WHEELS)
    steering = _joint_pair(joints, STEERING)
    front = _joint_pair(joints, FRONT_WHEELS)
    links = [-1, *joints.values()]
    wheels = set(rear + front)
    for link in links:
        group, touches = (
            (WHEEL_GROUP, GROUND_GROUP) if link in wheels else (VEHICLE_GROUP, GROUND_GROUP | OBSTACLE_GROUP)
        )
        pybullet.setCollisionFilterGroupMask(body, link, group, touches, physicsClientId=client)
    for link in links:
        pybullet.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
    for j in rear + front:
        pybullet.changeDynamics(body, j, lateralFriction=TYRE_FRICTION, physicsClientId=client)
    pybullet.setJointMotorControlArray(
        body, list(front), pybullet.VELOCITY_CONTROL, forces=[0.0, 0.0], physicsClientId=client
    )
    offset = tuple(pybullet.getDynamicsInfo(body, -1, physicsClientId=client)[3])
    return VehicleBody(body, rear, steering, front, offset)


def _joint_pair(joints: dict[str, int], names: tuple[str, str]) -> tuple[int, int]:
    """The joint indices of the (left, right) joint ``names``."""
    left, right = names
    return joints[left], joints[right]


class PhysicsWorld:
    """A PyBullet client holding the ground and a scenario's static obstacles, and the vehicles added to it.

    It owns the client: :meth:`close` (or the context manager) disconnects it.
    """

    def __init__(self, client: int, ground: int, obstacles: int | None, boxes: np.ndarray, cylinders: np.ndarray):
        self.client = client
        self.ground = ground  # body id
        self.obstacles = obstacles  # body id of the obstacle mesh, None without obstacles
        self.boxes = boxes  # (N, 5) every box, wall and map box, as boxes_array
        self.cylinders = cylinders  # (M, 3) as cylinders_array

    @classmethod
    def build(cls, world: World, physics_dt: float, gui: bool = False) -> PhysicsWorld:
        """Connect a client (GUI or headless) stepping ``physics_dt`` [s] and build the ground and ``world``'s
        obstacles in it. Raises :class:`SimulatorError` when PyBullet cannot start; disconnects on any failure.
        """
        boxes, cylinders = boxes_array(world.all_boxes), cylinders_array(world.cylinders)
        client = connect(gui)
        try:
            configure_physics(client, physics_dt)
            ground = add_ground(client)
            obstacles = add_obstacles(client, boxes, cylinders, visual=gui)
        except Exception:
            pybullet.disconnect(client)
            raise
        return cls(client, ground, obstacles, boxes, cylinders)

    def holds(self, world: World) -> bool:
        """Whether this world's obstacles are exactly ``world``'s (the same boxes and cylinders, in the same order),
        so that it can serve a scenario of ``world`` without being rebuilt.
        """
        boxes, cylinders = boxes_array(world.all_boxes), cylinders_array(world.cylinders)
        return np.array_equal(boxes, self.boxes) and np.array_equal(cylinders, self.cylinders)

    def add_vehicle(self, vehicle: VehicleParams, pose: Pose2D) -> VehicleBody:
        """Load ``vehicle`` with base_link at ``pose`` (see :func:`load_vehicle_body`)."""
        return load_vehicle_body(self.client, vehicle, pose)

    def remove_vehicle(self, body: VehicleBody) -> None:
        """Take ``body`` out of the world, with its joint motors and contacts.

        Removing the vehicle and loading it again is how an episode restarts: the new body is fresh by
        construction, whereas resetting pose, velocities and joints in place would rely on every piece of Bullet's
        per-body state (contact manifolds, joint motors, sleeping) being reset too. With only the static bodies
        left after the removal, the next :meth:`add_vehicle` gets the same body id and collision-object order as
        in a fresh world, and the episode is the same bit for bit (``test/unit/test_sim_reset.py``).
        """
        pybullet.removeBody(body.body, physicsClientId=self.client)

    def obstacle_contact(self, body: int) -> tuple[float, float] | None:
        """Where ``body`` touches an obstacle now: the first contact point (penetration >= 0) on the obstacle's
        side (x, y) [m]; None without contact. Valid after a ``stepSimulation``.
        """
        if self.obstacles is None:
            return None
        for point in pybullet.getContactPoints(body, self.obstacles, physicsClientId=self.client):
            if point[8] <= 0.0:  # contact distance [m]: <= 0 touches
                return float(point[6][0]), float(point[6][1])  # position on the obstacle
        return None

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self.client >= 0:
            pybullet.disconnect(self.client)
            self.client = -1

    def __enter__(self) -> PhysicsWorld:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
