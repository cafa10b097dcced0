"""Bags as ROS 2 Jazzy's rosbag2 reads them: type hashes, message definitions, metadata version 9 and QoS."""

import json
import os
import re
import sqlite3
import sys
from pathlib import Path

import pytest
import yaml

from vphmpc_ros.recording.bag_io import (
    CONTRACT_TOPICS,
    SENSOR_DATA_QOS,
    BagError,
    TopicQos,
    add_topic,
    open_writer,
    read_episode_info,
    typestore,
)


def installed_type_hash(msgtype: str) -> str:
    """The RIHS01 hash that rosidl generated for the installed package (share/<pkg>/msg/<Name>.json)."""
    package, _, name = msgtype.split('/')
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in [*prefixes, Path(sys.prefix)]:
        description = prefix / 'share' / package / 'msg' / f'{name}.json'
        if description.is_file():
            hashes = json.loads(description.read_text())['type_hashes']
            return next(h['hash_string'] for h in hashes if h['type_name'] == msgtype)
    raise AssertionError(f'{msgtype}: no installed type description')


README = Path(__file__).resolve().parents[2] / 'README.md'


def readme_topic_table():
    """(topic, pkg/msg/Type, QoS) rows of the README's topic table, the contract between the nodes."""
    rows = re.findall(r'^\| `(/[^`]+)` \| `([^`/]+)/([^`]+)` \| ([^|]+) \|', README.read_text(), re.MULTILINE)
    table = []
    for topic, package, name, qos in rows:
        qos = qos.strip()
        if qos == '`qos_profile_sensor_data`':
            parsed = SENSOR_DATA_QOS
        else:
            depth = int(re.search(r'depth (\d+)', qos).group(1))
            parsed = TopicQos(reliable='reliable' in qos, transient_local='transient local' in qos, depth=depth)
        table.append((topic, f'{package}/msg/{name}', parsed))
    return table


def test_the_recorded_topics_are_the_readme_contract():
    table = readme_topic_table()
    assert len(table) == 14
    assert sorted((s.name, s.msgtype, s.qos) for s in CONTRACT_TOPICS) == sorted(table)


RECORDED_TYPES = sorted({s.msgtype for s in CONTRACT_TOPICS} | {'ackermann_msgs/msg/AckermannDrive'})


@pytest.mark.parametrize('msgtype', RECORDED_TYPES)
def test_typestore_hashes_equal_the_installed_type_descriptions(msgtype):
    assert typestore().hash_rihs01(msgtype) == installed_type_hash(msgtype)


def write_contract_bag(path, storage):
    writer = open_writer(path, storage)
    for spec in CONTRACT_TOPICS:
        add_topic(writer, spec.name, spec.msgtype, spec.qos)
    writer.close()
    return path


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_metadata_is_rosbag2_version_9_with_the_contracts_qos_and_hashes(tmp_path, storage):
    bag = write_contract_bag(tmp_path / 'bag', storage)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == storage
    assert all((bag / name).is_file() for name in info['relative_file_paths'])
    topics = {t['topic_metadata']['name']: t['topic_metadata'] for t in info['topics_with_message_count']}
    assert set(topics) == {s.name for s in CONTRACT_TOPICS}
    for spec in CONTRACT_TOPICS:
        meta = topics[spec.name]
        assert meta['type'] == spec.msgtype and meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'] == installed_type_hash(spec.msgtype)
    # version 9 writes the profiles as a YAML list with rmw's policy names (rmw_qos_*_from_str)
    (scan,) = topics['/scan']['offered_qos_profiles']
    assert (scan['reliability'], scan['durability'], scan['history'], scan['depth']) == (
        'best_effort',
        'volatile',
        'keep_last',
        5,
    )  # qos_profile_sensor_data
    for latched in ('/goal_pose', '/sim/episode'):
        (qos,) = topics[latched]['offered_qos_profiles']
        assert (qos['reliability'], qos['durability'], qos['depth']) == ('reliable', 'transient_local', 1)
    (drive,) = topics['/drive']['offered_qos_profiles']
    assert (drive['reliability'], drive['durability'], drive['depth']) == ('reliable', 'volatile', 10)
    assert topics['/tf']['offered_qos_profiles'][0]['depth'] == 100


def test_sqlite3_bag_carries_the_message_definitions(tmp_path):
    bag = write_contract_bag(tmp_path / 'bag', 'sqlite3')
    with sqlite3.connect(bag / 'bag.db3') as db:
        rows = dict(db.execute('SELECT topic_type, encoded_message_definition FROM message_definitions'))
    assert 'float32 steering_angle' in rows['ackermann_msgs/msg/AckermannDriveStamped']
    assert 'float32[] ranges' in rows['sensor_msgs/msg/LaserScan']


def test_a_bag_is_never_overwritten_and_storages_are_checked(tmp_path):
    (tmp_path / 'taken').mkdir()
    with pytest.raises(BagError, match='exists already'):
        open_writer(tmp_path / 'taken', 'mcap')
    with pytest.raises(BagError, match="unknown bag storage 'zip'"):
        open_writer(tmp_path / 'new', 'zip')
    assert not (tmp_path / 'new').exists()


def test_episode_info_is_read_when_present(tmp_path):
    assert read_episode_info(tmp_path) is None
    (tmp_path / 'episode.json').write_text(
        json.dumps(
            {
                'scenario': '/abs/paper_like.yaml',
                'controller': 'vph_only',
                'seed': 4,
                'vehicle': 'manta',
                'result': {'outcome': 'timeout'},
            }
        )
    )
    info = read_episode_info(tmp_path)
    assert (info.scenario, info.controller, info.seed, info.vehicle, info.result) == (
        Path('/abs/paper_like.yaml'),
        'vph_only',
        4,
        'manta',
        {'outcome': 'timeout'},
    )
    (tmp_path / 'episode.json').write_text('{not json')
    with pytest.raises(BagError, match='episode.json: unreadable'):
        read_episode_info(tmp_path)


def test_installed_interfaces_stand_in_for_the_vendored_ones(monkeypatch, tmp_path):
    """In a colcon install there is no interfaces/ folder: the .msg files come from share/ackermann_msgs."""
    import vphmpc_ros.recording.bag_io as bag_io

    monkeypatch.setattr(bag_io, 'VENDORED_INTERFACES', tmp_path / 'not_there')
    bag_io.typestore.cache_clear()
    try:
        assert bag_io.interface_msg_dir('ackermann_msgs').parent.parent.name == 'share'
        stamped = 'ackermann_msgs/msg/AckermannDriveStamped'
        assert bag_io.typestore().hash_rihs01(stamped) == installed_type_hash(stamped)
    finally:
        bag_io.typestore.cache_clear()
