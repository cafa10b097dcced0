"""Vehicle descriptions shared by the controller and the simulator.

A vehicle is described once, in ``config/vehicles/<name>.yaml``; :func:`load_vehicle` reads and validates
such a file into a :class:`VehicleParams`. ``base_link`` is the centre of the rear axle, the reference point
of the kinematic bicycle model (paper eq. 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

from vphmpc_ros.core.paths import resolve_config_file


class VehicleConfigError(ValueError):
    """A vehicle file is missing, unreadable, or has a missing or invalid field."""


@dataclass(frozen=True)
class VehicleParams:
    """Geometry and actuator limits of a car-like vehicle. All values in SI units."""

    name: str
    wheelbase: float  # [m]
    track: float  # [m]
    wheel_radius: float  # [m]
    wheel_width: float  # [m]
    max_steering_angle: float  # [rad]
    max_steering_rate: float  # [rad/s]
    max_motor_torque: float  # [N*m] per driven wheel
    max_speed: float  # [m/s]
    max_acceleration: float  # [m/s^2]
    max_deceleration: float  # [m/s^2]
    body_length: float  # [m]
    body_width: float  # [m]
    body_height: float  # [m]
    body_rear_overhang: float  # [m] chassis extent behind the rear axle
    mass: float  # [kg]
    laser_x: float  # [m] laser position ahead of base_link
    laser_z: float  # [m] laser height above the ground

    @property
    def half_width(self) -> float:
        """Half the body width [m]."""
        return 0.5 * self.body_width

    @property
    def min_turning_radius(self) -> float:
        """Radius of the tightest circle the rear axle can drive, L / tan(delta_max) [m]."""
        return self.wheelbase / math.tan(self.max_steering_angle)


_POSITIVE = {f.name for f in fields(VehicleParams)} - {'name', 'laser_x', 'body_rear_overhang'}


def vehicle_path(name_or_path: str | Path) -> Path:
    """Resolve a vehicle name (``manta`` -> ``config/vehicles/manta.yaml``) or a path to a YAML file."""
    path = resolve_config_file(name_or_path, 'vehicles')
    if not path.is_file():
        raise VehicleConfigError(f'vehicle {str(name_or_path)!r}: no such file {path}')
    return path


def vehicle_from_dict(data: dict, source: str = '<dict>') -> VehicleParams:
    """Validate a mapping into :class:`VehicleParams`; errors name ``source`` and the field."""
    if not isinstance(data, dict):
        raise VehicleConfigError(f'{source}: expected a mapping of vehicle fields')
    values = {}
    for f in fields(VehicleParams):
        if f.name not in data:
            raise VehicleConfigError(f'{source}: missing field {f.name!r}')
        value = data[f.name]
        if f.name == 'name':
            if not isinstance(value, str) or not value:
                raise VehicleConfigError(f"{source}: field 'name' must be a non-empty string")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise VehicleConfigError(f'{source}: field {f.name!r} must be a finite number, got {value!r}')
            value = float(value)
            if f.name in _POSITIVE and value <= 0.0:
                raise VehicleConfigError(f'{source}: field {f.name!r} must be > 0, got {value}')
        values[f.name] = value
    unknown = set(data) - set(values)
    if unknown:
        raise VehicleConfigError(f'{source}: unknown field(s) {sorted(unknown)}')
    if values['max_steering_angle'] >= math.pi / 2:
        raise VehicleConfigError(f"{source}: field 'max_steering_angle' must be < pi/2 rad")
    return VehicleParams(**values)


def load_vehicle(name_or_path: str | Path) -> VehicleParams:
    """Load ``config/vehicles/<name>.yaml`` (or a YAML path) into :class:`VehicleParams`."""
    path = vehicle_path(name_or_path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise VehicleConfigError(f'{path}: cannot read vehicle file: {exc}') from exc
    return vehicle_from_dict(data, str(path))
