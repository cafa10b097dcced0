"""A URDF of a car-like vehicle generated from :class:`~vphmpc_ros.core.vehicle.VehicleParams`.

Links: ``base_link`` (at the rear-axle centre, carrying the chassis box), two driven rear wheels, two steering
knuckles with the front wheels, and ``laser``. Assumptions beyond the vehicle file (the paper gives none):

- each wheel is a solid cylinder of mass ``WHEEL_MASS_FRACTION * mass`` (manta: 1 kg, F1TENTH: 0.14 kg);
  each knuckle weighs a tenth of a wheel;
- the chassis box is ``body_length x body_width x body_height`` with uniform density, its bottom
  ``GROUND_CLEARANCE_FRACTION * wheel_radius`` above the ground;
- base_link sits at axle height (``wheel_radius`` above the ground);
- the wheels collide as spheres of ``wheel_radius`` and only with the ground; the chassis box, whose outline
  covers the wheels of both shipped vehicles, is what touches obstacles (so contact and footprint agree).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vphmpc_ros.core.vehicle import VehicleParams

WHEEL_MASS_FRACTION = 0.04  # [-] wheel mass / chassis mass (manta: 1 kg per wheel)
KNUCKLE_MASS_FRACTION = 0.1  # [-] knuckle mass / wheel mass
GROUND_CLEARANCE_FRACTION = 0.5  # [-] chassis bottom height / wheel radius
LASER_MASS = 0.01  # [kg] the scanner head (kept tiny; a mass-less link destabilises Featherstone)

REAR_WHEELS = ('rear_left_wheel_joint', 'rear_right_wheel_joint')
STEERING = ('front_left_steering_joint', 'front_right_steering_joint')
FRONT_WHEELS = ('front_left_wheel_joint', 'front_right_wheel_joint')


@dataclass(frozen=True)
class VehicleLayout:
    """Where the generated URDF puts things, relative to base_link [m]."""

    chassis_centre: tuple[float, float, float]  # centre of the chassis box (= base link's centre of mass)
    laser: tuple[float, float, float]  # the laser frame
    wheel_mass: float  # [kg]
    knuckle_mass: float  # [kg]
    max_wheel_angle: float  # [rad] the inner wheel's angle at full lock

    def total_mass(self, vehicle: VehicleParams) -> float:
        """Chassis, four wheels, two knuckles and the laser [kg]."""
        return vehicle.mass + 4.0 * self.wheel_mass + 2.0 * self.knuckle_mass + LASER_MASS


def vehicle_layout(v: VehicleParams) -> VehicleLayout:
    """The layout :func:`vehicle_urdf` uses for ``v``."""
    clearance = GROUND_CLEARANCE_FRACTION * v.wheel_radius
    chassis_z = clearance + 0.5 * v.body_height - v.wheel_radius
    wheel_mass = WHEEL_MASS_FRACTION * v.mass
    cot = 1.0 / math.tan(v.max_steering_angle)
    inner = math.atan(1.0 / (cot - 0.5 * v.track / v.wheelbase))
    return VehicleLayout(
        chassis_centre=(0.5 * v.body_length - v.body_rear_overhang, 0.0, chassis_z),
        laser=(v.laser_x, 0.0, v.laser_z - v.wheel_radius),
        wheel_mass=wheel_mass,
        knuckle_mass=KNUCKLE_MASS_FRACTION * wheel_mass,
        max_wheel_angle=inner,
    )


def _inertial(mass: float, ixx: float, iyy: float, izz: float, xyz=(0.0, 0.0, 0.0)) -> str:
    return (
        f'<inertial><origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}"/><mass value="{mass:.6f}"/>'
        f'<inertia ixx="{ixx:.8f}" iyy="{iyy:.8f}" izz="{izz:.8f}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def _wheel_link(name: str, v: VehicleParams, mass: float) -> str:
    r, w = v.wheel_radius, v.wheel_width
    side = mass * (3.0 * r * r + w * w) / 12.0
    visual = f'<origin rpy="{math.pi / 2:.6f} 0 0"/><geometry><cylinder radius="{r:.6f}" length="{w:.6f}"/></geometry>'
    # a sphere rolls on one contact point: no contact-manifold jitter (a cylinder's manifold drifts)
    collision = f'<geometry><sphere radius="{r:.6f}"/></geometry>'
    return (
        f'<link name="{name}">{_inertial(mass, side, 0.5 * mass * r * r, side)}'
        f'<visual>{visual}<material name="black"/></visual><collision>{collision}</collision></link>'
    )


def _joint(name: str, kind: str, parent: str, child: str, xyz, axis=(0, 0, 1), limit: str = '') -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}"/><axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
        f'{limit}</joint>'
    )


def vehicle_urdf(v: VehicleParams) -> str:
    """The URDF text of vehicle ``v``: chassis on base_link, Ackermann-steered front wheels, driven rear wheels."""
    lay = vehicle_layout(v)
    m = v.mass
    lx, ly, lz = v.body_length, v.body_width, v.body_height
    chassis = (
        f'<origin xyz="{lay.chassis_centre[0]:.6f} 0 {lay.chassis_centre[2]:.6f}"/>'
        f'<geometry><box size="{lx:.6f} {ly:.6f} {lz:.6f}"/></geometry>'
    )
    chassis_inertial = _inertial(
        m, m * (ly**2 + lz**2) / 12, m * (lx**2 + lz**2) / 12, m * (lx**2 + ly**2) / 12, lay.chassis_centre
    )
    parts = [
        f'<?xml version="1.0"?>\n<robot name="{v.name}">',
        '<material name="body"><color rgba="0.9 0.5 0.1 1"/></material>',
        '<material name="black"><color rgba="0.1 0.1 0.1 1"/></material>',
        f'<link name="base_link">{chassis_inertial}'
        f'<visual>{chassis}<material name="body"/></visual><collision>{chassis}</collision></link>',
    ]
    knuckle = lay.knuckle_mass * v.wheel_radius**2 * 0.1  # [kg m^2] a small, roughly point-like part
    steer_limit = (
        f'<limit lower="{-lay.max_wheel_angle - 0.05:.6f}" upper="{lay.max_wheel_angle + 0.05:.6f}" '
        f'effort="1000" velocity="{v.max_steering_rate * 2:.6f}"/>'
    )
    wheel_limit = f'<limit effort="{v.max_motor_torque:.6f}" velocity="1000"/>'
    for side, sign in (('left', 1.0), ('right', -1.0)):
        y = sign * 0.5 * v.track
        parts.append(_wheel_link(f'rear_{side}_wheel', v, lay.wheel_mass))
        parts.append(
            _joint(
                f'rear_{side}_wheel_joint',
                'continuous',
                'base_link',
                f'rear_{side}_wheel',
                (0.0, y, 0.0),
                (0, 1, 0),
                wheel_limit,
            )
        )
        parts.append(
            f'<link name="front_{side}_knuckle">{_inertial(lay.knuckle_mass, knuckle, knuckle, knuckle)}</link>'
        )
        parts.append(
            _joint(
                f'front_{side}_steering_joint',
                'revolute',
                'base_link',
                f'front_{side}_knuckle',
                (v.wheelbase, y, 0.0),
                (0, 0, 1),
                steer_limit,
            )
        )
        parts.append(_wheel_link(f'front_{side}_wheel', v, lay.wheel_mass))
        parts.append(
            _joint(
                f'front_{side}_wheel_joint',
                'continuous',
                f'front_{side}_knuckle',
                f'front_{side}_wheel',
                (0.0, 0.0, 0.0),
                (0, 1, 0),
            )
        )
    tiny = LASER_MASS * 1e-3
    parts.append(f'<link name="laser">{_inertial(LASER_MASS, tiny, tiny, tiny)}</link>')
    parts.append(_joint('laser_joint', 'fixed', 'base_link', 'laser', lay.laser))
    parts.append('</robot>\n')
    return '\n'.join(parts)
