"""recorder_node: records the stack's topics to a rosbag2 bag (MCAP or sqlite3) with ``rosbags``.

Subscriptions take the serialised CDR bytes (``raw=True``) and hand them, stamped with the receive time on the
node's clock (sim time with ``use_sim_time``), to :class:`~vphmpc_ros.recording.bag_recorder.BagRecorder`, which
writes them on its own thread. Topics of the README's contract get its types and QoS; any other topic is subscribed
once discovery shows a publisher, with the type and a QoS compatible with the publishers it finds. On shutdown
(SIGINT, SIGTERM, Ctrl-C) the queue is drained and the bag closed, so it is always readable; the counts (received vs
written, per topic) are logged then and reported on ``/diagnostics`` every ``diagnostic_period``.

Parameters (read-only; config/recorder.yaml): ``output`` (bag folder to create), ``storage`` (``mcap`` |
``sqlite3``), ``topics``, ``diagnostic_period`` [s].
"""

from __future__ import annotations

import importlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

from vphmpc_ros.recording.bag_io import (
    CONTRACT_BY_NAME,
    DEFAULT_STORAGE,
    DEFAULT_TOPICS,
    STORAGES,
    BagError,
    TopicQos,
    TopicSpec,
    check_recordable,
)
from vphmpc_ros.recording.bag_recorder import BagRecorder, RecorderReport
from vphmpc_ros.ros.conversions import diagnostics_to_msg
from vphmpc_ros.ros.events import advertise
from vphmpc_ros.ros.node_main import run_node
from vphmpc_ros.ros.params import ParameterError, ParamSpec, declare_params

#: History kept per subscription between executor turns; deep enough for bursts of a lock-step run at many
#: times real time. The recorder's QoS stays compatible: depth does not take part in QoS matching.
SUBSCRIPTION_DEPTH = 1000  # [messages]
DISCOVERY_PERIOD = 0.5  # [s] wall time between looks for publishers of topics outside the contract

PARAMS = (
    ParamSpec(
        'output',
        '',
        'bag folder to create; it must not exist. Empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory',
        read_only=True,
    ),
    ParamSpec('storage', DEFAULT_STORAGE, f'rosbag2 storage plugin: {" or ".join(STORAGES)}', read_only=True),
    ParamSpec(
        'topics',
        list(DEFAULT_TOPICS),
        "absolute names of the topics to record; types and QoS of the README's topics are known, others are discovered",
        read_only=True,
    ),
    ParamSpec(
        'diagnostic_period',
        1.0,
        'period of the /diagnostics report, in wall time (it goes on while sim time stands still)',
        's',
        0.1,
        60.0,
        read_only=True,
    ),
)


@dataclass(frozen=True)
class RecorderConfig:
    """Validated parameters of the recorder."""

    output: Path
    storage: str
    topics: tuple[str, ...]
    diagnostic_period: float  # [s] wall time


def build_config(values: dict[str, Any], now: float | None = None) -> RecorderConfig:
    """Parameter values -> :class:`RecorderConfig`; ``ParameterError`` naming the parameter when invalid."""
    storage = values['storage']
    if storage not in STORAGES:
        raise ParameterError(f"parameter 'storage': {storage!r} is not one of {sorted(STORAGES)}")
    topics = tuple(values['topics'])
    if not topics:
        raise ParameterError("parameter 'topics': give at least one topic")
    for topic in topics:
        if not isinstance(topic, str) or not topic.startswith('/') or topic.endswith('/') or ' ' in topic:
            raise ParameterError(f"parameter 'topics': {topic!r} is not an absolute topic name")
    if len(set(topics)) != len(topics):
        raise ParameterError("parameter 'topics': a topic is listed twice")
    output = values['output'] or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now))
    return RecorderConfig(
        output=Path(output).absolute(), storage=storage, topics=topics, diagnostic_period=values['diagnostic_period']
    )


def subscription_qos(qos: TopicQos) -> QoSProfile:
    """The recorder's subscription QoS for a topic offered with ``qos``: same reliability and durability
    (a best-effort reader matches sensor-data publishers, a transient-local one gets the latched goal), and a
    deep keep-last history.
    """
    return QoSProfile(
        history=QoSHistoryPolicy.KEEP_LAST,
        depth=SUBSCRIPTION_DEPTH,
        reliability=QoSReliabilityPolicy.RELIABLE if qos.reliable else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else QoSDurabilityPolicy.VOLATILE,
    )


