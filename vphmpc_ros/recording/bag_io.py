"""rosbag2 bags of this package, written and read with ``rosbags``: the typestore, the recorded-topic contract,
and the ``episode.json`` sidecar a run leaves in its bag folder.

Pure (no rclpy): the recorder node, the plotting tool and the tests share it. Bags are rosbag2 metadata version 9
(ROS 2 Jazzy's): ``offered_qos_profiles`` as a YAML list with enum names, ``type_description_hash`` (RIHS01) and
the message definitions per type, so that ``ros2 bag info`` and ``ros2 bag play`` of a Jazzy install accept them.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

#: rosbag2 metadata version written: 9 is ROS 2 Jazzy's (8 would be Iron's).
METADATA_VERSION: Literal[9] = 9
#: Storage plugins by the names ``ros2 bag record -s`` uses.
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
DEFAULT_STORAGE = 'mcap'
#: The sidecar file the episode runner writes into the bag folder once the recorder has closed the bag.
EPISODE_FILE = 'episode.json'
#: Interface packages vendored in the source tree because the PyPI wheels lack them (not installed by colcon).
VENDORED_INTERFACES = Path(__file__).resolve().parents[2] / 'interfaces'


class BagError(ValueError):
    """A bag or its sidecar file is missing, unreadable, or lacks what was asked for."""


@dataclass(frozen=True)
class TopicQos:
    """The QoS a topic's publisher offers (README topic table); deadline, lifespan, liveliness: rclpy defaults."""

    reliable: bool
    transient_local: bool
    depth: int


SENSOR_DATA_QOS = TopicQos(reliable=False, transient_local=False, depth=5)  # rclpy qos_profile_sensor_data
RELIABLE_QOS = TopicQos(reliable=True, transient_local=False, depth=10)
LATCHED_QOS = TopicQos(reliable=True, transient_local=True, depth=1)
TF_QOS = TopicQos(reliable=True, transient_local=False, depth=100)
TF_STATIC_QOS = TopicQos(reliable=True, transient_local=True, depth=100)  # as static broadcasters (and tf2) have it


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the contract: name, ROS 2 type name (``pkg/msg/Name``) and offered QoS."""

    name: str
    msgtype: str
    qos: TopicQos


#: The README's topic table: every topic of the stack, in the order the recorder lists them.
CONTRACT_TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec('/scan', 'sensor_msgs/msg/LaserScan', SENSOR_DATA_QOS),
    TopicSpec('/odom', 'nav_msgs/msg/Odometry', RELIABLE_QOS),
    TopicSpec('/goal_pose', 'geometry_msgs/msg/PoseStamped', LATCHED_QOS),
    TopicSpec('/vph/status', 'diagnostic_msgs/msg/DiagnosticArray', RELIABLE_QOS),
    TopicSpec('/vph/desired_heading', 'geometry_msgs/msg/PoseStamped', RELIABLE_QOS),
    TopicSpec('/vph/histogram', 'sensor_msgs/msg/LaserScan', SENSOR_DATA_QOS),
    TopicSpec('/vph/markers', 'visualization_msgs/msg/MarkerArray', RELIABLE_QOS),
    TopicSpec('/drive', 'ackermann_msgs/msg/AckermannDriveStamped', RELIABLE_QOS),
    TopicSpec('/mpc/predicted_path', 'nav_msgs/msg/Path', RELIABLE_QOS),
    TopicSpec('/tf', 'tf2_msgs/msg/TFMessage', TF_QOS),
    TopicSpec('/tf_static', 'tf2_msgs/msg/TFMessage', TF_STATIC_QOS),
    TopicSpec('/clock', 'rosgraph_msgs/msg/Clock', RELIABLE_QOS),
    TopicSpec('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', RELIABLE_QOS),
    TopicSpec('/sim/episode', 'diagnostic_msgs/msg/DiagnosticArray', LATCHED_QOS),
)
CONTRACT_BY_NAME: dict[str, TopicSpec] = {spec.name: spec for spec in CONTRACT_TOPICS}
DEFAULT_TOPICS: tuple[str, ...] = tuple(spec.name for spec in CONTRACT_TOPICS)


@functools.cache
def typestore() -> Typestore:
    """The typestore: rosbags' ROS 2 Jazzy store plus the contract's packages it lacks (ackermann_msgs), read from
    their .msg files (see :func:`interface_msg_dir`).

    The hashes it computes equal the installed packages' type description hashes (a unit test checks).
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    lacking = sorted({spec.msgtype.split('/')[0] for spec in CONTRACT_TOPICS if spec.msgtype not in store.fielddefs})
    types: dict = {}
    for package in lacking:
        folder = interface_msg_dir(package)
        for msg_file in sorted(folder.glob('*.msg')) if folder else ():
            types.update(get_types_from_msg(msg_file.read_text(), f'{package}/msg/{msg_file.stem}'))
    store.register(types)
    return store


