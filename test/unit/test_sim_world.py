"""The PyBullet world (vphmpc_sim/world.py): the static part alone, the vehicle placed at its pose and removed,
contacts, whether it holds a given set of obstacles; and
base_link from the body's centre of mass (vphmpc_sim/simulator.py)."""

import math

import pybullet
import pytest

from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_sim.geometry import Box, Cylinder, Pose2D
from vphmpc_sim.scenario import World
from vphmpc_sim.simulator import base_link_from_com, yaw_of_quaternion
from vphmpc_sim.world import PhysicsWorld

MANTA = load_vehicle('manta')  # body from 0.15 m behind base_link to 0.75 m ahead, 0.45 m wide
YAW_90 = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))  # quaternion (x, y, z, w) of a quarter turn about z


def body_count(world):
    return pybullet.getNumBodies(physicsClientId=world.client)


def test_the_static_world_has_the_ground_and_one_obstacle_mesh_and_no_vehicle():
    world = World((Box(5.0, 0.0, 0.0, 1.0, 1.0),), (Cylinder(8.0, 1.0, 0.5), Cylinder(9.0, -1.0, 0.5)))
    with PhysicsWorld.build(world, physics_dt=0.01) as physics:
        assert body_count(physics) == 2 and physics.obstacles is not None
        assert physics.boxes.shape == (1, 5) and physics.cylinders.shape == (2, 3)
    with PhysicsWorld.build(World(), physics_dt=0.01) as empty:
        assert body_count(empty) == 1 and empty.obstacles is None
        assert empty.obstacle_contact(0) is None


def test_close_disconnects_once():
    physics = PhysicsWorld.build(World(), physics_dt=0.01)
    client = physics.client
    physics.close()
    physics.close()
    assert physics.client == -1 and not pybullet.isConnected(physicsClientId=client)


def test_the_vehicle_is_placed_at_its_pose_on_its_wheels():
    with PhysicsWorld.build(World(), physics_dt=0.01) as physics:
        body = physics.add_vehicle(MANTA, Pose2D(2.0, -1.0, 0.5))
        assert body_count(physics) == 2
        com, q = pybullet.getBasePositionAndOrientation(body.body, physicsClientId=physics.client)
        x, y, z = base_link_from_com(com, q, body.inertial_offset)
    assert (x, y, z) == pytest.approx((2.0, -1.0, MANTA.wheel_radius), abs=1e-9)  # base_link at axle height
    assert yaw_of_quaternion(q) == pytest.approx(0.5)


def test_a_body_overlapping_an_obstacle_touches_it_on_the_obstacle():
    wall = Box(0.3, 0.0, 0.0, 0.2, 2.0)  # x in [0.2, 0.4], y in [-1, 1]: across the chassis
    with PhysicsWorld.build(World((wall,)), physics_dt=0.01) as physics:
        inside = physics.add_vehicle(MANTA, Pose2D(0.0, 0.0, 0.0))
        clear = physics.add_vehicle(MANTA, Pose2D(5.0, 0.0, 0.0))
        pybullet.stepSimulation(physicsClientId=physics.client)
        x, y = physics.obstacle_contact(inside.body)
        assert physics.obstacle_contact(clear.body) is None
    assert 0.2 - 1e-6 <= x <= 0.4 + 1e-6 and abs(y) <= MANTA.half_width + 1e-6


def test_the_wheels_touch_the_ground_only_and_the_chassis_the_obstacles():
    # a post 1 cm beside the chassis (|y| <= 0.225 m) at the rear axle, 6 cm from the rear left wheel's centre
    # (y = 0.175 m): inside that wheel's collision sphere (radius 0.09 m), so only the wheel could touch it
    post = Box(0.0, 0.245, 0.0, 0.1, 0.02)  # x in [-0.05, 0.05], y in [0.235, 0.255]
    with PhysicsWorld.build(World((post,)), physics_dt=0.01) as physics:
        body = physics.add_vehicle(MANTA, Pose2D(0.0, 0.0, 0.0))
        for _ in range(5):
            pybullet.stepSimulation(physicsClientId=physics.client)
        assert physics.obstacle_contact(body.body) is None
        com, q = pybullet.getBasePositionAndOrientation(body.body, physicsClientId=physics.client)
    assert base_link_from_com(com, q, body.inertial_offset)[2] == pytest.approx(MANTA.wheel_radius, abs=2e-3)


def test_holds_only_the_same_obstacles():
    boxes, cylinders = (Box(5.0, 0.0, 0.0, 1.0, 1.0),), (Cylinder(8.0, 1.0, 0.5),)
    with PhysicsWorld.build(World(boxes, cylinders), physics_dt=0.01) as physics:
        assert physics.holds(World(boxes, cylinders))
        assert not physics.holds(World(boxes, (Cylinder(8.0, 1.0, 0.6),)))  # one radius differs
        assert not physics.holds(World(boxes))
        assert not physics.holds(World())


def test_a_removed_vehicle_leaves_the_static_world_and_its_successor_takes_its_id():
    with PhysicsWorld.build(World((Box(5.0, 0.0, 0.0, 1.0, 1.0),)), physics_dt=0.01) as physics:
        first = physics.add_vehicle(MANTA, Pose2D(0.0, 0.0, 0.0))
        physics.remove_vehicle(first)
        assert body_count(physics) == 2  # the ground and the obstacle mesh
        second = physics.add_vehicle(MANTA, Pose2D(1.0, 0.0, 0.0))
        assert body_count(physics) == 3 and second.body == first.body


def test_base_link_from_the_centre_of_mass():
    # the centre of mass 0.3 m ahead of and 0.1 m above base_link; the vehicle turned a quarter left: base_link
    # is 0.3 m behind the centre of mass along -y, 0.1 m below it
    assert base_link_from_com((1.0, 2.0, 0.5), YAW_90, (0.3, 0.0, 0.1)) == pytest.approx((1.0, 1.7, 0.4))
    assert base_link_from_com((1.0, 2.0, 0.5), (0.0, 0.0, 0.0, 1.0), (0.3, 0.0, 0.1)) == pytest.approx((0.7, 2.0, 0.4))
    assert yaw_of_quaternion(YAW_90) == pytest.approx(math.pi / 2)
    assert yaw_of_quaternion((0.0, 0.0, 1.0, 0.0)) == pytest.approx(math.pi)