def offered_qos_of(publishers) -> TopicQos:
    """The QoS to record for a discovered topic, from its publishers' ``TopicEndpointInfo``: reliable unless one
    publisher is best effort, transient local only if all are (so that the subscription matches every one).
    """
    profiles = [p.qos_profile for p in publishers]
    reliable = all(p.reliability == QoSReliabilityPolicy.RELIABLE for p in profiles)
    transient_local = all(p.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    depth = max((p.depth for p in profiles if p.history == QoSHistoryPolicy.KEEP_LAST and p.depth > 0), default=10)
    return TopicQos(reliable=reliable, transient_local=transient_local, depth=depth)


def message_class(msgtype: str):
    """``'pkg/msg/Name'`` -> the rclpy message class; ``BagError`` when it is not installed."""
    package, _, name = msgtype.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise BagError(f'message type {msgtype} is not installed: {exc}') from exc


class RecorderNode(Node):
    """Records topics to a rosbag2 bag; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__('recorder_node', **kwargs)
        self.config = build_config(declare_params(self, PARAMS))
        contract = [CONTRACT_BY_NAME[t] for t in self.config.topics if t in CONTRACT_BY_NAME]
        self._pending = [t for t in self.config.topics if t not in CONTRACT_BY_NAME]
        self._recorder = BagRecorder(self.config.output, self.config.storage, contract)
        self._summary_logged = False
        try:
            for spec in contract:
                self._subscribe(spec)
            self._diagnostics = advertise(self, DiagnosticArray, '/diagnostics', 10)
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(self.config.diagnostic_period, self._publish_diagnostics, clock=steady)
            self._discovery_timer = (
                self.create_timer(DISCOVERY_PERIOD, self._discover, clock=steady) if self._pending else None
            )
        except BaseException:  # e.g. Ctrl-C during start-up: the bag must still be closed
            self._recorder.close()
            raise
        self.get_logger().info(
            f'recording {len(self.config.topics)} topics to {self.config.output} ({self.config.storage})'
            + (f'; waiting for publishers of {", ".join(self._pending)}' if self._pending else '')
        )

    def _subscribe(self, spec: TopicSpec) -> None:
        """Subscribe ``spec.name`` with raw (CDR) delivery, each message stamped with its receive time."""
        submit, clock = self._recorder.submit, self.get_clock()

        def on_message(data: bytes, topic: str = spec.name) -> None:
            submit(topic, clock.now().nanoseconds, data)

        def on_incompatible_qos(event, topic: str = spec.name) -> None:
            self._recorder.count_incompatible(topic)
            self.get_logger().warning(
                f"{topic}: a publisher offers a QoS incompatible with the recorder's "
                f'(policy {event.last_policy_kind}); its messages are not recorded'
            )

        def on_lost(event, topic: str = spec.name) -> None:  # samples DDS reports lost before they reached us
            self._recorder.count_lost(topic, event.total_count_change)

        events = SubscriptionEventCallbacks(
            incompatible_qos=on_incompatible_qos, message_lost=on_lost, use_default_callbacks=False
        )  # see vphmpc_ros/ros/events.py
        self.create_subscription(
            message_class(spec.msgtype),
            spec.name,
            on_message,
            subscription_qos(spec.qos),
            raw=True,
            event_callbacks=events,
        )

    def _discover(self) -> None:
        """Subscribe the pending topics that now have publishers of one known type."""
        types = dict(self.get_topic_names_and_types())
        for topic in list(self._pending):
            if topic not in types:
                continue
            self._pending.remove(topic)
            try:
                if len(types[topic]) != 1:
                    raise BagError(f'it has several types {types[topic]}')
                publishers = self.get_publishers_info_by_topic(topic)
                if not publishers:
                    self._pending.append(topic)  # only subscribers so far
                    continue
                spec = TopicSpec(topic, types[topic][0], offered_qos_of(publishers))
                check_recordable(spec)
                message_class(spec.msgtype)
            except BagError as exc:
                self.get_logger().error(f'{topic}: not recorded: {exc}')
                continue
            self._recorder.add_topic(spec)
            self._subscribe(spec)
            self.get_logger().info(f'{topic}: discovered as {spec.msgtype}, recording')
        if not self._pending and self._discovery_timer is not None:
            self.destroy_timer(self._discovery_timer)
            self._discovery_timer = None

    def _publish_diagnostics(self) -> None:
        """Counts on /diagnostics: totals, then ``received <topic>`` / ``written <topic>`` (see RecorderReport)."""
        report = self.report()
        self._diagnostics.publish(
            diagnostics_to_msg(
                self.get_name(),
                report.level,
                report.message,
                report.values(),
                self.get_clock().now().to_msg(),
                str(self.config.output),
            )
        )

    def report(self) -> RecorderReport:
        """The recorder's counts now."""
        return self._recorder.report()

    def close_bag(self) -> RecorderReport:
        """Drain the queue, close the bag and log the counts once; return the final report."""
        report = self._recorder.close()
        if not self._summary_logged:
            self._summary_logged = True
            # after a signal the context is shut down and the node's logger could not reach /rosout
            logger = self.get_logger() if self.context.ok() else get_logger(f'{self.get_name()}.exit')
            (logger.error if report.error or report.dropped else logger.info)(f'closed {report.summary()}')
        return report

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.close_bag()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; exit code 0, 1 after a write error, 2 for an invalid configuration
    (bad parameter, existing output folder).
    """
    return run_node('recorder_node', RecorderNode, args, finish=lambda node: 1 if node.close_bag().error else 0)


if __name__ == '__main__':
    sys.exit(main())
