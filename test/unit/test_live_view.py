"""The live view's pure parts: the --foxglove option, the ros2msg schemas, and a port that is taken."""

from __future__ import annotations

import math
import socket
from pathlib import Path

import numpy as np
import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from vphmpc_ros.apps.foxglove_bridge import (
    DEFAULT_PORT,
    FoxgloveBridge,
    LiveViewError,
    port_argument,
    ros2msg_schema,
)
from vphmpc_ros.apps.runner import build_parser, config_from_args
from vphmpc_ros.recording.bag_io import CONTRACT_TOPICS, typestore

ROOT = Path(__file__).resolve().parents[2]
SEPARATOR = '=' * 80


# --- the --foxglove option -------------------------------------------------------------------------------------


def test_foxglove_option_defaults_to_the_foxglove_port_and_is_off_without_it():
    parser = build_parser()
    assert config_from_args(parser.parse_args(['--scenario', 'empty'])).foxglove_port is None
    assert config_from_args(parser.parse_args(['--scenario', 'empty', '--foxglove'])).foxglove_port == DEFAULT_PORT
    assert config_from_args(parser.parse_args(['--scenario', 'empty', '--foxglove', '9001'])).foxglove_port == 9001
    assert DEFAULT_PORT == 8765  # the Foxglove app's default address is ws://localhost:8765


@pytest.mark.parametrize('text', ['0', '1', '65535'])
def test_port_argument_accepts_every_port(text):
    assert port_argument(text) == int(text)


@pytest.mark.parametrize('text', ['-1', '65536', 'http', '87.5'])
def test_an_impossible_port_is_a_usage_error_naming_it(text, capsys):
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(['--scenario', 'empty', '--foxglove', text])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert '--foxglove' in err and repr(text).strip("'") in err


def test_a_port_in_use_is_refused_naming_it():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(LiveViewError, match=rf'--foxglove {port}: .*127\.0\.0\.1:{port}.*in use'):
            FoxgloveBridge(domain_id=0, port=port)


# --- schemas ---------------------------------------------------------------------------------------------------


def test_laser_scan_schema_is_its_definition_then_its_dependencies():
    """sensor_msgs/LaserScan.msg: a Header, seven float32 and two float32 arrays; Header needs Time."""
    schema = ros2msg_schema('sensor_msgs/msg/LaserScan')
    own, *dependencies = schema.split(SEPARATOR + '\n')
    assert own.splitlines()[0] == 'std_msgs/Header header'
    assert 'float32[] ranges' in own.splitlines() and 'float32[] intensities' in own.splitlines()
    assert sorted(d.splitlines()[0] for d in dependencies) == ['MSG: builtin_interfaces/Time', 'MSG: std_msgs/Header']


def test_every_contract_schema_decodes_its_cdr_as_foxglove_would():
    """An independent ros2msg parser (mcap_ros2, as Foxglove reads MCAP) builds a decoder from every schema; a
    LaserScan serialised by rosbags decodes to the values put in.
    """
    factory = DecoderFactory()  # it caches a decoder per schema id: one id per type
    types = sorted({spec.msgtype for spec in CONTRACT_TOPICS})
    decoders = {
        msgtype: factory.decoder_for(
            'cdr', Schema(id=i + 1, name=msgtype, encoding='ros2msg', data=ros2msg_schema(msgtype).encode())
        )
        for i, msgtype in enumerate(types)
    }
    assert all(decoders.values())
    store = typestore()
    LaserScan, Header, Time = (
        store.types[t] for t in ('sensor_msgs/msg/LaserScan', 'std_msgs/msg/Header', 'builtin_interfaces/msg/Time')
    )
    ranges = np.array([1.0, 2.5, math.inf], dtype=np.float32)
    scan = LaserScan(
        Header(Time(3, 500), 'laser'),
        -math.pi / 2,
        math.pi / 2,
        math.pi / 2,
        0.0,
        0.05,
        0.0,
        80.0,
        ranges,
        np.zeros(3, dtype=np.float32),
    )
    decoded = decoders['sensor_msgs/msg/LaserScan'](bytes(store.serialize_cdr(scan, 'sensor_msgs/msg/LaserScan')))
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec, decoded.header.frame_id) == (3, 500, 'laser')
    assert list(decoded.ranges) == [1.0, 2.5, math.inf]
    assert decoded.angle_max == pytest.approx(math.pi / 2)
