import math

import pytest
import yaml

from vphmpc_ros.core.vehicle import VehicleConfigError, load_vehicle, vehicle_from_dict, vehicle_path


def test_manta_matches_table_one_of_the_paper():
    manta = load_vehicle('manta')
    assert manta.track == pytest.approx(0.35)
    assert manta.wheel_radius == pytest.approx(0.09)
    assert manta.wheelbase == pytest.approx(0.6)
    assert manta.max_steering_angle == pytest.approx(math.radians(30.0))
    assert manta.max_steering_rate == pytest.approx(math.radians(70.0))
    assert manta.max_motor_torque == pytest.approx(60.0)
    # tightest turn of the rear axle: L / tan(30 deg) = 0.6 / 0.57735 = 1.0392 m
    assert manta.min_turning_radius == pytest.approx(1.0392, abs=1e-4)


def test_f1tenth_matches_the_issue():
    car = load_vehicle('f1tenth')
    assert (car.wheelbase, car.body_width, car.body_length) == pytest.approx((0.3302, 0.31, 0.58))
    assert (car.max_steering_angle, car.max_steering_rate) == pytest.approx((0.4189, 3.2))


def test_vehicle_path_is_accepted(tmp_path):
    data = yaml.safe_load(vehicle_path('manta').read_text())
    path = tmp_path / 'custom.yaml'
    path.write_text(yaml.safe_dump({**data, 'name': 'custom', 'wheelbase': 1.2}))
    assert load_vehicle(str(path)).wheelbase == 1.2


@pytest.mark.parametrize(
    ('field', 'value', 'message'),
    [
        ('wheelbase', None, "missing field 'wheelbase'"),
        ('wheelbase', -1.0, "'wheelbase' must be > 0"),
        ('max_steering_angle', 'fast', "'max_steering_angle' must be a finite number"),
        ('max_steering_angle', 2.0, "'max_steering_angle' must be < pi/2"),
        ('mass', float('nan'), "'mass' must be a finite number"),
        ('colour', 'red', 'unknown field'),
    ],
)
def test_bad_vehicle_fields_are_named(field, value, message):
    data = yaml.safe_load(vehicle_path('manta').read_text())
    if value is None:
        del data[field]
    else:
        data[field] = value
    with pytest.raises(VehicleConfigError, match=message.replace('(', r'\(')) as info:
        vehicle_from_dict(data, 'bad.yaml')
    assert str(info.value).startswith('bad.yaml:')


def test_unknown_vehicle_name_is_a_clear_error():
    with pytest.raises(VehicleConfigError, match='no such file'):
        load_vehicle('no_such_vehicle')