def interface_msg_dir(package: str) -> Path | None:
    """The ``msg/`` folder of an interface package: the source tree's vendored copy (``interfaces/``), else the
    installed ``share/<package>/msg`` of a prefix on ``AMENT_PREFIX_PATH`` or of this Python environment.
    """
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    candidates = [
        VENDORED_INTERFACES / package / 'msg',
        *(p / 'share' / package / 'msg' for p in prefixes),
        Path(sys.prefix) / 'share' / package / 'msg',
    ]
    return next((folder for folder in candidates if folder.is_dir()), None)


def bag_qos(qos: TopicQos) -> Qos:
    """A :class:`TopicQos` as the rosbags QoS profile stored in the bag's ``offered_qos_profiles``.

    Durations 0 are rmw's "unspecified" (the rclpy default the publishers use), liveliness system default.
    """
    unspecified = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        qos.depth,
        QosReliability.RELIABLE if qos.reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if qos.transient_local else QosDurability.VOLATILE,
        unspecified,
        unspecified,
        QosLiveliness.SYSTEM_DEFAULT,
        unspecified,
        False,
    )


def storage_plugin(storage: str) -> StoragePlugin:
    """``'mcap'`` or ``'sqlite3'`` -> the rosbags storage plugin; ``BagError`` for anything else."""
    try:
        return STORAGES[storage]
    except KeyError:
        raise BagError(f'unknown bag storage {storage!r}: expected one of {sorted(STORAGES)}') from None


def open_writer(path: Path | str, storage: str = DEFAULT_STORAGE) -> Writer:
    """A new, opened rosbag2 writer at ``path`` (which must not exist yet). Close it with ``writer.close()``."""
    path = Path(path)
    if path.exists():
        raise BagError(f'{path} exists already: a bag is never overwritten, choose a new output folder')
    writer = Writer(path, version=METADATA_VERSION, storage_plugin=storage_plugin(storage))
    writer.open()
    return writer


def check_recordable(spec: TopicSpec) -> None:
    """Raise ``BagError`` unless ``spec`` names an absolute topic of a type the typestore knows."""
    if not spec.name.startswith('/'):
        raise BagError(f'topic {spec.name!r}: expected an absolute topic name')
    if spec.msgtype not in typestore().fielddefs:
        raise BagError(f'topic {spec.name}: type {spec.msgtype} is unknown to the bag typestore')


def add_topic(writer: Writer, name: str, msgtype: str, qos: TopicQos) -> Connection:
    """Declare a topic in the bag, with its message definition, RIHS01 type hash and offered QoS."""
    check_recordable(TopicSpec(name, msgtype, qos))
    return writer.add_connection(name, msgtype, typestore=typestore(), offered_qos_profiles=[bag_qos(qos)])


@dataclass(frozen=True)
class BagMessage:
    """One message read from a bag: topic, bag timestamp [ns] (the recorder's receive time) and the message."""

    topic: str
    timestamp: int
    msg: Any


def read_messages(bag: Path | str, topics: Iterable[str]) -> Iterator[BagMessage]:
    """Deserialised messages of ``topics`` from a bag folder (either storage), in bag-timestamp order."""
    wanted = set(topics)
    store = typestore()
    try:
        with Reader(Path(bag)) as reader:
            connections = [c for c in reader.connections if c.topic in wanted]
            for connection, timestamp, rawdata in reader.messages(connections=connections):
                yield BagMessage(connection.topic, timestamp, store.deserialize_cdr(rawdata, connection.msgtype))
    except (FileNotFoundError, ReaderError) as exc:
        raise BagError(f'{bag}: not a readable rosbag2 folder: {exc}') from exc


def stamp_seconds(stamp: Any) -> float:
    """A deserialised ``builtin_interfaces/Time`` -> seconds [s]."""
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass(frozen=True)
class EpisodeInfo:
    """What ``episode.json`` in a bag folder says about the run recorded there."""

    scenario: Path | None = None  # absolute path of the scenario YAML
    controller: str | None = None  # e.g. 'vphmpc', 'vph_only'
    seed: int | None = None
    vehicle: str | None = None  # name of the vehicle the run used
    result: dict = field(default_factory=dict)  # the runner's result (outcome, time [s], path_length [m], ...)


def read_episode_info(bag: Path | str) -> EpisodeInfo | None:
    """``BAG/episode.json`` as :class:`EpisodeInfo`, or None when the file is absent. ``BagError`` if broken."""
    path = Path(bag) / EPISODE_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise BagError(f'{path}: unreadable: {exc}') from exc
    if not isinstance(data, dict):
        raise BagError(f'{path}: expected a JSON object')
    scenario, controller, seed, vehicle, result = (
        data.get(k) for k in ('scenario', 'controller', 'seed', 'vehicle', 'result')
    )
    for key, value in (('scenario', scenario), ('controller', controller), ('vehicle', vehicle)):
        if value is not None and not isinstance(value, str):
            raise BagError(f'{path}: field {key!r} must be a string')
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise BagError(f"{path}: field 'seed' must be an integer")
    if result is not None and not isinstance(result, dict):
        raise BagError(f"{path}: field 'result' must be an object")
    return EpisodeInfo(
        scenario=None if scenario is None else Path(scenario),
        controller=controller,
        seed=seed,
        vehicle=vehicle,
        result=result or {},
    )
