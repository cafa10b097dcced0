"""The message packages the PyPI wheels lack must be upstream's, field for field: same type hashes."""

import json
from pathlib import Path

import ackermann_msgs.msg
import pytest
import tf2_msgs.msg
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROOT = Path(__file__).resolve().parents[2]

# RIHS01 hashes of the upstream Jazzy packages (ros-drivers/ackermann_msgs and ros2/geometry2), as published in
# the upstream generated code and golden-hash tests.
UPSTREAM_HASHES = {
    'ackermann_msgs/msg/AckermannDriveStamped': (
        'RIHS01_48ca7612a08d3bb72744fd98b71b7cf2ea24c6ad50fa4e1aa0bbad963c90d8cf'
    ),
    'tf2_msgs/msg/TFMessage': 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087',
}


def test_vendored_sources_hash_like_upstream():
    """Hash the vendored .msg sources independently of rosidl (rosbags' RIHS01 implementation)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in ('AckermannDrive', 'AckermannDriveStamped'):
        text = (ROOT / 'interfaces' / 'ackermann_msgs' / 'msg' / f'{name}.msg').read_text()
        types.update(get_types_from_msg(text, f'ackermann_msgs/msg/{name}'))
    store.register(types)
    assert (
        store.hash_rihs01('ackermann_msgs/msg/AckermannDriveStamped')
        == UPSTREAM_HASHES['ackermann_msgs/msg/AckermannDriveStamped']
    )
    text = (ROOT / 'interfaces' / 'tf2_msgs' / 'msg' / 'TFMessage.msg').read_text()
    fresh = get_typestore(Stores.EMPTY)
    fresh.register(get_typestore(Stores.ROS2_JAZZY).fielddefs | get_types_from_msg(text, 'tf2_msgs/msg/TFMessage'))
    assert fresh.hash_rihs01('tf2_msgs/msg/TFMessage') == UPSTREAM_HASHES['tf2_msgs/msg/TFMessage']


@pytest.mark.parametrize('module', [ackermann_msgs.msg, tf2_msgs.msg])
def test_importable_packages_carry_upstream_hashes(module):
    """Whatever provides the packages (the venv build or apt), the installed type descriptions match upstream."""
    share = Path(module.__file__).resolve()
    while share.name not in ('lib', 'local') and share.parent != share:
        share = share.parent
    package = module.__name__.split('.')[0]
    descriptions = list((share.parent / 'share' / package / 'msg').glob('*.json'))
    assert descriptions, f'no type descriptions installed for {package}'
    found = {}
    for path in descriptions:
        data = json.loads(path.read_text())
        for entry in data['type_hashes']:
            found[entry['type_name']] = entry['hash_string']
    for type_name, expected in UPSTREAM_HASHES.items():
        if type_name.startswith(package):
            assert found[type_name] == expected


def test_fields_as_upstream():
    drive = ackermann_msgs.msg.AckermannDriveStamped()
    assert drive.get_fields_and_field_types() == {'header': 'std_msgs/Header', 'drive': 'ackermann_msgs/AckermannDrive'}
    assert ackermann_msgs.msg.AckermannDrive.get_fields_and_field_types() == {
        'steering_angle': 'float',
        'steering_angle_velocity': 'float',
        'speed': 'float',
        'acceleration': 'float',
        'jerk': 'float',
    }
    assert tf2_msgs.msg.TFMessage.get_fields_and_field_types() == {
        'transforms': 'sequence<geometry_msgs/TransformStamped>'
    }


def test_vendored_sources_are_hidden_from_colcon():
    assert (ROOT / 'interfaces' / 'COLCON_IGNORE').is_file()
